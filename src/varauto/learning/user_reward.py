"""The user's commands as a reward: bias, ``r_u = f(bias)`` and its bounds (docs/model.md §4).

Every function here works on Python floats and, element-wise, on numpy arrays of the same
shape, so the single learner and the batch of learners share one implementation.

**The upper bound** ``r = r_T + r_u < (1 - g) Q(s,a)`` is the paper's: at a fixed point of
the update it is equivalent to ``Q(s,a) < V(s')``, values strictly increase along a greedy
route and a greedy cycle is impossible. It holds only at a fixed point; *at every moment*
the same order is kept by the invariant of :mod:`varauto.learning.invariant`
(docs/model.md §4.3), which the learners restore after every update.

**The lower bound** is the paper's ``r > -V(s)`` (no transition is penalised by more than
the whole current value of its state), tightened where the transition is worth something
without the user (``r_T + g V(s') > 0``): a penalty takes at most the fraction
``keep = 1 - margin`` of that worth, so the target stays positive, a positive Q stays
positive, and no user can drive the start's value to 0 (where the greedy policy could
cycle among ties).

**Strict, relative margin.** Each bound is made strict by ``margin * |bound term|``, so the
clip never touches an update without a user (raw r_u = 0 lies inside whenever Q >= 0): the
task's own learning is plain Q-learning. Into the goal the upper bound is ``r_u <= 0``: a
command can make arriving worth less, never more than the goal reward (docs/model.md §4.2).
When the interval is empty the upper bound wins.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from varauto.learning.settings import LearnSettings


def add_command(bias: np.ndarray, counts: np.ndarray, actions: np.ndarray, a: int) -> None:
    """Record one command of action ``a`` in a state, in place (docs/model.md §4).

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
    """``r_u = f(bias(s,a))`` before the bounds (docs/model.md §4.1).

    Share: ``kappa * r_goal * b / N(s) = kappa * r_goal * (n * N(s,a) / N(s) - 1)``, in
    ``[-kappa r_goal, (n - 1) kappa r_goal]``: the action's share of the commands given in s,
    centred on the uniform share and scaled to the range of the values, so one consistent
    command reaches the bounds and a user who answers at random fades out as
    ``1 / sqrt(N(s))``.

    Linear: ``f(b) = kappa * b``. Normalised: ``kappa * b / ((n - 1) * N(s))`` with N(s) the
    commands given in s; it lies in ``[-kappa / (n - 1), kappa]`` and a user who answers at
    random fades out as ``1 / sqrt(N(s))``. It is 0 where no command was given or n = 1.
    """
    bias = np.asarray(bias, dtype=float)
    if settings.user_reward == "linear":
        return settings.kappa * bias
    if settings.user_reward == "share":
        n_cmd = np.asarray(n_commands, dtype=float)
        scale = settings.kappa * settings.r_goal
        return np.where(n_cmd > 0.0, scale * bias / np.where(n_cmd > 0.0, n_cmd, 1.0), 0.0)
    denom = (np.asarray(n_actions, dtype=float) - 1.0) * np.asarray(n_commands, dtype=float)
    safe = np.where(denom > 0.0, denom, 1.0)
    return np.where(denom > 0.0, settings.kappa * bias / safe, 0.0)


def budget_factor(settings: LearnSettings, task_time: float) -> float:
    """``rho = gamma ** ((max_detour - 1) * T_task)``, the command budget's factor
    (docs/model.md §4.4): a penalty may scale an action's worth down to ``rho`` times it, as
    if it arrived ``(max_detour - 1) * T_task`` later. ``-1`` for ``max_detour = inf``: the
    paper's bounds, no budget. ``task_time`` is ``TransitionTables.task_time``."""
    m = settings.max_detour
    if math.isinf(m):
        return -1.0
    if m == 1.0 or task_time == 0.0:
        return 1.0
    return float(settings.gamma ** ((m - 1.0) * task_time))  # 0.0 when task_time is inf


