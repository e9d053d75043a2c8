"""The agent's policy class of ``semi-explore``: a Gaussian whose mean cannot leave the action bounds.

SB3's PPO acts with a Gaussian of unbounded mean and clips each sample to the ``Box``. Once the
mean has passed a bound by a few standard deviations, every sample clips to the same action,
every rollout step on that axis is the same, and the policy gradient has nothing left to
compare: the axis is stuck at the wall, whatever the reward says there. The Fetch policy check
(``benchmarks/results/policy_check/``) found PPO + SEMI(PA) stuck so on every axis of both
seeds, at the states its own reward rated lowest. :class:`BoundedMeanPolicy` maps the mean into
the bounds with ``tanh``; the noise and the clipping of samples stay as they are, so at a
bound half of the samples still move away from it and the gradient can bring the mean back.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import MultiInputActorCriticPolicy

__all__ = ["BoundedMeanPolicy"]


class BoundedMeanPolicy(MultiInputActorCriticPolicy):
    """SB3's ``MultiInputPolicy`` with the Gaussian's mean ``center + half_range * tanh(mu)``.

    Only a ``Box`` action space with finite bounds changes; any other space acts as the parent.

    Example:
        >>> import gymnasium as gym, torch
        >>> from stable_baselines3 import PPO
        >>> from semi_gym.policies import BoundedMeanPolicy
        >>> env = gym.wrappers.TransformObservation(
        ...     gym.make("Pendulum-v1"), lambda o: {"x": o},
        ...     gym.spaces.Dict({"x": gym.make("Pendulum-v1").observation_space}))
        >>> model = PPO(BoundedMeanPolicy, env, n_steps=64, batch_size=64, seed=0)
        >>> with torch.no_grad():
        ...     _ = model.policy.action_net.bias.fill_(50.0)  # a mean far past the upper bound
        ...     mean = model.policy.get_distribution(model.policy.obs_to_tensor(env.reset(seed=0)[0])[0]).distribution.mean
        >>> bool((mean <= 2.0).all() and (mean > 1.99).all())
        True
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space, *args: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, *args, **kwargs)
        self._bounded = (isinstance(action_space, spaces.Box) and isinstance(self.action_dist, DiagGaussianDistribution)
                         and bool(np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))))
        if self._bounded:
            low = torch.as_tensor(action_space.low, dtype=torch.float32).reshape(-1)
            high = torch.as_tensor(action_space.high, dtype=torch.float32).reshape(-1)
            # buffers, not parameters: saved with the policy, moved with it, never trained
            self.register_buffer("_center", (high + low) / 2, persistent=False)
            self.register_buffer("_half_range", (high - low) / 2, persistent=False)

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor) -> Distribution:
        if not self._bounded:
            return super()._get_action_dist_from_latent(latent_pi)
        mean = self._center + self._half_range * torch.tanh(self.action_net(latent_pi))
        return self.action_dist.proba_distribution(mean, self.log_std)
