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
  and ``kernels.learn`` (the bounded update and the order invariant);
* after each episode: the greedy route from the start (``QLearner.greedy_route``: the
  lowest index among tied actions) and what the experiments read off it.

It calls the learner's own kernels (``learning/kernels.py``, one implementation of each
formula) in the Python loop's order and draws from the learner's and the user's own
``numpy.random.Generator`` (numba advances their states as numpy would), so Q, the bias,
the command counts and log, the episode counter and both generators afterwards are those of
the Python loop, bit for bit (``tests/experiments/test_compiled_runs.py``).
:func:`applies` says when a run may use it; everything else keeps the Python loop.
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
from varauto.experiments.baselines.advise import AdviseLearner
from varauto.experiments.baselines.shaping import ShapingLearner
from varauto.learning import kernels
from varauto.learning.policy import GUIDE_CONSISTENCY
from varauto.learning.qlearning import QLearner
from varauto.supervisor.graph import SMDPGraph

_NJIT = {"cache": True, "nogil": True}
MODES = ("guidance", "training", "full")


@njit(**_NJIT)
def _block_sum(x: np.ndarray, lo: int, n: int) -> float:
    """numpy's sum of at most 128 contiguous float64 values: 8 lanes, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += x[lo + i]
        return res
    r = x[lo:lo + 8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += x[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += x[lo + i]
        i += 1
    return res


@njit(**_NJIT)
def _half(n: int) -> int:
    half = n // 2
    return half - half % 8


@njit(**_NJIT)
def numpy_sum(x: np.ndarray, lo: int, n: int) -> float:
    """``x[lo:lo+n].sum()`` as numpy adds a contiguous float64 vector: blocks of 128 by
    :func:`_block_sum`, longer runs split in two (pairwise) and added left + right.

    numpy recurses; this walks the same tree with an explicit stack (numba cannot load a
    cached recursive function).
    """
    if n <= 128:
        return _block_sum(x, lo, n)
    los, ns = np.empty(64, dtype=np.int64), np.empty(64, dtype=np.int64)
    stage, left = np.zeros(64, dtype=np.int64), np.empty(64)
    top, los[0], ns[0], result = 0, lo, n, 0.0
    while top >= 0:
        if ns[top] > 128 and stage[top] == 0:  # descend into the left half
            stage[top] = 1
            los[top + 1], ns[top + 1], stage[top + 1] = los[top], _half(ns[top]), 0
            top += 1
            continue
        result = _block_sum(x, los[top], ns[top])
        top -= 1
        while top >= 0:  # hand the result up
            if stage[top] == 1:  # left done: keep it, go right
                left[top], stage[top] = result, 2
                h = _half(ns[top])
                los[top + 1], ns[top + 1], stage[top + 1] = los[top] + h, ns[top] - h, 0
                top += 1
                break
            result = left[top] + result  # right done
            top -= 1
    return result


@njit(**_NJIT)
def advise_row(q: np.ndarray, adm: np.ndarray, s: int, epsilon: float, delta: np.ndarray,
               lc: float, out: np.ndarray) -> None:
    """``AdviseLearner.combined(s)`` into ``out``: the epsilon-greedy Q policy times the
    feedback's ``expit(Delta * log(C / (1 - C)))``, renormalised (``lc`` is the log)."""
    n = q.shape[1]
    best, n_adm = -np.inf, 0
    for b in range(n):
        if adm[s, b]:
            n_adm += 1
            if q[s, b] > best:
                best = q[s, b]
    n_greedy = 0
    for b in range(n):
        if adm[s, b] and q[s, b] >= best:
            n_greedy += 1
    explore = epsilon / float(max(n_adm, 1))
    exploit = (1.0 - epsilon) / float(max(n_greedy, 1))
    for b in range(n):
        p_q = (explore if adm[s, b] else 0.0) + (exploit if adm[s, b] and q[s, b] >= best
                                                 else 0.0)
        feedback = 1.0 / (1.0 + np.exp(-(delta[s, b] * lc)))  # scipy's expit
        out[b] = p_q * feedback * (1.0 if adm[s, b] else 0.0)
    total = numpy_sum(out, 0, n)
    for b in range(n):
        out[b] = out[b] / total


