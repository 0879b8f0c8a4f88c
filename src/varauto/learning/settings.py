"""Settings of the SMDP Q-learner: every decision of docs/model.md §2-§4 is a field here."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

DISCOUNTS = ("smdp", "step")
EXPLORATIONS = ("epsilon", "boltzmann")
USER_REWARDS = ("linear", "normalised", "share")
MODES = ("guidance", "training", "full")
MAX_REWARD = 1e9
"""Largest task reward ``r_goal`` and time cost per second: rewards are O(1) (docs/model.md
§2), and this keeps every value a learner reaches far inside what an agent file holds
(magnitude 1e15, learning/agent_file.py), so a learner that was saved can be loaded."""
MAX_SCALE = 1e3
"""Largest ``|q_init|`` and ``kappa``, both in units of ``r_goal`` (so the initial Q and
the share user reward stay within 1e12)."""
MAX_DECISIONS = 1_000_000
"""Most decisions an episode may take (``max_decisions``): an episode keeps its route, one
8-byte state per decision, so a larger limit is memory no graph needs (the default is
4 x the number of via points)."""


@dataclass(frozen=True)
class LearnSettings:
    """How the robot learns from its own transitions and from the user's commands."""

    alpha: float = 0.5
    """Learning rate of the Q update, in (0, 1] (docs/model.md §2); at 1 the lower bound
    oscillates."""
    gamma: float = 0.95
    """Discount per second (``discount="smdp"``) or per decision (``"step"``), in (0, 1)."""
    discount: str = "smdp"
    """``"smdp"``: discount ``gamma ** tau``, tau in seconds; ``"step"``: tau = 1 per decision."""
    r_goal: float = 100.0
    """Task reward ``R_goal`` on the transition that reaches the goal (docs/model.md §2), in
    (0, :data:`MAX_REWARD`]."""
    discount_goal_reward: bool = True
    """Pay ``R_goal`` on arrival, discounted by the last leg's ``gamma ** tau`` (the fastest
    route is then optimal); ``False`` pays it undiscounted, making the last leg's time free."""
    time_cost: float = 0.0
    """Time cost c: every transition also earns ``-c * tau`` (tau in seconds), in
    [0, :data:`MAX_REWARD`]."""
    q_init: float = 1.0
    """Initial Q of every admissible action, as a fraction of ``r_goal`` (1: optimistic, untried
    actions look best, so exploration is directed; 0: the zero start of docs/model.md §4), at
    most :data:`MAX_SCALE` in magnitude."""
    exploration: str = "epsilon"
    """``"epsilon"`` (epsilon-greedy) or ``"boltzmann"`` (softmax of Q / temperature)."""
    epsilon: float = 0.3
    """Exploration probability of epsilon-greedy in the first episode, in [0, 1]."""
    epsilon_decay: float = 0.99
    """Factor applied to epsilon after every episode, in (0, 1]."""
    epsilon_min: float = 0.05
    """Floor of the decayed epsilon, in [0, epsilon]."""
    temperature: float = 1.0
    """Temperature of Boltzmann exploration (same units as Q), > 0."""
    guide_exploration: bool = False
    """Mode ``"full"``: the commands also steer exploration, a prior on the exploratory share
    and on greedy ties, never on Q (learning/policy.py, docs/model.md §6)."""
    kappa: float = 1.0
    """Scale of the user reward ``f`` (docs/model.md §4.1), in [0, :data:`MAX_SCALE`]; for
    ``"share"`` in units of ``r_goal`` (1: one consistent command reaches the bounds)."""
    user_reward: str = "share"
    """``"share"`` (default): ``kappa * r_goal * b / N(s)``; ``"linear"``: ``kappa * b`` (the
    paper's form); ``"normalised"``: ``kappa * b / ((n - 1) * N(s))`` (docs/model.md §4.1)."""
    bounds: bool = True
    """Clip r_u to the loop bounds of docs/model.md §4 (``False`` is the unbounded ablation)."""
    margin: float = 0.001
    """Relative margin that makes each bound strict (``margin * |bound term|`` inside it) and
    the order invariant's ``keep = 1 - margin`` (docs/model.md §4.2-§4.3), >= 0."""
    max_detour: float = 2.0
    """How much a command may cost (docs/model.md §4.4): a route the user commanded is kept
    while it takes at most ``max_detour`` times the task's fastest time, i.e. a command may
    buy at most ``max_detour - 1`` times that time in extra run time; a costlier one is
    followed when commanded and then ignored. >= 1 (1: a command buys nothing through the
    reward); ``inf`` is the paper's bounds alone, with no budget (written ``null`` in
    JSON)."""
    mode: str = "full"
    """How commands are used: ``"guidance"``, ``"training"`` or ``"full"`` (docs/learning.md)."""
    max_decisions: int | None = None
    """Decisions per episode before it is cut off, in 1..:data:`MAX_DECISIONS`; ``None``
    means 4 x the number of states."""

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"LearnSettings.{name} = {getattr(self, name)!r}: {why}")

        for name in ("alpha", "gamma", "r_goal", "q_init", "time_cost", "epsilon", "epsilon_decay",
                     "epsilon_min", "temperature", "kappa", "margin"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise bad(name, "must be a number")
            if not math.isfinite(value):
                raise bad(name, "must be finite")
        if not 0.0 < self.alpha <= 1.0:
            raise bad("alpha", "must be in (0, 1]")
        if not 0.0 < self.gamma < 1.0:
            raise bad("gamma", "must be in (0, 1)")
        for name, choices in (("discount", DISCOUNTS), ("exploration", EXPLORATIONS),
                              ("user_reward", USER_REWARDS), ("mode", MODES)):
            if getattr(self, name) not in choices:
                raise bad(name, f"must be one of {', '.join(choices)}")
        if self.r_goal <= 0.0:
            raise bad("r_goal", "must be > 0 (docs/model.md §2: the task reward is positive)")
        for name in ("time_cost", "kappa", "margin", "epsilon_min"):
            if getattr(self, name) < 0.0:
                raise bad(name, "must be >= 0")
        for name, most in (("r_goal", MAX_REWARD), ("time_cost", MAX_REWARD),
                           ("q_init", MAX_SCALE), ("kappa", MAX_SCALE)):
            if abs(getattr(self, name)) > most:
                raise bad(name, f"must be at most {most:g} in magnitude (rewards are O(1), "
                                "docs/model.md §2; an agent file holds values up to 1e15)")
        if not 0.0 <= self.epsilon <= 1.0:
            raise bad("epsilon", "must be in [0, 1]")
        if not 0.0 < self.epsilon_decay <= 1.0:
            raise bad("epsilon_decay", "must be in (0, 1]")
        if self.epsilon_min > self.epsilon:
            raise bad("epsilon_min", f"must not exceed epsilon = {self.epsilon}")
        if self.temperature <= 0.0:
            raise bad("temperature", "must be > 0")
        for name in ("bounds", "discount_goal_reward", "guide_exploration"):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, "must be true or false")
        if isinstance(self.max_detour, bool) or not isinstance(self.max_detour, int | float):
            raise bad("max_detour", "must be a number")
        if not self.max_detour >= 1.0:  # NaN fails too
            raise bad("max_detour", "must be >= 1 (inf: the paper's bounds, no budget)")
        if self.max_decisions is not None and (
            isinstance(self.max_decisions, bool)
            or not isinstance(self.max_decisions, int)
            or not 1 <= self.max_decisions <= MAX_DECISIONS
        ):
            raise bad("max_decisions", f"must be an integer in 1..{MAX_DECISIONS:,} or None")

    def decisions_limit(self, n_states: int) -> int:
        """Decisions per episode on a graph of ``n_states`` via points."""
        return self.max_decisions if self.max_decisions is not None else 4 * n_states

    def epsilon_at(self, episode: int) -> float:
        """Epsilon after ``episode`` finished episodes: ``max(min, epsilon * decay ** episode)``."""
        return max(self.epsilon_min, self.epsilon * self.epsilon_decay**episode)

    @property
    def q_init_abs(self) -> float:
        """The initial Q in reward units: ``q_init * r_goal``."""
        return self.q_init * self.r_goal

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values, the inverse of ``from_dict`` (``max_detour = inf`` as
        ``None``: JSON has no infinity)."""
        data = asdict(self)
        if math.isinf(self.max_detour):
            data["max_detour"] = None
        return data

    @classmethod
    def from_saved(cls, data: dict[str, Any]) -> LearnSettings:
        """:meth:`from_dict` of settings a learner was saved with (an agent file, a stored or
        replayed web session). Saved before ``max_detour`` existed, they lack it: that
        learner learned under the paper's bounds, so it gets them back (``inf``) and goes on
        as it would have, rather than today's default (docs/model.md §4.4)."""
        return cls.from_dict({"max_detour": None, **data})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnSettings:
        """Settings from ``to_dict`` output (``max_detour: None`` is ``inf``); unknown keys
        raise ``ValueError`` naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"LearnSettings: unknown field(s) {', '.join(unknown)}")
        if "max_detour" in data and data["max_detour"] is None:
            data = {**data, "max_detour": math.inf}
        return cls(**data)
