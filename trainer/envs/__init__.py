"""NetHack environments for ONI: task rewards, extended actions and macros, captions, progress
stats. The tasks themselves are data in oni_core.tasks.

Pure gymnasium + nle code; Sample Factory registration lives elsewhere (``trainer.sf_env``).
"""

from trainer.envs.actions import ACTION_NAMES, EXTENDED_ACTIONS
from trainer.envs.base import POLICY_KEYS, KeyNLE
from trainer.envs.captions import (
    CaptionCountWrapper,
    EpisodeCaptionCounter,
    decode_caption,
    messages_before_prompt,
)
from trainer.envs.factory import DEFAULT_MAX_EPISODE_STEPS, make_env
from trainer.envs.macros import MacroWrapper, answer_prompt
from trainer.envs.stats import (
    STAT_FIELDS,
    EpisodeStats,
    EpisodeStatsWrapper,
    count_gold_pickups,
    count_kills,
)
from trainer.envs.tasks import (
    ORACLE_GLYPH,
    TaskRewardWrapper,
    oracle_adjacent,
    staircase_success,
)

__all__ = [
    "ACTION_NAMES",
    "DEFAULT_MAX_EPISODE_STEPS",
    "EXTENDED_ACTIONS",
    "ORACLE_GLYPH",
    "POLICY_KEYS",
    "STAT_FIELDS",
    "CaptionCountWrapper",
    "EpisodeCaptionCounter",
    "EpisodeStats",
    "EpisodeStatsWrapper",
    "KeyNLE",
    "MacroWrapper",
    "TaskRewardWrapper",
    "answer_prompt",
    "count_gold_pickups",
    "count_kills",
    "decode_caption",
    "make_env",
    "messages_before_prompt",
    "oracle_adjacent",
    "staircase_success",
]
