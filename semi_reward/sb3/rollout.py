"""Score a whole rollout at once for SB3's on-policy algorithms (PPO, A2C).

:class:`~semi_reward.sb3.VecIntrinsicReward` scores every vector step as it happens: one reward
call (and, for SEMI(PA), one pass of ``pi_r``) per batch of ``num_envs`` transitions. PPO does not
look at a reward before its rollout ends, so :class:`RolloutIntrinsicReward` only records the
transitions while the rollout runs and :class:`ScoreRolloutCallback` scores them at its end, in
chunks of hundreds of transitions, which is what RLlib's connector does with a train batch:

1. the recorded steps go to :meth:`RewardMixer.rollout`, which scores and observes them in chunks
   that end where step-by-step observing would change the scores (a training round, RND's
   observation statistics, SEMI's reference batch before its first round), so every step is
   scored by the same model as in the per-step wrapper, and the reward trains on the same data;
2. the normalized intrinsic rewards (times ``intrinsic_coef``) are added to the rollout buffer's
   rewards. The env's reward (times ``extrinsic_coef``) was returned step by step, so SB3's
   bootstrap of timeouts (``gamma * V(terminal obs)``, added to the step's reward) stays in;
3. returns and advantages are recomputed from the new rewards and the rollout's last values.

Where the two paths differ (see ``docs/rewards.md``): the agent's policy is copied into ``pi_r``
at the end of a rollout, not at the exact step (:class:`~semi_reward.sb3.PolicySyncCallback`
syncs there with this wrapper; the same parameters when ``sync_every`` is a multiple of the
rollout), and a reward's scores come from batches of a chunk, not of one step (float rounding).

Callbacks that read the reward's infos get them at the end of the rollout: put
:class:`ScoreRolloutCallback` before :class:`~semi_reward.sb3.RewardLoggerCallback` and
:class:`~semi_reward.sb3.PolicySyncCallback` (both refuse to run on an unscored rollout).
Off-policy algorithms store each transition's reward as it comes: use ``VecIntrinsicReward``.

Example:
    >>> import gymnasium as gym
    >>> from stable_baselines3 import PPO
    >>> from stable_baselines3.common.vec_env import DummyVecEnv
    >>> from semi_reward import RND
    >>> def make():
    ...     env = gym.make("CartPole-v1")
    ...     return gym.wrappers.TransformObservation(env, lambda o: {"state": o},
    ...                                              gym.spaces.Dict({"state": env.observation_space}))
    >>> venv = DummyVecEnv([make, make])
    >>> reward = RND(venv.observation_space, venv.action_space, feature_dim=8, batch_size=16,
    ...              learning_starts=16, train_freq=16, seed=0)
    >>> venv = RolloutIntrinsicReward(venv, reward)
    >>> model = PPO("MultiInputPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    >>> _ = model.learn(128, callback=ScoreRolloutCallback())  # two rollouts of 32 steps x 2 envs
    >>> reward.num_observed, venv.rollout_rewards.shape
    (128, (32, 2))
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from semi_reward.sb3.callbacks import find_intrinsic_wrapper
from semi_reward.sb3.vec_env import VecIntrinsicReward, transition_ends
from semi_reward.wrappers.common import copy_obs

__all__ = ["RolloutIntrinsicReward", "ScoreRolloutCallback"]


class RolloutIntrinsicReward(VecIntrinsicReward):
    """A :class:`~semi_reward.sb3.VecIntrinsicReward` that records a rollout's transitions and
    scores them all at its end (:meth:`score_rollout`, called by :class:`ScoreRolloutCallback`).

    While training (``train=True``) each step returns ``extrinsic_coef * r_ext`` and sets
    ``info["extrinsic_reward"]``; :meth:`score_rollout` then writes ``"intrinsic_reward"`` and
    ``"reward_components"`` into the same info dicts (:attr:`rollout_infos`). With
    ``train=False`` (evaluation, a checkpoint's replay) it scores every step as the parent does.
    Arguments as :class:`~semi_reward.sb3.VecIntrinsicReward`.
    """

    deferred = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._steps: list[tuple[dict, np.ndarray, dict, np.ndarray]] = []
        self._infos: list[list[dict]] = []
        #: the info dicts of the last scored rollout (``[step][env]``), filled in by :meth:`score_rollout`
        self.rollout_infos: list[list[dict]] = []
        #: ``(T, num_envs)`` normalized intrinsic rewards of the last scored rollout
        self.rollout_rewards = np.zeros((0, self.num_envs), dtype=np.float32)

    @property
    def pending(self) -> int:
        """Steps recorded and not scored yet."""
        return len(self._steps)

    def reset(self):
        self._steps.clear()
        self._infos = []
        return super().reset()

    def step_wait(self):
        if not self.mixer.train:
            return super().step_wait()
        obs, rewards, dones, infos = self.venv.step_wait()
        if self._last_obs is None:
            raise RuntimeError("RolloutIntrinsicReward.step() was called before reset(): the reward needs O_t. "
                               "Fix: call venv.reset() first (SB3 algorithms do).")
        next_obs = copy_obs(obs, "RolloutIntrinsicReward")
        self._steps.append((self._last_obs, self._actions, transition_ends(next_obs, dones, infos), self._starts))
        self._last_obs, self._starts = next_obs, np.asarray(dones, dtype=bool).copy()
        for i, info in enumerate(infos):
            info["extrinsic_reward"] = float(rewards[i])
        self._infos.append(list(infos))
        return obs, (self.mixer.extrinsic_coef * np.asarray(rewards, np.float64)).astype(np.float32), dones, infos

    def score_rollout(self) -> np.ndarray:
        """Score, observe (train) and normalize the recorded steps; returns ``(T, num_envs)``
        ``intrinsic_coef * r_int``, the amount to add to the rollout's rewards."""
        if not self._steps:
            raise RuntimeError("RolloutIntrinsicReward.score_rollout(): no steps recorded since the last rollout.")
        steps, self._steps = self._steps, []
        self.rollout_infos, self._infos = self._infos, []
        stack = lambda i: {k: np.stack([s[i][k] for s in steps]) for k in steps[0][i]}  # noqa: E731
        r_int, comps = self.mixer.rollout(stack(0), np.stack([s[1] for s in steps]), stack(2),
                                          starts=np.stack([s[3] for s in steps]))
        for t, infos in enumerate(self.rollout_infos):
            for i, info in enumerate(infos):
                info["intrinsic_reward"] = float(r_int[t, i])
                info["reward_components"] = {k: float(v[t, i]) for k, v in comps.items()}
        self.rollout_rewards = r_int
        return (self.mixer.intrinsic_coef * r_int).astype(np.float32)


class ScoreRolloutCallback(BaseCallback):
    """At each rollout's end: score it (:meth:`RolloutIntrinsicReward.score_rollout`), add the
    intrinsic rewards to the rollout buffer, and recompute returns and advantages.

    Put it first in the callback list (before ``RewardLoggerCallback`` and ``PolicySyncCallback``).

    Args:
        wrapper: the :class:`RolloutIntrinsicReward`; ``None`` finds it in the training env's chain.
        verbose: SB3 verbosity.
    """

    def __init__(self, wrapper: RolloutIntrinsicReward | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.wrapper = wrapper

    def _init_callback(self) -> None:
        if not isinstance(self.model, OnPolicyAlgorithm):
            raise TypeError(f"ScoreRolloutCallback is for on-policy algorithms (PPO, A2C); {type(self.model).__name__} "
                            "stores each reward as it comes: wrap the env in VecIntrinsicReward instead.")
        if self.wrapper is None:
            self.wrapper = find_intrinsic_wrapper(self.training_env)
        if not getattr(self.wrapper, "deferred", False):
            raise TypeError(f"ScoreRolloutCallback needs a RolloutIntrinsicReward in the env chain, found "
                            f"{type(self.wrapper).__name__} (which scores every step already).")

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        assert self.wrapper is not None
        added = self.wrapper.score_rollout()
        buffer = self.model.rollout_buffer  # type: ignore[union-attr]
        if added.shape != buffer.rewards.shape:
            raise RuntimeError(f"the rollout recorded {added.shape} steps x envs, the rollout buffer holds "
                               f"{buffer.rewards.shape}: the wrapper must be the algorithm's own env")
        buffer.rewards += added
        buffer.compute_returns_and_advantage(last_values=self.locals["values"], dones=self.locals["dones"])
