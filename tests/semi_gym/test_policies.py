"""BoundedMeanPolicy: the Gaussian's mean stays inside the bounds, and PPO can bring it back from a wall."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3 import PPO
from stable_baselines3.common.policies import MultiInputActorCriticPolicy

from semi_gym.policies import BoundedMeanPolicy

ZERO = {"x": np.zeros(1, np.float32)}


class Bandit(gym.Env):
    """One-step episodes; the reward is highest at action -0.5 (of a [-1, 1] Box)."""

    observation_space = spaces.Dict({"x": spaces.Box(-1, 1, (1,), np.float32)})

    def __init__(self, action_space: spaces.Space | None = None) -> None:
        self.action_space = action_space or spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return dict(ZERO), {}

    def step(self, action):
        a = float(np.clip(np.asarray(action, np.float64).reshape(-1)[0], -1, 1))
        return dict(ZERO), -((a + 0.5) ** 2), True, False, {}


def _ppo(policy, env=None, **kw):
    torch.manual_seed(0)
    return PPO(policy, env or Bandit(), n_steps=256, batch_size=64, n_epochs=4, learning_rate=1e-3, ent_coef=0.0,
               normalize_advantage=False, seed=0, policy_kwargs={"log_std_init": float(np.log(1 / np.sqrt(3)))}, **kw)


def _mean(model) -> np.ndarray:
    obs = model.policy.obs_to_tensor(dict(ZERO))[0]
    with torch.no_grad():
        return model.policy.get_distribution(obs).distribution.mean.numpy()[0]


def test_ppo_brings_a_bounded_mean_back_from_the_wall_and_not_an_unbounded_one():
    """Both start with the mean at the upper bound (pre-activation 3), the best action is -0.5."""
    finals = {}
    for name, policy in (("bounded", BoundedMeanPolicy), ("plain", "MultiInputPolicy")):
        model = _ppo(policy)
        with torch.no_grad():
            model.policy.action_net.bias.fill_(3.0)
        model.learn(2048)
        finals[name] = float(model.predict(dict(ZERO), deterministic=True)[0][0])
    # unbounded: every sample clips to 1, the advantages carry nothing, the mean stays past the bound
    assert finals["plain"] == 1.0
    # bounded: half the samples fall inside, they score better, and the mean walks back
    assert finals["bounded"] < 0.25


@settings(max_examples=20, deadline=None)
@given(low=st.floats(-5, 0.5), width=st.floats(0.1, 10), bias=st.floats(-1e3, 1e3))
def test_the_mean_is_inside_any_finite_box(low, width, bias):
    box = spaces.Box(np.float32(low), np.float32(low + width), (2,), np.float32)
    model = _ppo(BoundedMeanPolicy, Bandit(box))
    with torch.no_grad():
        model.policy.action_net.bias.fill_(bias)
    mean = _mean(model)
    assert np.all(mean >= box.low - 1e-5) and np.all(mean <= box.high + 1e-5)


def test_near_zero_it_is_the_plain_gaussian_and_it_saves_and_loads(tmp_path):
    bounded, plain = _ppo(BoundedMeanPolicy), _ppo("MultiInputPolicy")
    plain.policy.load_state_dict(bounded.policy.state_dict())  # same parameter names: tanh adds none
    # PPO starts the mean near 0 (orthogonal init, gain 0.01), where tanh is the identity
    np.testing.assert_allclose(_mean(bounded), _mean(plain), atol=1e-4)
    with torch.no_grad():
        bounded.policy.action_net.bias.fill_(10.0)
    bounded.save(tmp_path / "agent.zip")
    loaded = PPO.load(tmp_path / "agent.zip", device="cpu")
    assert isinstance(loaded.policy, BoundedMeanPolicy)
    np.testing.assert_allclose(_mean(loaded), _mean(bounded))
    assert _mean(loaded)[0] == pytest.approx(1.0)


def test_a_discrete_or_unbounded_space_acts_as_the_parent():
    # SB3's algorithms refuse infinite bounds; the policy class alone may still meet them
    for space in (spaces.Discrete(3), spaces.Box(-np.inf, np.inf, (1,), np.float32)):
        pair = [cls(Bandit.observation_space, space, lambda _: 1e-3) for cls in (BoundedMeanPolicy, MultiInputActorCriticPolicy)]
        pair[1].load_state_dict(pair[0].state_dict())
        obs = pair[0].obs_to_tensor(dict(ZERO))[0]
        with torch.no_grad():
            for p in pair:
                p.action_net.bias.fill_(5.0)
            a, b = (p.get_distribution(obs).distribution for p in pair)
        if isinstance(space, spaces.Discrete):
            torch.testing.assert_close(a.probs, b.probs)
        else:
            torch.testing.assert_close(a.mean, b.mean)
            assert float(a.mean.min()) > 4.0  # not squashed: there is no bound to keep it in
