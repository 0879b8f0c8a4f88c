"""Learning runs with a budgeted simulated user, compiled whole (issue 8: ``reproduce all``).

The experiments' seeds mostly run one plain :class:`~varauto.learning.qlearning.QLearner`
for many episodes from the task's start, with at most one budgeted user (``oracle:P``,
``random:P``, ``adversary:P``; :class:`~varauto.commands.users.BudgetedUser`), and read
the greedy route from the start after every episode. In Python
(``commands.episodes.run_episode``) that costs about 100 microseconds per decision: the
user is asked, its command checked over the graph and logged, the learner chooses and
updates. :func:`user_episodes` runs the same loop, decision for decision, inside one numba
kernel:

* the user: ``rng.random() < P`` (while its budget lasts), then one of its candidates for
  the state (``BudgetedUser.candidates``; drawn by ``rng.integers`` where the user draws).
  A budgeted user's command is always admissible, so the supervisor accepts it;
* the learner: the commanded action, or ``kernels.choose_epsilon`` with a draw of the
  learner's generator; then, by mode, ``add_command`` and ``kernels.raw_user_reward``,
  and ``kernels.learn`` (the bounded update and the order invariant); after a command in
  mode full with a finite ``max_detour``, the update of the state's other actions
  (``QLearner._learn_others``);
* after each episode: the greedy route from the start (``QLearner.greedy_route``: the
  first in the learner's tie order among tied actions) and what the experiments read off it.

It calls the learner's own kernels (``learning/kernels.py``, one implementation of each
formula) in the Python loop's order and draws from the learner's and the user's own
``numpy.random.Generator`` (numba advances their states as numpy would), so Q, the bias,
the command counts and log, the episode counter and both generators afterwards are those of
the Python loop, bit for bit (``tests/experiments/test_compiled_runs.py``).
:func:`applies` says when a run may use it; everything else keeps the Python loop.

Compiled on first use and cached on disk (``cache=True``). numba checks a cached kernel
against its own source file only, so this module drops its cache at import when
``learning/kernels.py`` or ``compiled_policy.py`` changed since it was written
(:func:`~varauto.learning.jit_cache.drop_if_stale`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from varauto.commands.episodes import check_command
from varauto.commands.types import SubgoalCommand
from varauto.commands.users import BudgetedUser, LoopUser, User
from varauto.experiments import compiled_policy
from varauto.experiments.baselines.advise import AdviseLearner
from varauto.experiments.baselines.shaping import ShapingLearner
from varauto.experiments.compiled_policy import (
    advise_row,
    greedy_route,
    guided_choice,
    loop_free,
    loop_user_started,
    numpy_sum,
    potential,
    route_time,
)
from varauto.learning import kernels
from varauto.learning.jit_cache import JitOptions, drop_if_stale
from varauto.learning.policy import GUIDE_CONSISTENCY
from varauto.learning.qlearning import QLearner
from varauto.supervisor.graph import SMDPGraph

_NJIT: JitOptions = {"cache": True, "nogil": True}
drop_if_stale(__file__, [kernels.__file__, compiled_policy.__file__])
MODES = ("guidance", "training", "full")


@njit(**_NJIT)
def user_episodes(rng: np.random.Generator, urng: np.random.Generator, q: np.ndarray,
                  bias: np.ndarray, counts: np.ndarray, adm: np.ndarray, rank: np.ndarray,
                  links: np.ndarray, n_actions: np.ndarray, task_reward: np.ndarray,
                  discount: np.ndarray,
                  tau: np.ndarray, reaches: np.ndarray, goal: int, start: int,
                  epsilons: np.ndarray, limit: int, alpha: float, margin: float,
                  bounds: bool, kappa: float, r_goal: float, reward_mode: int, mode: int,
                  kind: int, p: float, remaining: int, cand: np.ndarray,
                  n_cand: np.ndarray, draws: bool, best_time: float,
                  check_all: bool, shaping: bool, scale: float,
                  advised_into: np.ndarray, advise: bool, delta: np.ndarray,
                  lc: float, first: int, loop_a: int, loop_b: int, start_episode: int,
                  active: bool, best_adm: np.ndarray, sub_plan: np.ndarray,
                  sub_len: np.ndarray, guide: bool, glc: float, pool: np.ndarray,
                  watch: int, rho: float) -> tuple:
    """``len(epsilons) - 1`` episodes from ``start`` with the user (``kind``), in place.

    Args:
        rng, urng: The learner's and the user's generators.
        q, bias, counts: The learner's Q, bias and command counts, updated in place.
        adm, links, n_actions, task_reward, discount: The learner's ``TransitionTables``;
            ``rank``: its greedy tie order (``QLearner.tie_rank``).
        tau: The graph's run times; ``reaches``: the tables' ``reaches_goal``.
        epsilons: Epsilon of each episode (``LearnSettings.epsilon_at``).
        limit: Decisions per episode; the other scalars are the learner's settings
            (``reward_mode``: ``kernels.user_reward_mode``; ``mode``: index in ``MODES``).
        kind: 0 no user, 1 a ``BudgetedUser``, 2 a ``LoopUser``.
        p, remaining, cand, n_cand, draws: The budgeted user (``remaining < 0``: no budget;
            for the loop user ``remaining`` is its count K).
        best_time: The optimal route's run time (the ``optimal`` flag).
        check_all: Also compute ``QLearner.loop_free`` after each episode (else True).
        shaping, scale, advised_into: The potential-based shaping baseline
            (``ShapingLearner``: commands counted into ``advised_into`` in place, the
            shaped reward ``g Phi(s') - Phi(s)`` added to each update).
        advise, delta, lc: The Advise baseline (``AdviseLearner``: labels counted into
            ``delta`` in place, choice and greedy policy by :func:`advise_row`;
            ``epsilons`` then has one more entry, the epsilon after the last episode).
        first: The learner's episode counter at the start.
        loop_a, loop_b, start_episode, active, best_adm, sub_plan, sub_len: The loop user
            (``LoopUser``): its pair, the episode it starts at (-1: once the greedy route
            is optimal, by the optimal actions ``best_adm``), whether it has started, and
            per state the checked route of its subgoal A (``sub_len`` -1: refused).
        guide, glc: Guided exploration (:func:`guided_choice`) where commands were given.
        pool: Random starts (``QLearner.random_start``: ``pool[rng.integers(0, len)]`` per
            episode); empty: every episode from ``start``. The greedy route is read from
            ``start`` either way.
        watch: A via point: ``passes`` says whether the greedy route passes it (-1: none).
        rho: The learner's command budget (``QLearner.budget_factor``; -1: the paper's bounds).

    Returns:
        ``(ran, remaining, active, reached, run_time, commands, optimal, revisit,
        reaches_goal, v_start, loop_free, passes, log)``: episodes run, the user's budget
        left, whether the loop user started, then per episode the last state was the goal,
        the episode's run time (the sum of tau), commands given, and of the greedy route from
        the start
        afterwards: optimal, revisits a state, ends at the goal; ``V(start)``; loop-free
        from every state; ``log`` rows ``(episode offset, s, a)`` of recorded commands.
    """
    n_ep, n = len(epsilons) - 1, q.shape[0]
    row = np.zeros(n)
    work = kernels.workspace(n)
    reached = np.zeros(n_ep, dtype=np.bool_)
    run_time = np.zeros(n_ep)
    commands = np.zeros(n_ep, dtype=np.int64)
    optimal = np.zeros(n_ep, dtype=np.bool_)
    revisit = np.zeros(n_ep, dtype=np.bool_)
    ends = np.zeros(n_ep, dtype=np.bool_)
    v_start = np.zeros(n_ep)
    free = np.ones(n_ep, dtype=np.bool_)
    passes = np.zeros(n_ep, dtype=np.bool_)
    log = np.empty((16, 3), dtype=np.int64)
    logged, route, ran = 0, np.empty(n + 1, dtype=np.int64), 0
    plan, plan_at, plan_end = np.empty(n + 1, dtype=np.int64), 0, 0
    for e in range(n_ep):
        s, plan_at, plan_end = start, 0, 0
        if len(pool):
            s = pool[rng.integers(0, len(pool))]
        for _ in range(limit):
            if s == goal or n_actions[s] == 0:
                break
            a, commanded = -1, False
            if plan_at < plan_end:  # the steps of an accepted subgoal, each a command
                a, commanded = plan[plan_at], True
                plan_at += 1
                commands[e] += 1
            elif kind == 1 and remaining != 0 and urng.random() < p and n_cand[s] > 0:
                a = cand[s, urng.integers(0, n_cand[s])] if draws else cand[s, 0]
                if remaining > 0:
                    remaining -= 1
                commands[e] += 1
                commanded = True
            elif kind == 2:  # LoopUser.command
                if not active:
                    active = first + e >= start_episode if start_episode >= 0 else \
                        loop_user_started(q, adm, rank, links, n_actions, goal, start, route,
                                          advise, delta, lc, epsilons[e], row, best_adm)
                if active and remaining > 0:
                    commands[e] += 1
                    if s == loop_a or s == loop_b:
                        remaining -= 1
                        a, commanded = loop_b if s == loop_a else loop_a, True
                    elif sub_len[s] > 0:  # "go via A", accepted: its route, step by step
                        a, commanded = sub_plan[s, 0], True
                        plan_end = sub_len[s] - 1
                        plan[:plan_end] = sub_plan[s, 1:sub_len[s]]
                        plan_at = 0
            if a < 0 and advise:  # AdviseLearner.choose
                advise_row(q, adm, links, s, epsilons[e], delta, lc, row)
                k = 0
                for b in range(n):
                    if adm[s, b]:
                        route[k] = b
                        k += 1
                picks = np.empty(k)
                for i in range(k):
                    picks[i] = row[route[i]]
                x = rng.random() * numpy_sum(picks, 0, k)
                i, total = 0, 0.0
                while i < k:  # searchsorted(cumsum(picks), x, "right")
                    total += picks[i]
                    if total > x:
                        break
                    i += 1
                a = route[min(i, k - 1)]
            elif a < 0 and guide and counts[s].sum() > 0:
                a = guided_choice(q, adm, links, counts, s, epsilons[e], glc, rng.random())
            elif a < 0:
                a = kernels.choose_epsilon(q[s], kernels.successors(links, s), epsilons[e],
                                           rng.random())
            elif mode == 0:  # guidance: a commanded transition is not learned from
                run_time[e] += tau[s, a]
                s = a
                continue
            elif advise:  # AdviseLearner.update: a right label on a, wrong on the others
                for b in range(n):
                    if adm[s, b]:
                        delta[s, b] -= 1.0
                delta[s, a] += 2.0
            if commanded and mode == 2:  # full: the command enters the bias (add_command)
                for b in range(n):
                    if adm[s, b]:
                        bias[s, b] -= 1
                bias[s, a] += n_actions[s]
                counts[s, a] += 1
                if logged == log.shape[0]:
                    bigger = np.empty((2 * logged, 3), dtype=np.int64)
                    bigger[:logged] = log
                    log = bigger
                log[logged, 0], log[logged, 1], log[logged, 2] = e, s, a
                logged += 1
            raw, extra = 0.0, 0.0
            if mode == 2:
                raw = kernels.raw_user_reward(bias[s, a], n_actions[s], float(counts[s].sum()),
                                              kappa, r_goal, reward_mode)
            if shaping:  # ShapingLearner.update
                if commanded:
                    advised_into[a] += 1
                extra = discount[s, a] * potential(advised_into, a, goal, scale) - \
                    potential(advised_into, s, goal, scale)
            kernels.learn(q, s, a, raw, extra, links, task_reward, discount, goal,
                          alpha, margin, bounds, rho, work)
            if commanded and mode == 2 and rho >= 0.0:  # QLearner._learn_others
                for k in range(links[s], links[s + 1]):
                    b = links[k]
                    if b != a:
                        raw = kernels.raw_user_reward(bias[s, b], n_actions[s],
                                                      float(counts[s].sum()), kappa, r_goal,
                                                      reward_mode)
                        kernels.learn(q, s, b, raw, 0.0, links, task_reward, discount, goal,
                                      alpha, margin, bounds, rho, work)
            run_time[e] += tau[s, a]
            s = a
        reached[e] = s == goal
        k = greedy_route(q, adm, rank, links, n_actions, goal, start, route, advise, delta,
                         lc, epsilons[e + 1], row)
        optimal[e] = route_time(tau, route, k, goal) <= best_time + 1e-9
        last = route[k - 1]
        ends[e] = last == goal
        for i in range(k):
            if i < k - 1 and route[i] == last:
                revisit[e] = True
            if route[i] == watch:
                passes[e] = True
        v_start[e] = kernels.value(q, links, start, goal)
        if check_all:
            free[e] = loop_free(q, adm, rank, links, n_actions, goal, reaches, route, advise,
                                delta, lc, epsilons[e + 1], row)
        ran = e + 1
    return (ran, remaining, active, reached[:ran], run_time[:ran], commands[:ran],
            optimal[:ran], revisit[:ran], ends[:ran], v_start[:ran], free[:ran], passes[:ran],
            log[:logged])


@dataclass(frozen=True)
class Episodes:
    """Per episode of :func:`run_episodes` (the greedy route is read after the episode)."""

    reached_goal: np.ndarray
    """The episode ended at the goal (``EpisodeLog.reached_goal``)."""
    run_time: np.ndarray
    """The episode's run time in seconds: the sum of its transitions' tau."""
    commands: np.ndarray
    """Commands the user gave in the episode (``len(EpisodeLog.commands)``)."""
    optimal: np.ndarray
    """The greedy route from the start is as fast as the fastest route."""
    revisit: np.ndarray
    """The greedy route from the start revisits a state (a greedy loop)."""
    reaches_goal: np.ndarray
    """The greedy route from the start ends at the goal."""
    v_start: np.ndarray
    """``learner.value(start)``."""
    loop_free: np.ndarray
    """``learner.loop_free()`` (all True unless asked for)."""
    passes: np.ndarray
    """The greedy route from the start passes the ``watch`` via point."""


def applies(learner: QLearner, users: Sequence[User]) -> bool:
    """A run of ``learner`` with ``users`` may use :func:`run_episodes`.

    A plain ``QLearner`` (guided exploration or not) or one of the two baselines,
    epsilon-greedy exploration, and no user, one budgeted user whose candidates are
    admissible, or one loop user.
    """
    st = learner.settings
    if type(learner) not in (QLearner, ShapingLearner, AdviseLearner) \
            or st.exploration != "epsilon":
        return False
    if not users:
        return True
    if len(users) > 1 or not isinstance(users[0], BudgetedUser | LoopUser):
        return False
    if isinstance(users[0], LoopUser):
        return users[0].graph is learner.graph
    cand, n_cand, _ = users[0].table()
    mask = np.arange(cand.shape[1])[None, :] < n_cand[:, None]
    rows = np.broadcast_to(np.arange(len(cand))[:, None], cand.shape)
    return bool(users[0].graph is learner.graph and
                np.all(learner.tables.admissible[rows[mask], cand[mask]]))


def _shaping(learner: QLearner) -> tuple[bool, float, np.ndarray]:
    """The kernel's shaping arguments: the learner's own counts, updated in place."""
    if not isinstance(learner, ShapingLearner):
        return False, 0.0, np.zeros(1)
    if not (learner.advised_into.dtype == np.float64 and learner.advised_into.flags.writeable):
        learner.advised_into = np.array(learner.advised_into, dtype=np.float64)
    return True, float(learner.shaping.scale), learner.advised_into


def _advise(learner: QLearner) -> tuple[bool, np.ndarray, float]:
    """The kernel's Advise arguments: the learner's labels (updated in place), log C/(1-C)."""
    if not isinstance(learner, AdviseLearner):
        return False, np.zeros((1, 1)), 0.0
    if not (learner.delta.dtype == np.float64 and learner.delta.flags.c_contiguous
            and learner.delta.flags.writeable):
        learner.delta = np.array(learner.delta, dtype=np.float64)
    c = learner.advise.consistency
    return True, learner.delta, math.log(c / (1.0 - c))


def _loop(user: User | None,
          graph: SMDPGraph) -> tuple[int, int, int, bool, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's loop-user arguments (:class:`~varauto.commands.users.LoopUser`)."""
    n = graph.n_states
    if not isinstance(user, LoopUser):
        return (-1, -1, -1, False, np.zeros((1, 1), dtype=np.bool_),
                np.zeros((1, 1), dtype=np.int64), np.zeros(1, dtype=np.int64))
    best = np.zeros((n, n), dtype=np.bool_)
    for u, targets in user.optimal_actions.items():
        best[u, list(targets)] = True
    sub_plan, sub_len = _subgoal_routes(graph, user.a, user.b)
    start = -1 if user.start_episode is None else int(user.start_episode)
    return user.a, user.b, start, bool(user.active), best, sub_plan, sub_len


_ROUTES: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray]] = {}


