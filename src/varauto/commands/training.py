"""Training jobs of a live session: autonomous episodes at once, journaled compactly.

:func:`train_session` runs the episodes (``RobotSession.train``, the web app's **Train**)
in the compiled episode loop when the learner allows it (``learning.episode_loop``,
bit-equal to ``commands.episodes.train``, whose per-episode logs are not built here), else
in ``train``, and writes ONE journal record for them:

``{"kind": "train", "via_points": [names], "states": [i, j, ...], "lengths": [n, ...]}``

``states`` are the via points the episodes visited, one episode after the other, as
indices into ``via_points``, and ``lengths`` how many of them each episode visited (flat
lists of ints: a list per episode would give the garbage collector 100,000 more objects to
walk, and its pauses of 0.1-0.3 s stalled the web app's frames). A 100,000-episode
job on ``office`` is one record instead of about 520,000 (a transition record per step and
an episode record per episode). :func:`trained_records` turns it back into those records
for replay (``persistence.replay``) and the Minari export.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from varauto.commands.session import RobotSession


def train_session(session: RobotSession, episodes: int) -> int:
    """Learn ``episodes`` autonomous episodes of the session's learner from the start.

    They go to the learning curve like live ones and to the journal as one ``train``
    record. Returns how many reached the goal.
    """
    from varauto.commands.episodes import train
    from varauto.learning.episode_loop import compiled_loop_applies, run_compiled

    lrn, n = session.learner, int(episodes)
    if compiled_loop_applies(lrn):
        states, ends, durations, _, _ = run_compiled(lrn, n, lrn.graph.start)
        lengths = [hi - lo + 1 for lo, hi in zip([0, *ends[:-1]], ends, strict=True)]
    else:
        log = train(lrn, n)
        states = [int(v) for ep in log.episodes for v in ep.states]
        lengths = [len(ep.states) for ep in log.episodes]
        durations = [ep.duration for ep in log.episodes]
    session._record("train", via_points=list(lrn.graph.names), states=states, lengths=lengths)
    session.episode_durations.extend(round(float(d), 3) for d in durations)
    goal, reached, end = lrn.graph.goal, 0, 0
    for k in lengths:
        end += k
        reached += states[end - 1] == goal
    return reached


def warm_up(session: RobotSession) -> None:
    """Load (or compile) the compiled episode loop now, on a copy of the session's learner,
    so that the first training job does not spend its first slice (about 80 ms, longer when
    numba compiles) loading it. Changes nothing of the session."""
    from varauto.learning.episode_loop import compiled_loop_applies, run_compiled
    from varauto.learning.qlearning import QLearner

    lrn = session.learner
    if compiled_loop_applies(lrn):
        copy = QLearner(lrn.graph, lrn.settings, lrn.seed)
        run_compiled(copy, 1, copy.graph.start)


def trained_records(session: RobotSession,
                    rec: Mapping[str, Any]) -> Iterator[dict[str, Any]]:
    """The ``transition`` and ``episode`` records one ``train`` record stands for.

    A training job journals each episode as the via points it visited (indices into the
    record's ``via_points``), not as one record per transition; its transitions were not
    commanded and took the controllers' planned times (:func:`train_session`).

    Raises:
        ValueError: if the record's via points are not this map's, or its states and
            lengths are not indices of them and episode lengths.
    """
    graph = session.learner.graph
    names = graph.names
    if list(rec["via_points"]) != list(names):
        raise ValueError("its via points are not this map's")
    states, lengths = rec["states"], rec["lengths"]
    n = len(names)
    if not (isinstance(states, list) and all(type(v) is int and 0 <= v < n for v in states)):
        raise ValueError(f"states must list via point indices 0..{n - 1}")
    if not (isinstance(lengths, list) and all(type(k) is int and k > 0 for k in lengths)
            and sum(lengths) == len(states)):
        raise ValueError("lengths must be positive and add up to the number of states")
    start = 0
    for k in lengths:
        route, start = states[start:start + k], start + k
        duration = 0.0
        for s, a in zip(route[:-1], route[1:], strict=True):
            duration += float(graph.tau[s, a])
            yield {"kind": "transition", "s": names[s], "a": names[a], "commanded": False}
        yield {"kind": "episode", "duration": round(duration, 3), "trained": True}
