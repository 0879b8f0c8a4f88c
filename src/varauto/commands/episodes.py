"""Episodes over the SMDP graph with simulated users: check, execute, learn (docs/model.md §3).

At each decision the users are asked in order; the first command wins. Every command is
checked over the graph by the supervisor's rules: an action that is not admissible here is
overridden (the agent chooses instead) and a subgoal becomes the shortest safe route,
followed step by step, each step a user command for its state. The mode of the learner's
settings says what the learner makes of commanded transitions (``QLearner.update``).

Episodes without users run compiled (:func:`run_episodes_compiled`,
``learning/episode_loop.py``) whenever the learner allows it: a plain ``QLearner`` with
unguided epsilon-greedy exploration. The result is bit-equal to the Python loop (same Q,
episode counter, generator stream, states, durations and update records), about 8x
faster on ``office`` (docs/benchmarks.md, "Learning"); subclasses (the baselines),
Boltzmann and guided exploration keep the Python loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from varauto.commands.subgoals import cost_sentence, subgoal_cost, subgoal_route
from varauto.commands.types import Command, SubgoalCommand
from varauto.commands.users import Decision, User
from varauto.learning.episode_loop import CompiledRecords, compiled_loop_applies, run_compiled
from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.supervisor.checks import check_on_graph
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.verdicts import Reason

REASONS = ("ok", *(reason.value for reason in Reason))
"""Outcome codes of a command check; everything but ``ok`` means the command was not run."""


@dataclass(frozen=True)
class CheckResult:
    """The supervisor's verdict on one command in one state, in state indices."""

    reason: str
    """One of ``REASONS``."""
    route: tuple[int, ...] = ()
    """Via points to drive to, in order (one for an action, the route for a subgoal)."""

    @property
    def accepted(self) -> bool:
        return self.reason == "ok"


def check_command(graph: SMDPGraph, state: int, command: Command) -> CheckResult:
    """Check a command over the graph with the supervisor's rules (``check_on_graph``).

    An accepted subgoal is led along ``subgoals.subgoal_route``: the supervisor's shortest
    route, unless the robot could then only go on to the goal by coming back through it.
    """
    subgoal = isinstance(command, SubgoalCommand)
    verdict = check_on_graph(graph, graph.names[state], command.target, subgoal=subgoal)
    if not verdict.accepted:
        return CheckResult(verdict.reason.value if verdict.reason else "unknown")
    route = [graph.index(name) for name in verdict.route]
    if subgoal:
        route = subgoal_route(graph, state, route[-1]) or route
    return CheckResult("ok", tuple(route[1:]))


def subgoal_costs(learner: QLearner, specs: Sequence[str]) -> list[dict[str, Any]]:
    """For every ``subgoal:V@E`` spec, what its route from the start (where it is given)
    is expected to cost and whether the learner keeps it (``subgoals.subgoal_cost``):
    ``spec``, ``at``, ``route``, the cost's figures and ``detail``, its sentence."""
    graph, out = learner.graph, []
    for spec in specs:
        kind, _, rest = spec.partition(":")
        name = rest.partition("@")[0]
        if kind != "subgoal" or name not in graph.names:
            continue
        check = check_command(graph, graph.start, SubgoalCommand(name))
        route = [graph.start, *check.route]
        cost = subgoal_cost(graph, route, learner.settings, learner.tables.task_time) \
            if check.accepted else None
        if cost is not None:
            out.append({"spec": spec, "at": graph.names[graph.start],
                        "route": [graph.names[s] for s in route], **cost.to_dict(),
                        "detail": cost_sentence(cost, learner.settings)})
    return out


@dataclass(frozen=True)
class CommandRecord:
    """What was commanded at a decision, what was executed, and why."""

    episode: int
    """Episode index."""
    decision: int
    """Decision index within the episode."""
    state: str
    """Via point the robot was at."""
    source: str
    """Who commanded: a user's spec, or ``"<spec>: go via <v>"`` for a subgoal route's steps."""
    commanded: str
    """The command, e.g. ``go to via-004`` or ``go via via-007``."""
    executed: str
    """The action run at this decision, e.g. ``go to via-003``."""
    reason: str
    """``ok`` or why the command was rejected (one of ``REASONS``)."""

    @property
    def overridden(self) -> bool:
        return self.reason != "ok"


