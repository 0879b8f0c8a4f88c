"""One build of each world per process; graphs built in workers equal the ones built here."""

from __future__ import annotations

import numpy as np

from varauto.experiments import common
from varauto.experiments.backends import LocalBackend
from varauto.experiments.generated_maps import ring_map
from varauto.smdp.world import make_world


def same_graph(a, b) -> bool:
    return (a.names == b.names and a.start == b.start and a.goal == b.goal
            and np.array_equal(a.admissible, b.admissible) and np.array_equal(a.tau, b.tau)
            and np.array_equal(a.length, b.length))


def test_a_world_is_built_once_and_a_map_is_known_by_its_content(monkeypatch) -> None:
    built = []

    def counting(source):
        built.append(source)
        return make_world(source)

    monkeypatch.setattr(common, "make_world", counting)
    monkeypatch.setattr(common, "_WORLDS", {})
    monkeypatch.setattr(common, "_GRAPHS", {})
    first = common.shared_world("loop")
    assert common.shared_world("loop") is first
    assert common.shared_graph("loop") is common.shared_graph("loop")
    # the same generated map made twice is one world; another seed is another map
    common.shared_world(ring_map(2, 0))
    common.shared_world(ring_map(2, 0))
    common.shared_world(ring_map(2, 1))
    assert len(built) == 3


def test_graphs_built_on_the_pool_equal_the_graphs_built_here(monkeypatch) -> None:
    monkeypatch.setattr(common, "_GRAPHS", {})
    sources = ["loop", ring_map(2, 0)]
    with LocalBackend(2) as pool:
        assert common.build_graphs(pool, sources) == 2
        assert common.build_graphs(pool, sources) == 0  # already there
    for source in sources:
        assert same_graph(common.shared_graph(source), make_world(source).task())