@njit(**_NJIT)
def guided_choice(q: np.ndarray, adm: np.ndarray, counts: np.ndarray, s: int, epsilon: float,
                  glc: float, u: float) -> int:
    """``QLearner.choose`` with guided exploration in a state where commands were given:
    ``policy.action_probabilities`` with the command prior (``expit(Delta * glc)``, ``glc``
    the log of ``GUIDE_CONSISTENCY / (1 - GUIDE_CONSISTENCY)``) and ``sample_actions``."""
    n = q.shape[1]
    best, n_adm, given = -np.inf, 0, 0.0
    for b in range(n):
        given += float(counts[s, b])
        if adm[s, b]:
            n_adm += 1
            if q[s, b] > best:
                best = q[s, b]
    n_greedy = 0
    for b in range(n):
        if adm[s, b] and q[s, b] >= best:
            n_greedy += 1
    explore, ties = np.empty(n), np.empty(n)
    for b in range(n):
        prior = 1.0 / (1.0 + np.exp(-((2.0 * float(counts[s, b]) - given) * glc)))
        explore[b] = (1.0 if adm[s, b] else 0.0) * prior
        ties[b] = (1.0 if adm[s, b] and q[s, b] >= best else 0.0) * prior
    total_e, total_t = numpy_sum(explore, 0, n), numpy_sum(ties, 0, n)
    cdf, total = np.empty(n), 0.0
    for b in range(n):
        e = explore[b] / total_e if total_e > 0.0 else 0.0
        t = ties[b] / total_t if total_t > 0.0 else 0.0
        total += epsilon * e + (1.0 - epsilon) * t
        cdf[b] = total
    threshold = u * cdf[n - 1]
    for b in range(n):
        if cdf[b] > threshold:
            return b
    return 0


@njit(**_NJIT)
def greedy_action(q: np.ndarray, adm: np.ndarray, s: int, advise: bool, delta: np.ndarray,
                  lc: float, epsilon: float, row: np.ndarray) -> int:
    """``QLearner.greedy``: the admissible action of largest Q, the lowest index among ties;
    with ``advise``, ``AdviseLearner.greedy`` (the largest combined probability; ``row`` is
    scratch)."""
    values = q[s]
    if advise:
        advise_row(q, adm, s, epsilon, delta, lc, row)
        values = row
    arg, best = -1, -np.inf
    for b in range(q.shape[1]):
        if adm[s, b] and (arg < 0 or values[b] > best):
            arg, best = b, values[b]
    return arg


@njit(**_NJIT)
def greedy_route(q: np.ndarray, adm: np.ndarray, n_actions: np.ndarray, goal: int, start: int,
                 route: np.ndarray, advise: bool, delta: np.ndarray, lc: float,
                 epsilon: float, row: np.ndarray) -> int:
    """``QLearner.greedy_route`` into ``route`` (length >= S + 1); returns its length."""
    n = q.shape[0]
    seen = np.zeros(n, dtype=np.bool_)
    route[0], seen[start], k = start, True, 1
    while route[k - 1] != goal and n_actions[route[k - 1]] > 0:
        nxt = greedy_action(q, adm, route[k - 1], advise, delta, lc, epsilon, row)
        route[k] = nxt
        k += 1
        if seen[nxt]:
            break
        seen[nxt] = True
    return k


@njit(**_NJIT)
def _route_time(tau: np.ndarray, route: np.ndarray, k: int, goal: int) -> float:
    """``common.route_duration``: the route's run time, ``inf`` unless it ends at the goal."""
    if route[k - 1] != goal:
        return np.inf
    total = 0.0
    for i in range(k - 1):
        total += tau[route[i], route[i + 1]]
    return total


@njit(**_NJIT)
def _loop_free(q: np.ndarray, adm: np.ndarray, n_actions: np.ndarray, goal: int,
               reaches: np.ndarray, route: np.ndarray, advise: bool, delta: np.ndarray,
               lc: float, epsilon: float, row: np.ndarray) -> bool:
    """``QLearner.loop_free``: the greedy route reaches the goal from every state that can."""
    for s in range(q.shape[0]):
        if reaches[s] and s != goal:
            k = greedy_route(q, adm, n_actions, goal, s, route, advise, delta, lc, epsilon, row)
            if route[k - 1] != goal:
                return False
    return True


