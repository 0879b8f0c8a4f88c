"""Many independent autonomous learners on one graph, stepped together.

The agents share nothing but the graph: each has its own Q, state, decision and episode
counters. Every decision applies the learner's own compiled formulas (``kernels.learn``,
``kernels.choose_epsilon``: the functions ``QLearner`` runs) to every agent, so a batch is
the fast way to run many seeds (benchmarks, ablations), not a second implementation of
the update. There are no users in a batch; the bias stays zero unless set by the caller.
"""

from __future__ import annotations

import numpy as np

from varauto.learning import kernels
from varauto.learning.invariant import enforce_order, keep_factor
from varauto.learning.policy import action_probabilities, sample_actions, tie_ranks
from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables
from varauto.learning.user_reward import budget_factor
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import optimal_actions

_DRAWS = 1 << 18
"""Draws made at a time by ``BatchQLearner.run`` (decisions times agents): 4 MiB."""


class BatchQLearner:
    """``agents`` autonomous SMDP Q-learners on one graph, one generator for the batch."""

    def __init__(self, graph: SMDPGraph, settings: LearnSettings | None = None, seed: int = 0,
                 agents: int = 256, random_starts: bool = False):
        if agents < 1:
            raise ValueError(f"BatchQLearner: agents = {agents} must be >= 1")
        self.graph = graph
        self.settings = settings if settings is not None else LearnSettings()
        self.tables = TransitionTables.from_graph(graph, self.settings)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed))
        self.random_starts = random_starts
        n = graph.n_states
        q0 = np.where(graph.admissible, self.settings.q_init_abs, 0.0)
        if self.settings.bounds:
            enforce_order(q0, self.tables, keep_factor(self.settings))
        self.q = np.repeat(q0[None], agents, axis=0)
        # (agents, S): each agent's greedy tie order (policy.tie_ranks)
        self.tie_rank = np.stack([tie_ranks(seed, n, (i,)) for i in range(agents)])
        self.bias = np.zeros((agents, n, n))
        self.n_commands = np.zeros((agents, n))
        self.episodes = np.zeros(agents, dtype=np.int64)
        self.decisions = np.zeros(agents, dtype=np.int64)
        self._agents = np.arange(agents)
        starts = np.flatnonzero(self.tables.reaches_goal)
        self._starts = starts[starts != graph.goal]
        self.state = self._start(agents)

    @property
    def agents(self) -> int:
        return len(self._agents)

    def _start(self, count: int) -> np.ndarray:
        if not self.random_starts:
            return np.full(count, self.graph.start, dtype=np.int64)
        return self._starts[self.rng.integers(len(self._starts), size=count)]

    def _epsilon(self, episodes: np.ndarray) -> np.ndarray:
        """Each agent's exploration probability after ``episodes`` episodes."""
        st = self.settings
        return np.maximum(st.epsilon_min, st.epsilon * st.epsilon_decay**episodes)

    def update(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Agent ``i`` learns the transition ``s[i] -> a[i]`` (docs/model.md §2, §4), or the
        transitions ``s[i, k] -> a[i, k]`` for k = 0, 1, ... in turn; returns the TD errors,
        shaped as ``s``."""
        t, st = self.tables, self.settings
        s, a = np.asarray(s, dtype=np.int64), np.asarray(a, dtype=np.int64)
        if s.shape != a.shape or s.ndim not in (1, 2) or s.shape[0] != self.agents:
            raise ValueError(f"BatchQLearner.update: s and a must both be ({self.agents},) or "
                             f"({self.agents}, k), not {s.shape} and {a.shape}")
        # raw_user_reward, bounded_user_reward, smdp_update and restore_after_update per
        # agent, compiled and bit-equal (learning/kernels.py).
        # (agents, k), C-contiguous: one compiled signature whatever the caller passed
        s_k, a_k = (np.ascontiguousarray(x.reshape(self.agents, -1)) for x in (s, a))
        td = kernels.batch_update(
            self.q, self.bias, self.n_commands, s_k, a_k, t.links, t.n_actions, t.task_reward,
            t.discount, t.goal, st.alpha, st.margin, st.bounds, st.kappa, st.r_goal,
            kernels.user_reward_mode(st), budget_factor(st, t.task_time))
        return td.reshape(s.shape)

    def step(self) -> None:
        """One decision of every agent: explore, act, learn; finished episodes restart."""
        self.run(1)

    def run(self, steps: int) -> None:
        """``steps`` decisions of every agent (``steps * agents`` Q updates).

        Each decision draws from the batch's generator, in this order, a uniform per agent
        (its choice) and, with random starts, a start per agent (where it restarts if this
        decision ends its episode). Epsilon-greedy batches run compiled, each agent all
        its decisions of a block at once (``kernels.batch_run``), bit-equal to stepping
        the agents together.
        """
        st, t = self.settings, self.tables
        limit = st.decisions_limit(self.graph.n_states)
        while steps > 0:
            k = min(steps, max(1, _DRAWS // self.agents))
            u, starts = self._draws(k)
            if st.exploration == "epsilon":
                kernels.batch_run(
                    self.q, self.bias, self.n_commands, self.state, self.episodes,
                    self.decisions, t.links, t.n_actions, t.task_reward, t.discount, t.goal,
                    st.alpha, st.margin, st.bounds, st.kappa, st.r_goal,
                    kernels.user_reward_mode(st), budget_factor(st, t.task_time),
                    self._epsilon(np.arange(int(self.episodes.max()) + k + 1)), u, starts,
                    -1 if self.random_starts else self.graph.start, limit)
            else:
                for j in range(k):
                    self._step_numpy(u[:, j], starts[:, j] if self.random_starts else None, limit)
            steps -= k

    def _draws(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The draws of ``k`` decisions, ``[i, j]`` agent i's at decision j (each agent's
        draws contiguous): uniforms, and starts (random starts; else an unused
        ``(1, 1)``)."""
        u = np.empty((k, self.agents))
        starts = np.empty((k, self.agents) if self.random_starts else (1, 1), dtype=np.int64)
        for j in range(k):
            self.rng.random(out=u[j])
            if self.random_starts:
                starts[j] = self._starts[self.rng.integers(len(self._starts), size=self.agents)]
        return np.ascontiguousarray(u.T), np.ascontiguousarray(starts.T)

    def _step_numpy(self, u: np.ndarray, starts: np.ndarray | None, limit: int) -> None:
        """One decision of every agent with the numpy policy functions (Boltzmann)."""
        t, s = self.tables, self.state
        p = action_probabilities(self.q[self._agents, s], t.admissible[s],
                                 self._epsilon(self.episodes), self.settings)
        a = sample_actions(p, u)
        self.update(s, a)
        self.decisions += 1
        done = (a == t.goal) | (self.decisions >= limit) | (t.n_actions[a] == 0)
        self.episodes += done
        self.decisions[done] = 0
        a[done] = self.graph.start if starts is None else starts[done]
        self.state[:] = a

    def greedy_route_optimal(self) -> np.ndarray:
        """``(agents,)`` bool: the agent's greedy route from the start is a fastest route."""
        t, n = self.tables, self.graph.n_states
        best = np.zeros((n, n), dtype=bool)
        for s, acts in optimal_actions(self.graph, self.graph.goal).items():
            best[s, list(acts)] = True
        masked = np.where(t.admissible[None], self.q, -np.inf)
        top = masked == masked.max(axis=2, keepdims=True)  # ties: the agent's tie order
        policy = np.argmin(np.where(top, self.tie_rank[:, None, :], n), axis=2)
        cur = np.full(self.agents, self.graph.start)
        ok = np.ones(self.agents, dtype=bool)
        for _ in range(n):
            moving = cur != t.goal
            nxt = policy[self._agents, cur]
            ok &= ~moving | best[cur, nxt]
            cur = np.where(moving, nxt, cur)
        return ok & (cur == t.goal)
