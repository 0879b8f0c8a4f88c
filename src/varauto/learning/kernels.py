"""Compiled fast paths (numba) of the learner's formulas, bit-equal to the numpy versions.

The formulas live, documented, where they are defined: :func:`~varauto.learning.qlearning.
smdp_update`, :func:`~varauto.learning.user_reward.raw_user_reward` and
:func:`~varauto.learning.user_reward.bounded_user_reward` (docs/model.md §2, §4.2) and the
order invariant of :mod:`varauto.learning.invariant` (docs/model.md §4.3). The numpy
versions take whole arrays and say what is computed; the kernels here compute the same
values, operation for operation in the same order (no ``fastmath``), one transition at a
time, so ``QLearner`` (one agent) and ``BatchQLearner`` (a loop over agents inside the
kernel) spend no time in the interpreter. They read the graph as adjacency lists
(``TransitionTables.links``: the predecessors of s are
``links[links[S + 1 + s]:links[S + 2 + s]]``), so a value, a choice and the invariant's
checks touch a state's few actions, not a row of the graph.
``tests/learning/test_kernels.py`` checks them bit-equal to the numpy versions on random
graphs, Q tables and commands.

Compiled on first use and cached on disk (``cache=True``): about 15 s once per machine
(the 2-core machine of docs/benchmarks.md), then about a second per process to load.
Every kernel is in this one file on purpose: numba invalidates a cached kernel when its own
source file changes, not when a kernel it calls (from another file) does, so kernels that
call each other must share a file. The loops over many transitions are here too:
``batch_run`` (``BatchQLearner.run``) and ``autonomous_episodes`` (whole episodes without
users, ``learning/episode_loop.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from varauto.learning.jit_cache import JitOptions
from varauto.learning.settings import USER_REWARDS, LearnSettings

_NJIT: JitOptions = {"cache": True, "nogil": True}
_INLINE: JitOptions = {**_NJIT, "inline": "always"}  # small helpers: inlined into their callers


def user_reward_mode(settings: LearnSettings) -> int:
    """The ``mode`` argument of :func:`raw_user_reward` for ``settings.user_reward``."""
    return USER_REWARDS.index(settings.user_reward)


@njit(**_INLINE)
def successors(links: np.ndarray, s: int) -> np.ndarray:
    """A(s), ascending: the admissible actions of s (``TransitionTables.links``)."""
    return links[links[s]:links[s + 1]]


@njit(**_INLINE)
def value(q: np.ndarray, links: np.ndarray, s: int, goal: int) -> float:
    """``V(s) = max_{b in A(s)} Q(s,b)``; 0 at the goal and where A(s) is empty."""
    lo, hi = links[s], links[s + 1]
    if s == goal or lo == hi:
        return 0.0
    best = -np.inf
    for k in range(lo, hi):
        if q[s, links[k]] > best:
            best = q[s, links[k]]
    return best


@njit(**_INLINE)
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


@njit(**_INLINE)
def bounded_user_reward(raw: float, q_sa: float, v_s: float, r_task: float, g: float,
                        terminal: bool, margin: float, bounds: bool, v_next: float,
                        rho: float) -> tuple[float, float, float]:
    """:func:`~varauto.learning.user_reward.bounded_user_reward` of one transition; ``rho``
    is :func:`~varauto.learning.user_reward.budget_factor` (-1: the paper's bounds)."""
    keep = 1.0 - margin
    natural = r_task + g * (0.0 if terminal else v_next)
    if rho >= 0.0:  # the command budget (docs/model.md §4.4)
        lower = max((rho - 1.0) * natural, -keep * natural) if natural > 0.0 else 0.0
        upper = min(0.0 if terminal else (1.0 - g) * q_sa - r_task, 0.0)
        if not bounds:
            return raw, lower, upper
        hi = min(0.0 if terminal else (1.0 - g) * (q_sa - margin * abs(q_sa)) - r_task, 0.0)
        return min(max(raw, lower), hi), lower, upper
    worth = -keep * natural if natural > 0.0 else -np.inf
    lower = max(-v_s - r_task, worth)
    upper = 0.0 if terminal else (1.0 - g) * q_sa - r_task
    if not bounds:
        return raw, lower, upper
    lo = max(-v_s + margin * abs(v_s) - r_task, worth)
    hi = 0.0 if terminal else (1.0 - g) * (q_sa - margin * abs(q_sa)) - r_task
    return min(max(raw, lo), hi), lower, upper


@njit(**_NJIT)
def workspace(n: int) -> np.ndarray:
    """Scratch of the invariant's restore for ``n`` states, made once per learner or per
    loop so that no update allocates: ``3 n`` floats, a flag per state (all 0 between
    calls), a list of states, and a value per state (one array: each array a kernel passes
    on costs every update a little, even where the call is not made). A longer array serves
    too, its first ``3 n`` floats the scratch (``update_one`` passes its whole pack)."""
    return np.zeros(3 * n)


@njit(**_NJIT)
def enforce_order(q: np.ndarray, links: np.ndarray, goal: int, keep: float) -> int:
    """:func:`~varauto.learning.invariant.enforce_order` of one ``(S, S)`` Q, in place."""
    return _enforce_order(q, links, goal, keep, workspace(q.shape[0]))


@njit(**_NJIT)
def _enforce_order(q: np.ndarray, links: np.ndarray, goal: int, keep: float,
                   work: np.ndarray) -> int:
    """:func:`enforce_order` in the scratch ``work`` (:func:`workspace`).

    The same widest-path sweep; the heap is a scan for the queued state of largest value
    (smallest index among ties, the heap's order), which is faster for the few dozen via
    points of a map and settles the same values. An entry is guarded (``positive`` there)
    when s is in A(p), ``Q(p,s) > 0`` and s is not the goal: read from Q, which the sweep
    does not change.
    """
    n = q.shape[0]
    state, best = work[:n], work[2 * n:]  # state: 0 not queued, 1 queued, 2 settled
    for p in range(n):
        exempt = -np.inf
        for k in range(links[p], links[p + 1]):
            s = links[k]
            if not (q[p, s] > 0.0 and s != goal) and q[p, s] > exempt:
                exempt = q[p, s]
        best[p] = exempt if links[p + 1] > links[p] else 0.0
    for s in range(n):
        if s != goal and np.isfinite(best[s]):
            state[s] = 1.0
    while True:
        s, top = -1, -np.inf
        for k in range(n):
            if state[k] == 1.0 and (s < 0 or best[k] > top):
                s, top = k, best[k]
        if s < 0:
            break
        state[s] = 2.0
        if top <= 0.0 or s == goal:
            continue
        for k in range(links[n + 1 + s], links[n + 2 + s]):
            p = links[k]
            if q[p, s] > 0.0:
                through = min(q[p, s], keep * top)
                if through > best[p] and state[p] != 2.0:
                    best[p] = through
                    state[p] = 1.0
    clipped = 0
    for s in range(n):
        if s != goal:
            clipped += _clip_into(q, links, s, keep * max(best[s] if state[s] == 2.0 else 0.0,
                                                          0.0))
        state[s] = 0.0
    return clipped


@njit(**_INLINE)
def _clip_into(q: np.ndarray, links: np.ndarray, x: int, cap: float) -> int:
    """Clip every guarded ``Q(p,x) > cap`` to ``cap`` (x not the goal); returns how many."""
    clipped, n = 0, q.shape[0]
    for k in range(links[n + 1 + x], links[n + 2 + x]):
        p = links[k]
        if q[p, x] > 0.0 and q[p, x] > cap:
            q[p, x] = cap
            clipped += 1
    return clipped


@njit(**_NJIT)
def restore_after_update(q: np.ndarray, links: np.ndarray, goal: int, s: int, a: int,
                         keep: float) -> int:
    """:func:`~varauto.learning.invariant.restore_after_update` of one agent's update (see
    :func:`_restore`, which runs it in a given scratch)."""
    return _restore(q, links, goal, s, a, keep, workspace(q.shape[0]))


@njit(**_INLINE)
def _restore(q: np.ndarray, links: np.ndarray, goal: int, s: int, a: int, keep: float,
             work: np.ndarray) -> int:
    """:func:`restore_after_update` in the scratch ``work`` (:func:`workspace`).

    The same Q and count as :func:`enforce_order` run when the update broke the
    invariant, computed on the states it can affect. The invariant held before the update
    of ``Q(s,a)``. If the update raised ``Q(s,a)`` above ``keep V(a)``, that entry is the
    only one to clip (``V(s)`` does not fall below its old value). If it lowered ``V(s)``,
    the states whose value may fall are s and, transitively, every state whose best entry
    that is exempt or leads outside that set is below its value (:func:`_affected`); every
    other state keeps its value, so the widest-path sweep of ``enforce_order`` restricted
    to the affected states, with the others as fixed sources, settles the same values
    (:func:`_sweep_affected`). With ``keep = 1`` (no margin: a positive cycle may hold
    itself up, so only the whole sweep is right) the whole sweep runs, as it always did.
    The checks are inlined into the update; the sweeps are calls, made only when needed.
    """
    if keep >= 1.0 or s == a:
        return _check_then_sweep(q, links, goal, s, a, keep, work)
    q_sa = q[s, a]
    if q_sa > 0.0 and a != goal:
        cap = keep * max(value(q, links, a, goal), 0.0)
        if q_sa > cap:
            q[s, a] = cap
            return 1
    if s == goal:
        return 0
    n = q.shape[0]
    cap = keep * value(q, links, s, goal)
    for k in range(links[n + 1 + s], links[n + 2 + s]):
        p = links[k]
        if q[p, s] > 0.0 and q[p, s] > cap:
            return _restore_lowered(q, links, goal, s, keep, work)
    return 0


@njit(**_NJIT)
def _restore_lowered(q: np.ndarray, links: np.ndarray, goal: int, s: int, keep: float,
                     work: np.ndarray) -> int:
    """:func:`_restore` once ``V(s)`` fell below a predecessor's guarded entry: the affected
    states and their sweep (or the whole sweep, when most states are affected)."""
    n = q.shape[0]
    flags, members, best = work[:n], work[n:2 * n], work[2 * n:]  # flags 1: affected
    count = _affected(q, links, goal, s, flags, members)
    if 2 * count > n:  # most of the graph: the whole sweep is cheaper
        for i in range(count):
            flags[int(members[i])] = 0.0
        return _enforce_order(q, links, goal, keep, work)
    return _sweep_affected(q, links, goal, keep, members, count, flags, best)


@njit(**_INLINE)
def _support(q: np.ndarray, links: np.ndarray, goal: int, p: int, flags: np.ndarray) -> float:
    """Best entry of row p that no restore can change: exempt, or into an unaffected state
    (``flags`` 0)."""
    best = -np.inf
    for k in range(links[p], links[p + 1]):
        z = links[k]
        if (q[p, z] <= 0.0 or z == goal or flags[z] == 0.0) and q[p, z] > best:
            best = q[p, z]
    return best


@njit(**_NJIT)
def _affected(q: np.ndarray, links: np.ndarray, goal: int, s: int, flags: np.ndarray,
              members: np.ndarray) -> int:
    """The states whose value may fall after V(s) fell, into ``members`` (``flags`` 1);
    returns how many."""
    n = q.shape[0]
    flags[s], members[0], count, i = 1.0, s, 1, 0
    while i < count:
        x = int(members[i])
        i += 1
        for k in range(links[n + 1 + x], links[n + 2 + x]):
            p = links[k]
            # p's value can fall only through an entry that attains it (x is re-checked
            # as a way into the set when another attaining state joins it).
            if (flags[p] == 0.0 and p != goal and q[p, x] > 0.0
                    and _falls(q, links, goal, p, x, flags)):
                flags[p], members[count] = 1.0, p
                count += 1
    return count


@njit(**_INLINE)
def _falls(q: np.ndarray, links: np.ndarray, goal: int, p: int, x: int,
           flags: np.ndarray) -> bool:
    """``Q(p,x) >= V(p)`` and ``_support(p) < Q(p,x)``: the positive ``Q(p,x)`` attains p's
    value and no entry that a restore cannot change reaches it (one pass over the row)."""
    qx = q[p, x]
    for k in range(links[p], links[p + 1]):
        z = links[k]
        v = q[p, z]
        # an entry above Q(p,x), or one as high that no restore changes (v >= qx > 0: it
        # is exempt only as an entry into the goal or into an unaffected state)
        if v > qx or (v >= qx and (z == goal or flags[z] == 0.0)):
            return False
    return True


@njit(**_NJIT)
def _sweep_affected(q: np.ndarray, links: np.ndarray, goal: int, keep: float,
                    members: np.ndarray, count: int, flags: np.ndarray,
                    best: np.ndarray) -> int:
    """:func:`enforce_order`'s sweep and clip over the affected ``members[:count]``
    (``flags`` 1; set to 2 as each is settled, and back to 0 at the end); ``best`` is
    scratch."""
    n = q.shape[0]
    for i in range(count):
        x = int(members[i])
        best[x] = _support(q, links, goal, x, flags)
    while True:
        x, top = -1, -np.inf
        for i in range(count):
            k = int(members[i])
            if flags[k] == 1.0 and np.isfinite(best[k]) and (x < 0 or best[k] > top):
                x, top = k, best[k]
        if x < 0:
            break
        flags[x] = 2.0
        if top <= 0.0:
            continue
        for k in range(links[n + 1 + x], links[n + 2 + x]):  # members: flags 1 or 2
            p = links[k]
            if flags[p] == 1.0 and q[p, x] > 0.0:
                through = min(q[p, x], keep * top)
                if through > best[p]:
                    best[p] = through
    clipped = 0
    for i in range(count):
        x = int(members[i])
        settled = flags[x] == 2.0
        clipped += _clip_into(q, links, x, keep * max(best[x] if settled else 0.0, 0.0))
    for i in range(count):
        flags[int(members[i])] = 0.0
    return clipped


@njit(**_NJIT)
def _check_then_sweep(q: np.ndarray, links: np.ndarray, goal: int, s: int, a: int,
                      keep: float, work: np.ndarray) -> int:
    """:func:`enforce_order` when the update of ``Q(s,a)`` broke the invariant."""
    q_sa = q[s, a]
    raised = False
    if q_sa > 0.0 and a != goal:
        raised = q_sa > keep * value(q, links, a, goal)
    lowered = False
    if s != goal:
        cap, n = keep * value(q, links, s, goal), q.shape[0]
        for k in range(links[n + 1 + s], links[n + 2 + s]):
            p = links[k]
            if q[p, s] > 0.0 and q[p, s] > cap:
                lowered = True
                break
    if raised or lowered:
        return _enforce_order(q, links, goal, keep, work)
    return 0


@njit(**_INLINE)
def learn(q: np.ndarray, s: int, a: int, raw: float, extra: float, links: np.ndarray,
          task_reward: np.ndarray, discount: np.ndarray, goal: int, alpha: float,
          margin: float, bounds: bool, rho: float, work: np.ndarray) -> tuple:
    """One bounded SMDP update of ``Q(s,a)`` in place, then the invariant restored (in the
    scratch ``work``, :func:`workspace`).

    ``Q(s,a) <- Q(s,a) + alpha (r_T + r_u + extra + g V(s') - Q(s,a))`` with r_u the bounded
    ``raw`` (``QLearner._learn``; ``rho``: the budget factor, -1 for the paper's bounds).
    Returns ``(r_u, lower, upper, td, q_before, q_after, clipped)``.
    """
    return learn_transition(q, s, a, raw, extra, links, task_reward[s, a], discount[s, a],
                            goal, alpha, margin, bounds, rho, work)


@njit(**_INLINE)
def learn_transition(q: np.ndarray, s: int, a: int, raw: float, extra: float,
                     links: np.ndarray, r_task: float, g: float, goal: int, alpha: float,
                     margin: float, bounds: bool, rho: float, work: np.ndarray) -> tuple:
    """:func:`learn` given the transition's task reward ``r_task`` and discount ``g``."""
    q_sa = q[s, a]
    terminal = a == goal
    v_next = 0.0 if terminal else value(q, links, a, goal)
    r_u, lower, upper = bounded_user_reward(raw, q_sa, value(q, links, s, goal), r_task, g,
                                            terminal, margin, bounds, v_next, rho)
    td = r_task + r_u + extra + g * v_next - q_sa
    q_new = q_sa + alpha * td
    q[s, a] = q_new
    clipped = _restore(q, links, goal, s, a, 1.0 - margin, work) if bounds else 0
    return r_u, lower, upper, td, q_sa, q_new, clipped


@njit(**_INLINE)
def _update_packed(q: np.ndarray, bias: np.ndarray, counts: np.ndarray, ints: np.ndarray,
                   floats: np.ndarray, s: int, a: int) -> tuple:
    """``QLearner.update`` of ``s -> a``: raw r_u (mode ``"full"``), then :func:`learn`.
    The learner's tables, settings and scratch come as two arrays, its pack
    (``learning/update_pack.py``), since every argument costs every call its conversion;
    each is read in place (a view of an array costs a little too):

    * ``ints``: ``TransitionTables.links``, then ``goal``, ``user_reward_mode``, mode
      ``"full"`` (0/1) and ``bounds`` (0/1);
    * ``floats``: the :func:`workspace` (``3 S``), then ``task_reward``, ``discount`` and
      tau of ``TransitionTables.packed`` (``S * S`` each), then ``alpha``, ``margin``,
      ``kappa``, ``r_goal`` and ``rho`` (``user_reward.budget_factor``).

    Returns ``(tau, r_T, raw, r_u, lower, upper, td, q_before, q_after, clipped)``, clipped
    -1 (and Q left alone) when ``s -> a`` is not an admissible transition of the graph.
    """
    n = q.shape[0]
    lo, hi = 0, 0
    if 0 <= s < n and 0 <= a < n:
        lo, hi = ints[s], ints[s + 1]
    k = lo
    while k < hi and ints[k] != a:  # a in A(s) (ascending)
        k += 1
    if k == hi:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1
    head, nn = len(ints) - 4, n * n
    goal, mode, full, bounds = ints[head], ints[head + 1], ints[head + 2], ints[head + 3]
    sa = 3 * n + s * n + a  # (s, a) of task_reward; discount and tau follow, S * S apart
    r_task, g, tau = floats[sa], floats[sa + nn], floats[sa + 2 * nn]
    top = 3 * n + 3 * nn
    alpha, margin, kappa, r_goal = floats[top], floats[top + 1], floats[top + 2], \
        floats[top + 3]
    rho = floats[top + 4]
    raw = 0.0
    if full != 0:
        total = 0  # counts[s].sum()
        for b in range(n):
            total += counts[s, b]
        raw = raw_user_reward(bias[s, a], hi - lo, float(total), kappa, r_goal, mode)
    r_u, lower, upper, td, q_sa, q_new, clipped = learn_transition(
        q, s, a, raw, 0.0, ints, r_task, g, goal, alpha, margin, bounds != 0, rho, floats)
    return tau, r_task, raw, r_u, lower, upper, td, q_sa, q_new, clipped


@njit(**_NJIT)
def update_one(q: np.ndarray, bias: np.ndarray, counts: np.ndarray, ints: np.ndarray,
               floats: np.ndarray, s: int, a: int) -> int:
    """:func:`_update_packed`, returning only the entries the invariant clipped (-1: not a
    transition): ``QLearner.update(record=False)``."""
    return _update_packed(q, bias, counts, ints, floats, s, a)[9]


@njit(**_NJIT)
def update_one_record(q: np.ndarray, bias: np.ndarray, counts: np.ndarray, ints: np.ndarray,
                      floats: np.ndarray, s: int, a: int, commanded: bool) -> tuple:
    """:func:`_update_packed`, returning the fields of its ``UpdateRecord`` in order (state -1
    when ``s -> a`` is not a transition): ``QLearner.update``."""
    tau, r_task, raw, r_u, lower, upper, td, q_sa, q_new, clipped = _update_packed(
        q, bias, counts, ints, floats, s, a)
    return (s if clipped >= 0 else -1, a, tau, r_task, raw, r_u, lower, upper, td, q_sa,
            q_new, commanded, clipped if clipped >= 0 else 0)


@njit(**_NJIT)
def batch_update(q: np.ndarray, bias: np.ndarray, n_commands: np.ndarray, s: np.ndarray,
                 a: np.ndarray, links: np.ndarray, n_actions: np.ndarray,
                 task_reward: np.ndarray, discount: np.ndarray, goal: int, alpha: float,
                 margin: float, bounds: bool, kappa: float, r_goal: float,
                 mode: int, rho: float) -> np.ndarray:
    """``BatchQLearner.update``: agent ``i`` learns ``s[i, k] -> a[i, k]`` for k = 0, 1, ...
    in turn (all of an agent's transitions at once, as :func:`batch_run`); returns the
    ``(agents, k)`` TD errors."""
    td, work = np.empty(s.shape), workspace(q.shape[1])
    for i in range(s.shape[0]):
        for k in range(s.shape[1]):
            si, ai = s[i, k], a[i, k]
            raw = raw_user_reward(bias[i, si, ai], n_actions[si], n_commands[i, si], kappa,
                                  r_goal, mode)
            td[i, k] = learn(q[i], si, ai, raw, 0.0, links, task_reward, discount, goal,
                             alpha, margin, bounds, rho, work)[3]
    return td


@njit(**_NJIT)
def batch_run(q: np.ndarray, bias: np.ndarray, n_commands: np.ndarray, state: np.ndarray,
              episodes: np.ndarray, decisions: np.ndarray, links: np.ndarray,
              n_actions: np.ndarray, task_reward: np.ndarray, discount: np.ndarray, goal: int,
              alpha: float, margin: float, bounds: bool, kappa: float, r_goal: float,
              mode: int, rho: float, epsilons: np.ndarray, u: np.ndarray, starts: np.ndarray,
              start: int, limit: int) -> None:
    """``BatchQLearner.run``: ``u.shape[1]`` decisions of every agent, all in place.

    At decision ``k`` agent ``i`` in ``state[i]`` chooses (:func:`choose_epsilon` with
    ``epsilons[episodes[i]]`` and the draw ``u[i, k]``), learns (as :func:`batch_update`)
    and counts the decision; when its episode ends (the goal, a dead end or ``limit``
    decisions) it counts the episode and restarts at ``start``, or at ``starts[i, k]`` when
    ``start`` is -1. The agents share nothing, so each makes all its decisions at once:
    its Q stays in the cache, and no value depends on the order of the agents.
    """
    work = workspace(q.shape[1])
    for i in range(len(state)):
        s = state[i]
        for k in range(u.shape[1]):
            a = choose_epsilon(q[i, s], successors(links, s), epsilons[episodes[i]], u[i, k])
            raw = raw_user_reward(bias[i, s, a], n_actions[s], n_commands[i, s], kappa,
                                  r_goal, mode)
            learn(q[i], s, a, raw, 0.0, links, task_reward, discount, goal, alpha, margin,
                  bounds, rho, work)
            decisions[i] += 1
            if a == goal or decisions[i] >= limit or n_actions[a] == 0:
                episodes[i] += 1
                decisions[i] = 0
                a = start if start >= 0 else starts[i, k]
            s = a
        state[i] = s


@njit(**_INLINE)
def greedy_counts(q_s: np.ndarray, acts: np.ndarray) -> tuple[float, int, int]:
    """Of one state's row ``q_s`` and its admissible actions ``acts``: the largest Q, how many
    actions, and how many tie at the largest (the greedy ones), as every epsilon-greedy
    policy here reads them."""
    best = -np.inf
    for k in range(len(acts)):
        b = acts[k]
        if q_s[b] > best:
            best = q_s[b]
    n_greedy = 0
    for k in range(len(acts)):
        b = acts[k]
        if q_s[b] >= best:
            n_greedy += 1
    return best, len(acts), n_greedy


@njit(**_INLINE)
def choose_epsilon(q_s: np.ndarray, acts: np.ndarray, epsilon: float, u: float) -> int:
    """:func:`~varauto.learning.policy.action_probabilities` (epsilon-greedy) of one state
    (row ``q_s``, admissible actions ``acts`` ascending) and
    :func:`~varauto.learning.policy.sample_actions` with the uniform draw ``u``."""
    best, n_adm, n_greedy = greedy_counts(q_s, acts)
    explore = epsilon / float(max(n_adm, 1))
    exploit = (1.0 - epsilon) / float(max(n_greedy, 1))
    # The cumulative sum of the probabilities twice, not stored (the same sums, no
    # allocation); the actions off A(s) add 0.0 to it, which changes no bit.
    total = 0.0
    for k in range(len(acts)):
        b = acts[k]
        total += explore + (exploit if q_s[b] >= best else 0.0)
    threshold, cum = u * total, 0.0
    for k in range(len(acts)):  # sample_cdf of that cumulative sum
        b = acts[k]
        cum += explore + (exploit if q_s[b] >= best else 0.0)
        if cum > threshold:
            return b
    return 0


@njit(**_NJIT)
def sample_cdf(cdf: np.ndarray, u: float) -> int:
    """:func:`~varauto.learning.policy.sample_actions` of one row: the first action whose
    cumulative probability exceeds ``u`` times the row's total."""
    threshold = u * cdf[len(cdf) - 1]
    for b in range(len(cdf)):
        if cdf[b] > threshold:
            return b
    return 0


@njit(**_NJIT)
def batch_choose(q: np.ndarray, s: np.ndarray, links: np.ndarray, epsilon: np.ndarray,
                 u: np.ndarray) -> np.ndarray:
    """The epsilon-greedy choice of every agent, :func:`choose_epsilon` per agent (the choice
    that :func:`batch_run` makes at each decision; tested against the numpy policy
    functions, and the tests' step-by-step reference of ``BatchQLearner.run``)."""
    a = np.empty(len(s), dtype=np.int64)
    for i in range(len(s)):
        a[i] = choose_epsilon(q[i, s[i]], successors(links, s[i]), epsilon[i], u[i])
    return a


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
                        counts: np.ndarray, links: np.ndarray, n_actions: np.ndarray,
                        task_reward: np.ndarray, discount: np.ndarray, tau: np.ndarray,
                        goal: int, start: int, pool: np.ndarray, epsilons: np.ndarray,
                        limit: int, alpha: float, margin: float, bounds: bool, kappa: float,
                        r_goal: float, reward_mode: int, full: bool, rho: float) -> tuple:
    """``len(epsilons)`` autonomous episodes of one learner, Q updated in place.

    Args:
        rng: The learner's generator (advanced as the Python loop advances it).
        q: ``(S, S)`` float64 C-contiguous Q, updated in place.
        bias, counts: The learner's user bias and command counts (read only).
        links, n_actions, task_reward, discount: The learner's ``TransitionTables``.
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
        rho: The budget factor (``user_reward.budget_factor``; -1: the paper's bounds).

    Returns:
        ``(states, ends, durations, records, clipped)``: episode ``e`` visited
        ``states[ends[e-1]+e : ends[e]+e+1]`` (``ends[-1]`` taken as 0) and made the updates
        ``ends[e-1]:ends[e]``; ``records`` is ``(updates, 7)`` of
        ``episode_loop.RECORD_FIELDS``,
        ``clipped`` the entries the invariant clipped per update.
    """
    n_episodes = len(epsilons)
    states = np.empty(64 + n_episodes, dtype=np.int64)
    records = np.empty((64, 7))
    clipped = np.empty(64, dtype=np.int64)
    ends = np.empty(n_episodes, dtype=np.int64)
    durations = np.empty(n_episodes)
    m, work = 0, workspace(q.shape[0])  # updates so far, the restore's scratch
    for e in range(n_episodes):
        s = start if start >= 0 else pool[rng.integers(0, len(pool))]
        states = _grown(states, m + e + limit + 1)
        states[m + e] = s
        duration = 0.0
        for _ in range(limit):
            if s == goal or n_actions[s] == 0:
                break
            a = choose_epsilon(q[s], successors(links, s), epsilons[e], rng.random())
            raw = 0.0
            if full:
                raw = raw_user_reward(bias[s, a], n_actions[s], float(counts[s].sum()),
                                              kappa, r_goal, reward_mode)
            records = _grown(records, m + 1)
            clipped = _grown(clipped, m + 1)
            r_u, lower, upper, td, q_sa, q_new, n_clipped = learn(
                q, s, a, raw, 0.0, links, task_reward, discount, goal, alpha, margin,
                bounds, rho, work)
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
