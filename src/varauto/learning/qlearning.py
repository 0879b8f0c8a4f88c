"""SMDP Q-learning over the supervisor's graph, with the bounded user reward.

The update is docs/model.md §2, the user reward and its bounds §4.
"""

from __future__ import annotations

import operator
from typing import Any, NamedTuple

import numpy as np

from varauto.learning import kernels, update_pack
from varauto.learning.invariant import enforce_order, keep_factor
from varauto.learning.policy import (
    action_probabilities,
    greedy_among,
    sample_actions,
    tie_ranks,
)
from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables
from varauto.learning.user_reward import add_command, budget_factor
from varauto.supervisor.graph import SMDPGraph


def smdp_update(q_sa: Any, r: Any, g: Any, v_next: Any, alpha: float) -> tuple[Any, Any]:
    """One SMDP Q-learning step (docs/model.md §2), element-wise on floats or arrays.

    ``Q(s,a) <- Q(s,a) + alpha * (r + gamma**tau * max_{a' in A(s')} Q(s',a') - Q(s,a))``

    Args:
        q_sa: Current ``Q(s,a)``.
        r: Composite reward ``r_T + r_u`` of the transition.
        g: ``gamma ** tau`` of the transition.
        v_next: ``max_{a' in A(s')} Q(s',a')``; the caller passes 0 when s' is terminal.
        alpha: Learning rate.

    Returns:
        ``(new Q(s,a), temporal-difference error)``.
    """
    td = r + g * v_next - q_sa
    return q_sa + alpha * td, td


_compiled_update = update_pack.compiled_update
_compiled_update_record = update_pack.compiled_update_record


class UpdateRecord(NamedTuple):
    """The parts of one Q update, for logs and for plotting Q and r_u over time.

    A named tuple (immutable, fields by name), the cheapest record to build: the compiled
    update returns its fields in this order (``kernels.update_one_record``).
    """

    state: int
    """s, the via point the controller started from."""
    action: int
    """a = s', the via point reached."""
    tau: float
    """Run time of the controller in seconds."""
    r_task: float
    """Task reward r_T."""
    r_user_raw: float
    """``f(bias(s,a))`` before the bounds (0 unless mode is ``"full"``)."""
    r_user: float
    """r_u after the bounds, as used in the update."""
    lower: float
    """Lower bound ``-max_b Q(s,b) - r_T``."""
    upper: float
    """Upper bound ``(1 - gamma**tau) Q(s,a) - r_T`` (``0`` into the goal)."""
    td_error: float
    """``r + gamma**tau V(s') - Q(s,a)``."""
    q_before: float
    """``Q(s,a)`` before the update."""
    q_after: float
    """``Q(s,a)`` after the update."""
    commanded: bool
    """The transition was commanded by the user."""
    clipped: int = 0
    """Q entries the order invariant clipped after this update (docs/model.md §4.3)."""


