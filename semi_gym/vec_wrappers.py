"""Two small SB3 ``VecEnvWrapper``s of ``semi-explore``: action recording and reward scaling."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

__all__ = ["ActionRecorder", "ScaledReward"]


class ActionRecorder(VecEnvWrapper):
    """Passes everything through and keeps every action batch and the latest observation.

    The recorded actions let :mod:`semi_gym.checkpoint` rebuild the envs' state by replay.
    """

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.actions: list[np.ndarray] = []
        self.last_obs: Any = None

    def reset(self) -> Any:
        self.last_obs = self.venv.reset()
        return self.last_obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions.append(np.array(actions, copy=True))
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.last_obs = obs
        return obs, rewards, dones, infos


class ScaledReward(VecEnvWrapper):
    """The env's rewards times ``coef`` (``--reward none``; ``coef=0``: PPO gets no reward at all)."""

    def __init__(self, venv: VecEnv, coef: float) -> None:
        super().__init__(venv)
        self.coef = float(coef)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, (self.coef * np.asarray(rewards)).astype(np.float32), dones, infos
