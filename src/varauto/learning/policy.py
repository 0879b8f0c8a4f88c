"""Exploration over the admissible actions, shared by the single learner and the batch.

Both functions take a leading batch axis: ``q`` and ``admissible`` are ``(B, S)`` rows (one
state per row), so one learner is the batch ``B = 1``.

**Guided exploration** (``LearnSettings.guide_exploration``, docs/model.md §6). The user's
commands may also steer *which* action the robot tries, as policy shaping does (Advise,
Griffith et al. 2013): a command "go to a" in s is the label *right* on a and *wrong* on
every other admissible action, ``Delta(s,a) = rights - wrongs = 2 N(s,a) - N(s)``, and

    ``prior(s,a) = C**Delta / (C**Delta + (1 - C)**Delta)``,   C = :data:`GUIDE_CONSISTENCY`,

multiplies the exploration distribution. It acts only where the learner's own evidence does
not decide: on the exploratory share epsilon (which decays per episode) and among greedy
actions tied in Q (which separate as values are learned). The greedy action itself, when
unique, is taken with probability ``1 - epsilon`` as without guidance, so the prior fades as
the learner's evidence grows. A choice of action never changes Q: Q changes only through the
bounded update of the transition that was executed, so the loop-freedom argument of
docs/model.md §4, which is about the values and holds whatever the order of transitions, is
untouched. States without commands get the unguided distribution, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import expit

from varauto.learning.settings import LearnSettings

TIE_STREAM = 1
"""The spawn key of the child of a learner's seed that draws its tie order
(:func:`tie_ranks`), so the learner's own generator draws exactly what it drew before."""
GUIDE_CONSISTENCY = 0.8
"""C of the guided-exploration prior: the assumed probability that a command is right
(Advise's middle value; Griffith et al. study 0.55 to 1)."""


def tie_ranks(seed: int, n: int, key: tuple[int, ...] = ()) -> np.ndarray:
    """``(n,)`` int64: each via point's place in a learner's tie order, a random permutation.

    The greedy action of a state is the admissible action of largest value; among tied
    values, the one that comes first in this order (docs/model.md §2). The order is drawn
    once, from the child ``SeedSequence(seed, spawn_key=(TIE_STREAM,))`` of the learner's
    seed: random, never by index (an index order would make the goal, or whatever via point
    the map lists first, win every tie of an untrained learner), and fixed for the learner's
    life, so the greedy policy is a function of the values and reproducible from the seed.
    ``key`` names one learner of several with the same seed (the agents of a batch).
    """
    sequence = np.random.SeedSequence(seed, spawn_key=(TIE_STREAM, *key))
    order = np.random.default_rng(sequence).permutation(n)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    return rank


def greedy_among(values: np.ndarray, acts: np.ndarray, rank: np.ndarray) -> int:
    """The action of ``acts`` of largest ``values[a]``, ties to the lowest ``rank[a]``."""
    row = values[acts]
    tied = acts[row == row.max()]
    return int(tied[0] if len(tied) == 1 else tied[np.argmin(rank[tied])])


def command_prior(counts: np.ndarray) -> np.ndarray:
    """``P(a optimal | commands)`` of every action of every row (0.5 where none was given).

    Args:
        counts: ``(B, S)`` commands ``N(s, a)`` given in the rows' states.
    """
    counts = np.asarray(counts, dtype=float)
    delta = 2.0 * counts - counts.sum(axis=1, keepdims=True)
    return expit(delta * math.log(GUIDE_CONSISTENCY / (1.0 - GUIDE_CONSISTENCY)))


def action_probabilities(
    q: np.ndarray, admissible: np.ndarray, epsilon: np.ndarray | float, settings: LearnSettings,
    counts: np.ndarray | None = None,
) -> np.ndarray:
    """Probability of each action of each row under the exploration rule.

    Epsilon-greedy: ``epsilon`` spread uniformly over the admissible actions, the rest over
    the greedy ones (ties share it equally, so ties are broken at random). Boltzmann:
    ``exp(Q / temperature)`` normalised over the admissible actions. Rows without any
    admissible action are all zero. With ``counts``, rows where commands were given are
    guided by :func:`command_prior` (module docstring).

    Args:
        q: ``(B, S)`` Q-values of the rows' states.
        admissible: ``(B, S)`` bool admissible actions of the rows' states.
        epsilon: Current epsilon, scalar or ``(B,)``.
        settings: ``exploration`` and ``temperature``.
        counts: ``(B, S)`` command counts of the rows' states, or ``None`` (no guidance).
    """
    masked = np.where(admissible, q, -np.inf)
    best = masked.max(axis=1, keepdims=True)
    if settings.exploration == "boltzmann":
        shift = np.where(np.isfinite(best), best, 0.0)
        w = np.exp((masked - shift) / settings.temperature)  # exp(-inf) = 0 off A(s)
        p = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
        return p if counts is None else _guided(p, p, 1.0, counts)
    greedy = masked >= best  # never true off A(s): -inf < best unless the row is empty
    greedy &= admissible
    eps = np.reshape(np.asarray(epsilon, dtype=float), (-1, 1))
    n_adm = np.maximum(admissible.sum(axis=1, keepdims=True), 1)
    n_greedy = np.maximum(greedy.sum(axis=1, keepdims=True), 1)
    p = admissible * (eps / n_adm) + greedy * ((1.0 - eps) / n_greedy)
    return p if counts is None else _guided(p, greedy, eps, counts, admissible)


def _guided(p: np.ndarray, greedy: np.ndarray, eps: np.ndarray | float, counts: np.ndarray,
            admissible: np.ndarray | None = None) -> np.ndarray:
    """``p`` with the prior applied to the exploratory share and the greedy ties of each row.

    Boltzmann passes its distribution as ``greedy`` with ``eps = 1``: the whole softmax is
    exploratory and is multiplied by the prior.
    """
    prior = command_prior(counts)
    base = p if admissible is None else admissible.astype(float)
    explore = _normalised(base * prior)
    ties = _normalised(greedy * prior)
    eps = np.reshape(np.asarray(eps, dtype=float), (-1, 1))
    guided = eps * explore + (1.0 - eps) * ties
    commanded = np.asarray(counts).sum(axis=1, keepdims=True) > 0
    return np.where(commanded, guided, p)


def _normalised(w: np.ndarray) -> np.ndarray:
    total = w.sum(axis=1, keepdims=True)
    return np.divide(w, total, out=np.zeros_like(w, dtype=float), where=total > 0)


def sample_actions(probabilities: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF sample of one action per row from uniform draws ``u`` of shape ``(B,)``.

    Zero-probability actions are never drawn; rows of all zeros give action 0 (the caller
    must not sample a state without admissible actions).
    """
    cdf = np.cumsum(probabilities, axis=1)
    return np.argmax(cdf > u[:, None] * cdf[:, -1:], axis=1)
