"""Read-only views of a live session: what viewers draw and what a higher-level agent asks.

Each view is a function of a :class:`~varauto.commands.session.RobotSession` that returns
plain JSON-able data and changes nothing: :func:`frame` (what the web page draws every
frame; the events go separately, each once: :func:`events_after`), :func:`learning_curve`
(all episodes' durations, binned), :func:`action_panel` (Q-values and bounded user
rewards of one via point's actions, docs/model.md §3), :func:`status`, :func:`policy`,
:func:`learning_state` and :func:`pattern_values`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from varauto.commands.autonomy import Autonomy
from varauto.commands.curve import Curve
from varauto.commands.session import RobotSession
from varauto.learning import kernels

FRAME_EVENTS = 30
"""Events a viewer shows: a new viewer gets this many, then each new event once."""
CURVE_POINTS = 200
"""The learning curve a frame carries has at most this many points (all episodes, binned)."""


def frame(session: RobotSession) -> dict[str, Any]:
    """The state viewers draw every frame (32 a second in the web app): JSON-able and small.

    The event log is not repeated in every frame: ``event_seq`` is the newest event's
    number, and a viewer gets the events themselves once each (:func:`events_after`).
    The quick part is :func:`frame_state`; the web app sends the others (``path``,
    ``policy``, ``actions``, ``curve``) only when they change (``interfaces.web.frames``).
    """
    s = session
    here = s.decision_point()
    return {
        **frame_state(s, here),
        "path": leg_path(s),
        "policy": policy_arrows(s),
        "actions": action_panel(s, here) if here else [],
        "curve": learning_curve(s.episode_durations),
    }


def frame_state(session: RobotSession, here: str | None) -> dict[str, Any]:
    """The quick part of :func:`frame`: time, pose, situation, ``here`` (the decision point)."""
    s, leg = session, session.leg
    return {
        "t": round(s.time, 3),
        "pose": {"x": round(s.pose.x, 3), "y": round(s.pose.y, 3),
                 "theta": round(s.pose.theta, 3)},
        **_situation(s),
        "pattern": leg.motion.pattern.value if leg else None,
        "epsilon": round(s.learner.epsilon, 4),
        "decision_at": here,
        "zones": [{"name": z.name, "active": z.active} for z in s.world.grid.zones],
        "event_seq": s.event_seq,
    }


def leg_path(session: RobotSession) -> list[list[float]]:
    """The current leg's planned path (world metres), ``[]`` between legs."""
    leg = session.leg
    return leg.motion.path.points.round(3).tolist() if leg else []


def policy_arrows(session: RobotSession) -> list[dict[str, str]]:
    """The greedy policy as arrows ``{from, to}`` between via points."""
    names = session.names
    return [{"from": names[a], "to": names[b]}
            for a, b in session.learner.greedy_policy().items()]


