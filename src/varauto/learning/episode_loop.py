"""Autonomous episodes compiled whole: choose, bounded update, invariant, transition, log.

``commands.episodes.run_episode`` and ``train`` run an episode decision by decision in
Python: ask the users, ``QLearner.choose``, ``QLearner.update``, log. Without users every
decision is the learner's own epsilon-greedy choice followed by its autonomous update, and
``kernels.autonomous_episodes`` runs that loop, over many episodes, inside one numba
kernel (in ``kernels.py`` with the kernels it calls: numba's on-disk cache is invalidated
per source file, so a kernel must live in the file of every kernel it calls). It calls the
same kernels as ``QLearner`` (``kernels.choose_epsilon``,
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

from varauto.learning import kernels
from varauto.learning.kernels import autonomous_episodes
from varauto.learning.qlearning import QLearner, UpdateRecord

RECORD_FIELDS = ("r_user_raw", "r_user", "lower", "upper", "td_error", "q_before", "q_after")
"""The float columns of ``kernels.autonomous_episodes``' ``records``, in order
(``UpdateRecord``)."""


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
                UpdateRecord._make((s, a, float(tau[s, a]), float(reward[s, a]), *row, False, k))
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
    """Autonomous episodes of ``learner`` may run in ``kernels.autonomous_episodes``.

    Only a plain ``QLearner`` (a subclass may override ``choose`` or ``update``: the
    baselines do) with epsilon-greedy exploration that no command guides (Boltzmann and
    guided exploration keep the Python loop).
    """
    st = learner.settings
    return (type(learner) is QLearner and st.exploration == "epsilon"
            and not (st.guide_exploration and bool(learner.counts.any())))


def run_compiled(learner: QLearner, episodes: int, start: int | None) -> tuple:
    """``kernels.autonomous_episodes`` of ``learner`` from ``start`` (``None``: random starts).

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
        np.ascontiguousarray(learner.counts, dtype=np.int64), t.links,
        np.asarray(t.n_actions, dtype=np.int64), t.task_reward, t.discount, tau, t.goal, first,
        np.asarray(pool, dtype=np.int64), epsilons, st.decisions_limit(n), st.alpha, st.margin,
        st.bounds, st.kappa, st.r_goal, kernels.user_reward_mode(st), st.mode == "full",
        learner.budget_factor)
    learner.episodes += episodes  # QLearner.end_episode per episode
    return states.tolist(), ends.tolist(), durations.tolist(), records, clipped
