"""``varauto bench building``: both children run, and the ratios are what they report."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.linalg import eigsh

from varauto.benchmarks.building import laplacian, run


def test_the_reference_is_the_five_point_laplacian_of_the_free_cells():
    free = np.array([[1, 1, 0], [1, 1, 1]], dtype=bool)
    matrix = laplacian(free).toarray()
    assert matrix.shape == (5, 5) and np.allclose(matrix, matrix.T)
    assert np.allclose(np.diag(matrix), 4.0)
    assert (matrix < 0).sum() == 2 * 5  # five neighbour pairs among the free cells
    assert eigsh(laplacian(free), k=1, which="SA")[0][0] > 0  # positive definite


def test_the_building_benchmark_runs_train_from_cold_beside_one_factorisation():
    pytest.importorskip("sksparse.cholmod", reason="the reference is CHOLMOD itself")
    report = run("office", episodes=5)
    ref, ours = report["reference"], report["varauto"]
    assert ref["unknowns"] > 0 and ref["factorise_s"] > 0 and ref["peak_rss_mib"] > 0
    assert ours["wall_s"] > 0 and ours["peak_rss_mib"] > 0
    assert report["time_ratio"] == pytest.approx(ours["wall_s"] / ref["factorise_s"])
    assert report["memory_ratio"] == pytest.approx(ours["peak_rss_mib"] / ref["peak_rss_mib"])