@njit(**_NJIT)
def _potential(advised_into: np.ndarray, s: int, goal: int, scale: float) -> float:
    """``ShapingLearner.potential``: ``scale * N_in(s) / (N_in(s) + 1)``, 0 at the goal."""
    if s == goal:
        return 0.0
    n = float(advised_into[s])
    return scale * n / (n + 1.0)


@njit(**_NJIT)
def _learned(q: np.ndarray, adm: np.ndarray, n_actions: np.ndarray, goal: int, start: int,
             route: np.ndarray, advise: bool, delta: np.ndarray, lc: float, epsilon: float,
             row: np.ndarray, best_adm: np.ndarray) -> bool:
    """``LoopUser._learned``: the greedy route from the start is optimal (optimal actions)."""
    k = greedy_route(q, adm, n_actions, goal, start, route, advise, delta, lc, epsilon, row)
    if route[k - 1] != goal:
        return False
    for i in range(k - 1):
        if not best_adm[route[i], route[i + 1]]:
            return False
    return True


@njit(**_NJIT)
def user_episodes(rng: np.random.Generator, urng: np.random.Generator, q: np.ndarray,
                  bias: np.ndarray, counts: np.ndarray, adm: np.ndarray,
                  n_actions: np.ndarray, task_reward: np.ndarray, discount: np.ndarray,
                  tau: np.ndarray, reaches: np.ndarray, goal: int, start: int,
                  epsilons: np.ndarray, limit: int, alpha: float, margin: float,
                  bounds: bool, kappa: float, r_goal: float, reward_mode: int, mode: int,
                  kind: int, p: float, remaining: int, cand: np.ndarray,
                  n_cand: np.ndarray, draws: bool, best_time: float, stop_at_optimal: bool,
                  check_all: bool, shaping: bool, scale: float,
                  advised_into: np.ndarray, advise: bool, delta: np.ndarray,
                  lc: float, first: int, loop_a: int, loop_b: int, start_episode: int,
                  active: bool, best_adm: np.ndarray, sub_plan: np.ndarray,
                  sub_len: np.ndarray, guide: bool, glc: float) -> tuple:
    """``len(epsilons) - 1`` episodes from ``start`` with the user (``kind``), in place.

    Args:
        rng, urng: The learner's and the user's generators.
        q, bias, counts: The learner's Q, bias and command counts, updated in place.
        adm, n_actions, task_reward, discount: The learner's ``TransitionTables``.
        tau: The graph's run times; ``reaches``: the tables' ``reaches_goal``.
        epsilons: Epsilon of each episode (``LearnSettings.epsilon_at``).
        limit: Decisions per episode; the other scalars are the learner's settings
            (``reward_mode``: ``kernels.user_reward_mode``; ``mode``: index in ``MODES``).
        kind: 0 no user, 1 a ``BudgetedUser``, 2 a ``LoopUser``.
        p, remaining, cand, n_cand, draws: The budgeted user (``remaining < 0``: no budget;
            for the loop user ``remaining`` is its count K).
        best_time: The optimal route's run time (the ``optimal`` flag).
        stop_at_optimal: Stop after the first episode whose greedy route is optimal.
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

    Returns:
        ``(ran, remaining, reached, commands, optimal, revisit, reaches_goal, v_start,
        loop_free, log)``: episodes run, the user's budget left, then per episode the
        last state was the goal, commands given, and of the greedy route from the start
        afterwards: optimal, revisits a state, ends at the goal; ``V(start)``; loop-free
        from every state; ``log`` rows ``(episode offset, s, a)`` of recorded commands.
    """
    n_ep, n = len(epsilons) - 1, q.shape[0]
    row = np.zeros(n)
    reached = np.zeros(n_ep, dtype=np.bool_)
    commands = np.zeros(n_ep, dtype=np.int64)
    optimal = np.zeros(n_ep, dtype=np.bool_)
    revisit = np.zeros(n_ep, dtype=np.bool_)
    ends = np.zeros(n_ep, dtype=np.bool_)
    v_start = np.zeros(n_ep)
    free = np.ones(n_ep, dtype=np.bool_)
    log = np.empty((16, 3), dtype=np.int64)
    logged, route, ran = 0, np.empty(n + 1, dtype=np.int64), 0
    plan, plan_at, plan_end = np.empty(n + 1, dtype=np.int64), 0, 0
    for e in range(n_ep):
        s, plan_at, plan_end = start, 0, 0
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
                        _learned(q, adm, n_actions, goal, start, route, advise, delta, lc,
                                 epsilons[e], row, best_adm)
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
                advise_row(q, adm, s, epsilons[e], delta, lc, row)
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
                a = guided_choice(q, adm, counts, s, epsilons[e], glc, rng.random())
            elif a < 0:
                a = kernels.choose_epsilon(q[s], adm[s], epsilons[e], rng.random())
            elif mode == 0:  # guidance: a commanded transition is not learned from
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
                extra = discount[s, a] * _potential(advised_into, a, goal, scale) - \
                    _potential(advised_into, s, goal, scale)
            kernels.learn(q, s, a, raw, extra, adm, n_actions, task_reward, discount, goal,
                          alpha, margin, bounds)
            s = a
        reached[e] = s == goal
        k = greedy_route(q, adm, n_actions, goal, start, route, advise, delta, lc,
                         epsilons[e + 1], row)
        optimal[e] = _route_time(tau, route, k, goal) <= best_time + 1e-9
        last = route[k - 1]
        ends[e] = last == goal
        for i in range(k - 1):
            if route[i] == last:
                revisit[e] = True
        v_start[e] = kernels.value(q, adm, start, goal)
        if check_all:
            free[e] = _loop_free(q, adm, n_actions, goal, reaches, route, advise, delta, lc,
                                 epsilons[e + 1], row)
        ran = e + 1
        if stop_at_optimal and optimal[e]:
            break
    return (ran, remaining, active, reached[:ran], commands[:ran], optimal[:ran], revisit[:ran],
            ends[:ran], v_start[:ran], free[:ran], log[:logged])


