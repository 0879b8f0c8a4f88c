"""The project's bounded update in plain Python, and the learning benchmark's same-run rates.

:class:`PlainLearner` is a loop of plain Python floats and lists doing what
``QLearner.update`` does for an autonomous transition: the SMDP update with the bounded
user reward (raw ``r_u = 0``), then the order invariant restored (docs/model.md §4.2,
§4.3). It is written for speed in plain Python (no numpy in the loop) and checked bit-equal
to ``QLearner`` in ``tests/benchmarks/test_reference.py``: issue 8's yardstick for the
batch, whose every agent learns the same transitions in the same order. It does more work
per update than the field's standard update (no bounds, no invariant), which is the
yardstick of ``QLearner.update`` (:mod:`varauto.benchmarks.standard`, issue 22);
:func:`reference_rates` times all of them in one run. They are measuring sticks, not used
by the learners.
"""

from __future__ import annotations

import heapq
import math
import os
import statistics
import time
from typing import Any

import numpy as np

from varauto.benchmarks.standard import StandardLearner, numba_rate, numpy_rate
from varauto.commands.episodes import train
from varauto.learning.batch import BatchQLearner
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables
from varauto.supervisor.graph import SMDPGraph


class PlainLearner:
    """One learner's Q as lists of floats, with the bounded update in plain Python."""

    def __init__(self, graph: SMDPGraph, settings: LearnSettings | None = None) -> None:
        st = settings or LearnSettings()
        t = TransitionTables.from_graph(graph, st)
        self.n, self.goal = graph.n_states, t.goal
        self.alpha, self.margin, self.keep = st.alpha, st.margin, 1.0 - st.margin
        self.budget = math.isfinite(st.max_detour)  # the command budget's rule (raw r_u 0)
        self.acts = [[int(b) for b in row] for row in t.actions]
        self.preds = [[p for p in range(self.n) if t.admissible[p, s]] for s in range(self.n)]
        self.reward = t.task_reward.tolist()
        self.discount = t.discount.tolist()
        self.q = QLearner(graph, st).q.tolist()  # the learner's start, invariant enforced

    def value(self, s: int) -> float:
        if s == self.goal or not self.acts[s]:
            return 0.0
        row = self.q[s]
        return max(row[b] for b in self.acts[s])

    def update(self, s: int, a: int) -> float:
        """``Q(s,a)`` after the bounded SMDP update of ``s -> a`` (raw user reward 0)."""
        q, keep, margin = self.q, self.keep, self.margin
        q_sa, r_task, g = q[s][a], self.reward[s][a], self.discount[s][a]
        terminal = a == self.goal
        v_next = 0.0 if terminal else self.value(a)
        v_s = self.value(s)
        natural = r_task + g * (0.0 if terminal else v_next)
        hi = 0.0 if terminal else (1.0 - g) * (q_sa - margin * abs(q_sa)) - r_task
        if self.budget:  # lower <= 0 and upper = min(hi, 0): raw 0 gives min(0, hi)
            r_u = min(0.0, hi)
        else:
            worth = -keep * natural if natural > 0.0 else -math.inf
            lo = max(-v_s + margin * abs(v_s) - r_task, worth)
            r_u = min(max(0.0, lo), hi)
        td = r_task + r_u + 0.0 + g * v_next - q_sa
        q[s][a] = q_new = q_sa + self.alpha * td
        if self._broken(s, a):
            self._enforce()
        return q_new

    def _broken(self, s: int, a: int) -> bool:
        q, keep, goal = self.q, self.keep, self.goal
        if q[s][a] > 0.0 and a != goal and q[s][a] > keep * self.value(a):
            return True
        if s == goal:
            return False
        cap = keep * self.value(s)
        return any(q[p][s] > 0.0 and q[p][s] > cap for p in self.preds[s])

    def _enforce(self) -> None:
        q, keep, goal, n = self.q, self.keep, self.goal, self.n
        positive = [[s != goal and q[p][s] > 0.0 for s in range(n)] for p in range(n)]
        best = []
        for p in range(n):
            exempt = [q[p][s] for s in self.acts[p] if not positive[p][s]]
            best.append((max(exempt) if exempt else -math.inf) if self.acts[p] else 0.0)
        settled = [False] * n
        heap = [(-best[s], s) for s in range(n) if s != goal and math.isfinite(best[s])]
        heapq.heapify(heap)
        while heap:
            neg, s = heapq.heappop(heap)
            if settled[s]:
                continue
            settled[s] = True
            if -neg <= 0.0:
                continue
            for p in self.preds[s]:
                if positive[p][s]:
                    through = min(q[p][s], keep * -neg)
                    if through > best[p] and not settled[p]:
                        best[p] = through
                        heapq.heappush(heap, (-through, p))
        for s in range(n):
            cap = math.inf if s == goal else keep * max(best[s] if settled[s] else 0.0, 0.0)
            for p in self.preds[s]:
                if positive[p][s] and q[p][s] > cap:
                    q[p][s] = cap


def _transitions(graph: SMDPGraph, count: int) -> list[tuple[int, int]]:
    rng = np.random.default_rng(0)
    pairs = np.argwhere(graph.admissible & (np.arange(graph.n_states) != graph.goal)[:, None])
    return [(int(s), int(a)) for s, a in pairs[rng.integers(len(pairs), size=count)]]


