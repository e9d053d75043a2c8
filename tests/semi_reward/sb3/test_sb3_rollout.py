"""Scoring a whole rollout at once (RolloutIntrinsicReward + ScoreRolloutCallback) against the
per-step VecIntrinsicReward: the same rewards in PPO's rollout buffer, the same returns and
advantages, the same reward training; and the errors for a wrong setup."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from _semi_reward_envs import GridAV  # noqa: E402
from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

from semi_reward import make_reward  # noqa: E402
from semi_reward.sb3 import (  # noqa: E402
    PolicySyncCallback,
    RewardLoggerCallback,
    RolloutIntrinsicReward,
    ScoreRolloutCallback,
    VecIntrinsicReward,
    multimodal_policy_kwargs,
)

MODALITIES = {"image": "image", "audio": "audio", "state": "vector"}
SMALL = {"feature_dim": 16, "batch_size": 32, "learning_starts": 32, "train_freq": 32, "seed": 0}


class Keep(BaseCallback):
    """Copies of the rollout buffer's rewards, returns and advantages at every rollout's end."""

    def __init__(self) -> None:
        super().__init__()
        self.rollouts: list[dict[str, np.ndarray]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        b = self.model.rollout_buffer
        self.rollouts.append({k: getattr(b, k).copy() for k in ("rewards", "returns", "advantages")})


def _run(spec: str, deferred: bool, iterations: int = 3, extrinsic_coef: float = 0.5, **reward_kw):
    # 10-step episodes over 64-step rollouts: timeouts inside every rollout (SB3 bootstraps them)
    venv = VecMonitor(DummyVecEnv([lambda: GridAV(episode_length=10)] * 2))
    venv.seed(0)
    reward = make_reward(spec, venv.observation_space, venv.action_space, modalities=MODALITIES,
                         **{**SMALL, **reward_kw})
    cls = RolloutIntrinsicReward if deferred else VecIntrinsicReward
    wrapped = cls(venv, reward, extrinsic_coef=extrinsic_coef)
    model = PPO("MultiInputPolicy", wrapped, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=multimodal_policy_kwargs(MODALITIES, feature_dim=16, net_arch=[32]))
    keep, logger = Keep(), RewardLoggerCallback()
    callbacks = ([ScoreRolloutCallback()] if deferred else []) + [logger, keep]
    if "semi-pa" in spec:
        callbacks.insert(1 if deferred else 0, PolicySyncCallback(sync_every=128))
    model.learn(64 * iterations, callback=callbacks)
    return keep.rollouts, reward, logger


@pytest.mark.parametrize("spec", ["rnd", "icm", "disagreement", "rnd+icm", "semi-p", "semi-pa", "she", "semi-pa+she", "noisy-agents",
                                  "e3b", "re3", "ride", "ngu", "pseudo-counts", "pseudo-counts-episodic", "semi-pa+e3b"])
def test_the_rollout_buffer_gets_the_per_step_rewards_returns_and_advantages(spec):
    """semi-pa: the agent's policy as pi_r, copied every 128 steps (every second rollout of 64)."""
    step, step_reward, step_log = _run(spec, deferred=False)
    roll, roll_reward, roll_log = _run(spec, deferred=True)
    assert len(step) == len(roll) == 3
    for a, b in zip(step, roll, strict=True):
        for key in a:
            np.testing.assert_allclose(b[key], a[key], rtol=1e-4, atol=1e-5, err_msg=key)
    # trained alike: the same number of gradient steps on the same data, the same model
    assert roll_reward.num_updates == step_reward.num_updates
    assert step_reward.num_updates > 0 or spec in ("re3", "pseudo-counts", "pseudo-counts-episodic")  # these never train
    for k, v in step_log.last_values.items():
        assert roll_log.last_values[k] == pytest.approx(v, rel=1e-3, abs=1e-5), k


def test_callbacks_in_the_wrong_order_or_a_wrong_setup_are_refused():
    venv = DummyVecEnv([lambda: GridAV(episode_length=10)])
    reward = make_reward("rnd", venv.observation_space, venv.action_space, modalities=MODALITIES, **SMALL)
    model = PPO("MultiInputPolicy", RolloutIntrinsicReward(venv, reward), n_steps=32, batch_size=32, n_epochs=1,
                seed=0, device="cpu", policy_kwargs=multimodal_policy_kwargs(MODALITIES, feature_dim=16))
    with pytest.raises(RuntimeError, match="put semi_reward.sb3.ScoreRolloutCallback before"):
        model.learn(32, callback=[RewardLoggerCallback(), ScoreRolloutCallback()])
    per_step = PPO("MultiInputPolicy", VecIntrinsicReward(DummyVecEnv([lambda: GridAV()]), "rnd"), n_steps=32,
                   batch_size=32, n_epochs=1, device="cpu", policy_kwargs=multimodal_policy_kwargs(MODALITIES, feature_dim=16))
    with pytest.raises(TypeError, match="needs a RolloutIntrinsicReward"):
        per_step.learn(32, callback=ScoreRolloutCallback())


def test_an_off_policy_algorithm_is_refused():
    from gymnasium import spaces

    class Continuous(GridAV):
        def __init__(self):
            super().__init__(episode_length=10)
            self.action_space = spaces.Box(-1, 1, (1,), np.float32)

        def step(self, action):
            return super().step(int(np.clip((float(action[0]) + 1) * 2.5, 0, 4)))

    venv = RolloutIntrinsicReward(DummyVecEnv([Continuous]), "rnd")
    sac = SAC("MultiInputPolicy", venv, learning_starts=0, buffer_size=64, device="cpu",
              policy_kwargs=multimodal_policy_kwargs(MODALITIES, feature_dim=16, algorithm="sac"))
    with pytest.raises(TypeError, match="on-policy algorithms"):
        sac.learn(4, callback=ScoreRolloutCallback())


def test_evaluation_scores_step_by_step_and_trains_nothing():
    venv = RolloutIntrinsicReward(DummyVecEnv([lambda: GridAV(episode_length=10)] * 2), "rnd")
    venv.train = False
    venv.reset()
    _, rewards, _, infos = venv.step(np.array([1, 2]))
    assert venv.pending == 0 and "intrinsic_reward" in infos[0] and venv.reward.num_observed == 0
    assert rewards.dtype == np.float32