@dataclass
class EpisodeLog:
    """One episode: the states visited, every Q update and every command.

    ``updates`` is a list, or for a compiled episode a ``CompiledRecords`` sequence of the
    same records built when first read.
    """

    episode: int
    start: int
    states: list[int] = field(default_factory=list)
    updates: Sequence[UpdateRecord] = field(default_factory=list)
    commands: list[CommandRecord] = field(default_factory=list)
    duration: float = 0.0
    reached_goal: bool = False

    @property
    def decisions(self) -> int:
        return len(self.states) - 1

    @property
    def overrides(self) -> int:
        return sum(record.overridden for record in self.commands)


@dataclass
class TrainLog:
    """The episodes of one ``train`` call."""

    episodes: list[EpisodeLog] = field(default_factory=list)

    @property
    def overrides(self) -> int:
        return sum(log.overrides for log in self.episodes)

    @property
    def commands(self) -> int:
        return sum(len(log.commands) for log in self.episodes)


def run_episodes_compiled(learner: QLearner, episodes: int,
                          starts: int | str | None = None) -> TrainLog:
    """``episodes`` autonomous episodes in one compiled loop (``kernels.autonomous_episodes``
    through ``learning/episode_loop.py``).

    Bit-equal to ``train(learner, episodes, starts=starts)`` without users, which calls it;
    the web app's training job and the experiments get it through ``train``/``run_episode``.

    Args:
        learner: A plain ``QLearner`` whose exploration is unguided epsilon-greedy
            (``compiled_loop_applies``); trained in place.
        episodes: Number of episodes.
        starts: ``None`` for the graph's start, a state index, or ``"random"``.

    Raises:
        ValueError: the learner needs the Python loop, or ``starts`` is not a start.
    """
    if not compiled_loop_applies(learner):
        raise ValueError(f"run_episodes_compiled: {type(learner).__name__} with these "
                         "settings needs the Python loop (train)")
    graph, first = learner.graph, learner.episodes
    start = None if starts == "random" else graph.start if starts is None else starts
    if isinstance(start, str):
        raise ValueError(f"train: starts = {starts!r} must be None, a state index or 'random'")
    states, ends, durations, records, clipped = run_compiled(learner, episodes, start)
    shared, goal = (records, clipped, graph.tau, learner.tables.task_reward), graph.goal
    log, lo = TrainLog(), 0
    append = log.episodes.append
    for e, (hi, duration) in enumerate(zip(ends, durations, strict=True)):
        visited = states[lo + e:hi + e + 1]
        append(EpisodeLog(first + e, visited[0], visited, CompiledRecords(visited, shared, lo, hi),
                          [], duration, visited[-1] == goal))
        lo = hi
    return log


def run_episode(
    learner: QLearner, users: Sequence[User] = (), *, start: int | None = None
) -> EpisodeLog:
    """Run one episode from ``start`` (default the graph's) to the goal or ``max_decisions``.

    Without users, compiled when the learner allows it (:func:`run_episodes_compiled`).
    """
    if not users and compiled_loop_applies(learner):
        return run_episodes_compiled(learner, 1, start).episodes[0]
    graph, settings = learner.graph, learner.settings
    s = graph.start if start is None else start
    log = EpisodeLog(learner.episodes, s, [s])
    updates: list[UpdateRecord] = []
    log.updates = updates
    plan: list[int] = []
    source = ""
    for d in range(settings.decisions_limit(graph.n_states)):
        if s == graph.goal or not len(learner.tables.actions[s]):
            break
        if plan:
            a, commanded = plan.pop(0), True
            name = f"go to {graph.names[a]}"
            log.commands.append(
                CommandRecord(log.episode, d, graph.names[s], source, name, name, "ok")
            )
        else:
            a, commanded, plan, source = _ask(learner, users, s, d, log)
        record = learner.update(s, a, commanded=commanded)
        if record is not None:
            updates.append(record)
        log.duration += float(graph.tau[s, a])
        s = a
        log.states.append(s)
    log.reached_goal = s == graph.goal
    learner.end_episode()
    return log


