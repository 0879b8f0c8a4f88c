"""Segment checks: the supercover lists exactly the cells a segment touches."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.control.geometry import segment_cells, segment_free_ij

# Arbitrary floats, and quarter-cell values that hit cell edges and corners exactly.
coord = st.one_of(st.floats(-3.0, 8.0, allow_nan=False), st.integers(-12, 32).map(lambda k: k / 4))


def square_distance(r: int, c: int, a: np.ndarray, b: np.ndarray) -> float:
    """Distance between the segment a-b and the closed square of cell (r, c)."""
    ts = np.linspace(0.0, 1.0, 2001)
    pts = a + ts[:, None] * (b - a)
    d = np.maximum(np.abs(pts - (r, c)) - 0.5, 0.0)
    return float(np.min(np.hypot(d[:, 0], d[:, 1])))


@settings(max_examples=80, deadline=None)
@given(coord, coord, coord, coord)
def test_supercover_is_exactly_the_touched_cells(i0, j0, i1, j1):
    a, b = np.array([i0, j0]), np.array([i1, j1])
    cells = set(segment_cells(i0, j0, i1, j1))
    # Every point of the segment lies in a listed closed square ...
    ts = np.linspace(0.0, 1.0, 997)
    for p in a + ts[:, None] * (b - a):
        near = {(math.floor(p[0] + 0.5), math.floor(p[1] + 0.5))}
        assert near & cells
    # ... and every listed square touches the segment (up to the sampling of the check).
    step = float(np.hypot(*(b - a))) / 2000
    for r, c in cells:
        assert square_distance(r, c, a, b) <= step + 1e-9


def test_corner_touch_counts_as_touching():
    # The diagonal through the shared corner of four cells touches all four.
    assert set(segment_cells(0.0, 0.0, 1.0, 1.0)) == {(0, 0), (0, 1), (1, 0), (1, 1)}
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 1] = True
    assert not segment_free_ij(blocked, 0.0, 0.0, 1.0, 1.0)
    assert segment_free_ij(blocked, 1.0, 0.0, 2.0, 1.0)


def test_leaving_the_grid_is_not_free():
    blocked = np.zeros((3, 3), dtype=bool)
    assert not segment_free_ij(blocked, 1.0, 1.0, 1.0, 3.0)


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    ends=st.lists(st.floats(-2.0, 14.0, allow_nan=False), min_size=4, max_size=4),
    snap=st.booleans(),
)
def test_the_compiled_segment_test_is_the_supercover_of_segment_cells(seed, ends, snap):
    blocked = np.random.default_rng(seed).random((12, 12)) < 0.15
    i0, j0, i1, j1 = (round(v * 2) / 2 if snap else v for v in ends)  # corners and edges too
    rows, cols = blocked.shape
    expected = all(0 <= r < rows and 0 <= c < cols and not blocked[r, c]
                   for r, c in segment_cells(i0, j0, i1, j1))
    assert segment_free_ij(blocked, i0, j0, i1, j1) == expected
