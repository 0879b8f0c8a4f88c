"""learning layer: SMDP Q-learning with the bounded user reward, patterns, agent files."""

from varauto.learning.agent_file import (
    AgentFileError,
    graph_fingerprint,
    load_agent,
    load_patterns,
    save_agent,
)
from varauto.learning.batch import BatchQLearner
from varauto.learning.patterns import PATTERNS, PatternLearner, PatternSettings, path_difference
from varauto.learning.qlearning import QLearner, UpdateRecord, smdp_update
from varauto.learning.settings import LearnSettings
from varauto.learning.user_reward import add_command, bounded_user_reward, raw_user_reward

__all__ = [
    "PATTERNS",
    "AgentFileError",
    "BatchQLearner",
    "LearnSettings",
    "PatternLearner",
    "PatternSettings",
    "QLearner",
    "UpdateRecord",
    "add_command",
    "bounded_user_reward",
    "graph_fingerprint",
    "load_agent",
    "load_patterns",
    "path_difference",
    "raw_user_reward",
    "save_agent",
    "smdp_update",
]
