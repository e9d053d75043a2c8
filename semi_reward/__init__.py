"""Intrinsic rewards from multisensory observations (SEMI and baselines), learned online.

* :class:`SEMI`: Self-supervised Exploration via Multisensory Incongruity (perceptual + action).
* :class:`IntrinsicReward`: the interface every reward implements.
* :class:`IntrinsicRewardWrapper` / :class:`VectorIntrinsicRewardWrapper`: Gymnasium wrappers
  that score, return and train a reward online; ``semi_reward.sb3.VecIntrinsicReward`` for SB3.

Importing ``semi_reward`` never imports Stable-Baselines3 nor changes torch's thread count.

Example:
    >>> import semi_reward
    >>> semi_reward.SEMI.component_names
    ('perceptual', 'action')
"""

from __future__ import annotations

from semi_reward.base import IntrinsicReward
from semi_reward.episodes import Episodes
from semi_reward.modalities import MODALITY_KINDS, resolve_modalities
from semi_reward.normalization import RewardNormalizer
from semi_reward.registry import available_rewards, make_reward, register_reward
from semi_reward.rewards.combined import CombinedReward
from semi_reward.rewards.disagreement import Disagreement
from semi_reward.rewards.icm import ICM
from semi_reward.rewards.rnd import RND
from semi_reward.rewards.semi import SEMI
from semi_reward.wrappers import IntrinsicRewardWrapper, VectorIntrinsicRewardWrapper

__version__ = "0.1.0"

__all__ = [
    "IntrinsicReward",
    "Episodes",
    "SEMI",
    "IntrinsicRewardWrapper",
    "VectorIntrinsicRewardWrapper",
    "RewardNormalizer",
    "resolve_modalities",
    "MODALITY_KINDS",
]

# The baselines (Pathak et al. 2017, 2019; Burda et al. 2018) and the reward registry.
__all__ += ["ICM", "Disagreement", "RND", "CombinedReward", "make_reward", "register_reward", "available_rewards"]