def _subgoal_routes(graph: SMDPGraph, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """Per state, the supervisor's checked route of ``go via a`` (``check_command``, as
    ``run_episode`` runs it); a search over simple routes, so kept per graph and pair."""
    key = (tuple(graph.names), graph.admissible.tobytes(), graph.tau.tobytes(), graph.start,
           graph.goal, a, b)
    if key not in _ROUTES:
        n = graph.n_states
        plan, length = np.zeros((n, n + 1), dtype=np.int64), np.full(n, -1, dtype=np.int64)
        command = SubgoalCommand(graph.names[a])
        for s in range(n):
            if s in (a, b) or s == graph.goal:
                continue
            verdict = check_command(graph, s, command)
            if verdict.accepted:
                plan[s, :len(verdict.route)] = verdict.route
                length[s] = len(verdict.route)
        if len(_ROUTES) > 64:
            _ROUTES.clear()
        _ROUTES[key] = (plan, length)
    return _ROUTES[key]


def run_episodes(learner: QLearner, users: Sequence[User], episodes: int, best_time: float,
                 *, check_all: bool = False,
                 random_starts: bool = False, watch: int = -1) -> Episodes:
    """``episodes`` episodes, as ``run_episode(learner, users)`` each: from the task's start,
    or with ``random_starts`` from ``learner.random_start()``; the greedy route is read from
    the task's start after each (``watch``: whether it passes that via point).

    The learner (Q, bias, counts, command log, episode counter, generator) and the user
    (budget, generator) end as the Python loop leaves them.

    Raises:
        ValueError: when :func:`applies` is false, or no via point can be a random start.
    """
    if not applies(learner, users):
        raise ValueError("run_episodes: this learner or user needs the Python loop")
    pool = np.zeros(0, dtype=np.int64)
    if random_starts:
        pool = np.asarray(learner.start_pool(), dtype=np.int64)
        if not len(pool):
            raise ValueError("no via point other than the goal can reach the goal")
    t, st, graph = learner.tables, learner.settings, learner.graph
    user = users[0] if users else None
    cand, n_cand, draws = np.zeros((1, 1), dtype=np.int64), np.zeros(1, np.int64), False
    p, remaining, urng, kind = 0.0, -1, learner.rng, 0
    if isinstance(user, BudgetedUser):
        cand, n_cand, draws = user.table()
        p, remaining, urng, kind = user.p, -1 if user.remaining is None else user.remaining, \
            user.rng, 1
    elif isinstance(user, LoopUser):
        remaining, kind = user.remaining, 2
    q = learner.q
    if not (q.dtype == np.float64 and q.flags.c_contiguous and q.flags.writeable):
        learner.q = q = np.ascontiguousarray(q, dtype=np.float64)
    for name in ("bias", "counts"):
        arr, dtype = getattr(learner, name), np.float64 if name == "bias" else np.int64
        if not (arr.dtype == dtype and arr.flags.c_contiguous and arr.flags.writeable):
            setattr(learner, name, np.ascontiguousarray(arr, dtype=dtype))
    first = learner.episodes
    epsilons = np.array([st.epsilon_at(first + i) for i in range(episodes + 1)])
    # One tuple, not three ``*`` in the call: mypy matches only one unpacked tuple by position.
    learner_args = (*_shaping(learner), *_advise(learner), first, *_loop(user, graph))
    out = user_episodes(
        learner.rng, urng, q, learner.bias, learner.counts, t.admissible, learner.tie_rank,
        t.links,
        np.asarray(t.n_actions, dtype=np.int64), t.task_reward, t.discount,
        np.ascontiguousarray(graph.tau, dtype=np.float64), t.reaches_goal, t.goal, graph.start,
        epsilons, st.decisions_limit(graph.n_states), st.alpha, st.margin, st.bounds,
        st.kappa, st.r_goal, kernels.user_reward_mode(st), MODES.index(st.mode),
        kind, p, remaining, cand, n_cand, draws, best_time,
        check_all, *learner_args,
        st.guide_exploration, math.log(GUIDE_CONSISTENCY / (1.0 - GUIDE_CONSISTENCY)), pool,
        int(watch), learner.budget_factor)
    ran, left, active, *per_episode, log = out
    learner.episodes += int(ran)
    learner.command_log.extend((first + int(e), int(s), int(a)) for e, s, a in log.tolist())
    if isinstance(user, BudgetedUser | LoopUser) and user.remaining is not None:
        user.remaining = int(left)
    if isinstance(user, LoopUser):
        user.active = bool(active)
    return Episodes(*per_episode)
