"""``VectorIntrinsicRewardWrapper``: batched scoring and online training over a Gymnasium ``VectorEnv``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from semi_reward.base import IntrinsicReward
from semi_reward.wrappers.common import (
    MixerAPI,
    RewardMixer,
    as_reward,
    check_mixing,
    check_observation_space,
    copy_obs,
    with_rows_replaced,
)

__all__ = ["VectorIntrinsicRewardWrapper"]


class VectorIntrinsicRewardWrapper(MixerAPI, VectorWrapper):
    """Intrinsic reward for all sub-envs of a ``VectorEnv``, scored and trained in one batch per step.

    Autoreset modes (``envs.metadata["autoreset_mode"]``, ``NEXT_STEP`` when absent, as in
    Gymnasium's own wrappers):

    * ``NEXT_STEP`` (Gymnasium's default): the step after an env's episode ended returns its reset
      observation, reward 0, and ignores the action. That is not a transition: it is **masked**
      (not scored, stored, trained on, nor counted by the normalizer; intrinsic reward 0). The
      step that ended the episode is scored normally on its true final observation.
    * ``SAME_STEP``: a done env's returned observation is already the reset one; its true final
      observation ``infos["final_obs"][i]`` is scored and stored instead.
    * ``DISABLED``: every step is a real transition; after ``reset(options={"reset_mask": m})`` the
      stored ``O_t`` of the masked envs is replaced.

    An episodic reward (:mod:`semi_reward.episodes`) is told where each env's episode begins: at
    ``reset``, at the row after the fake step (``NEXT_STEP``), at the row after a done one
    (``SAME_STEP``), at a masked reset (``DISABLED``).

    ``infos`` gains per-env arrays ``"intrinsic_reward"``, ``"extrinsic_reward"`` and
    ``"reward_components"`` (dict of arrays), with Gymnasium-style masks ``"_intrinsic_reward"``
    etc. (True where the row was a real, scored transition). On steps where the reward trained,
    ``infos["reward_metrics"]`` is ``{metric: (num_envs,) array}`` (the round's value repeated in
    every row, mask ``"_reward_metrics"`` all True; ``wrapper.metrics`` holds the same values as
    floats), so every info value is a per-env array and Gymnasium's ``DictInfoToList`` and
    ``RecordEpisodeStatistics`` work on top. See :class:`semi_reward.wrappers.IntrinsicRewardWrapper`
    for the arguments.

    Example:
        >>> import gymnasium as gym
        >>> from semi_reward import SEMI
        >>> def make():
        ...     env = gym.make("CartPole-v1", render_mode="rgb_array")
        ...     return gym.wrappers.AddRenderObservation(env, render_only=False)
        >>> envs = gym.vector.SyncVectorEnv([make, make])
        >>> reward = SEMI(envs.single_observation_space, envs.single_action_space, feature_dim=16,
        ...               batch_size=8, learning_starts=8, train_freq=8, seed=0)
        >>> envs = VectorIntrinsicRewardWrapper(envs, reward)
        >>> obs, infos = envs.reset(seed=0)
        >>> obs, r, term, trunc, infos = envs.step(envs.action_space.sample())
        >>> r.shape, infos["reward_components"]["perceptual"].shape
        ((2,), (2,))
    """

    def __init__(self, env: VectorEnv, reward: IntrinsicReward | str, *, intrinsic_coef: float = 1.0,
                 extrinsic_coef: float = 0.0, normalize: bool = True, gamma: float = 0.99,
                 train: bool = True, clip: float | None = None):
        check_mixing(intrinsic_coef, extrinsic_coef, clip)  # before anything is built
        super().__init__(env)
        self.reward = as_reward(reward, env.single_observation_space, env.single_action_space, env.metadata)
        check_observation_space(self.reward, env.single_observation_space)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.autoreset_mode = AutoresetMode(mode) if not isinstance(mode, AutoresetMode) else mode
        self.mixer = RewardMixer(self.reward, env.num_envs, intrinsic_coef=intrinsic_coef,
                                 extrinsic_coef=extrinsic_coef, normalize=normalize, gamma=gamma,
                                 train=train, clip=clip)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._prev_done = np.zeros(env.num_envs, dtype=bool)
        self._starts = np.ones(env.num_envs, dtype=bool)  # whether each env's O_t began its episode

    def reset(self, *, seed=None, options: dict[str, Any] | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        new = copy_obs(obs, "VectorIntrinsicRewardWrapper")
        mask = None if options is None else options.get("reset_mask")
        if mask is not None and self._last_obs is not None:
            mask = np.asarray(mask, dtype=bool)
            for k in self._last_obs:
                self._last_obs[k][mask] = new[k][mask]
            self._prev_done[mask] = False
            self._starts[mask] = True
        else:
            self._last_obs = new
            self._prev_done[:] = False
            self._starts[:] = True
        return obs, infos

    def step(self, actions):
        self._check_open()
        if self._last_obs is None:
            raise RuntimeError(
                "VectorIntrinsicRewardWrapper.step() was called before reset(): the reward needs O_t. "
                "Fix: call envs.reset() first."
            )
        obs, r_ext, terminated, truncated, infos = self.env.step(actions)
        done = np.logical_or(terminated, truncated)
        next_obs = copy_obs(obs, "VectorIntrinsicRewardWrapper")
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            valid = ~self._prev_done  # the step after a done one is the fake reset transition
        else:
            valid = np.ones(self.num_envs, dtype=bool)
        next_obs_scored = next_obs
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final = infos.get("final_obs")
            if final is None:
                raise RuntimeError(
                    "SAME_STEP autoreset but infos has no 'final_obs', so the step that ended an episode "
                    "cannot be scored. Fix: wrap the VectorEnv directly (Gymnasium's SAME_STEP mode fills "
                    "infos['final_obs']), or keep any wrapper in between from dropping that key."
                )
            next_obs_scored = with_rows_replaced(next_obs, ((i, final[i]) for i in np.flatnonzero(done)))
        last, starts = self._last_obs, self._starts
        self._last_obs, self._prev_done = next_obs, done.copy()  # move on even if scoring raises
        # the next O_t begins an episode after the fake step (NEXT_STEP) or a done one (SAME_STEP)
        self._starts = done.copy() if self.autoreset_mode == AutoresetMode.SAME_STEP else ~valid
        r_int, comps = self.mixer(last, actions, next_obs_scored, valid, starts)
        infos = dict(infos)
        infos["intrinsic_reward"], infos["_intrinsic_reward"] = r_int, valid.copy()
        infos["extrinsic_reward"], infos["_extrinsic_reward"] = np.asarray(r_ext, dtype=np.float32), valid.copy()
        infos["reward_components"] = comps
        infos["_reward_components"] = valid.copy()
        if self.mixer.last_metrics is not None:  # one training round for all envs: the same values in every row
            infos["reward_metrics"] = {k: np.full(self.num_envs, v, dtype=np.float64)
                                       for k, v in self.mixer.last_metrics.items()}
            infos["_reward_metrics"] = np.ones(self.num_envs, dtype=bool)
        reward = self.mixer.mix(r_int, r_ext).astype(np.float64)
        return obs, reward, terminated, truncated, infos
