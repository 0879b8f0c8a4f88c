"""Per-graph look-up tables of the SMDP: discount and task reward of every transition."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from varauto.learning.settings import LearnSettings
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import cost_to_go


@dataclass(frozen=True, eq=False)
class TransitionTables:
    """Everything an update reads about a transition, precomputed once per graph.

    Transitions between via points are deterministic (the action "go to v" ends in v), so
    the SMDP is a handful of ``(S, S)`` arrays.
    """

    admissible: np.ndarray
    """``(S, S)`` bool: the supervisor's admissible sets A(s)."""
    actions: tuple[np.ndarray, ...]
    """``actions[s]``: admissible targets of s, ascending."""
    n_actions: np.ndarray
    """``(S,)`` int: n = |A(s)|."""
    discount: np.ndarray
    """``(S, S)`` float: ``g = gamma ** tau`` (tau = 1 with step discounting); 0 elsewhere."""
    task_reward: np.ndarray
    """``(S, S)`` float: ``r_T = R_goal [v == goal] (* g on arrival) - c tau``
    (docs/model.md §2)."""
    reaches_goal: np.ndarray
    """``(S,)`` bool: the goal can be reached from s over admissible actions."""
    goal: int
    """The terminal state."""
    starts: np.ndarray
    """Ascending via points other than the goal that can reach it (the random starts)."""
    task_time: float
    """The fastest time from the graph's start to the goal, in the discount's units (seconds
    with ``discount="smdp"``, decisions with ``"step"``; ``inf`` when the goal cannot be
    reached): the unit of a command's budget (``LearnSettings.max_detour``,
    docs/model.md §4.4)."""
    packed: np.ndarray
    """``(3, S, S)`` float: ``task_reward``, ``discount`` and tau (run time, 0 off A(s))
    stacked (``QLearner.update``'s compiled call reads a copy, in its pack:
    ``learning/update_pack.py``); ``task_reward`` and ``discount`` are views of it."""
    links: np.ndarray
    """int64 adjacency of A for the compiled kernels (``kernels.successors`` and
    ``kernels.predecessors``): the offsets of each state's actions (``S + 1``), of each
    state's predecessors (``S + 1``), then the actions of every state and the predecessors
    of every state, each list ascending."""

    @classmethod
    def from_graph(cls, graph: SMDPGraph, settings: LearnSettings) -> TransitionTables:
        adm = np.asarray(graph.admissible, dtype=bool).copy()
        tau = np.where(adm, graph.tau, 0.0)
        if np.any(~np.isfinite(tau)) or np.any(tau[adm] <= 0.0):
            raise ValueError("SMDPGraph.tau must be finite and > 0 on every admissible action")
        steps = tau if settings.discount == "smdp" else np.ones_like(tau)
        discount = np.where(adm, settings.gamma**steps, 0.0)
        into_goal = np.zeros_like(adm)
        into_goal[:, graph.goal] = True
        goal_reward = settings.r_goal * (discount if settings.discount_goal_reward else 1.0)
        reward = np.where(adm, goal_reward * into_goal - settings.time_cost * tau, 0.0)
        actions = tuple(np.flatnonzero(row) for row in adm)
        packed = np.stack([reward, discount, tau]).astype(np.float64)
        reaches = np.isfinite(cost_to_go(graph, graph.goal))
        starts = np.flatnonzero(reaches).astype(np.int64)
        starts = starts[starts != graph.goal]
        links = _links(adm)
        task_time = _fastest(adm, steps, graph.start, graph.goal)
        for array in (adm, packed, starts, links):
            array.setflags(write=False)
        return cls(
            admissible=adm,
            actions=actions,
            n_actions=adm.sum(axis=1).astype(np.int64),
            discount=packed[1],
            task_reward=packed[0],
            reaches_goal=reaches,
            goal=graph.goal,
            starts=starts,
            task_time=task_time,
            packed=packed,
            links=links,
        )


def _fastest(adm: np.ndarray, steps: np.ndarray, start: int, goal: int) -> float:
    """The smallest total of ``steps`` over admissible routes ``start -> goal``."""
    if start == goal:
        return 0.0
    rows, cols = np.nonzero(adm)
    n = adm.shape[0]
    weights = csr_matrix((steps[rows, cols], (rows, cols)), shape=(n, n))
    return float(dijkstra(weights, indices=start)[goal])


def _links(adm: np.ndarray) -> np.ndarray:
    """:attr:`TransitionTables.links` of the admissible sets ``adm``."""
    n = adm.shape[0]
    succ = np.flatnonzero(adm) % n  # row-major: by state, actions ascending
    pred = np.flatnonzero(adm.T) % n  # by target, predecessors ascending
    start = 2 * (n + 1)
    succ_ptr = start + np.concatenate([[0], np.cumsum(adm.sum(axis=1))])
    pred_ptr = start + len(succ) + np.concatenate([[0], np.cumsum(adm.sum(axis=0))])
    return np.concatenate([succ_ptr, pred_ptr, succ, pred]).astype(np.int64)
