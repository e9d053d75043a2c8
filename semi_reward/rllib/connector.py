"""The learner connector that adds the intrinsic bonus to the train batch, and a PPO Learner using it.

:class:`IntrinsicRewardConnector` is the first piece of the Learner's connector pipeline: it
hands the batch's episodes to the learner-only
:class:`~semi_reward.rllib.reward_module.IntrinsicRewardModule`, which scores them, trains on
them and writes the mixed reward into them. Everything after it (the bootstrap timestep of
``AddOneTsToEpisodesAndTruncate``, the reward column, GAE's advantages and value targets) then
works on the relabelled rewards.

:class:`IntrinsicRewardPPOLearner` is RLlib's ``PPOTorchLearner`` with that piece prepended, for
``config.learners(learner_class=IntrinsicRewardPPOLearner)``.
"""

from __future__ import annotations

from typing import Any

from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core import DEFAULT_MODULE_ID

from semi_reward.rllib.reward_module import REWARD_MODULE_ID, IntrinsicRewardModule

__all__ = ["IntrinsicRewardConnector", "IntrinsicRewardPPOLearner"]


class IntrinsicRewardConnector(ConnectorV2):
    """Learner connector piece: relabel the episodes' rewards with the intrinsic reward (before GAE).

    Args:
        reward_module_id: id of the :class:`IntrinsicRewardModule` in the MultiRLModule.
        policy_module_id: id of the policy module whose weights become SEMI's pi_r.
    """

    def __init__(self, input_observation_space: Any = None, input_action_space: Any = None, *,
                 reward_module_id: str = REWARD_MODULE_ID, policy_module_id: str = DEFAULT_MODULE_ID,
                 **kwargs: Any) -> None:
        super().__init__(input_observation_space, input_action_space, **kwargs)
        self.reward_module_id = reward_module_id
        self.policy_module_id = policy_module_id

    def __call__(self, *, rl_module: Any, batch: dict[str, Any], episodes: list[Any], explore: bool | None = None,
                 shared_data: dict | None = None, metrics: Any = None, **kwargs: Any) -> Any:
        if self.reward_module_id not in rl_module:
            raise ValueError(
                f"IntrinsicRewardConnector found no module {self.reward_module_id!r} in the MultiRLModule "
                f"({list(rl_module.keys())}). Fix: build the RLModule spec with "
                "semi_reward.rllib.multisensory_module_spec(...)."
            )
        reward = rl_module[self.reward_module_id].unwrapped()
        if not isinstance(reward, IntrinsicRewardModule):
            raise TypeError(f"module {self.reward_module_id!r} is a {type(reward).__name__}, not an IntrinsicRewardModule")
        policy = rl_module[self.policy_module_id].unwrapped() if self.policy_module_id in rl_module else None
        sa_episodes = list(self.single_agent_episode_iterator(episodes, agents_that_stepped_only=False))
        reward.relabel(sa_episodes, policy)
        if metrics is not None:
            for key, value in reward.last_values.items():
                metrics.log_value((self.reward_module_id, key), value, reduce="mean", window=1)
        return batch


class IntrinsicRewardPPOLearner(PPOTorchLearner):
    """``PPOTorchLearner`` whose connector pipeline starts with :class:`IntrinsicRewardConnector`.

    The reward model trains with its own optimizer and schedule inside the connector; the
    Learner's optimizer only sees the policy module (the reward module has no value function, so
    this Learner registers no optimizer for it). One Learner holds the one reward model: use
    ``num_learners`` 0 (in the driver) or 1 (a remote Learner, e.g. on a GPU node).
    """

    def build(self) -> None:
        super().build()
        if self.config.num_learners > 1:
            raise ValueError(
                f"num_learners={self.config.num_learners}: each Learner would train its own copy of the "
                "intrinsic reward on a part of the batch. Fix: use num_learners=0 or 1."
            )
        if REWARD_MODULE_ID not in self.module:
            raise ValueError(
                f"IntrinsicRewardPPOLearner needs the learner-only module {REWARD_MODULE_ID!r} "
                f"(modules here: {list(self.module.keys())}). Fix: build the RLModule spec with "
                "semi_reward.rllib.multisensory_module_spec(...)."
            )
        if self._learner_connector is not None:
            # first of all pieces: before PPO's AddOneTsToEpisodesAndTruncate (its bootstrap step gets
            # no bonus) and long before GAE
            self._learner_connector.prepend(IntrinsicRewardConnector())

    def configure_optimizers_for_module(self, module_id: str, config: Any = None) -> None:
        if module_id == REWARD_MODULE_ID:  # the reward trains with its own optimizer, in the connector
            return
        super().configure_optimizers_for_module(module_id, config)
