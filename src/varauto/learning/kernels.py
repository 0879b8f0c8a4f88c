"""Compiled fast paths (numba) of the learner's formulas, bit-equal to the numpy versions.

The formulas live, documented, where they are defined: :func:`~varauto.learning.qlearning.
smdp_update`, :func:`~varauto.learning.user_reward.raw_user_reward` and
:func:`~varauto.learning.user_reward.bounded_user_reward` (docs/model.md §2, §4.2) and the
order invariant of :mod:`varauto.learning.invariant` (docs/model.md §4.3). The numpy
versions take whole arrays and say what is computed; the kernels here compute the same
values, operation for operation in the same order (no ``fastmath``), one transition at a
time, so ``QLearner`` (one agent) and ``BatchQLearner`` (a loop over agents inside the
kernel) spend no time in the interpreter. ``tests/learning/test_kernels.py`` checks them
bit-equal to the numpy versions on random graphs, Q tables and commands.

Compiled on first use and cached on disk (``cache=True``): about a second once per machine.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from varauto.learning.settings import USER_REWARDS, LearnSettings

_NJIT = {"cache": True, "nogil": True}


def user_reward_mode(settings: LearnSettings) -> int:
    """The ``mode`` argument of :func:`raw_user_reward` for ``settings.user_reward``."""
    return USER_REWARDS.index(settings.user_reward)


@njit(**_NJIT)
def value(q: np.ndarray, adm: np.ndarray, s: int, goal: int) -> float:
    """``V(s) = max_{b in A(s)} Q(s,b)``; 0 at the goal and where A(s) is empty."""
    if s == goal:
        return 0.0
    best, found = -np.inf, False
    for b in range(q.shape[1]):
        if adm[s, b]:
            found = True
            if q[s, b] > best:
                best = q[s, b]
    return best if found else 0.0


@njit(**_NJIT)
def raw_user_reward(bias: float, n_actions: int, n_commands: float, kappa: float,
                    r_goal: float, mode: int) -> float:
    """:func:`~varauto.learning.user_reward.raw_user_reward` of one transition; ``mode`` is
    the index of ``settings.user_reward`` in ``USER_REWARDS`` (:func:`user_reward_mode`)."""
    if mode == 0:  # linear
        return kappa * bias
    if mode == 2:  # share
        return kappa * r_goal * bias / n_commands if n_commands > 0.0 else 0.0
    denom = (float(n_actions) - 1.0) * n_commands  # normalised
    return kappa * bias / denom if denom > 0.0 else 0.0


@njit(**_NJIT)
def bounded_user_reward(raw: float, q_sa: float, v_s: float, r_task: float, g: float,
                        terminal: bool, margin: float, bounds: bool,
                        v_next: float) -> tuple[float, float, float]:
    """:func:`~varauto.learning.user_reward.bounded_user_reward` of one transition."""
    keep = 1.0 - margin
    natural = r_task + g * (0.0 if terminal else v_next)
    worth = -keep * natural if natural > 0.0 else -np.inf
    lower = max(-v_s - r_task, worth)
    upper = 0.0 if terminal else (1.0 - g) * q_sa - r_task
    if not bounds:
        return raw, lower, upper
    lo = max(-v_s + margin * abs(v_s) - r_task, worth)
    hi = 0.0 if terminal else (1.0 - g) * (q_sa - margin * abs(q_sa)) - r_task
    return min(max(raw, lo), hi), lower, upper


@njit(**_NJIT)
def enforce_order(q: np.ndarray, adm: np.ndarray, n_actions: np.ndarray, goal: int,
                  keep: float) -> int:
    """:func:`~varauto.learning.invariant.enforce_order` of one ``(S, S)`` Q, in place.

    The same widest-path sweep; the heap is a scan for the queued state of largest value
    (smallest index among ties, the heap's order), which is faster for the few dozen via
    points of a map and settles the same values.
    """
    n = q.shape[0]
    positive = np.zeros((n, n), dtype=np.bool_)  # the entries the invariant constrains
    best = np.empty(n)
    for p in range(n):
        exempt = -np.inf
        for s in range(n):
            if adm[p, s]:
                if q[p, s] > 0.0 and s != goal:
                    positive[p, s] = True
                elif q[p, s] > exempt:
                    exempt = q[p, s]
        best[p] = exempt if n_actions[p] > 0 else 0.0
    settled = np.zeros(n, dtype=np.bool_)
    queued = np.zeros(n, dtype=np.bool_)
    for s in range(n):
        if s != goal and np.isfinite(best[s]):
            queued[s] = True
    while True:
        s, top = -1, -np.inf
        for k in range(n):
            if queued[k] and not settled[k] and (s < 0 or best[k] > top):
                s, top = k, best[k]
        if s < 0:
            break
        settled[s] = True
        if top <= 0.0:
            continue
        for p in range(n):
            if positive[p, s]:
                through = min(q[p, s], keep * top)
                if through > best[p] and not settled[p]:
                    best[p] = through
                    queued[p] = True
    clipped = 0
    for s in range(n):
        cap = np.inf if s == goal else keep * max(best[s] if settled[s] else 0.0, 0.0)
        for p in range(n):
            if positive[p, s] and q[p, s] > cap:
                q[p, s] = cap
                clipped += 1
    return clipped


@njit(**_NJIT)
def restore_after_update(q: np.ndarray, adm: np.ndarray, n_actions: np.ndarray, goal: int,
                         s: int, a: int, keep: float) -> int:
    """:func:`~varauto.learning.invariant.restore_after_update` of one agent's update."""
    q_sa = q[s, a]
    raised = False
    if q_sa > 0.0 and a != goal:
        raised = q_sa > keep * value(q, adm, a, goal)
    lowered = False
    if s != goal:
        cap = keep * value(q, adm, s, goal)
        for p in range(q.shape[0]):
            if adm[p, s] and q[p, s] > 0.0 and q[p, s] > cap:
                lowered = True
                break
    if raised or lowered:
        return enforce_order(q, adm, n_actions, goal, keep)
    return 0


@njit(**_NJIT)
def learn(q: np.ndarray, s: int, a: int, raw: float, extra: float, adm: np.ndarray,
          n_actions: np.ndarray, task_reward: np.ndarray, discount: np.ndarray, goal: int,
          alpha: float, margin: float, bounds: bool) -> tuple:
    """One bounded SMDP update of ``Q(s,a)`` in place, then the invariant restored.

    ``Q(s,a) <- Q(s,a) + alpha (r_T + r_u + extra + g V(s') - Q(s,a))`` with r_u the bounded
    ``raw`` (``QLearner._learn``). Returns ``(r_u, lower, upper, td, q_before, q_after,
    clipped)``.
    """
    q_sa, r_task, g = q[s, a], task_reward[s, a], discount[s, a]
    terminal = a == goal
    v_next = 0.0 if terminal else value(q, adm, a, goal)
    r_u, lower, upper = bounded_user_reward(raw, q_sa, value(q, adm, s, goal), r_task, g,
                                            terminal, margin, bounds, v_next)
    td = r_task + r_u + extra + g * v_next - q_sa
    q_new = q_sa + alpha * td
    q[s, a] = q_new
    clipped = restore_after_update(q, adm, n_actions, goal, s, a, 1.0 - margin) if bounds else 0
    return r_u, lower, upper, td, q_sa, q_new, clipped


@njit(**_NJIT)
def batch_update(q: np.ndarray, bias: np.ndarray, n_commands: np.ndarray, s: np.ndarray,
                 a: np.ndarray, adm: np.ndarray, n_actions: np.ndarray,
                 task_reward: np.ndarray, discount: np.ndarray, goal: int, alpha: float,
                 margin: float, bounds: bool, kappa: float, r_goal: float,
                 mode: int) -> np.ndarray:
    """``BatchQLearner.update``: agent ``i`` learns ``s[i] -> a[i]``; returns the TD errors."""
    td = np.empty(len(s))
    for i in range(len(s)):
        si, ai = s[i], a[i]
        raw = raw_user_reward(bias[i, si, ai], n_actions[si], n_commands[i, si], kappa, r_goal,
                              mode)
        td[i] = learn(q[i], si, ai, raw, 0.0, adm, n_actions, task_reward, discount, goal,
                      alpha, margin, bounds)[3]
    return td


@njit(**_NJIT)
def choose_epsilon(q_s: np.ndarray, adm_s: np.ndarray, epsilon: float, u: float) -> int:
    """:func:`~varauto.learning.policy.action_probabilities` (epsilon-greedy) of one state
    and :func:`~varauto.learning.policy.sample_actions` with the uniform draw ``u``."""
    n = q_s.shape[0]
    best, n_adm = -np.inf, 0
    for b in range(n):
        if adm_s[b]:
            n_adm += 1
            if q_s[b] > best:
                best = q_s[b]
    n_greedy = 0
    for b in range(n):
        if adm_s[b] and q_s[b] >= best:
            n_greedy += 1
    explore = epsilon / float(max(n_adm, 1))
    exploit = (1.0 - epsilon) / float(max(n_greedy, 1))
    cdf = np.empty(n)
    total = 0.0
    for b in range(n):
        p = (explore if adm_s[b] else 0.0) + (exploit if adm_s[b] and q_s[b] >= best else 0.0)
        total += p
        cdf[b] = total
    threshold = u * cdf[n - 1]
    for b in range(n):
        if cdf[b] > threshold:
            return b
    return 0


@njit(**_NJIT)
def batch_choose(q: np.ndarray, s: np.ndarray, adm: np.ndarray, epsilon: np.ndarray,
                 u: np.ndarray) -> np.ndarray:
    """``BatchQLearner.step``'s epsilon-greedy choice: :func:`choose_epsilon` per agent."""
    a = np.empty(len(s), dtype=np.int64)
    for i in range(len(s)):
        a[i] = choose_epsilon(q[i, s[i]], adm[s[i]], epsilon[i], u[i])
    return a
