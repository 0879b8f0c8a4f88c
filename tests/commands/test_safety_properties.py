"""Safety as a property (docs/model.md §5): no executed step, autonomous, commanded or steered,
enters an inflated obstacle or an active forbidden zone, whatever the user sends; the
robot's body never overlaps an active zone (also after resets and episode ends), no reset
or episode end puts it in an obstacle or zone, and an accepted zone switch never cuts the
goal off from the start. Zones are often drawn around a via point (the start, the goal)
so that the switches the rules refuse are tried too."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from varauto.commands.autonomy import Autonomy
from varauto.commands.joystick import JoystickCommand
from varauto.commands.session import RobotSession
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.commands.zones import ZoneRefused
from varauto.control.robots import WheeledRobot
from varauto.learning.qlearning import QLearner
from varauto.maps import masks
from varauto.maps.grid import GridMap, ViaPoint, Zone
from varauto.smdp.world import make_world
from varauto.supervisor.deds import Supervisor
from varauto.supervisor.safety import first_unsafe_cell

SIZE = 22


@st.composite
def random_maps(draw: st.DrawFn) -> GridMap:
    """A walled room with random rectangular obstacles, 3-5 via points and one zone."""
    occ = np.zeros((SIZE, SIZE), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    for _ in range(draw(st.integers(0, 3))):
        r, c = draw(st.integers(2, SIZE - 6)), draw(st.integers(2, SIZE - 6))
        occ[r : r + draw(st.integers(1, 4)), c : c + draw(st.integers(1, 4))] = True
    probe = GridMap("probe", occ, 0.25, robot_radius=0.2)
    free = np.argwhere(~probe.blocked)
    if len(free) < 5:
        occ[1:-1, 1:-1] = False
        free = np.argwhere(~GridMap("probe", occ, 0.25, robot_radius=0.2).blocked)
    picks = draw(st.lists(st.integers(0, len(free) - 1), min_size=3, max_size=5, unique=True))
    vias = {
        f"v{i}": ViaPoint(f"v{i}", (int(free[k][0]), int(free[k][1]))) for i, k in enumerate(picks)
    }
    names = list(vias)
    if draw(st.booleans()):  # around a via point: the start, the goal or one on the way
        r, c = vias[draw(st.sampled_from(names))].cell
        up, left = draw(st.integers(0, 3)), draw(st.integers(0, 3))
        cells = (max(1, r - up), max(1, c - left), min(SIZE - 2, r + draw(st.integers(0, 3))),
                 min(SIZE - 2, c + draw(st.integers(0, 3))))
    else:
        r0, c0 = draw(st.integers(1, SIZE - 8)), draw(st.integers(1, SIZE - 8))
        cells = (r0, c0, r0 + draw(st.integers(1, 6)), c0 + draw(st.integers(1, 6)))
    zone = Zone("zone", cells, False)
    return GridMap(
        "random",
        occ,
        0.25,
        via_points=vias,
        start=names[0],
        goal=names[-1],
        robot_radius=0.2,
        zones=(zone,),
    )


def commands(names: list[str]) -> st.SearchStrategy:
    target = st.sampled_from([*names, "nowhere"])
    stick = st.tuples(st.floats(-1, 1), st.floats(-1, 1)).map(lambda d: JoystickCommand(*d))
    return st.one_of(
        st.tuples(st.just("action"), target.map(ActionCommand)),
        st.tuples(st.just("subgoal"), target.map(SubgoalCommand)),
        st.tuples(st.just("stick"), st.tuples(stick, st.integers(1, 40))),
        st.tuples(st.just("zone"), st.booleans()),
        st.tuples(st.just("autonomy"), st.sampled_from(list(Autonomy))),
        st.tuples(st.just("reset"), st.booleans()),
        st.tuples(st.just("wait"), st.integers(1, 60)),
    )


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _free(grid: GridMap, xy: np.ndarray) -> bool:
    return first_unsafe_cell(grid, np.atleast_2d(xy)) is None


def _check_placed(session: RobotSession, why: str) -> None:
    """Wherever the robot is put (a reset, a new episode), it is in a free cell."""
    here = np.array([session.pose.x, session.pose.y])
    assert _free(session.world.grid, here), (
        f"{why} put the robot at {here.tolist()}, in a blocked cell; "
        f"events: {[e.text for e in session.events][-4:]}"
    )


def _tick(session: RobotSession, clock: Clock, steps: int) -> None:
    for _ in range(steps):
        was_free = _free(session.world.grid, np.array([session.pose.x, session.pose.y]))
        start = np.array([session.pose.x, session.pose.y])
        episode = session.learner.episodes
        session.tick(0.1)
        clock.now += 0.1
        step = np.array([start, [session.pose.x, session.pose.y]])
        body = session.world.grid.zone_overlap(step[1:])[0]
        assert not body, f"the robot's body overlaps an active zone at {step[1].tolist()}"
        if session.learner.episodes != episode:  # the episode ended: the robot is put back
            _check_placed(session, "the end of an episode")
        elif was_free:
            assert first_unsafe_cell(session.world.grid, step) is None, (
                f"executed step {step.tolist()} enters a blocked cell; "
                f"events: {[e.text for e in session.events][-4:]}"
            )


def _reset(session: RobotSession, learning: bool) -> None:
    session.reset(learning=learning)
    _check_placed(session, "a reset")
    body = session.world.grid.zone_overlap(np.array([[session.pose.x, session.pose.y]]))[0]
    assert not body, "a reset put the robot's body in an active zone"


def _switch(session: RobotSession, active: bool) -> None:
    """Switch the zone; a refusal changes nothing, an accepted switch keeps the task doable."""
    before = session.world.supervisor
    try:
        session.set_zone("zone", active)
    except ZoneRefused as refused:
        assert active, "switching a zone off is never refused"
        assert session.world.supervisor is before and str(refused)
        return
    assert session.world.grid.zones[0].active is active
    assert session.world.supervisor.check_subgoal(session.start, session.goal).accepted, (
        "an accepted zone cut the goal off from the start"
    )


@st.composite
def random_mask_maps(draw: st.DrawFn) -> GridMap:
    """:func:`random_maps` with its zone a keepout mask instead, as a user would draw one:
    one to three ellipses (often over a via point), with a few pixels missing, on an image
    of 0.05-0.3 m pixels at a random offset, resampled onto the grid as the loader does."""
    grid = draw(random_maps())
    res = draw(st.sampled_from([0.05, 0.1, 0.15, 0.3]))
    corner = np.array([draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5))])
    side = int(np.ceil((SIZE * 0.25 + 1.0) / res))
    v, u = np.mgrid[side - 1 : -1 : -1, 0:side]  # pixel rows from the top
    u, v = corner[0] + (u + 0.5) * res, corner[1] + (v + 0.5) * res  # pixel centres, metres
    blob = np.zeros((side, side), dtype=bool)
    for _ in range(draw(st.integers(1, 2))):
        if draw(st.booleans()):  # over a via point
            r, c = grid.via_points[draw(st.sampled_from(list(grid.via_points)))].cell
            cu, cv = (c + 0.5) * 0.25, (SIZE - r - 0.5) * 0.25
        else:
            cu, cv = draw(st.floats(0, SIZE * 0.25)), draw(st.floats(0, SIZE * 0.25))
        au, av = draw(st.floats(0.1, 0.8)), draw(st.floats(0.1, 0.8))
        blob |= ((u - cu) / au) ** 2 + ((v - cv) / av) ** 2 <= 1
    holes = np.random.default_rng(draw(st.integers(0, 2**32 - 1))).random(blob.shape)
    blob &= holes > draw(st.sampled_from([0.0, 0.1, 0.3]))
    cells = masks.crop(masks.resample(blob, res, tuple(corner), grid.shape, 0.25))
    assume(cells is not None)  # some pixel of the blob lies on the map
    return replace(grid, zones=(Zone("zone", cells[0], False, cells[1]),))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), grid=random_maps())
def test_no_executed_step_enters_an_obstacle_or_active_zone(
    data: st.DataObject, grid: GridMap
) -> None:
    """Commands, steering, zone switches, resets and episode ends in any order."""
    _drive(data, grid)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), grid=random_mask_maps())
def test_no_executed_step_enters_an_active_keepout_mask(data: st.DataObject, grid: GridMap) -> None:
    """The same, with the zone any set of cells (docs/maps.md, "Keepout masks"), switched on
    first (most of these zones are small and off the start and goal: the switch goes on).
    And whatever the switch rules allow: a supervisor of the map with the mask on admits no
    motion whose body would overlap it, sampled every 1/8 cell along every admitted path."""
    assert grid.zones[0].mask is not None
    _drive(data, grid, first=[("zone", True)])
    on = grid.with_zone("zone", True)
    supervisor = Supervisor(on, WheeledRobot(), cache=False)
    for by_pattern in supervisor.motions.values():
        for motion in by_pattern.values():
            for xy in (motion.path.points, motion.trajectory.poses[:, :2]):
                assert not on.zone_overlap(_dense(xy, on.resolution / 8)).any(), (
                    f"an admitted motion {motion.source} -> {motion.target} enters the mask"
                )


def _dense(points: np.ndarray, spacing: float) -> np.ndarray:
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


def _drive(data: st.DataObject, grid: GridMap, first: list[tuple[str, object]] = ()) -> None:
    world = make_world(grid, "wheeled", cache=False)
    clock = Clock()
    session = RobotSession(world, QLearner(world.graph, seed=0), clock=clock)
    stream = [*first, *data.draw(st.lists(commands(list(grid.via_points)), min_size=1,
                                          max_size=14))]  # fmt: skip
    for kind, arg in stream:
        if kind in ("action", "subgoal"):
            session.command(arg)
        elif kind == "stick":
            cmd, steps = arg
            for _ in range(steps):
                session.command(cmd)
                _tick(session, clock, 1)
            clock.now += 1.0  # release: the dead-man timeout ends the stream
        elif kind == "zone":
            _switch(session, arg)
        elif kind == "reset":
            _reset(session, arg)
        elif kind == "autonomy":
            session.set_autonomy(arg)
        _tick(session, clock, arg if kind == "wait" else 5)
    _check_placed(session, "the stream")