def budget_time(settings: LearnSettings, task_time: float) -> float:
    """The most extra time a command may buy, in the discount's units (seconds with
    ``discount="smdp"``): ``(max_detour - 1) T_task``, and never more than the floor of the
    penalty allows, ``ln(1 / margin) / ln(1 / gamma)`` (134.7 s at the defaults: a penalty
    leaves at least ``1 - keep = margin`` of the worth). ``inf`` for ``max_detour = inf``
    (the paper's bounds set no budget) and for a task that cannot be done (docs/model.md
    §4.4)."""
    m = settings.max_detour
    if math.isinf(m):
        return math.inf
    budget = 0.0 if m == 1.0 else (m - 1.0) * task_time
    floor = math.inf if settings.margin == 0.0 else \
        math.log(1.0 / settings.margin) / math.log(1.0 / settings.gamma)
    return min(budget, floor)


def bounded_user_reward(
    raw: Any, q_sa: Any, v_s: Any, r_task: Any, g: Any, terminal: Any, settings: LearnSettings,
    v_next: Any = 0.0, task_time: float | None = None,
) -> tuple[Any, Any, Any]:
    """Clip r_u into ``lower < r_u < upper`` (docs/model.md §4.2, §4.4).

    With ``natural = r_T + g V(s')`` (``V(s') = 0`` into the goal), the worth of the
    transition without the user:

    * ``max_detour = inf``, the paper's bounds: ``upper = (1 - g) Q(s,a) - r_T`` (``0`` into
      the goal) and ``lower = max(-V(s) - r_T, -keep * natural)``, the second term only where
      ``natural > 0``: a penalty may take away at most the fraction ``keep = 1 - margin`` of
      the worth, so a positive target stays positive. Both are made strict by the relative
      margin (``|bound| * margin`` inside).
    * finite ``max_detour``, the command budget: ``upper = min(paper's upper, 0)`` (a command
      never raises a value) and, where ``natural > 0``, ``lower = max((rho - 1) natural,
      -keep * natural)`` with ``rho = budget_factor(settings, task_time)``: the target is at
      least ``rho`` times the worth (the action looks ``(max_detour - 1) T_task`` slower, at
      most), and never below ``(1 - keep)`` times it; where ``natural <= 0``, ``lower = 0``
      (nothing to take). The upper bound keeps the paper's margin.

    The upper one wins when the interval is empty, and ``bounds=False`` switches the clip off.

    Args:
        raw: ``f(bias(s,a))``.
        q_sa: Current ``Q(s,a)``.
        v_s: Current ``max_b Q(s,b)`` over the admissible actions of s.
        r_task: The task reward r_T of the transition.
        g: ``gamma ** tau`` of the transition.
        terminal: Whether the transition enters the goal.
        settings: ``bounds``, ``margin``, ``max_detour`` and ``gamma``.
        v_next: ``V(s')`` (ignored into the goal).
        task_time: ``TransitionTables.task_time`` of the learner's graph; needed unless
            ``max_detour`` is ``inf``.

    Returns:
        ``(r_u, lower, upper)``, the bounds before the margin; ``upper`` is ``0`` into the goal.
    """
    q_sa, v_s = np.asarray(q_sa, dtype=float), np.asarray(v_s, dtype=float)
    keep, margin = 1.0 - settings.margin, settings.margin
    natural = r_task + g * np.where(terminal, 0.0, v_next)
    if not math.isinf(settings.max_detour):
        if task_time is None:
            raise ValueError("bounded_user_reward: a finite max_detour needs the task_time")
        rho = budget_factor(settings, task_time)
        lower = np.where(natural > 0.0, np.maximum((rho - 1.0) * natural, -keep * natural), 0.0)
        upper = np.minimum(np.where(terminal, 0.0, (1.0 - g) * q_sa - r_task), 0.0)
        if not settings.bounds:
            return np.asarray(raw, dtype=float), lower, upper
        hi = np.minimum(np.where(terminal, 0.0, (1.0 - g) * (q_sa - margin * np.abs(q_sa))
                                 - r_task), 0.0)
        return np.minimum(np.maximum(raw, lower), hi), lower, upper
    worth = np.where(natural > 0.0, -keep * natural, -np.inf)
    lower = np.maximum(-v_s - r_task, worth)
    upper = np.where(terminal, 0.0, (1.0 - g) * q_sa - r_task)
    if not settings.bounds:
        return np.asarray(raw, dtype=float), lower, upper
    lo = np.maximum(-v_s + margin * np.abs(v_s) - r_task, worth)
    hi = np.where(terminal, 0.0, (1.0 - g) * (q_sa - margin * np.abs(q_sa)) - r_task)
    r_u = np.minimum(np.maximum(raw, lo), hi)
    return r_u, lower, upper
