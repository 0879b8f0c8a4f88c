"""The DEDS supervisor: admissible controller activations and the checking of every command.

docs/model.md §1 and §5. The supervisor owns the map with its current forbidden zones and the
robot. From them it builds every controller's motion (the harmonic path, simulated in
continuous time by the robot) and keeps, as admissible, exactly the activations whose
motion is safe: it converges to its via point, keeps the robot's footprint out of the
inflated obstacles and out of active forbidden zones. Every command, autonomous or from the
user, passes :meth:`Supervisor.check_action`, :meth:`check_subgoal` or :meth:`check_motion`
before anything moves; toggling a zone rebuilds the admissible sets.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from varauto.control.domains import DomainSettings, controller_paths
from varauto.control.follow import Trajectory, follow_path
from varauto.control.geometry import world_to_ij
from varauto.control.harmonic import controller_fields
from varauto.control.paths import Path
from varauto.control.patterns import Pattern, straight_path, two_segment_path
from varauto.control.robots import LeggedRobot, Robot, fit_robot
from varauto.maps.grid import GridMap
from varauto.supervisor.checks import check_on_graph
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.safety import first_unsafe_cell
from varauto.supervisor.verdicts import Reason, Verdict

_KEPT_MARGIN = 3
"""Cells round a motion's box that a changed cell must stay out of for the motion to be
taken over after a zone toggle (a segment's cells reach one cell past its ends; a
pursuit step ends within a tick, well under a cell, of a pose)."""


@dataclass(frozen=True)
class Motion:
    """One controller activation between two via points, as the robot would execute it."""

    source: str
    target: str
    pattern: Pattern
    path: Path
    trajectory: Trajectory

    @property
    def tau(self) -> float:
        """Run time in seconds (the SMDP transition's duration)."""
        return float(self.trajectory.duration_s)


Motions = dict[tuple[str, str], dict[Pattern, Motion]]
"""A supervisor's motions: per ``(source, target)`` activation, by pattern."""


class Supervisor:
    """Admissible activations per via point, topological plans and command checks."""

    def __init__(
        self,
        grid: GridMap,
        robot: Robot,
        domain: DomainSettings | None = None,
        *,
        cache: bool = True,
        progress: Callable[[str], None] | None = None,
        previous: Supervisor | None = None,
    ) -> None:
        grid, self.robot = fit_robot(grid, robot)
        self.domain = domain or DomainSettings()
        self._cache = cache
        self._progress = progress  # told each step of the first build (docs/benchmarks.md)
        same_robot = previous is not None and type(previous.robot) is type(self.robot)
        self._rebuild(grid, (previous.grid, previous.motions)
                      if previous is not None and same_robot else None)
        self._progress = None

    # ------------------------------------------------------------------ building
    def _rebuild(self, grid: GridMap, previous: tuple[GridMap, Motions] | None = None) -> None:
        """Every field, path and motion of ``grid``. With ``previous`` (the grid and motions
        of the same map, robot alike, before a zone toggle) a motion is taken over where it
        cannot have changed (:meth:`_kept`), instead of simulated again."""
        old = None
        if previous is not None and previous[0].shape == grid.shape:
            old = (previous[1], np.argwhere(previous[0].blocked != grid.blocked))
        self.grid: GridMap = grid
        self.names: tuple[str, ...] = tuple(grid.via_points)
        self.usable = {n for n in self.names if not grid.blocked[grid.via_points[n].cell]}
        reachable_grid = replace(  # in the map's order: nothing may depend on string hashing
            grid, via_points={n: grid.via_points[n] for n in self.names if n in self.usable})
        say = self._progress
        self.fields = (
            controller_fields(reachable_grid, cache=self._cache, progress=say)
            if self.usable
            else {}
        )
        self.motions: Motions = {}
        if say is not None:
            say(f"controller paths between {len(self.usable)} via points")
        pairs = controller_paths(reachable_grid, self.fields, self.domain)
        for k, ((src, dst), path) in enumerate(pairs.items()):
            if say is not None:
                say(f"simulating motion {k + 1} of {len(pairs)}")
            before = old[0].get((src, dst), {}) if old is not None else {}
            changed = old[1] if old is not None else None
            harmonic = self._motion(src, dst, Pattern.HARMONIC, path,
                                    before.get(Pattern.HARMONIC), changed)
            if harmonic is None:
                continue
            self.motions[(src, dst)] = {Pattern.HARMONIC: harmonic}
            if isinstance(self.robot, LeggedRobot):
                self._add_patterns(src, dst, before, changed)
        self.graph = self._graph()

    def _motion(self, src: str, dst: str, pattern: Pattern, path: Path | None,
                before: Motion | None = None,
                changed: np.ndarray | None = None) -> Motion | None:
        """The motion along ``path``, or ``None`` when it is not safe to execute; ``before``
        is taken over when it is this motion (:meth:`_kept`, ``changed`` the cells whose
        ``blocked`` changed since it was simulated)."""
        if path is None or not path.reached:
            return None
        if before is not None and changed is not None and self._kept(before, path, changed):
            return Motion(src, dst, pattern, path, before.trajectory)
        traj = follow_path(self.robot, self.grid, path)
        if not traj.reached or traj.collided:
            return None
        if first_unsafe_cell(self.grid, traj.poses[:, :2]) is not None:
            return None
        return Motion(src, dst, pattern, path, traj)

    def _kept(self, before: Motion, path: Path, changed: np.ndarray) -> bool:
        """Whether simulating ``path`` again would give ``before``'s trajectory exactly.

        The follower reads the grid only through ``blocked``, along segments between its
        poses and the path's points (and a step's end, within a tick of a pose), and the
        trajectory's clearance reads only the walls. So when the path's points are the same
        and no cell whose ``blocked`` changed lies in the box round the path and the
        trajectory (widened by ``_KEPT_MARGIN`` cells), the simulation reads the same cells
        and gives the same trajectory, which was checked safe on them
        (``tests/supervisor/test_zone_reuse.py`` checks it against a fresh build).
        """
        if not np.array_equal(before.path.points, path.points):
            return False
        if not len(changed):
            return True
        xy = np.vstack([path.points, before.trajectory.poses[:, :2]])
        i, j = world_to_ij(self.grid, xy[:, 0], xy[:, 1])
        lo_i, hi_i = np.floor(i.min()) - _KEPT_MARGIN, np.ceil(i.max()) + _KEPT_MARGIN
        lo_j, hi_j = np.floor(j.min()) - _KEPT_MARGIN, np.ceil(j.max()) + _KEPT_MARGIN
        inside = ((changed[:, 0] >= lo_i) & (changed[:, 0] <= hi_i)
                  & (changed[:, 1] >= lo_j) & (changed[:, 1] <= hi_j))
        return not inside.any()

    def _add_patterns(self, src: str, dst: str, before: dict[Pattern, Motion] | None = None,
                      changed: np.ndarray | None = None) -> None:
        a, b = self.grid.via_xy(src), self.grid.via_xy(dst)
        before = before or {}
        for pattern, planner in (
            (Pattern.STRAIGHT, straight_path),
            (Pattern.TWO_SEGMENT, two_segment_path),
        ):
            motion = self._motion(src, dst, pattern, planner(self.grid, a, b),
                                  before.get(pattern), changed)
            if motion is not None:
                self.motions[(src, dst)][pattern] = motion

    def _graph(self) -> SMDPGraph:
        n = len(self.names)
        index = {name: i for i, name in enumerate(self.names)}
        adm = np.zeros((n, n), dtype=bool)
        tau = np.full((n, n), np.inf)
        length = np.full((n, n), np.inf)
        for (src, dst), by_pattern in self.motions.items():
            m = by_pattern[Pattern.HARMONIC]
            i, j = index[src], index[dst]
            adm[i, j], tau[i, j], length[i, j] = True, m.tau, m.path.length_m
        start = index.get(self.grid.start or self.names[0], 0)
        goal = index.get(self.grid.goal or self.names[-1], n - 1)
        return SMDPGraph(self.names, adm, tau, length, start, goal)

    def set_zone(self, name: str, active: bool) -> None:
        """Switch a forbidden zone on or off and recompute every admissible set."""
        self._rebuild(self.grid.with_zone(name, active), (self.grid, self.motions))

    def with_zone(self, name: str, active: bool) -> Supervisor:
        """A new supervisor for this map with zone ``name`` switched; ``self`` is untouched.

        The rebuild is the slow part of a zone toggle, so a caller may run it aside (e.g. in
        a worker thread) while this supervisor keeps serving.

        Raises:
            ValueError: naming the unknown zone and listing the map's zones.
        """
        return Supervisor(self.grid.with_zone(name, bool(active)), self.robot, self.domain,
                          cache=self._cache, previous=self)

    # ------------------------------------------------------------------- queries
    def motion(self, src: str, dst: str, pattern: Pattern = Pattern.HARMONIC) -> Motion:
        """The motion of an admissible activation (falls back to the harmonic pattern)."""
        by_pattern = self.motions[(src, dst)]
        return by_pattern.get(pattern, by_pattern[Pattern.HARMONIC])

    def admissible(self, src: str) -> list[str]:
        """Via points whose controller may run from ``src``."""
        return [dst for dst in self.names if (src, dst) in self.motions]

    # ------------------------------------------------------------------- checks
    def _check_zone(self, target: str) -> Verdict | None:
        """Refuse a target inside an active forbidden zone, naming the zone."""
        if target not in self.grid.via_points:
            return None
        cell = self.grid.via_points[target].cell
        zones = self.grid.zones_blocking(*cell)
        if zones:
            where = "in" if self.grid.zones_containing(*cell) else "too close to"
            return Verdict.refuse(
                Reason.FORBIDDEN_ZONE, f"{target} lies {where} the active forbidden zone "
                f"{zones[0]!r} (the robot's body would overlap it)"
            )
        return None

    def check_action(self, current: str | None, target: str) -> Verdict:
        """May the controller to ``target`` run now from via point ``current``?"""
        refused = self._check_zone(target)
        return refused or check_on_graph(self.graph, current, target, subgoal=False)

    def check_subgoal(self, current: str | None, target: str) -> Verdict:
        """Plan the shortest safe route of controllers from ``current`` to ``target``."""
        refused = self._check_zone(target)
        return refused or check_on_graph(self.graph, current, target, subgoal=True)

    def check_motion(self, points: np.ndarray) -> Verdict:
        """May the robot move along the polyline ``points`` ((N, 2) metres)? For joystick steps."""
        bad = first_unsafe_cell(self.grid, np.asarray(points, dtype=float))
        if bad is None:
            return Verdict.ok()
        inside = self.grid.in_bounds(*bad) and not self.grid.inflated[bad]
        zones = self.grid.zones_blocking(*bad) if inside else []
        if zones:
            return Verdict.refuse(
                Reason.FORBIDDEN_ZONE, f"the motion would enter the forbidden zone {zones[0]!r}"
            )
        return Verdict.refuse(
            Reason.COLLISION_IMMINENT, "the motion would bring the robot too close to an obstacle"
        )