def learning_curve(durations: Sequence[float] | Curve,
                   points: int = CURVE_POINTS) -> dict[str, Any]:
    """Every episode's duration, downsampled to at most ``points`` values for the page.

    Point ``i`` is the mean duration of episodes ``i * stride + 1 ..`` ``(i + 1) * stride``
    (the last one may hold fewer), so the curve spans all ``episodes`` of the session, not
    only the last few hundred. ``durations`` is one value per episode, or a session's
    :class:`~varauto.commands.curve.Curve` (already thinned: each of its values counts for
    the episodes it stands for).
    """
    blocks = durations.blocks() if isinstance(durations, Curve) else [(d, 1) for d in durations]
    n = sum(w for _, w in blocks)
    group = max(1, -(-len(blocks) // points))
    full = blocks[0][1] if blocks else 1
    if group == 1 and full == 1:
        return {"episodes": n, "stride": 1, "durations": [v for v, _ in blocks]}
    means = []
    for i in range(0, len(blocks), group):  # plain slices and sums: ~1 ms for 8,192 blocks
        part = blocks[i:i + group]
        weight = sum(w for _, w in part)
        means.append(round(sum(v * w for v, w in part) / weight, 3))
    return {"episodes": n, "stride": full * group, "durations": means}


def events_after(session: RobotSession, seq: int, limit: int = FRAME_EVENTS) -> list[dict]:
    """The session's events numbered above ``seq``, oldest first, at most the last ``limit``.

    Walks the log from its newest end, so a frame with nothing new costs one comparison.
    """
    new: list[dict[str, Any]] = []
    for event in reversed(session.events):
        if event.seq <= seq or len(new) == limit:
            break
        new.append(asdict(event))
    return new[::-1]


def action_panel(session: RobotSession, here: str) -> list[dict[str, Any]]:
    """Q-values, user rewards and their bounds for the actions of via point ``here``."""
    s, lrn, t = session.world.graph.index(here), session.learner, session.learner.tables
    names, rows, v_s, greedy = session.names, [], lrn.value(s), lrn.greedy(s)
    for a in t.actions[s]:
        a = int(a)
        raw = lrn.user_reward(s, a)
        # bounded_user_reward, compiled and bit-equal (learning/kernels.py)
        r_u, lo, hi = kernels.bounded_user_reward(
            raw, float(lrn.q[s, a]), v_s, float(t.task_reward[s, a]), float(t.discount[s, a]),
            a == t.goal, lrn.settings.margin, lrn.settings.bounds, lrn.value(a), lrn.budget_factor,
        )
        rows.append({
            "action": names[a],
            "q": round(float(lrn.q[s, a]), 3),
            "bias": float(lrn.bias[s, a]),
            "r_user_raw": round(float(raw), 3),
            "r_user": round(float(r_u), 3),
            "lower": round(float(lo), 3),
            "upper": None if not np.isfinite(hi) else round(float(hi), 3),
            "greedy": a == greedy,
            "pattern": _greedy_pattern(session, here, names[a]),
        })
    return rows


def _greedy_pattern(session: RobotSession, src: str, dst: str) -> str | None:
    """The walking robot's learned pattern for ``src -> dst`` (``None`` on wheels)."""
    motions = session.world.supervisor.motions
    if session.patterns is None or (src, dst) not in motions:
        return None
    return session.patterns.greedy((src, dst), list(motions[(src, dst)]))


def _situation(s: RobotSession) -> dict[str, Any]:
    """What :func:`frame` and :func:`status` both say: where the robot is, what it does."""
    return {
        "at": s.at,
        "last_via": s.last_via,
        "heading_to": s.leg.motion.target if s.leg else None,
        "route": list(s.route),
        "steering": s.steering is not None,
        "autonomy": s.autonomy.value,
        "paused": s.paused,
        "speed": s.speed,
        "start": s.start,
        "goal": s.goal,
        "episode": s.learner.episodes,
        "waiting_s": _waiting(s),
    }


def _waiting(s: RobotSession) -> float | None:
    """Seconds a supervised robot still waits at its via point for a command before it
    decides itself, or ``None`` when it is not waiting (docs/web.md)."""
    if (s.autonomy is not Autonomy.SUPERVISED or s.leg is not None or s.at is None
            or s.route or s.steering is not None or s.at == s.goal):
        return None
    return round(max(0.0, s.settings.decision_timeout_s - s.waited), 2)


def status(session: RobotSession) -> dict[str, Any]:
    """Where the robot is and what it is doing, for a higher-level agent."""
    s = session
    return {
        "time": round(s.time, 3),
        "pose": {"x": s.pose.x, "y": s.pose.y, "theta": s.pose.theta},
        **_situation(s),
        "episodes_by_goal": {g: lrn.episodes for g, lrn in s.learners.items()},
        # Why the task cannot be done (the goal cut off: walls, margin, zone), else None.
        "task_problem": s.world.task_problem(s.start, s.goal),
    }


def policy(session: RobotSession) -> dict[str, Any]:
    """The greedy next via point and the Q-values of every via point's actions."""
    lrn, names = session.learner, session.learner.graph.names
    greedy = lrn.greedy_policy()
    states = [
        {
            "via": name,
            "next": names[greedy[s]] if s in greedy else None,
            "q": {names[int(a)]: float(lrn.q[s, int(a)]) for a in lrn.tables.actions[s]},
        }
        for s, name in enumerate(names)
    ]
    return {"goal": session.goal, "episode": lrn.episodes, "loop_free": lrn.loop_free(),
            "states": states}


def learning_state(session: RobotSession) -> dict[str, Any]:
    """What the robot has learned, per goal: Q, bias, counts, episodes (JSON-able)."""
    out = {}
    for goal, lrn in sorted(session.learners.items()):
        adm = lrn.tables.admissible
        out[goal] = {
            "episodes": lrn.episodes,
            "q": np.where(adm, lrn.q, 0.0).tolist(),
            "bias": lrn.bias.tolist(),
            "counts": lrn.counts.tolist(),
        }
    return out


def pattern_values(session: RobotSession) -> list[dict[str, Any]] | None:
    """The pattern learner's values as the agent file writes them (``None`` on wheels)."""
    if session.patterns is None:
        return None
    return [{"from": a, "to": b, "values": dict(v)}
            for (a, b), v in sorted(session.patterns.values.items())]