def _ask(
    learner: QLearner, users: Sequence[User], s: int, d: int, log: EpisodeLog
) -> tuple[int, bool, list[int], str]:
    """The first user's command, checked; otherwise (or when rejected) the agent's choice."""
    graph = learner.graph
    for user in users:
        command = user.command(Decision(learner, s, log.episode, d))
        if command is None:
            continue
        verdict = check_command(graph, s, command)
        a = verdict.route[0] if verdict.accepted else learner.choose(s)
        log.commands.append(
            CommandRecord(
                log.episode,
                d,
                graph.names[s],
                user.spec,
                command.name,
                f"go to {graph.names[a]}",
                verdict.reason,
            )
        )
        plan = list(verdict.route[1:]) if isinstance(command, SubgoalCommand) else []
        return a, verdict.accepted, plan, f"{user.spec}: {command.name}"
    return learner.choose(s), False, [], ""


def train(
    learner: QLearner,
    episodes: int,
    users: Sequence[User] = (),
    *,
    starts: int | str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TrainLog:
    """Run ``episodes`` episodes; epsilon decays after each (``QLearner.end_episode``).

    Args:
        learner: The learner, trained in place.
        episodes: Number of episodes.
        users: Simulated users, asked in order at every decision.
        starts: ``None`` for the graph's start, a state index, or ``"random"`` for a random
            via point that can reach the goal (drawn from the learner's generator).
        progress: Called with ``(done, episodes)`` after each episode.

    Without users, compiled when the learner allows it (:func:`run_episodes_compiled`): in
    one kernel call, or one per episode when ``progress`` is given.
    """
    if starts is not None and starts != "random" and not isinstance(starts, int):
        raise ValueError(f"train: starts = {starts!r} must be None, a state index or 'random'")
    if not users and compiled_loop_applies(learner):
        if progress is None:
            return run_episodes_compiled(learner, episodes, starts)
        log = TrainLog()
        for i in range(episodes):
            log.episodes += run_episodes_compiled(learner, 1, starts).episodes
            progress(i + 1, episodes)
        return log
    log = TrainLog()
    for i in range(episodes):
        start = learner.random_start() if starts == "random" else starts
        log.episodes.append(run_episode(learner, users, start=start))  # type: ignore[arg-type]
        if progress is not None:
            progress(i + 1, episodes)
    return log


def has_revisit(route: Sequence[int]) -> bool:
    """The route visits some state twice (a greedy route that does so has a loop)."""
    return len(set(route)) < len(route)


def episode_history(log: TrainLog, greedy_routes: Sequence[Sequence[int]],
                    graph: SMDPGraph) -> list[dict[str, Any]]:
    """One entry per episode for ``varauto train --json`` (docs/learning.md).

    ``greedy_routes[i]`` is the greedy route from the start after episode i. An episode
    boundary has a greedy loop iff that route revisits a state.
    """
    if len(greedy_routes) != len(log.episodes):
        raise ValueError("episode_history: one greedy route per episode is needed")
    names = graph.names
    return [{
        "episode": ep.episode,
        "route": [names[s] for s in ep.states],
        "greedy_route": [names[s] for s in route],
        "greedy_loop_free": not has_revisit(route),
        "reached_goal": ep.reached_goal,
        "commands": len(ep.commands),
    } for ep, route in zip(log.episodes, greedy_routes, strict=True)]


def history_summary(history: Sequence[dict[str, Any]], goal: str) -> dict[str, Any]:
    """What ``train`` prints: when the final greedy route was first reached, greedy loops.

    Args:
        history: ``episode_history`` entries.
        goal: The goal's name.
    """
    loops = [not h["greedy_loop_free"] for h in history]
    reached = [i for i, h in enumerate(history)
               if h["greedy_loop_free"] and h["greedy_route"][-1] == goal]
    final = history[-1]["greedy_route"] if history else None
    return {
        "final_route_first_at": next((h["episode"] for h in history
                                      if h["greedy_route"] == final), None),
        "greedy_route_first_reached_goal_at": history[reached[0]]["episode"] if reached else None,
        "episodes_with_a_greedy_loop": sum(loops),
        "greedy_loops_after_first_reaching_goal": sum(loops[reached[0]:]) if reached else 0,
    }
