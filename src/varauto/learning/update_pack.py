"""One learner's tables, settings and scratch as two arrays: its compiled update's arguments.

Every argument of a compiled call costs every call: numba's dispatch looks up the type of
each, then converts it; with the 19 arguments the update had, that was most of its time
(docs/benchmarks.md, "Learning"). So ``QLearner.update`` passes seven, Q, the bias, the
command counts, this pack and the transition (the layout is ``kernels._update_packed``'s
docstring), and calls the machine code of the one signature the learner guarantees
(:func:`compiled_update`), with no type look-up at all. The learner rebuilds the pack
whenever its tables or its settings change.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import types

from varauto.learning import kernels
from varauto.learning.settings import LearnSettings
from varauto.learning.tables import TransitionTables
from varauto.learning.user_reward import budget_factor

SIGNATURE = (types.float64[:, ::1], types.float64[:, ::1], types.int64[:, ::1],
             types.int64[::1], types.float64[::1], types.int64, types.int64)
"""``kernels.update_one``'s argument types: ``q``, ``bias``, ``counts``, ``ints``, ``floats``,
``s``, ``a``; ``kernels.update_one_record`` takes ``commanded`` (a bool) after them."""


def pack(tables: TransitionTables, settings: LearnSettings) -> tuple[np.ndarray, np.ndarray]:
    """``(ints, floats)`` of ``kernels.update_one`` for these tables and settings (the layout
    is ``kernels._update_packed``'s docstring)."""
    n = tables.admissible.shape[0]
    head = [tables.goal, kernels.user_reward_mode(settings), settings.mode == "full",
            settings.bounds]
    ints = np.concatenate([tables.links, np.array(head, dtype=np.int64)])
    floats = np.concatenate([
        kernels.workspace(n), tables.packed.ravel(),
        np.array([settings.alpha, settings.margin, settings.kappa, settings.r_goal,
                  budget_factor(settings, tables.task_time)], dtype=np.float64)])
    return ints, floats


@functools.cache
def compiled_update() -> Callable[..., int]:
    """``kernels.update_one`` compiled (or loaded from numba's cache) for :data:`SIGNATURE`,
    called directly: numba then checks no type, so every caller passes exactly these types
    (float64 and int64, C-contiguous, Q writable), as ``QLearner``'s setters make sure.
    With numba's JIT disabled (``NUMBA_DISABLE_JIT=1``) it is the Python function."""
    return _specialised(kernels.update_one, SIGNATURE)


@functools.cache
def compiled_update_record() -> Callable[..., tuple]:
    """``kernels.update_one_record`` as :func:`compiled_update`, ``commanded`` a bool."""
    return _specialised(kernels.update_one_record, (*SIGNATURE, types.boolean))


def _specialised(kernel: Any, signature: tuple) -> Callable[..., Any]:
    compile_for = getattr(kernel, "compile", None)  # a numba dispatcher
    return kernel if compile_for is None else compile_for(signature)
