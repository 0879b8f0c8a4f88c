"""Autonomous episodes compiled whole: choose, bounded update, invariant, transition, log.

``commands.episodes.run_episode`` and ``train`` run an episode decision by decision in
Python: ask the users, ``QLearner.choose``, ``QLearner.update``, log. Without users every
decision is the learner's own epsilon-greedy choice followed by its autonomous update, and
:func:`autonomous_episodes` runs that loop, over many episodes, inside one numba kernel.
It calls the same kernels as ``QLearner`` (``kernels.choose_epsilon``,
``kernels.raw_user_reward``, ``kernels.learn``: one implementation of each formula) in the
same order, and draws from the learner's own ``numpy.random.Generator`` (numba shares the
generator's state and draws ``random()`` and ``integers(0, k)`` bit-equal to numpy's, which
``tests/learning/test_episode_loop.py`` checks), so Q, the episode counter and the
generator's stream afterwards are those of the Python loop, bit for bit.

What the Python loop logs, the kernel returns as arrays: the states visited, each episode's
duration, and per update the floats of ``UpdateRecord`` (``commands.episodes`` builds the
records only when a caller reads them).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import overload

import numpy as np
from numba import njit

from varauto.learning import kernels
from varauto.learning.qlearning import QLearner, UpdateRecord

_NJIT = {"cache": True, "nogil": True}

RECORD_FIELDS = ("r_user_raw", "r_user", "lower", "upper", "td_error", "q_before", "q_after")
"""The float columns of :func:`autonomous_episodes`' ``records``, in order (``UpdateRecord``)."""


@njit(**_NJIT)
def _grown(array: np.ndarray, need: int) -> np.ndarray:
    """``array`` itself when it has ``need`` rows, else a copy with at least twice the rows."""
    if need <= array.shape[0]:
        return array
    bigger = np.empty((max(need, 2 * array.shape[0]),) + array.shape[1:], dtype=array.dtype)
    bigger[:array.shape[0]] = array
    return bigger


@njit(**_NJIT)
def autonomous_episodes(rng: np.random.Generator, q: np.ndarray, bias: np.ndarray,
                        counts: np.ndarray, adm: np.ndarray, n_actions: np.ndarray,
                        task_reward: np.ndarray, discount: np.ndarray, tau: np.ndarray,
                        goal: int, start: int, pool: np.ndarray, epsilons: np.ndarray,
                        limit: int, alpha: float, margin: float, bounds: bool, kappa: float,
                        r_goal: float, reward_mode: int, full: bool) -> tuple:
    """``len(epsilons)`` autonomous episodes of one learner, Q updated in place.

    Args:
        rng: The learner's generator (advanced as the Python loop advances it).
        q: ``(S, S)`` float64 C-contiguous Q, updated in place.
        bias, counts: The learner's user bias and command counts (read only).
        adm, n_actions, task_reward, discount: The learner's ``TransitionTables``.
        tau: The graph's run times (the episode durations).
        goal: The terminal state.
        start: Start of every episode, or -1: a start drawn per episode from ``pool``
            (``QLearner.random_start``: ``pool[rng.integers(0, len(pool))]``).
        pool: The random starts (ignored when ``start >= 0``).
        epsilons: Epsilon of each episode (``LearnSettings.epsilon_at``).
        limit: Decisions per episode (``LearnSettings.decisions_limit``).
        alpha, margin, bounds, kappa, r_goal: The learner's settings.
        reward_mode: ``kernels.user_reward_mode`` of the settings.
        full: The settings' mode is ``"full"`` (the raw user reward is applied).

    Returns:
        ``(states, ends, durations, records, clipped)``: episode ``e`` visited
        ``states[ends[e-1]+e : ends[e]+e+1]`` (``ends[-1]`` taken as 0) and made the updates
        ``ends[e-1]:ends[e]``; ``records`` is ``(updates, 7)`` of :data:`RECORD_FIELDS`,
        ``clipped`` the entries the invariant clipped per update.
    """
    n_episodes = len(epsilons)
    states = np.empty(64 + n_episodes, dtype=np.int64)
    records = np.empty((64, 7))
    clipped = np.empty(64, dtype=np.int64)
    ends = np.empty(n_episodes, dtype=np.int64)
    durations = np.empty(n_episodes)
    m = 0  # updates so far
    for e in range(n_episodes):
        s = start if start >= 0 else pool[rng.integers(0, len(pool))]
        states = _grown(states, m + e + limit + 1)
        states[m + e] = s
        duration = 0.0
        for _ in range(limit):
            if s == goal or n_actions[s] == 0:
                break
            a = kernels.choose_epsilon(q[s], adm[s], epsilons[e], rng.random())
            raw = 0.0
            if full:
                raw = kernels.raw_user_reward(bias[s, a], n_actions[s], float(counts[s].sum()),
                                              kappa, r_goal, reward_mode)
            records = _grown(records, m + 1)
            clipped = _grown(clipped, m + 1)
            r_u, lower, upper, td, q_sa, q_new, n_clipped = kernels.learn(
                q, s, a, raw, 0.0, adm, n_actions, task_reward, discount, goal, alpha, margin,
                bounds)
            row = records[m]
            row[0], row[1], row[2], row[3] = raw, r_u, lower, upper
            row[4], row[5], row[6] = td, q_sa, q_new
            clipped[m] = n_clipped
            duration += tau[s, a]
            m += 1
            s = a
            states[m + e] = s
        ends[e] = m
        durations[e] = duration
    return states[:m + n_episodes], ends, durations, records[:m], clipped[:m]


