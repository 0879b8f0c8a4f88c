"""The policies and greedy routes of the compiled learning runs (``compiled_runs.py``).

Each function is one learner method compiled (numba), operation for operation in the
numpy version's order, so its results are bit-equal: ``QLearner.greedy`` and
``greedy_route``, ``AdviseLearner.combined`` and ``greedy``, guided exploration's
``policy.action_probabilities`` with ``sample_actions``, ``ShapingLearner.potential``,
``LoopUser``'s start rule, and numpy's own summation of a float64 vector (the order of
its additions decides the last bit). ``tests/experiments/test_compiled_runs.py`` checks
them through whole runs against the Python loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from varauto.learning import kernels
from varauto.learning.jit_cache import JitOptions, drop_if_stale
from varauto.learning.kernels import greedy_counts, sample_cdf

_NJIT: JitOptions = {"cache": True, "nogil": True}
drop_if_stale(__file__, [kernels.__file__])  # its kernels call kernels.py's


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
def advise_row(q: np.ndarray, adm: np.ndarray, links: np.ndarray, s: int, epsilon: float,
               delta: np.ndarray, lc: float, out: np.ndarray) -> None:
    """``AdviseLearner.combined(s)`` into ``out``: the epsilon-greedy Q policy times the
    feedback's ``expit(Delta * log(C / (1 - C)))``, renormalised (``lc`` is the log)."""
    n = q.shape[1]
    best, n_adm, n_greedy = greedy_counts(q[s], kernels.successors(links, s))
    explore = epsilon / float(max(n_adm, 1))
    exploit = (1.0 - epsilon) / float(max(n_greedy, 1))
    for b in range(n):
        p_q = (explore if adm[s, b] else 0.0) + (exploit if adm[s, b] and q[s, b] >= best
                                                 else 0.0)
        feedback = 1.0 / (1.0 + np.exp(-(delta[s, b] * lc)))  # scipy's expit
        out[b] = p_q * feedback * (1.0 if adm[s, b] else 0.0)
    total = numpy_sum(out, 0, n)
    if total <= 0.0:  # every label so wrong that expit underflowed: the Q policy alone
        for b in range(n):
            out[b] = ((explore if adm[s, b] else 0.0)
                      + (exploit if adm[s, b] and q[s, b] >= best else 0.0))
        total = numpy_sum(out, 0, n)
    for b in range(n):
        out[b] = out[b] / total


@njit(**_NJIT)
def guided_choice(q: np.ndarray, adm: np.ndarray, links: np.ndarray, counts: np.ndarray,
                  s: int, epsilon: float, glc: float, u: float) -> int:
    """``QLearner.choose`` with guided exploration in a state where commands were given:
    ``policy.action_probabilities`` with the command prior (``expit(Delta * glc)``, ``glc``
    the log of ``GUIDE_CONSISTENCY / (1 - GUIDE_CONSISTENCY)``) and ``sample_actions``."""
    n = q.shape[1]
    best, _, _ = greedy_counts(q[s], kernels.successors(links, s))
    given = 0.0
    for b in range(n):
        given += float(counts[s, b])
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
    return sample_cdf(cdf, u)


@njit(**_NJIT)
def greedy_action(q: np.ndarray, adm: np.ndarray, rank: np.ndarray, links: np.ndarray,
                  s: int, advise: bool, delta: np.ndarray, lc: float, epsilon: float,
                  row: np.ndarray) -> int:
    """``QLearner.greedy``: the admissible action of largest Q, ties to the lowest
    ``rank`` (the learner's ``tie_rank``); with ``advise``, ``AdviseLearner.greedy`` (the
    largest combined probability; ``row`` is scratch)."""
    values = q[s]
    if advise:
        advise_row(q, adm, links, s, epsilon, delta, lc, row)
        values = row
    arg, best = -1, -np.inf
    for b in range(q.shape[1]):
        if adm[s, b] and (arg < 0 or values[b] > best
                          or (values[b] == best and rank[b] < rank[arg])):
            arg, best = b, values[b]
    return arg


@njit(**_NJIT)
def greedy_route(q: np.ndarray, adm: np.ndarray, rank: np.ndarray, links: np.ndarray,
                 n_actions: np.ndarray, goal: int, start: int, route: np.ndarray, advise: bool,
                 delta: np.ndarray, lc: float, epsilon: float, row: np.ndarray) -> int:
    """``QLearner.greedy_route`` into ``route`` (length >= S + 1); returns its length."""
    n = q.shape[0]
    seen = np.zeros(n, dtype=np.bool_)
    route[0], seen[start], k = start, True, 1
    while route[k - 1] != goal and n_actions[route[k - 1]] > 0:
        nxt = greedy_action(q, adm, rank, links, route[k - 1], advise, delta, lc, epsilon,
                            row)
        route[k] = nxt
        k += 1
        if seen[nxt]:
            break
        seen[nxt] = True
    return k


@njit(**_NJIT)
def route_time(tau: np.ndarray, route: np.ndarray, k: int, goal: int) -> float:
    """``common.route_duration``: the route's run time, ``inf`` unless it ends at the goal."""
    if route[k - 1] != goal:
        return np.inf
    total = 0.0
    for i in range(k - 1):
        total += tau[route[i], route[i + 1]]
    return total


@njit(**_NJIT)
def loop_free(q: np.ndarray, adm: np.ndarray, rank: np.ndarray, links: np.ndarray,
              n_actions: np.ndarray, goal: int, reaches: np.ndarray, route: np.ndarray,
              advise: bool, delta: np.ndarray, lc: float, epsilon: float,
              row: np.ndarray) -> bool:
    """``QLearner.loop_free``: the greedy route reaches the goal from every state that can."""
    for s in range(q.shape[0]):
        if reaches[s] and s != goal:
            k = greedy_route(q, adm, rank, links, n_actions, goal, s, route, advise, delta,
                             lc, epsilon, row)
            if route[k - 1] != goal:
                return False
    return True


@njit(**_NJIT)
def potential(advised_into: np.ndarray, s: int, goal: int, scale: float) -> float:
    """``ShapingLearner.potential``: ``scale * N_in(s) / (N_in(s) + 1)``, 0 at the goal."""
    if s == goal:
        return 0.0
    n = float(advised_into[s])
    return scale * n / (n + 1.0)


@njit(**_NJIT)
def loop_user_started(q: np.ndarray, adm: np.ndarray, rank: np.ndarray, links: np.ndarray,
                      n_actions: np.ndarray, goal: int, start: int, route: np.ndarray,
                      advise: bool, delta: np.ndarray, lc: float, epsilon: float,
                      row: np.ndarray, best_adm: np.ndarray) -> bool:
    """``LoopUser._learned``: the greedy route from the start is optimal (optimal actions)."""
    k = greedy_route(q, adm, rank, links, n_actions, goal, start, route, advise, delta, lc,
                     epsilon, row)
    if route[k - 1] != goal:
        return False
    for i in range(k - 1):
        if not best_adm[route[i], route[i + 1]]:
            return False
    return True
