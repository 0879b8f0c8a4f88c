"""Movement patterns of the walking robot: safe or None."""

from __future__ import annotations

import numpy as np
from control_testmaps import maps_with_vias
from hypothesis import given, settings

from varauto.control.geometry import polyline_free
from varauto.control.harmonic import controller_fields
from varauto.control.patterns import Pattern, pattern_path, straight_path, two_segment_path


def test_straight_path_only_with_a_free_line(office):
    assert straight_path(office, office.via_xy("via-d"), office.via_xy("via-e")) is not None
    assert straight_path(office, office.via_xy("via-a"), office.via_xy("via-b")) is None


def test_two_segment_path_goes_around_a_corner(office):
    a, b = office.via_xy("via-c"), office.via_xy("via-f")
    assert straight_path(office, a, b) is None
    path = two_segment_path(office, a, b)
    assert path is not None and len(path.points) == 3
    assert polyline_free(office, path.points)
    direct = float(np.hypot(*(np.array(b) - np.array(a))))
    assert direct < path.length_m < 1.5 * direct


def test_two_segment_path_is_shortest_over_cell_corners(office):
    a, b = office.via_xy("via-c"), office.via_xy("via-f")
    best = two_segment_path(office, a, b).length_m
    for r, c in np.argwhere(~office.blocked):
        corner = office.cell_to_world(r, c)
        pts = np.array([a, corner, b])
        if polyline_free(office, pts):
            assert np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() >= best - 1e-9


def test_two_segment_path_none_when_two_segments_cannot_make_it(office):
    assert two_segment_path(office, office.via_xy("via-a"), office.via_xy("via-g")) is None
    d, e = office.via_xy("via-d"), office.via_xy("via-e")
    assert straight_path(office, d, e) is not None
    assert two_segment_path(office, d, e) is None  # no corner to go round: that is straight
    a, b = office.via_xy("via-c"), office.via_xy("via-f")
    assert two_segment_path(office, a, b, max_length_m=1.0) is None


def test_pattern_path_by_name(office):
    fields = controller_fields(office)
    harmonic = pattern_path(office, fields, "harmonic", "via-c", "via-f")
    assert harmonic is not None and harmonic.reached and len(harmonic.points) > 3
    assert pattern_path(office, fields, Pattern.STRAIGHT, "via-c", "via-f") is None
    assert pattern_path(office, fields, Pattern.TWO_SEGMENT, "via-c", "via-f") is not None


@settings(max_examples=30, deadline=None)
@given(grid=maps_with_vias(n_vias=3))
def test_patterns_are_collision_free_or_none(grid):
    names = list(grid.via_points)
    fields = controller_fields(grid, cache=False)
    for u in names:
        for v in names:
            if u == v:
                continue
            for pattern in Pattern:
                path = pattern_path(grid, fields, pattern, u, v)
                if path is not None:
                    assert polyline_free(grid, path.points)
                    np.testing.assert_allclose(path.points[-1], grid.via_xy(v))
            connected = fields[v][grid.via_points[u].cell] > 0
            if pattern_path(grid, fields, Pattern.STRAIGHT, u, v) is not None:
                assert connected  # a free line is never also a "two-segment" path
                assert pattern_path(grid, fields, Pattern.TWO_SEGMENT, u, v) is None