class CompiledRecords(Sequence[UpdateRecord]):
    """The ``UpdateRecord`` s of one compiled episode, built when first read.

    A list of records costs more than the episode itself (a frozen dataclass per update),
    and most callers of ``train`` never read them; this sequence holds the episode's rows
    ``lo:hi`` of the kernel's arrays (shared by the episodes of one call) and builds the
    same records (``commanded=False``) on first access.
    """

    __slots__ = ("_built", "_hi", "_lo", "_shared", "_states")

    def __init__(self, states: list[int], shared: tuple[np.ndarray, ...], lo: int,
                 hi: int) -> None:
        """``shared`` is ``(records, clipped, tau, task_reward)``."""
        self._states, self._shared, self._lo, self._hi = states, shared, lo, hi
        self._built: list[UpdateRecord] | None = None

    def _list(self) -> list[UpdateRecord]:
        if self._built is None:
            records, clipped, tau, reward = self._shared
            lo, hi, states = self._lo, self._hi, self._states
            self._built = [
                UpdateRecord(s, a, float(tau[s, a]), float(reward[s, a]), *row, False, k)
                for s, a, row, k in zip(states[:-1], states[1:], records[lo:hi].tolist(),
                                        clipped[lo:hi].tolist(), strict=True)]
        return self._built

    def __len__(self) -> int:
        return self._hi - self._lo

    @overload
    def __getitem__(self, index: int) -> UpdateRecord: ...
    @overload
    def __getitem__(self, index: slice) -> list[UpdateRecord]: ...
    def __getitem__(self, index: int | slice) -> UpdateRecord | list[UpdateRecord]:
        return self._list()[index]

    def __iter__(self) -> Iterator[UpdateRecord]:
        return iter(self._list())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Sequence):
            return self._list() == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(self._list())


def compiled_loop_applies(learner: QLearner) -> bool:
    """Autonomous episodes of ``learner`` may run in :func:`autonomous_episodes`.

    Only a plain ``QLearner`` (a subclass may override ``choose`` or ``update``: the
    baselines do) with epsilon-greedy exploration that no command guides (Boltzmann and
    guided exploration keep the Python loop).
    """
    st = learner.settings
    return (type(learner) is QLearner and st.exploration == "epsilon"
            and not (st.guide_exploration and bool(learner.counts.any())))


def run_compiled(learner: QLearner, episodes: int, start: int | None) -> tuple:
    """:func:`autonomous_episodes` of ``learner`` from ``start`` (``None``: random starts).

    Updates Q, the generator and the episode counter as ``episodes`` calls of
    ``run_episode`` would; returns the kernel's arrays (``states`` as a list).

    Raises:
        ValueError: ``start`` is not a via point, or there is no random start.
    """
    t, st, n = learner.tables, learner.settings, learner.graph.n_states
    if start is None:
        pool = learner.start_pool()
        if len(pool) == 0:
            raise ValueError("no via point other than the goal can reach the goal")
        first = -1
    else:
        pool, first = np.zeros(1, dtype=np.int64), int(start)
        if not 0 <= first < n:
            raise ValueError(f"start {start} outside 0..{n - 1}")
    q = learner.q  # float64, C-contiguous, writable (QLearner.q)
    epsilons = np.array([st.epsilon_at(learner.episodes + i) for i in range(episodes)],
                        dtype=np.float64)
    tau = np.ascontiguousarray(learner.graph.tau, dtype=np.float64)
    states, ends, durations, records, clipped = autonomous_episodes(
        learner.rng, q, np.ascontiguousarray(learner.bias, dtype=np.float64),
        np.ascontiguousarray(learner.counts, dtype=np.int64), t.admissible,
        np.asarray(t.n_actions, dtype=np.int64), t.task_reward, t.discount, tau, t.goal, first,
        np.asarray(pool, dtype=np.int64), epsilons, st.decisions_limit(n), st.alpha, st.margin,
        st.bounds, st.kappa, st.r_goal, kernels.user_reward_mode(st), st.mode == "full")
    learner.episodes += episodes  # QLearner.end_episode per episode
    return states.tolist(), ends.tolist(), durations.tolist(), records, clipped