class QLearner:
    """The robot's task policy: Q, the user's bias and the command history on one graph.

    Owns its ``numpy.random.Generator`` (from ``SeedSequence(seed)``) and its episode counter,
    so learning a episodes then b episodes equals learning a + b.
    """

    def __init__(self, graph: SMDPGraph, settings: LearnSettings | None = None, seed: int = 0):
        self._settings = settings if settings is not None else LearnSettings()
        # a subclass hooks the update: update() then calls its _learn (an attribute of the
        # instance, which the interpreter reads faster than one of the class)
        self._hooked = type(self)._learn is not QLearner._learn
        self.seed = int(seed)
        self.rng = np.random.default_rng(np.random.SeedSequence(self.seed))
        self.episodes = 0
        self.command_log: list[tuple[int, int, int]] = []
        self._set_tables(graph)
        n = graph.n_states
        self.tie_rank = tie_ranks(self.seed, n)  # the greedy tie order (policy.tie_ranks)
        self.bias = np.zeros((n, n))
        self.counts = np.zeros((n, n), dtype=np.int64)
        self.q = np.where(graph.admissible, self.settings.q_init_abs, 0.0)
        self._enforce_order()

    @property
    def q(self) -> np.ndarray:
        """``(S, S)`` Q-values (float64, C-contiguous, writable: what the kernels update)."""
        return self._q

    @q.setter
    def q(self, value: np.ndarray) -> None:
        self._q = self._own("q", value, np.float64)

    @property
    def bias(self) -> np.ndarray:
        """``(S, S)`` bias of the user's commands (float64, C-contiguous, writable)."""
        return self._bias

    @bias.setter
    def bias(self, value: np.ndarray) -> None:
        self._bias = self._own("bias", value, np.float64)

    @property
    def counts(self) -> np.ndarray:
        """``(S, S)`` commands of a in s so far (int64, C-contiguous, writable)."""
        return self._counts

    @counts.setter
    def counts(self, value: np.ndarray) -> None:
        self._counts = self._own("counts", value, np.int64)

    def _own(self, name: str, value: np.ndarray, dtype: type) -> np.ndarray:
        """``value`` as the compiled update reads it: ``(S, S)`` of ``dtype``, C-contiguous,
        writable (a copy only when it is not; the update's call checks no type)."""
        array: np.ndarray = np.ascontiguousarray(value, dtype=dtype)
        n = self.graph.n_states
        if array.shape != (n, n):
            raise ValueError(f"QLearner.{name} must have shape ({n}, {n}), got {array.shape}")
        return array if array.flags.writeable else array.copy()

    @property
    def settings(self) -> LearnSettings:
        """The learner's settings; setting them rebuilds the compiled update's pack (the
        tables stay those of the graph, as they were built)."""
        return self._settings

    @settings.setter
    def settings(self, value: LearnSettings) -> None:
        self._settings = value
        self._repack()

    def _set_tables(self, graph: SMDPGraph) -> None:
        self.graph = graph
        self.tables = TransitionTables.from_graph(graph, self.settings)
        self._repack()

    def _repack(self) -> None:
        """The compiled update's arguments (learning/update_pack.py), of the current tables
        and settings; the start of ``floats`` is the invariant's scratch."""
        self._ints, self._floats = update_pack.pack(self.tables, self.settings)
        self._rho = budget_factor(self.settings, self.tables.task_time)

    @property
    def budget_factor(self) -> float:
        """The command budget's factor ``rho`` (``user_reward.budget_factor``; -1 with
        ``max_detour = inf``, the paper's bounds): of the learner's settings and graph."""
        return self._rho

    @property
    def epsilon(self) -> float:
        """Current exploration probability (decayed once per finished episode)."""
        return self.settings.epsilon_at(self.episodes)

    @property
    def n_commands(self) -> int:
        """Commands recorded in the bias so far."""
        return int(self.counts.sum())

    def value(self, s: int) -> float:
        """``V(s) = max_{a in A(s)} Q(s,a)``; 0 for the goal and for states without actions."""
        acts = self.tables.actions[s]
        if s == self.tables.goal or len(acts) == 0:
            return 0.0
        return float(self.q[s, acts].max())

    def user_reward(self, s: int, a: int) -> float:
        """Raw ``r_u(s,a) = f(bias(s,a))`` before the bounds (docs/model.md §4):
        ``raw_user_reward``, compiled and bit-equal (learning/kernels.py)."""
        st = self.settings
        return kernels.raw_user_reward(float(self.bias[s, a]), int(self.tables.n_actions[s]),
                                       float(self.counts[s].sum()), st.kappa, st.r_goal,
                                       kernels.user_reward_mode(st))

    def choose(self, s: int) -> int:
        """An action of s under the exploration rule (ties broken at random)."""
        self._actions(s)
        guide = self.counts[s][None] if self.settings.guide_exploration else None
        if self.settings.exploration == "epsilon" and (guide is None or not guide.any()):
            u = self.rng.random(1)[0]  # compiled, bit-equal (learning/kernels.py)
            return kernels.choose_epsilon(self.q[s], self.tables.actions[s], self.epsilon, u)
        p = action_probabilities(self.q[s][None], self.tables.admissible[s][None],
                                 self.epsilon, self.settings, guide)
        return int(sample_actions(p, self.rng.random(1))[0])

    def greedy(self, s: int) -> int:
        """The greedy action of s: largest Q, ties to the first in the learner's tie order
        (``tie_rank``: random from the seed, never by index; docs/model.md §2)."""
        return greedy_among(self.q[s], self._actions(s), self.tie_rank)

    def record_command(self, s: int, a: int) -> None:
        """Record a user command of action a in state s in the bias (docs/model.md §4)."""
        self._check(s, a)
        add_command(self.bias[s], self.counts[s], self.tables.actions[s], a)
        self.command_log.append((self.episodes, s, a))

    def update(self, s: int, a: int, *, commanded: bool = False,
               record: bool = True) -> UpdateRecord | None:
        """Learn from the executed transition s -> a, applying the mode (docs/model.md §2-§4).

        A commanded transition is, by mode: ``"guidance"`` not learned from (returns
        ``None``); ``"training"`` a sample updated with the task reward only; ``"full"``
        also recorded in the bias first, and, with a finite ``max_detour``, followed by the
        update of every other admissible action of s (:meth:`_learn_others`; not in the
        returned record). Every update uses ``r = r_T + r_u`` with r_u bounded.
        With ``record=False`` the same update returns ``None`` instead of its
        ``UpdateRecord``, which is then not built (the faster call, for callers that keep
        no record: docs/benchmarks.md, "Learning").

        Raises:
            TypeError: s or a is not an integer.
            ValueError: s -> a is not an admissible transition (naming the via points).
        """
        if type(s) is not int or type(a) is not int:  # numpy integers: Python ints
            s, a = operator.index(s), operator.index(a)  # (TypeError for 1.5, "1", ...)
        if commanded or self._hooked:
            return self._update_checked(s, a, commanded, record)
        # user_reward, then _learn, in one compiled call that also checks s -> a
        # (kernels.update_one_record or update_one, given the learner's pack).
        if record:
            fields = _compiled_update_record()(self._q, self._bias, self._counts, self._ints,
                                               self._floats, s, a, False)
            if fields[0] < 0:
                self._refuse(s, a)
            # UpdateRecord._make(fields) without its length check (the kernel returns all
            # 13 fields), which cost every update a tenth of its time
            return tuple.__new__(UpdateRecord, fields)
        if _compiled_update()(self._q, self._bias, self._counts, self._ints, self._floats,
                              s, a) < 0:
            self._refuse(s, a)
        return None

    def _update_checked(self, s: int, a: int, commanded: bool,
                        record: bool) -> UpdateRecord | None:
        """:meth:`update` of a commanded transition, or of a learner whose ``_learn`` is
        hooked (a subclass): the transition checked first, naming the via points."""
        self._check(s, a)
        st = self.settings
        if commanded:
            if st.mode == "guidance":
                return None
            if st.mode == "full":
                self.record_command(s, a)
        if self._hooked:
            out = self._learn(s, a, self.user_reward(s, a) if st.mode == "full" else 0.0,
                              commanded)
        else:
            fields = _compiled_update_record()(self._q, self._bias, self._counts, self._ints,
                                               self._floats, s, a, True)
            out = tuple.__new__(UpdateRecord, fields)
        if commanded and st.mode == "full" and self._rho >= 0.0:
            self._learn_others(s, a)
        return out if record else None

    def _learn_others(self, s: int, a: int) -> None:
        """After a command of ``a`` in ``s`` with a finite ``max_detour``: the ordinary update
        of every other admissible action of ``s``, ascending (docs/model.md §4.4).

        The command changed their biases, and the budget lets it act only through them (a
        command never raises a value): without these updates an action the user overrides
        each time the robot picks it would never be executed, so never learn its penalty.
        The transitions are deterministic and in the tables, so no execution is needed."""
        for b in self.tables.actions[s]:
            b = int(b)
            if b == a:
                continue
            if self._hooked:
                self._learn(s, b, self.user_reward(s, b), False)
            else:
                _compiled_update()(self._q, self._bias, self._counts, self._ints, self._floats,
                                   s, b)

    def _refuse(self, s: int, a: int) -> None:
        self._check(s, a)  # raises, naming the via points
        raise ValueError(f"state {s} -> action {a} is not a transition of the graph")

    def _learn(self, s: int, a: int, raw: float, commanded: bool,
               extra: float = 0.0) -> UpdateRecord:
        """``Q(s,a) <- Q(s,a) + alpha (r_T + r_u + extra + g V(s') - Q(s,a))``, r_u bounded.

        ``extra`` is 0 for this learner; the reward-shaping baseline passes its ``F(s, s')``.
        """
        t, st = self.tables, self.settings
        # smdp_update with bounded_user_reward, then the order invariant restored
        # (restore_after_update): compiled, bit-equal (learning/kernels.py).
        r_u, lower, upper, td, q_sa, q_new, clipped = kernels.learn(
            self._q, s, a, raw, extra, t.links, t.task_reward, t.discount, t.goal,
            st.alpha, st.margin, st.bounds, self._rho, self._floats)  # its start: the scratch
        return UpdateRecord(s, a, float(self.graph.tau[s, a]), float(t.task_reward[s, a]), raw,
                            r_u, lower, upper, td, q_sa, q_new, commanded, clipped)

    def _enforce_order(self) -> None:
        """Clip Q to the order invariant (docs/model.md §4.3) unless the bounds are off."""
        if self.settings.bounds:
            enforce_order(self.q, self.tables, keep_factor(self.settings))

    def end_episode(self) -> None:
        """Count a finished episode (epsilon decays per episode)."""
        self.episodes += 1

    def start_pool(self) -> np.ndarray:
        """The via points ``random_start`` draws from: not the goal, and can reach it."""
        return self.tables.starts

    def random_start(self) -> int:
        """A uniformly random via point, other than the goal, that can reach the goal."""
        starts = self.start_pool()
        if len(starts) == 0:
            raise ValueError("no via point other than the goal can reach the goal")
        return int(self.rng.choice(starts))

    def greedy_policy(self) -> dict[int, int]:
        """The greedy action of every non-goal state that has one."""
        goal = self.tables.goal
        return {s: self.greedy(s) for s in range(self.graph.n_states)
                if s != goal and len(self.tables.actions[s])}

    def greedy_route(self, start: int) -> list[int]:
        """States visited greedily from ``start``: up to the goal, a dead end, or a revisit.

        On a revisit the repeated state is appended, so ``route[-1] != goal`` shows the loop.
        """
        route, seen = [start], {start}
        while route[-1] != self.tables.goal and len(self.tables.actions[route[-1]]):
            nxt = self.greedy(route[-1])
            route.append(nxt)
            if nxt in seen:
                break
            seen.add(nxt)
        return route

    def loop_free(self) -> bool:
        """The greedy policy reaches the goal, without a revisit, from every via point that can."""
        goal = self.tables.goal
        return all(self.greedy_route(int(s))[-1] == goal
                   for s in np.flatnonzero(self.tables.reaches_goal) if s != goal)

    def set_graph(self, graph: SMDPGraph) -> None:
        """Adopt new admissible sets (zones toggled), keeping Q and bias where still admissible.

        Newly admissible actions start at ``q_init`` with no bias or commands. In a state
        that lost actions, the remaining biases are re-centred so they still sum to zero.
        """
        if tuple(graph.names) != tuple(self.graph.names):
            raise ValueError("set_graph: the new graph must have the same via points, in order")
        old = self.tables.admissible
        self._set_tables(graph)
        keep = old & self.tables.admissible
        fresh = np.where(self.tables.admissible, self.settings.q_init_abs, 0.0)
        self.q = np.where(keep, self.q, fresh)
        self.bias = np.where(keep, self.bias, 0.0)
        self.counts = np.where(keep, self.counts, 0)
        for s in np.flatnonzero((old & ~self.tables.admissible).any(axis=1)):
            acts = self.tables.actions[s]
            if len(acts):
                self.bias[s, acts] -= self.bias[s, acts].mean()
        self._enforce_order()

    def _actions(self, s: int) -> np.ndarray:
        acts = self.tables.actions[s]
        if len(acts) == 0:
            raise ValueError(f"via point {self.graph.names[s]!r} has no admissible action")
        return acts

    def _check(self, s: int, a: int) -> None:
        n = self.graph.n_states
        if not (0 <= s < n and 0 <= a < n):
            raise ValueError(f"state {s} or action {a} outside 0..{n - 1}")
        if not self.tables.admissible[s, a]:
            names = self.graph.names
            raise ValueError(f"go to {names[a]} is not admissible from {names[s]}")
