"""Stable-Baselines3 integration (optional dependency: ``pip install 'semi-gym[sb3]'``).

SB3 is imported only inside this subpackage, and lazily: ``import semi_reward.sb3`` is cheap and
each name is loaded on first use.

* :class:`VecIntrinsicReward` (``vec_env.py``): the intrinsic-reward ``VecEnvWrapper``.
* :class:`RolloutIntrinsicReward`, :class:`ScoreRolloutCallback` (``rollout.py``): the same, scoring
  a whole rollout at its end (PPO, A2C).
* :class:`MultiModalExtractor`, :func:`multimodal_policy_kwargs` (``extractor.py``): a features
  extractor with one encoder per modality and Eq. 3 fusion with modality dropout.
* :class:`PolicySyncCallback`, :class:`RewardLoggerCallback` (``callbacks.py``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "VecIntrinsicReward",
    "RolloutIntrinsicReward",
    "ScoreRolloutCallback",
    "MultiModalExtractor",
    "multimodal_policy_kwargs",
    "PolicySyncCallback",
    "RewardLoggerCallback",
    "find_intrinsic_wrapper",
    "lagged_policy_fn",
]

_WHERE = {
    "VecIntrinsicReward": "vec_env",
    "RolloutIntrinsicReward": "rollout",
    "ScoreRolloutCallback": "rollout",
    "MultiModalExtractor": "extractor",
    "multimodal_policy_kwargs": "extractor",
    "PolicySyncCallback": "callbacks",
    "RewardLoggerCallback": "callbacks",
    "find_intrinsic_wrapper": "callbacks",
    "lagged_policy_fn": "callbacks",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        try:
            module = importlib.import_module(f"semi_reward.sb3.{_WHERE[name]}")
        except ImportError as err:
            if "stable_baselines3" in str(err):
                raise ImportError(
                    f"semi_reward.sb3.{name} needs stable-baselines3: pip install 'semi-gym[sb3]'"
                ) from err
            raise
        return getattr(module, name)
    raise AttributeError(f"module 'semi_reward.sb3' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
