"""Ray RLlib integration (new API stack): multisensory PPO module and the intrinsic reward on the Learner.

* :class:`MultiModalPPOModule`: a ``TorchRLModule`` with one :mod:`semi_reward.nets.encoders` encoder
  per modality, fused with modality dropout (paper Eq. 3), policy and value heads.
* :class:`IntrinsicRewardModule`: a learner-only module holding any :mod:`semi_reward` reward,
  its normalizers and SEMI's pi_r (a lagged copy of the policy module), saved with checkpoints.
* :class:`IntrinsicRewardConnector` / :class:`IntrinsicRewardPPOLearner`: the learner connector
  that relabels each train batch's rewards before GAE, and the PPO Learner that runs it.
* :func:`multisensory_module_spec`: the ``MultiRLModuleSpec`` of the two modules.

Needs ``ray[rllib]`` (``pip install 'semi-gym[rllib]'``; see docs/rllib.md for the pinned
versions). Importing ``semi_reward`` alone never imports ray.

Example (see ``semi_gym.rllib_backend`` for a complete run)::

    from ray.rllib.algorithms.ppo import PPOConfig
    from semi_reward.rllib import IntrinsicRewardPPOLearner, multisensory_module_spec

    config = (PPOConfig().environment("my-multisensory-env")
              .rl_module(rl_module_spec=multisensory_module_spec(obs_space, act_space, reward="semi-pa"))
              .learners(learner_class=IntrinsicRewardPPOLearner))
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "MultiModalPPOModule",
    "IntrinsicRewardModule",
    "IntrinsicRewardConnector",
    "IntrinsicRewardPPOLearner",
    "REWARD_MODULE_ID",
    "multisensory_module_spec",
]

# Names load on first use, so that this package imports (and its docs build) without ray.
_WHERE = {
    "MultiModalPPOModule": "module",
    "IntrinsicRewardModule": "reward_module",
    "REWARD_MODULE_ID": "reward_module",
    "IntrinsicRewardConnector": "connector",
    "IntrinsicRewardPPOLearner": "connector",
    "multisensory_module_spec": "spec",
}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'semi_reward.rllib' has no attribute {name!r}")
    try:
        import ray.rllib  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "semi_reward.rllib needs Ray RLlib: pip install 'semi-gym[rllib]' (it pins gymnasium 1.2.2; "
            "keep it in a virtual environment of its own: SEMI_RLLIB=1 bash scripts/install.sh)."
        ) from exc
    return getattr(importlib.import_module(f"semi_reward.rllib.{_WHERE[name]}"), name)
