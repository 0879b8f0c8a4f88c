"""Exploration over the admissible actions, shared by the single learner and the batch.

Both functions take a leading batch axis: ``q`` and ``admissible`` are ``(B, S)`` rows (one
state per row), so one learner is the batch ``B = 1``.
"""

from __future__ import annotations

import numpy as np

from varauto.learning.settings import LearnSettings


def action_probabilities(
    q: np.ndarray, admissible: np.ndarray, epsilon: np.ndarray | float, settings: LearnSettings
) -> np.ndarray:
    """Probability of each action of each row under the exploration rule.

    Epsilon-greedy: ``epsilon`` spread uniformly over the admissible actions, the rest over
    the greedy ones (ties share it equally, so ties are broken at random). Boltzmann:
    ``exp(Q / temperature)`` normalised over the admissible actions. Rows without any
    admissible action are all zero.

    Args:
        q: ``(B, S)`` Q-values of the rows' states.
        admissible: ``(B, S)`` bool admissible actions of the rows' states.
        epsilon: Current epsilon, scalar or ``(B,)``.
        settings: ``exploration`` and ``temperature``.
    """
    masked = np.where(admissible, q, -np.inf)
    best = masked.max(axis=1, keepdims=True)
    if settings.exploration == "boltzmann":
        shift = np.where(np.isfinite(best), best, 0.0)
        w = np.exp((masked - shift) / settings.temperature)  # exp(-inf) = 0 off A(s)
        return w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
    greedy = masked >= best  # never true off A(s): -inf < best unless the row is empty
    greedy &= admissible
    eps = np.reshape(np.asarray(epsilon, dtype=float), (-1, 1))
    n_adm = np.maximum(admissible.sum(axis=1, keepdims=True), 1)
    n_greedy = np.maximum(greedy.sum(axis=1, keepdims=True), 1)
    return admissible * (eps / n_adm) + greedy * ((1.0 - eps) / n_greedy)


def sample_actions(probabilities: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF sample of one action per row from uniform draws ``u`` of shape ``(B,)``.

    Zero-probability actions are never drawn; rows of all zeros give action 0 (the caller
    must not sample a state without admissible actions).
    """
    cdf = np.cumsum(probabilities, axis=1)
    return np.argmax(cdf > u[:, None] * cdf[:, -1:], axis=1)
