"""The ``MultiRLModuleSpec`` of the multisensory policy and the learner-only intrinsic reward."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from gymnasium import spaces
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from semi_reward.modalities import resolve_modalities
from semi_reward.rllib.module import MultiModalPPOModule
from semi_reward.rllib.reward_module import REWARD_MODULE_ID, IntrinsicRewardModule

__all__ = ["multisensory_module_spec"]


def multisensory_module_spec(
    observation_space: spaces.Dict,
    action_space: spaces.Space,
    *,
    reward: str = "semi-pa",
    reward_kwargs: Mapping[str, Any] | None = None,
    modalities: Mapping[str, str] | None = None,
    metadata: Mapping[str, Any] | None = None,
    feature_dim: int = 128,
    modality_dropout: float = 0.25,
    intrinsic_coef: float = 1.0,
    extrinsic_coef: float = 0.0,
    gamma: float = 0.99,
    sync_every: int | None = None,
    policy_sync: bool = True,
) -> MultiRLModuleSpec:
    """The policy module and the learner-only reward module, built for the same modalities.

    Args:
        observation_space: the env's (single) ``Dict`` observation space.
        action_space: the env's (single) action space.
        reward: a :func:`semi_reward.make_reward` spec (``"semi-pa"``, ``"icm"``, ``"rnd"``, ...).
        reward_kwargs: passed to the reward (``seed``, ``device``, ``batch_size``, ...).
        modalities: ``{key: kind}``; default from ``metadata["modalities"]`` or the heuristics.
        metadata: the env's ``metadata``.
        feature_dim: feature size of the policy's and the reward's encoders.
        modality_dropout: the policy's modality dropout in training (Eq. 3).
        intrinsic_coef: weight of the normalised intrinsic reward.
        extrinsic_coef: weight of the env's reward (0: intrinsic only).
        gamma: discount of the reward normalizer.
        sync_every: transitions between copies of the policy into pi_r (``None``: the reward's own).
        policy_sync: use the policy module as SEMI's pi_r (``False``: SEMI's own head).

    Example:
        >>> import numpy as np
        >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
        ...                      "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
        >>> spec = multisensory_module_spec(space, spaces.Discrete(3), reward="rnd", feature_dim=16)
        >>> sorted(spec.rl_module_specs), spec.rl_module_specs[REWARD_MODULE_ID].learner_only
        (['default_policy', 'intrinsic_reward'], True)
    """
    kinds = dict(resolve_modalities(observation_space, modalities=modalities, metadata=metadata))
    r_kwargs = {"modalities": kinds, "feature_dim": int(feature_dim), **dict(reward_kwargs or {})}
    policy = RLModuleSpec(
        module_class=MultiModalPPOModule, observation_space=observation_space, action_space=action_space,
        model_config={"modalities": kinds, "feature_dim": int(feature_dim),
                      "modality_dropout": float(modality_dropout)},
    )
    reward_spec = RLModuleSpec(
        module_class=IntrinsicRewardModule, observation_space=observation_space, action_space=action_space,
        learner_only=True,
        model_config={"reward": reward, "reward_kwargs": r_kwargs, "intrinsic_coef": intrinsic_coef,
                      "extrinsic_coef": extrinsic_coef, "gamma": gamma, "sync_every": sync_every,
                      "policy_sync": policy_sync},
    )
    return MultiRLModuleSpec(rl_module_specs={DEFAULT_MODULE_ID: policy, REWARD_MODULE_ID: reward_spec})