@dataclass(frozen=True)
class Episodes:
    """Per episode of :func:`run_episodes` (the greedy route is read after the episode)."""

    reached_goal: np.ndarray
    """The episode ended at the goal (``EpisodeLog.reached_goal``)."""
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


def _loop(user: User | None, graph: SMDPGraph) -> tuple:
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
                 *, stop_at_optimal: bool = False, check_all: bool = False) -> Episodes:
    """``episodes`` episodes from the task's start, as ``run_episode(learner, users)`` each.

    The learner (Q, bias, counts, command log, episode counter, generator) and the user
    (budget, generator) end as the Python loop leaves them. ``stop_at_optimal`` stops after
    the first episode whose greedy route is optimal (the arrays are then shorter).

    Raises:
        ValueError: when :func:`applies` is false.
    """
    if not applies(learner, users):
        raise ValueError("run_episodes: this learner or user needs the Python loop")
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
    out = user_episodes(
        learner.rng, urng, q, learner.bias, learner.counts, t.admissible,
        np.asarray(t.n_actions, dtype=np.int64), t.task_reward, t.discount,
        np.ascontiguousarray(graph.tau, dtype=np.float64), t.reaches_goal, t.goal, graph.start,
        epsilons, st.decisions_limit(graph.n_states), st.alpha, st.margin, st.bounds,
        st.kappa, st.r_goal, kernels.user_reward_mode(st), MODES.index(st.mode),
        kind, p, remaining, cand, n_cand, draws, best_time, stop_at_optimal,
        check_all, *_shaping(learner), *_advise(learner), first, *_loop(user, graph),
        st.guide_exploration, math.log(GUIDE_CONSISTENCY / (1.0 - GUIDE_CONSISTENCY)))
    ran, left, active, *per_episode, log = out
    learner.episodes += int(ran)
    learner.command_log.extend((first + int(e), int(s), int(a)) for e, s, a in log.tolist())
    if user is not None and user.remaining is not None:
        user.remaining = int(left)
    if isinstance(user, LoopUser):
        user.active = bool(active)
    return Episodes(*per_episode)
