"""Many independent autonomous learners on one graph, stepped together with numpy.

The agents share nothing but the graph: each has its own Q, state, decision and episode
counters. Every step applies the same functions as ``QLearner`` (``action_probabilities``,
``bounded_user_reward``, ``smdp_update``) to all agents at once, so a batch is the fast way
to run many seeds (benchmarks, ablations), not a second implementation of the update.
There are no users in a batch; the bias stays zero unless set by the caller.
"""

from __future__ import annotations

import numpy as np

from varauto.learning import kernels
from varauto.learning.invariant import enforce_order, keep_factor
from varauto.learning.policy import action_probabilities, sample_actions
from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import optimal_actions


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

    def update(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """One transition ``s[i] -> a[i]`` per agent (docs/model.md §2, §4); returns the TD
        errors."""
        t, st = self.tables, self.settings
        # raw_user_reward, bounded_user_reward, smdp_update and restore_after_update per
        # agent, compiled and bit-equal (learning/kernels.py).
        return kernels.batch_update(
            self.q, self.bias, self.n_commands, np.asarray(s, dtype=np.int64),
            np.asarray(a, dtype=np.int64), t.admissible, t.n_actions, t.task_reward,
            t.discount, t.goal, st.alpha, st.margin, st.bounds, st.kappa, st.r_goal,
            kernels.user_reward_mode(st))

    def step(self) -> None:
        """One decision of every agent: explore, act, learn; finished episodes restart."""
        t, s = self.tables, self.state
        eps = np.maximum(self.settings.epsilon_min,
                         self.settings.epsilon * self.settings.epsilon_decay**self.episodes)
        u = self.rng.random(self.agents)
        limit = self.settings.decisions_limit(self.graph.n_states)
        if self.settings.exploration == "epsilon":
            # choose, update and count in one compiled pass, bit-equal (learning/kernels.py)
            st = self.settings
            a, done = kernels.batch_step(
                self.q, self.bias, self.n_commands, np.asarray(s, dtype=np.int64),
                t.admissible, t.n_actions, t.task_reward, t.discount, t.goal, st.alpha,
                st.margin, st.bounds, st.kappa, st.r_goal, kernels.user_reward_mode(st),
                np.asarray(eps, dtype=np.float64), u, self.decisions, limit)
        else:
            p = action_probabilities(self.q[self._agents, s], t.admissible[s], eps, self.settings)
            a = sample_actions(p, u)
            self.update(s, a)
            self.decisions += 1
            done = (a == t.goal) | (self.decisions >= limit) | (t.n_actions[a] == 0)
        self.episodes += done
        self.decisions[done] = 0
        a[done] = self._start(int(done.sum()))
        self.state = a

    def run(self, steps: int) -> None:
        """``steps`` decisions of every agent (``steps * agents`` Q updates)."""
        for _ in range(steps):
            self.step()

    def greedy_route_optimal(self) -> np.ndarray:
        """``(agents,)`` bool: the agent's greedy route from the start is a fastest route."""
        t, n = self.tables, self.graph.n_states
        best = np.zeros((n, n), dtype=bool)
        for s, acts in optimal_actions(self.graph, self.graph.goal).items():
            best[s, list(acts)] = True
        policy = np.argmax(np.where(t.admissible[None], self.q, -np.inf), axis=2)
        cur = np.full(self.agents, self.graph.start)
        ok = np.ones(self.agents, dtype=bool)
        for _ in range(n):
            moving = cur != t.goal
            nxt = policy[self._agents, cur]
            ok &= ~moving | best[cur, nxt]
            cur = np.where(moving, nxt, cur)
        return ok & (cur == t.goal)
