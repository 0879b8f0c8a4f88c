"""The user's commands as a reward: bias, ``r_u = f(bias)`` and its loop bounds (MODEL.md §4).

Every function here works on Python floats and, element-wise, on numpy arrays of the same
shape, so the single learner and the batch of learners share one implementation.

**Why the upper bound prevents loops.** At a fixed point of the update (MODEL.md §2),
``Q(s,a) = r + g * V(s')`` with ``g = gamma ** tau`` and ``V(s') = max_b Q(s',b)``. The bound
``r = r_T + r_u < (1 - g) * Q(s,a)`` is therefore equivalent to ``Q(s,a) - g*V(s') <
Q(s,a) - g*Q(s,a)``, that is ``Q(s,a) < V(s')``: along a greedy route values strictly
increase. A greedy cycle ``s1 -> s2 -> ... -> s1`` would need ``V(s1) < V(s2) < ... < V(s1)``,
which is impossible, so no user reward, however often it is given, makes a loop the learned
policy. With the margin m the fixed point even satisfies ``Q(s,a) <= V(s') - m / g``.

**Strictness.** Clipping exactly onto the bound lets a loop's values converge to a tie with
the real route and learning noise then picks the loop; hence the clip keeps ``m = margin *
r_goal`` inside each bound. Without a user (r_u raw = 0) the clip acts only where
``(1 - g) * Q(s,a) < m``, i.e. while Q is still near zero or very far from the goal: there
it works as a small cost of at most m per decision.

**Terminal exemption.** A loop cannot pass through the terminal goal and, at Q = 0, the
upper bound would be ``-R_goal`` and cancel the goal reward itself, so transitions into the
goal are clipped from below only.

**Empty interval.** When ``lo + m > hi - m`` the upper bound wins: it is the one that
prevents loops.

**Lower bound** ``r_u > -max_b Q(s,b) - r_T``, i.e. ``r > -V(s)``: no single transition can
be penalised by more than the whole current value of its state, so a persistent penalty
cannot drive an action's value without limit below zero (at a fixed point with ``V(s') >= 0``,
``Q(s,a) > -V(s)``) and a discouraged action can recover once the user's view changes. It
does *not* keep a penalised action greedy or ordered (a penalty up to V(s) is enough to
reorder any state), it does nothing for loop-freedom (that is the upper bound's job), it is
given up when the interval is empty, and the paper gives no derivation for it (it cites
Papudesi 2002). When the greedy action itself sits at the lower bound, r_u contains the
value being updated and the update is ``Q <- (1 - 2 alpha) Q + alpha (m + g V(s'))``: it
settles for alpha < 1 and cycles for ever at alpha = 1 (hence the default alpha = 0.5).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from varauto.learning.settings import LearnSettings


def add_command(bias: np.ndarray, counts: np.ndarray, actions: np.ndarray, a: int) -> None:
    """Record one command of action ``a`` in a state, in place (MODEL.md §4).

    ``bias(s,a) += n - 1`` and ``bias(s,b) -= 1`` for every other admissible ``b``, with n the
    number of admissible ``actions``; the biases of the state keep summing to zero.

    Args:
        bias: The state's bias row (integer array over all via points).
        counts: The state's command counts ``N(s, .)``.
        actions: The state's admissible actions (target indices).
        a: The commanded action; must be one of ``actions``.
    """
    bias[actions] -= 1
    bias[a] += len(actions)
    counts[a] += 1


def raw_user_reward(bias: Any, n_actions: Any, n_commands: Any, settings: LearnSettings) -> Any:
    """``r_u = f(bias(s,a))`` before the bounds (MODEL.md §4).

    Linear: ``f(b) = kappa * b``. Normalised: ``kappa * b / ((n - 1) * N(s))`` with N(s) the
    commands given in s; it lies in ``[-kappa / (n - 1), kappa]`` and a user who answers at
    random fades out as ``1 / sqrt(N(s))``. It is 0 where no command was given or n = 1.
    """
    bias = np.asarray(bias, dtype=float)
    if settings.user_reward == "linear":
        return settings.kappa * bias
    denom = (np.asarray(n_actions, dtype=float) - 1.0) * np.asarray(n_commands, dtype=float)
    safe = np.where(denom > 0.0, denom, 1.0)
    return np.where(denom > 0.0, settings.kappa * bias / safe, 0.0)


def bounded_user_reward(
    raw: Any, q_sa: Any, v_s: Any, r_task: Any, g: Any, terminal: Any, settings: LearnSettings
) -> tuple[Any, Any, Any]:
    """Clip r_u into ``-max_b Q(s,b) - r_T < r_u < (1 - g) * Q(s,a) - r_T`` (MODEL.md §4).

    The bounds use the current estimates and are re-applied at every update; they are made
    strict by the margin m, the upper one is not applied to transitions into the goal, and
    the upper one wins when the interval is empty (see the module docstring for why).

    Args:
        raw: ``f(bias(s,a))``.
        q_sa: Current ``Q(s,a)``.
        v_s: Current ``max_b Q(s,b)`` over the admissible actions of s.
        r_task: The task reward r_T of the transition.
        g: ``gamma ** tau`` of the transition.
        terminal: Whether the transition enters the goal.
        settings: ``bounds`` switches the clip off; ``margin`` sets m.

    Returns:
        ``(r_u, lower, upper)``; ``upper`` is ``inf`` for terminal transitions.
    """
    lower = -np.asarray(v_s, dtype=float) - r_task
    upper = np.where(terminal, np.inf, (1.0 - g) * np.asarray(q_sa, dtype=float) - r_task)
    if not settings.bounds:
        return np.asarray(raw, dtype=float), lower, upper
    m = settings.margin_abs
    r_u = np.minimum(np.maximum(raw, lower + m), upper - m)
    return r_u, lower, upper
