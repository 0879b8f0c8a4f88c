"""The order invariant that keeps the greedy policy loop-free at every moment (docs/model.md §4.3).

For every admissible transition ``p -> s`` that does not enter the goal and has ``Q(p,s) > 0``:

    Q(p,s) <= keep * V(s),    keep = 1 - margin,    V(s) = max_{b in A(s)} Q(s,b)

(``V = 0`` at the goal and where there is no action). Then from any state with ``V > 0`` the
greedy action leads to a state of strictly larger value, so the greedy route strictly
climbs in V and reaches the goal without revisiting a state. The paper's upper bound on the
user reward gives this only at a fixed point of the update; here it is restored after
*every* update: when an update lowers a V, the predecessors whose Q is now too high are
clipped down, and the clip cascades to their predecessors.

``enforce_order`` computes the largest Q' <= Q (element-wise) that satisfies the invariant,
in one pass: a Dijkstra-like sweep from the goal that settles states in decreasing V'
(a widest-path problem: along a positive edge the value can only shrink by ``keep``), so a
cycle whose values would chase each other down is settled at once, and positive values that
no longer lead to the goal are set to 0. Values <= 0 and transitions into the goal are never
changed. When Q already satisfies the invariant, Q is returned unchanged.

``restore_after_update`` is what the learners call after each update: a cheap check of the
only entries one update can break (the updated ``Q(s,a)`` against ``V(a)``, and every
``Q(p,s)`` against the possibly lower ``V(s)``), vectorised over a batch of agents, then
``enforce_order`` on the agents that need it. ``QLearner`` is the batch of one.

The learners run the compiled ``kernels.restore_after_update``, which gives the same Q and
count without sweeping the whole graph: with a margin, the largest Q' <= Q with the
invariant is the only fixed point below Q of clipping each guarded entry to
``keep * max(V, 0)``, so only the states whose value can fall after the update need the
sweep (tested bit-equal to the functions here).
"""

from __future__ import annotations

import heapq

import numpy as np

from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables


def keep_factor(settings: LearnSettings) -> float:
    """``keep = 1 - margin``: how far below ``V(s)`` a positive ``Q(p,s)`` must stay."""
    return 1.0 - settings.margin


def values(q: np.ndarray, tables: TransitionTables) -> np.ndarray:
    """``V(s) = max_{b in A(s)} Q(s,b)`` over the last axis, 0 at the goal and without actions.

    ``q`` is ``(..., S, S)``; the result is ``(..., S)``.
    """
    masked = np.where(tables.admissible, q, -np.inf).max(axis=-1)
    v = np.where(tables.n_actions > 0, masked, 0.0)
    v[..., tables.goal] = 0.0
    return v


def guarded(q: np.ndarray, tables: TransitionTables) -> np.ndarray:
    """``(..., S, S)`` bool: the entries the invariant constrains (positive, not into the goal)."""
    mask = tables.admissible & (q > 0.0)
    mask[..., tables.goal] = False
    return mask


def violations(q: np.ndarray, tables: TransitionTables, keep: float) -> np.ndarray:
    """``(..., S, S)`` bool: guarded entries with ``Q(p,s) > keep * V(s)``."""
    return guarded(q, tables) & (q > keep * values(q, tables)[..., None, :])


def enforce_order(q: np.ndarray, tables: TransitionTables, keep: float) -> int:
    """Clip one agent's ``(S, S)`` Q in place to the largest Q' <= Q with the invariant.

    Returns the number of entries changed.
    """
    n, goal = q.shape[0], tables.goal
    positive = guarded(q, tables)
    exempt = np.where(tables.admissible & ~positive, q, -np.inf).max(axis=1)
    best = np.where(tables.n_actions > 0, exempt, 0.0)  # V' from entries that are never clipped
    settled = np.zeros(n, dtype=bool)
    heap = [(-float(best[s]), s) for s in range(n) if s != goal and np.isfinite(best[s])]
    heapq.heapify(heap)
    succ, pred = np.nonzero(positive.T)  # every guarded p -> s, sorted by s
    bounds = np.searchsorted(succ, np.arange(n + 1))
    while heap:
        neg, s = heapq.heappop(heap)
        if settled[s]:
            continue
        settled[s] = True
        if -neg <= 0.0:
            continue
        for p in pred[bounds[s]:bounds[s + 1]]:
            through = min(float(q[p, s]), keep * -neg)
            if through > best[p] and not settled[p]:
                best[p] = through
                heapq.heappush(heap, (-through, int(p)))
    cap = keep * np.maximum(np.where(settled, best, 0.0), 0.0)
    cap[goal] = np.inf
    clipped = positive & (q > cap[None, :])
    q[clipped] = np.broadcast_to(cap[None, :], q.shape)[clipped]
    return int(clipped.sum())


def restore_after_update(q: np.ndarray, tables: TransitionTables, s: np.ndarray, a: np.ndarray,
                         settings: LearnSettings) -> np.ndarray:
    """Restore the invariant after each agent ``i`` updated ``Q_i(s[i], a[i])`` (in place).

    Args:
        q: ``(B, S, S)`` Q of B agents, which satisfied the invariant before the update.
        tables: The graph's tables.
        s: ``(B,)`` states updated.
        a: ``(B,)`` actions updated.
        settings: ``bounds=False`` (the ablation) leaves Q alone; ``margin`` sets ``keep``.

    Returns:
        ``(B,)`` number of entries clipped per agent.
    """
    clipped = np.zeros(len(q), dtype=np.int64)
    if not settings.bounds:
        return clipped
    keep, agents = keep_factor(settings), np.arange(len(q))
    v = values(q, tables)
    q_sa = q[agents, s, a]
    raised = (q_sa > 0.0) & (a != tables.goal) & (q_sa > keep * v[agents, a])
    column = q[agents, :, s]  # (B, S): Q(p, s) for every p
    lowered = tables.admissible[:, s].T & (column > 0.0) & (column > keep * v[agents, s][:, None])
    lowered &= (s != tables.goal)[:, None]
    for i in np.flatnonzero(raised | lowered.any(axis=1)):
        clipped[i] = enforce_order(q[i], tables, keep)
    return clipped
