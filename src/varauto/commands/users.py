"""Simulated users, parsed from ``--user SPEC`` strings (syntax in docs/learning.md).

A user is asked at every decision the robot makes (unless the robot is following one of
the user's subgoal routes) and may answer with a command. Each user owns its generator.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from varauto.commands.subgoals import dead_end_note
from varauto.commands.types import ActionCommand, Command, SubgoalCommand
from varauto.maps.errors import validation_reason
from varauto.maps.files import MIB, FileTooLarge, read_text
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import cost_to_go, optimal_actions

if TYPE_CHECKING:
    from varauto.learning.qlearning import QLearner


@dataclass(frozen=True)
class Decision:
    """What a user sees when the robot is about to decide."""

    learner: QLearner
    """The robot's learner (users read its graph and greedy policy, never change it)."""
    state: int
    """The via point the robot is at."""
    episode: int
    """Index of the current episode (``learner.episodes``)."""
    decision: int
    """Index of this decision within the episode, from 0."""


class User(Protocol):
    """Anything that may command the robot at a decision."""

    spec: str

    def command(self, decision: Decision) -> Command | None: ...


class BudgetedUser:
    """Base of the probabilistic users: ``kind:P[:K]`` commands with probability P, K at most.

    At a decision the user draws ``rng.random()`` (while budget remains) and, below P,
    commands one of its :meth:`candidates` for the state: a uniform draw among them
    (``rng.integers``) where the user draws, else the only one. The candidates are fixed by
    the graph, so they are computed once (:meth:`table`, which the compiled runs of
    ``experiments/compiled_runs.py`` read).
    """

    draws = True
    """Whether the user draws among its candidates (``False``: there is at most one)."""

    def __init__(self, spec: str, graph: SMDPGraph, p: float, budget: int | None,
                 rng: np.random.Generator):
        self.spec, self.graph, self.p, self.remaining, self.rng = spec, graph, p, budget, rng
        self._togo = cost_to_go(graph, graph.goal)
        self._best = optimal_actions(graph, graph.goal)
        self._candidates = [self.candidates(s) for s in range(graph.n_states)]
        self._table: tuple[np.ndarray, np.ndarray, bool] | None = None

    def command(self, decision: Decision) -> Command | None:
        if self.remaining == 0 or self.rng.random() >= self.p:
            return None
        target = self._pick(decision.state)
        if target is None:
            return None
        if self.remaining is not None:
            self.remaining -= 1
        return ActionCommand(self.graph.names[target])

    def _pick(self, s: int) -> int | None:
        cands = self._candidates[s]
        if not cands:
            return None
        return cands[int(self.rng.integers(len(cands)))] if self.draws else cands[0]

    def candidates(self, s: int) -> list[int]:
        """The actions the user may command in state ``s``, in the order it draws from."""
        raise NotImplementedError

    def table(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(cand, n_cand, draws)``: ``cand[s, :n_cand[s]]`` are :meth:`candidates` (s)."""
        if self._table is None:
            n = self.graph.n_states
            n_cand = np.array([len(c) for c in self._candidates], dtype=np.int64)
            cand = np.zeros((n, max(1, int(n_cand.max(initial=0)))), dtype=np.int64)
            for s, c in enumerate(self._candidates):
                cand[s, :len(c)] = c
            self._table = (cand, n_cand, self.draws)
        return self._table


class OracleUser(BudgetedUser):
    """``oracle:P[:K]``: an optimal action (by run time, ``plans.optimal_actions``)."""

    def candidates(self, s: int) -> list[int]:
        return sorted(self._best.get(s, ()))


class RandomUser(BudgetedUser):
    """``random:P[:K]``: a uniformly random admissible action."""

    def candidates(self, s: int) -> list[int]:
        return [int(a) for a in self.graph.actions(s)]


class AdversaryUser(BudgetedUser):
    """``adversary:P[:K]``: the action leading away from the goal (longest time to goal)."""

    draws = False

    def candidates(self, s: int) -> list[int]:
        acts = self.graph.actions(s)
        if not len(acts):
            return []
        return [int(acts[np.argmax(self.graph.tau[s, acts] + self._togo[acts])])]


class LoopUser:
    """``loop:A,B:K[@E]``: K loop commands A -> B -> A ...; a subgoal A when elsewhere.

    Starts at episode E, or without ``@E`` once the greedy route from the start is optimal.
    """

    def __init__(self, spec: str, graph: SMDPGraph, a: int, b: int, k: int, start: int | None):
        self.spec, self.graph, self.a, self.b, self.remaining = spec, graph, a, b, k
        self.start_episode, self.active = start, False
        self._best = optimal_actions(graph, graph.goal)

    @property
    def optimal_actions(self) -> dict[int, set[int]]:
        """``plans.optimal_actions`` of the goal: what "the greedy route is optimal" reads."""
        return self._best

    def command(self, decision: Decision) -> Command | None:
        if not self.active:
            self.active = self._learned(decision)
        if not self.active or self.remaining <= 0:
            return None
        names, s = self.graph.names, decision.state
        if s in (self.a, self.b):
            self.remaining -= 1
            return ActionCommand(names[self.b if s == self.a else self.a])
        return SubgoalCommand(names[self.a])

    def _learned(self, d: Decision) -> bool:
        if self.start_episode is not None:
            return d.episode >= self.start_episode
        route = d.learner.greedy_route(self.graph.start)
        return route[-1] == self.graph.goal and all(
            v in self._best.get(u, ()) for u, v in zip(route, route[1:], strict=False))


class SubgoalUser:
    """``subgoal:V@E``: one subgoal command V at the first decision of episode E."""

    def __init__(self, spec: str, target: str, episode: int):
        self.spec, self.target, self.episode, self.done = spec, target, episode, False

    def command(self, decision: Decision) -> Command | None:
        if self.done or decision.episode != self.episode or decision.decision != 0:
            return None
        self.done = True
        return SubgoalCommand(self.target)


class AvoidUser:
    """``avoid:V``: whenever V is admissible here, commands the best other action.

    "Best" is the shortest time to the goal on the graph without the controllers into V
    (or, if V cannot be avoided on the way, on the whole graph).
    """

    def __init__(self, spec: str, graph: SMDPGraph, v: int):
        self.spec, self.graph, self.v = spec, graph, v
        adm = graph.admissible.copy()
        adm[:, v] = False
        without = SMDPGraph(graph.names, adm, graph.tau, graph.length, graph.start, graph.goal)
        self._togo = (cost_to_go(without, graph.goal), cost_to_go(graph, graph.goal))

    def command(self, decision: Decision) -> Command | None:
        s = decision.state
        if s == self.v or not self.graph.admissible[s, self.v]:
            return None
        others = [int(b) for b in self.graph.actions(s) if b != self.v]
        for togo in self._togo:
            totals = [self.graph.tau[s, b] + togo[b] for b in others]
            if others and np.isfinite(min(totals)):
                return ActionCommand(self.graph.names[others[int(np.argmin(totals))]])
        return None


MAX_SCRIPT_BYTES = 16 * MIB
"""Largest ``script:FILE`` (a command line is about 60 bytes: over 250,000 commands)."""


class _ScriptLine(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    episode: int = Field(ge=0)
    at: str | None = None
    decision: int | None = Field(default=None, ge=0)
    action: str | None = None
    subgoal: str | None = None

    @model_validator(mode="after")
    def _one_command(self) -> _ScriptLine:
        if (self.action is None) == (self.subgoal is None):
            raise ValueError("exactly one of 'action' and 'subgoal' is required")
        return self


class ScriptUser:
    """``script:FILE``: timed commands from JSON lines; each line fires once, in file order."""

    def __init__(self, spec: str, graph: SMDPGraph, path: Path):
        self.spec, self.graph = spec, graph
        self.lines = _read_script(path, graph)
        self.pending = list(range(len(self.lines)))

    def command(self, decision: Decision) -> Command | None:
        for i in self.pending:
            line = self.lines[i]
            if line.episode == decision.episode and (
                line.at is None or self.graph.index(line.at) == decision.state
            ) and (line.decision is None or line.decision == decision.decision):
                self.pending.remove(i)
                if line.action is not None:
                    return ActionCommand(line.action)
                return SubgoalCommand(str(line.subgoal))
        return None


def _read_script(path: Path, graph: SMDPGraph) -> list[_ScriptLine]:
    try:
        text = read_text(path, MAX_SCRIPT_BYTES, "a script")
    except (OSError, UnicodeDecodeError, FileTooLarge) as err:
        raise ValueError(f"{path}: cannot read the script: {err}") from None
    lines: list[_ScriptLine] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            line = _ScriptLine.model_validate(json.loads(raw))
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}:{number}: not a JSON object: {err.msg}") from None
        except RecursionError:
            raise ValueError(f"{path}:{number}: not a JSON object: nested too deeply") from None
        except ValidationError as err:
            first = err.errors()[0]
            field = ".".join(str(p) for p in first["loc"]) or "line"
            reason = validation_reason(first)
            raise ValueError(f"{path}:{number}: field {field!r}: {reason}") from None
        except ValueError:  # Python's int-to-str limit: a number of thousands of digits
            raise ValueError(f"{path}:{number}: a number has more than 4300 digits") from None
        for field in ("at", "action", "subgoal"):
            name = getattr(line, field)
            if name is not None and name not in graph.names:
                raise ValueError(f"{path}:{number}: field {field!r}: unknown via point {name!r}")
        lines.append(line)
    return lines


class _Spec:
    """One ``--user`` spec being parsed: its errors name the spec and the problem."""

    def __init__(self, spec: str, graph: SMDPGraph):
        self.spec, self.graph = spec, graph

    def bad(self, why: str) -> ValueError:
        return ValueError(f"--user {self.spec!r}: {why}")

    def via(self, name: str) -> int:
        if name not in self.graph.names:
            raise self.bad(f"unknown via point {name!r}")
        return self.graph.index(name)

    def number(self, text: str, what: str, cast: type = int) -> float:
        try:
            value = cast(text)
        except ValueError:
            raise self.bad(f"{what} {text!r} is not a number") from None
        if not value >= 0:
            raise self.bad(f"{what} {text!r} must be >= 0")
        return value


def _budgeted(sp: _Spec, kind: str, rest: str, rng: np.random.Generator) -> User:
    parts = rest.split(":")
    if not rest or len(parts) > 2:
        raise sp.bad(f"expected {kind}:P or {kind}:P:K")
    p = sp.number(parts[0], "probability P", float)
    if p > 1.0:
        raise sp.bad(f"probability P {parts[0]!r} must be in [0, 1]")
    k = int(sp.number(parts[1], "budget K")) if len(parts) == 2 else None
    return _BUDGETED[kind](sp.spec, sp.graph, p, k, rng)


def _loop(sp: _Spec, rest: str) -> User:
    pair, _, tail = rest.partition(":")
    names = pair.split(",")
    k_text, at, episode = tail.partition("@")
    if len(names) != 2 or not k_text:
        raise sp.bad("expected loop:A,B:K or loop:A,B:K@E")
    a, b = sp.via(names[0]), sp.via(names[1])
    for u, v in ((a, b), (b, a)):
        if not sp.graph.admissible[u, v]:
            raise sp.bad(f"go to {sp.graph.names[v]} is not admissible from {sp.graph.names[u]}")
    start = int(sp.number(episode, "episode E")) if at else None
    return LoopUser(sp.spec, sp.graph, a, b, int(sp.number(k_text, "count K")), start)


def _subgoal(sp: _Spec, rest: str) -> User:
    name, sep, episode = rest.partition("@")
    if not sep:
        raise sp.bad("expected subgoal:V@E")
    sp.via(name)
    return SubgoalUser(sp.spec, name, int(sp.number(episode, "episode E")))


def _avoid(sp: _Spec, rest: str) -> User:
    v = sp.via(rest)
    if v == sp.graph.goal:
        raise sp.bad(f"{rest!r} is the goal: every route to the goal enters it")
    return AvoidUser(sp.spec, sp.graph, v)


def _script(sp: _Spec, rest: str) -> User:
    if not rest:
        raise sp.bad("expected script:FILE")
    return ScriptUser(sp.spec, sp.graph, Path(rest))


def parse_user(spec: str, graph: SMDPGraph, seed: int | np.random.SeedSequence = 0) -> User:
    """A simulated user from its ``--user`` spec (syntax in docs/learning.md).

    Raises:
        ValueError: naming the spec and what is wrong with it.
    """
    kind, _, rest = spec.partition(":")
    sp = _Spec(spec, graph)
    if kind in _BUDGETED:
        return _budgeted(sp, kind, rest, np.random.default_rng(seed))
    parsers = {"loop": _loop, "subgoal": _subgoal, "avoid": _avoid, "script": _script}
    if kind not in parsers:
        raise sp.bad(f"unknown kind {kind!r} (expected one of {', '.join(KINDS)})")
    return parsers[kind](sp, rest)


def parse_users(specs: list[str] | tuple[str, ...], graph: SMDPGraph,
                seed: int = 0) -> tuple[User, ...]:
    """Users for repeated ``--user`` options, each with its own child of ``SeedSequence(seed)``."""
    children = np.random.SeedSequence(seed).spawn(len(specs))
    return tuple(parse_user(spec, graph, child) for spec, child in zip(specs, children,
                                                                          strict=True))


_BUDGETED: dict[str, type[BudgetedUser]] = {
    "oracle": OracleUser, "random": RandomUser, "adversary": AdversaryUser,
}
KINDS = ("oracle", "random", "adversary", "loop", "subgoal", "avoid", "script")
"""The kinds of simulated user ``parse_user`` knows."""


def subgoal_warnings(graph: SMDPGraph, specs: list[str] | tuple[str, ...]) -> list[str]:
    """``dead_end_note`` for every ``subgoal:V@E`` spec (given at the start, as it is run)."""
    notes = []
    for spec in specs:
        kind, _, rest = spec.partition(":")
        name = rest.partition("@")[0]
        if kind == "subgoal" and name in graph.names:
            note = dead_end_note(graph, graph.start, graph.index(name))
            if note is not None:
                notes.append(f"--user {spec}: {note}")
    return notes