def call_rate(update: Any, picks: list[tuple[int, int]], seconds: float,
          record: bool | None = None) -> float:
    """Calls per second of ``update(s, a)`` (or ``update(s, a, record=record)``) over
    ``picks``, over and over for ``seconds``: the call written out, no wrapper."""
    done, start = 0, time.perf_counter()
    while True:
        if record is None:
            for s, a in picks:
                update(s, a)
        else:
            for s, a in picks:
                update(s, a, record=record)
        done += len(picks)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed


def side_by_side(graph: SMDPGraph, picks: list[tuple[int, int]], seconds: float,
                 rounds: int = 10) -> dict[str, float]:
    """Updates per second, each the median of ``rounds`` timings of ``seconds / rounds``
    taken in turn (so a change of load on a shared machine hits all alike), of: the
    standard plain-Python update (:class:`~varauto.benchmarks.standard.StandardLearner`),
    ``QLearner.update(s, a, record=False)``, ``QLearner.update(s, a)`` (the record built)
    and the bounded plain-Python reference (:class:`PlainLearner`), all on ``picks``."""
    learner = QLearner(graph)
    QLearner(graph).update(*picks[0])  # compiles (or loads) the kernels outside the timing
    QLearner(graph).update(*picks[0], record=False)
    runs: dict[str, tuple[Any, bool | None]] = {
        "standard": (StandardLearner(graph).update, None),
        "qlearner": (learner.update, False),
        "qlearner_record": (learner.update, True),
        "bounded": (PlainLearner(graph).update, None),
    }
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, (update, record) in runs.items():
            rates[name].append(call_rate(update, picks, seconds / rounds, record))
    return {name: statistics.median(values) for name, values in rates.items()}


def train_decision_rate(graph: SMDPGraph, seconds: float) -> float:
    """Whole decisions per second of ``train(learner, 20, starts="random")`` calls, from
    scratch, for ``seconds`` (autonomous: the compiled episode loop, learning/kernels.py)."""
    learner, done, start = QLearner(graph), 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        done += sum(log.decisions for log in train(learner, 20, starts="random").episodes)
    return done / (time.perf_counter() - start)


def batch_update_rate(graph: SMDPGraph, picks: list[tuple[int, int]], seconds: float,
                      agents: int = 256) -> float:
    """Updates per second of a ``BatchQLearner`` whose every agent learns ``picks`` in
    order, over and over for ``seconds``: ``agents`` copies of the reference's learner,
    updated with its transitions (``BatchQLearner.update`` of ``(agents, len(picks))``)."""
    batch = BatchQLearner(graph, agents=agents)
    s = np.ascontiguousarray(np.broadcast_to([p[0] for p in picks], (agents, len(picks))))
    a = np.ascontiguousarray(np.broadcast_to([p[1] for p in picks], (agents, len(picks))))
    batch.update(s[:, :1], a[:, :1])  # compiles the kernel (cached on disk) outside the timing
    done, start = 0, time.perf_counter()
    while True:
        batch.update(s, a)
        done += s.size
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed


def batch_decision_rate(graph: SMDPGraph, agents: int, steps: int) -> float:
    """Whole decisions per second of a ``BatchQLearner`` learning from scratch (random
    starts): ``steps`` decisions of every agent after two untimed ones."""
    batch = BatchQLearner(graph, agents=agents, random_starts=True)
    batch.run(2)
    start = time.perf_counter()
    batch.run(steps)
    return steps * agents / (time.perf_counter() - start)


def reference_rates(graph: SMDPGraph, seconds: float = 1.0, agents: int = 4096,
                    steps: int = 50) -> dict[str, Any]:
    """Measured in this run, all on the same 2000 transitions: updates per second of the
    standard SMDP update in plain Python, in a numba loop and in a numpy batch of 256 agents
    (:mod:`~varauto.benchmarks.standard`), of ``QLearner.update`` without and with its
    record and of the bounded plain-Python reference (:func:`side_by_side`), of a
    ``BatchQLearner`` of 256 agents (:func:`batch_update_rate`); whole decisions per second
    in ``train`` (:func:`train_decision_rate`) and of a batch of ``agents`` learning from
    scratch for ``steps`` decisions (:func:`batch_decision_rate`); the ratios to the
    standard plain-Python update and the load average before and after."""
    load_before = os.getloadavg()
    picks = _transitions(graph, 2000)
    rates = side_by_side(graph, picks, 4 * seconds)
    standard = rates["standard"]
    numba = numba_rate(StandardLearner(graph), picks, seconds)
    numpy = numpy_rate(StandardLearner(graph), picks, seconds, agents=256)
    batch = batch_update_rate(graph, picks, seconds)
    train_decision_rate(graph, min(seconds, 0.05))  # compiles outside the timing
    report: dict[str, Any] = {
        "standard_python_updates_per_s": standard,
        "standard_numba_updates_per_s": numba,
        "standard_numpy_updates_per_s": numpy,
        "standard_numpy_agents": 256,
        "qlearner_updates_per_s": rates["qlearner"],
        "qlearner_record_updates_per_s": rates["qlearner_record"],
        "bounded_python_updates_per_s": rates["bounded"],
        "batch_updates_per_s": batch,
        "train_decisions_per_s": train_decision_rate(graph, seconds),
        "batch_decisions_per_s": batch_decision_rate(graph, agents, steps),
    }
    report.update({
        "qlearner_vs_standard": rates["qlearner"] / standard,
        "qlearner_record_vs_standard": rates["qlearner_record"] / standard,
        "numba_vs_standard": numba / standard,
        "numpy_vs_standard": numpy / standard,
        "bounded_vs_standard": rates["bounded"] / standard,
        "batch_vs_bounded": batch / rates["bounded"],
        "load_average": [list(load_before), list(os.getloadavg())],
    })
    return report
