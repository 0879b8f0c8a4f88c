"""Zone switches at run time over random maps: what is refused and what a switch leaves.

    .venv/bin/python tools/measure_zone_switches.py N [SEED]

Each map is a 22 x 22 room at 0.25 m per cell with random boxes, 3-5 via points, a robot
of radius 0.2 m and one zone. A live session runs, and six times it is switched on or off
at random (with a random reset now and then). Counted: switches on, refused, accepted; an
accepted switch after which the goal is cut off from the start; resets that leave the
robot's body in an active zone; ticks with the body in an active zone; maps where no
episode ends within 300 s afterwards. docs/maps.md quotes one run.
"""
from __future__ import annotations

import sys

import numpy as np

from varauto.commands.session import RobotSession
from varauto.commands.zones import ZoneRefused
from varauto.learning.qlearning import QLearner
from varauto.maps.grid import GridMap, ViaPoint, Zone
from varauto.smdp.world import make_world

SIZE = 22
def random_map(rng):
    occ = np.zeros((SIZE, SIZE), bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    for _ in range(rng.integers(0, 4)):
        r, c = rng.integers(2, SIZE - 6, 2)
        occ[r:r + rng.integers(1, 5), c:c + rng.integers(1, 5)] = True
    free = np.argwhere(~GridMap("p", occ, 0.25, robot_radius=0.2).blocked)
    if len(free) < 5:
        occ[1:-1, 1:-1] = False
        free = np.argwhere(~GridMap("p", occ, 0.25, robot_radius=0.2).blocked)
    picks = rng.choice(len(free), size=rng.integers(3, 6), replace=False)
    vias = {f"v{i}": ViaPoint(f"v{i}", tuple(int(x) for x in free[k])) for i, k in enumerate(picks)}
    r0, c0 = rng.integers(1, SIZE - 8, 2)
    zone = Zone("zone", (r0, c0, r0 + rng.integers(1, 7), c0 + rng.integers(1, 7)), False)
    names = list(vias)
    return GridMap("r", occ, 0.25, via_points=vias, start=names[0], goal=names[-1],
                   robot_radius=0.2, zones=(zone,))

rng = np.random.default_rng(int(sys.argv[2]) if len(sys.argv) > 2 else 0)
n = int(sys.argv[1])
stats = dict(maps=0, switch_on=0, refused=0, accepted_on=0, inside_after_reset=0,
             goal_cut_after_accept=0, body_in_zone_ticks=0, episodes=0, stuck_maps=0)
for k in range(n):
    grid = random_map(rng)
    world = make_world(grid, "wheeled", cache=False)
    if world.task_problem() is not None:
        continue
    stats["maps"] += 1
    s = RobotSession(world, QLearner(world.graph, seed=0))
    for _switch in range(6):
        for _ in range(int(rng.integers(10, 200))):
            s.tick(0.1)
            if s.world.grid.zone_overlap(np.array([[s.pose.x, s.pose.y]]))[0]:
                stats["body_in_zone_ticks"] += 1
        active = bool(rng.integers(0, 2))
        if active:
            stats["switch_on"] += 1
        try:
            s.set_zone("zone", active)
        except ZoneRefused:
            stats["refused"] += 1
            continue
        if active:
            stats["accepted_on"] += 1
            if not s.world.supervisor.check_subgoal(s.start, s.goal).accepted:
                stats["goal_cut_after_accept"] += 1
        if rng.integers(0, 3) == 0:
            s.reset()
            if s.world.grid.zone_overlap(np.array([[s.pose.x, s.pose.y]]))[0]:
                stats["inside_after_reset"] += 1
    before = s.learner.episodes
    for _ in range(3000):
        s.tick(0.1)
        if s.learner.episodes > before:
            break
    stats["episodes"] += s.learner.episodes
    if s.learner.episodes == before:
        stats["stuck_maps"] += 1
    if k % 25 == 24:
        print(k + 1, stats, flush=True)
print(stats, flush=True)
