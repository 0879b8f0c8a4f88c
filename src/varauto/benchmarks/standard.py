"""The standard SMDP Q-learning update, three ways: the yardsticks of ``varauto bench learn``.

``Q(s,a) <- Q(s,a) + alpha (r + gamma**tau max_{a' in A(s')} Q(s',a') - Q(s,a))`` (Bradtke
and Duff 1995; docs/model.md §2), with ``r`` the task reward r_T and no user reward, no
bounds and no order invariant: the update a textbook tabular SMDP learner makes, which is
what the issue 22 target compares ``QLearner.update`` with. Each version learns the same
transitions from the same start (the learner's initial Q, its task rewards and run times);
``tests/benchmarks/test_standard.py`` checks the three end with the same Q, bit for bit:

* :class:`StandardLearner`: plain Python, a Q table of lists, ``gamma ** tau`` per update,
  written for speed (locals, a list comprehension for the max);
* :func:`numba_loop`: the same loop compiled (numba), over arrays of transitions;
* :func:`numpy_batch`: the same update of many agents at once, one numpy step per
  transition (every agent learns the same transitions, as ``BatchQLearner`` in the
  benchmark).

They are measuring sticks, not used by the learners; the project's bounded update in plain
Python is :mod:`varauto.benchmarks.reference`.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables
from varauto.supervisor.graph import SMDPGraph


class StandardLearner:
    """The standard SMDP Q-learning update in plain Python (lists and floats)."""

    def __init__(self, graph: SMDPGraph, settings: LearnSettings | None = None) -> None:
        st = settings or LearnSettings()
        t = TransitionTables.from_graph(graph, st)
        tau = np.where(graph.admissible, graph.tau, 0.0) if st.discount == "smdp" else \
            graph.admissible.astype(float)
        self.alpha, self.gamma, self.goal = st.alpha, st.gamma, t.goal
        self.acts = [[int(b) for b in row] for row in t.actions]
        self.reward = t.task_reward.tolist()
        self.tau = tau.tolist()
        self.q = QLearner(graph, st).q.tolist()  # the learner's start

    def update(self, s: int, a: int) -> float:
        """``Q(s,a)`` after the standard update of ``s -> a`` (0 for V of the goal)."""
        q, acts = self.q, self.acts[a]
        row = q[a]
        v_next = max([row[b] for b in acts]) if acts and a != self.goal else 0.0
        q_sa = q[s][a]
        q[s][a] = q_new = q_sa + self.alpha * (
            self.reward[s][a] + self.gamma ** self.tau[s][a] * v_next - q_sa)
        return q_new


def tables(learner: StandardLearner) -> tuple[np.ndarray, ...]:
    """``(q, links, reward, tau)`` arrays of ``learner``'s start, for :func:`numba_loop` and
    :func:`numpy_batch` (``links`` as ``TransitionTables.links``: the actions of s are
    ``links[links[s]:links[s + 1]]``)."""
    n = len(learner.q)
    counts = [len(row) for row in learner.acts]
    offsets = np.concatenate([[0], np.cumsum(counts)]) + n + 1
    flat = [b for row in learner.acts for b in row]
    links = np.concatenate([offsets, np.array(flat, dtype=np.int64)]).astype(np.int64)
    return (np.array(learner.q), links, np.array(learner.reward), np.array(learner.tau))


@njit(cache=True, nogil=True)
def numba_loop(q: np.ndarray, links: np.ndarray, reward: np.ndarray, tau: np.ndarray,
               s: np.ndarray, a: np.ndarray, alpha: float, gamma: float, goal: int) -> None:
    """:meth:`StandardLearner.update` of ``s[k] -> a[k]`` for k = 0, 1, ..., Q in place."""
    for k in range(len(s)):
        sk, ak = s[k], a[k]
        v_next = 0.0
        lo, hi = links[ak], links[ak + 1]
        if hi > lo and ak != goal:
            v_next = q[ak, links[lo]]
            for i in range(lo + 1, hi):
                v_next = max(v_next, q[ak, links[i]])
        q_sa = q[sk, ak]
        q[sk, ak] = q_sa + alpha * (reward[sk, ak] + gamma ** tau[sk, ak] * v_next - q_sa)


def numpy_batch(q: np.ndarray, acts: list[np.ndarray], reward: np.ndarray, tau: np.ndarray,
                s: np.ndarray, a: np.ndarray, alpha: float, gamma: float, goal: int) -> None:
    """:meth:`StandardLearner.update` of ``s[k] -> a[k]`` for k = 0, 1, ... in every agent's
    ``q[i]`` at once (``q`` is ``(agents, S, S)``, updated in place)."""
    for sk, ak in zip(s.tolist(), a.tolist(), strict=True):
        if len(acts[ak]) and ak != goal:
            v_next = q[:, ak, acts[ak]].max(axis=1)
        else:
            v_next = np.zeros(q.shape[0])
        q_sa = q[:, sk, ak]
        q[:, sk, ak] = q_sa + alpha * (reward[sk, ak] + gamma ** tau[sk, ak] * v_next - q_sa)


def numba_rate(learner: StandardLearner, picks: list[tuple[int, int]],
               seconds: float) -> float:
    """Updates per second of :func:`numba_loop` learning ``picks`` over and over, from
    ``learner``'s start (compiled, or loaded from numba's cache, outside the timing)."""
    q, links, reward, tau = tables(learner)
    s = np.array([p[0] for p in picks], dtype=np.int64)
    a = np.array([p[1] for p in picks], dtype=np.int64)
    args = (links, reward, tau, s, a, learner.alpha, learner.gamma, learner.goal)
    numba_loop(q.copy(), *args)
    done, start = 0, time.perf_counter()
    while True:
        numba_loop(q, *args)
        done += len(picks)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed


def numpy_rate(learner: StandardLearner, picks: list[tuple[int, int]], seconds: float,
               agents: int = 256) -> float:
    """Updates per second of :func:`numpy_batch`: ``agents`` copies of ``learner``'s start,
    every one learning ``picks`` over and over (at least one pass)."""
    q, _, reward, tau = tables(learner)
    batch = np.repeat(q[None], agents, axis=0)
    acts = [np.array(row, dtype=np.int64) for row in learner.acts]
    s = np.array([p[0] for p in picks], dtype=np.int64)
    a = np.array([p[1] for p in picks], dtype=np.int64)
    done, start = 0, time.perf_counter()
    while True:
        numpy_batch(batch, acts, reward, tau, s, a, learner.alpha, learner.gamma, learner.goal)
        done += agents * len(picks)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed
