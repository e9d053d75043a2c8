"""``VecIntrinsicReward``: the intrinsic-reward wrapper for Stable-Baselines3 ``VecEnv``s.

SB3's ``VecEnv`` is its own API: ``step`` returns ``(obs, rewards, dones, infos)`` with one info
dict per env, and a done env is reset in the same step: the returned observation is already the
reset one and the true last observation is ``infos[i]["terminal_observation"]``. That final
observation is what gets scored and stored for the step that ended the episode, so no fake
transition ever reaches the reward.

Build the reward from the **wrapped venv's** observation space (``venv.observation_space``): if
SB3 has transposed image keys to channels-first (``VecTransposeImage``), the reward's encoders then
see the same CHW layout as the observations (the encoders accept both).

Example:
    >>> import gymnasium as gym
    >>> from stable_baselines3.common.vec_env import DummyVecEnv
    >>> from semi_reward import SEMI
    >>> def make():
    ...     env = gym.make("CartPole-v1", render_mode="rgb_array")
    ...     return gym.wrappers.AddRenderObservation(env, render_only=False)
    >>> venv = DummyVecEnv([make, make])
    >>> reward = SEMI(venv.observation_space, venv.action_space, feature_dim=16, batch_size=8,
    ...               learning_starts=8, train_freq=8, seed=0)
    >>> venv = VecIntrinsicReward(venv, reward)
    >>> obs = venv.reset()
    >>> obs, rewards, dones, infos = venv.step(np.array([0, 1]))
    >>> rewards.shape, sorted(infos[0]["reward_components"])
    ((2,), ['action', 'perceptual', 'total'])
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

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

__all__ = ["VecIntrinsicReward", "transition_ends"]


def transition_ends(next_obs: dict[str, np.ndarray], dones: np.ndarray, infos: list[dict]) -> dict[str, np.ndarray]:
    """The observations each env's transition of this step ended in: ``next_obs``, with a done env's
    row replaced by its ``infos[i]["terminal_observation"]`` (SB3 returns the reset one)."""
    done_idx = np.flatnonzero(dones)
    if not done_idx.size:
        return next_obs
    missing = [int(i) for i in done_idx if infos[i].get("terminal_observation") is None]
    if missing:
        raise RuntimeError(
            f"env(s) {missing} are done but their info has no 'terminal_observation', so the step "
            "that ended the episode cannot be scored. Fix: wrap an SB3 DummyVecEnv/SubprocVecEnv "
            "(they set it), or keep any VecEnvWrapper in between from dropping that key."
        )
    return with_rows_replaced(next_obs, ((i, infos[i]["terminal_observation"]) for i in done_idx))


class VecIntrinsicReward(MixerAPI, VecEnvWrapper):
    """SB3 ``VecEnvWrapper`` that scores, returns and trains an intrinsic reward online.

    Args:
        venv: the SB3 VecEnv (Dict observations).
        reward: an :class:`~semi_reward.base.IntrinsicReward` built for ``venv.observation_space``
            and ``venv.action_space``, or a spec string for ``semi_reward.make_reward``.
        intrinsic_coef, extrinsic_coef, normalize, gamma, train, clip: as in
            :class:`semi_reward.wrappers.IntrinsicRewardWrapper`.

    ``infos[i]`` gains ``"intrinsic_reward"``, ``"extrinsic_reward"`` and ``"reward_components"``
    (floats); ``metrics``, ``save(path)`` and ``load(path)`` as in the Gymnasium wrappers. The
    returned rewards are ``float32`` like SB3's.
    """

    def __init__(self, venv: VecEnv, reward: IntrinsicReward | str, *, intrinsic_coef: float = 1.0,
                 extrinsic_coef: float = 0.0, normalize: bool = True, gamma: float = 0.99,
                 train: bool = True, clip: float | None = None):
        check_mixing(intrinsic_coef, extrinsic_coef, clip)  # before anything is built
        super().__init__(venv)
        meta = None
        try:
            meta = venv.get_attr("metadata", indices=[0])[0]
        except Exception:  # noqa: BLE001 - metadata is optional
            meta = None
        self.reward = as_reward(reward, venv.observation_space, venv.action_space, meta)
        check_observation_space(self.reward, venv.observation_space)
        self.mixer = RewardMixer(self.reward, venv.num_envs, intrinsic_coef=intrinsic_coef,
                                 extrinsic_coef=extrinsic_coef, normalize=normalize, gamma=gamma,
                                 train=train, clip=clip)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._actions: np.ndarray | None = None
        # whether each env's O_t began its episode: after reset, and after a done step (SB3 resets then)
        self._starts = np.ones(venv.num_envs, dtype=bool)

    def reset(self):
        obs = self.venv.reset()
        self._last_obs = copy_obs(obs, "VecIntrinsicReward")
        self._starts = np.ones(self.num_envs, dtype=bool)
        return obs

    def resume_at(self, obs: dict[str, np.ndarray], starts: np.ndarray | None = None) -> None:
        """Continue from envs restored to a saved state: ``obs`` is their latest observation, the
        ``O_t`` of the next transitions (a checkpoint's resume sets it after ``reset``); ``starts``:
        which of them began an episode (default: none, the episodes go on)."""
        self._last_obs = copy_obs(obs, type(self).__name__)
        self._starts = np.zeros(self.num_envs, dtype=bool) if starts is None else np.asarray(starts, dtype=bool).copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        self._actions = np.array(actions, copy=True)
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        if self._last_obs is None:
            raise RuntimeError(
                "VecIntrinsicReward.step() was called before reset(): the reward needs O_t. "
                "Fix: call venv.reset() first (SB3 algorithms do)."
            )
        next_obs = copy_obs(obs, "VecIntrinsicReward")
        scored = transition_ends(next_obs, dones, infos)
        last, self._last_obs = self._last_obs, next_obs  # move on even if scoring raises
        starts, self._starts = self._starts, np.asarray(dones, dtype=bool).copy()
        r_int, comps = self.mixer(last, self._actions, scored, starts=starts)
        for i, info in enumerate(infos):
            info["intrinsic_reward"] = float(r_int[i])
            info["extrinsic_reward"] = float(rewards[i])
            info["reward_components"] = {k: float(v[i]) for k, v in comps.items()}
        return obs, self.mixer.mix(r_int, rewards).astype(np.float32), dones, infos
