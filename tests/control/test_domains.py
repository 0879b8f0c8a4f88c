"""Controller domains: limited applicability, yet every mutually reachable via point connected."""

from __future__ import annotations

import numpy as np
import pytest
from control_testmaps import maps_with_vias
from hypothesis import given, settings
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from topology_testmaps import courtyard

from varauto.control.domains import (
    DomainSettings,
    controller_paths,
    limited_paths,
    passes_through,
)
from varauto.control.geometry import polyline_free
from varauto.control.harmonic import controller_fields
from varauto.control.paths import descend
from varauto.maps.topology import voronoi_of, with_topology
from varauto.maps.topology.voronoi import cycle_rank


def strongly_connected(names: list[str], pairs) -> bool:
    pos = {n: k for k, n in enumerate(names)}
    adj = np.zeros((len(names), len(names)))
    for u, v in pairs:
        adj[pos[u], pos[v]] = 1
    n, _ = connected_components(csr_matrix(adj), directed=True, connection="strong")
    return n == 1


def test_length_limit_makes_routes_need_several_controllers(office):
    fields = controller_fields(office)
    settings = DomainSettings(max_path_m=4.0)
    limited = limited_paths(office, fields, settings)
    assert limited and len(limited) < len(office.via_points) * (len(office.via_points) - 1)
    assert all(p.reached and p.length_m <= 4.0 for p in limited.values())
    assert ("via-a", "via-b") not in limited  # across the map: needs a sequence


def test_controllers_connect_all_via_points_of_a_map(office):
    fields = controller_fields(office)
    pairs = controller_paths(office, fields, DomainSettings(max_path_m=4.0))
    assert strongly_connected(list(office.via_points), pairs)
    for (u, v), path in pairs.items():
        assert u != v and path.reached
        assert polyline_free(office, path.points)
        np.testing.assert_allclose(path.points[0], office.via_xy(u))
        np.testing.assert_allclose(path.points[-1], office.via_xy(v))


def test_added_connections_are_the_shortest_missing_ones(office):
    fields = controller_fields(office)
    settings = DomainSettings(max_path_m=4.0)
    limited = limited_paths(office, fields, settings)
    added = set(controller_paths(office, fields, settings)) - set(limited)
    # via-a is alone within 4 m; it is joined to its nearest neighbour by path, via-d.
    assert ("via-a", "via-d") in added and ("via-d", "via-a") in added
    assert not any("via-b" in pair and "via-a" in pair for pair in added)


def test_line_of_sight_setting_removes_controllers_around_corners(office):
    fields = controller_fields(office)
    plain = limited_paths(office, fields, DomainSettings(max_path_m=20.0))
    sight = limited_paths(office, fields, DomainSettings(max_path_m=20.0, line_of_sight=True))
    assert set(sight) < set(plain)


@settings(max_examples=25, deadline=None)
@given(grid=maps_with_vias(n_vias=5))
def test_mutually_reachable_via_points_are_strongly_connected(grid):
    fields = controller_fields(grid, cache=False)
    pairs = controller_paths(grid, fields, DomainSettings(max_path_m=1.0))
    labels, _ = ndimage.label(~grid.blocked)
    groups: dict[int, list[str]] = {}
    for name, vp in grid.via_points.items():
        groups.setdefault(int(labels[vp.cell]), []).append(name)
    for names in groups.values():
        inside = [(u, v) for (u, v) in pairs if u in names and v in names]
        assert len(names) == 1 or strongly_connected(names, inside)
    for u, v in pairs:  # never across components
        assert labels[grid.via_points[u].cell] == labels[grid.via_points[v].cell]


@settings(max_examples=25, deadline=None)
@given(grid=maps_with_vias(n_vias=5))
def test_a_controller_joins_neighbours_and_passes_through_no_other_via_point(grid):
    fields = controller_fields(grid, cache=False)
    near = voronoi_of(grid).neighbours()
    for (u, v), path in limited_paths(grid, fields, DomainSettings()).items():
        assert (u, v) in near
        assert passes_through(path, grid, u, v) is None


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_a_building_keeps_its_loops_at_every_resolution(res):
    grid = with_topology(courtyard(res))
    pairs = controller_paths(grid, controller_fields(grid, cache=False))
    natural = {tuple(sorted(p)) for p in voronoi_of(grid).boundary}
    undirected = {tuple(sorted(p)) for p in pairs}
    assert len(undirected & natural) >= 0.8 * len(natural)
    assert cycle_rank(undirected) >= cycle_rank(natural) >= 3  # round the courtyard, doors
    for (u, v), path in pairs.items():
        assert passes_through(path, grid, u, v) is None


def test_a_path_through_another_via_point_is_named():
    grid = with_topology(courtyard())
    fields = controller_fields(grid, cache=False)
    u, v = "room-2", "room-3"  # two rooms off the corridor: the way runs by their doors
    path = descend(grid, fields[v], grid.via_xy(u), grid.via_points[v].cell)
    assert path.reached and passes_through(path, grid, u, v) is not None
