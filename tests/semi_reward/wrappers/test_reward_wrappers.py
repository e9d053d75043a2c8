"""Wrappers: single env, vector env (NEXT_STEP / SAME_STEP / DISABLED autoreset), SB3 VecEnv, normalizer."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from _semi_reward_envs import Clock, GridAV
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from hypothesis import given
from hypothesis import strategies as st

from semi_reward import (
    SEMI,
    IntrinsicReward,
    IntrinsicRewardWrapper,
    RewardNormalizer,
    VectorIntrinsicRewardWrapper,
)


class Spy(IntrinsicReward):
    """Scores a transition by the clock of its next observation; records what it saw."""

    name = "spy"
    component_names = ("t",)

    def __init__(self, observation_space, action_space, scale=1.0, **kw):
        super().__init__(observation_space, action_space, **{"batch_size": 2, "learning_starts": 10**9, **kw})
        self.scale = scale
        self.scored: list[tuple[tuple, tuple]] = []
        self.observed: list[tuple[tuple, tuple]] = []
        with self.seeded():
            self.nets["w"] = torch.nn.Linear(1, 1)
        self.setup_optimizer()

    @staticmethod
    def _pairs(obs, next_obs):
        return [(tuple(o), tuple(n)) for o, n in zip(obs["state"].tolist(), next_obs["state"].tolist(), strict=True)]

    def _score(self, obs, actions, next_obs):
        self.scored += self._pairs(obs, next_obs)
        return {"t": self.scale * (next_obs["state"][:, 1] + 1.0)}

    def observe(self, obs, actions, next_obs):
        out = super().observe(obs, actions, next_obs)
        self.observed += self._pairs(obs, next_obs)
        return out

    def _loss(self, batch):
        return self.nets["w"].weight.sum() * 0.0, {}


def spy_for(env_space, action_space=None, **kw):
    return Spy(env_space, spaces.Discrete(2) if action_space is None else action_space, **kw)


def assert_real_transitions(pairs):
    for (ep0, t0), (ep1, t1) in pairs:
        assert ep1 == ep0 and t1 == t0 + 1, ((ep0, t0), (ep1, t1))


# ------------------------------------------------------------------ normalizer
@given(gamma=st.floats(0.0, 0.99), rewards=st.lists(st.lists(st.floats(0.0, 10.0), min_size=2, max_size=2),
                                                    min_size=1, max_size=40), statistic=st.sampled_from(["rms", "std"]))
def test_normalizer_forward_filter_by_hand(gamma, rewards, statistic):
    r = np.array(rewards)
    norm = RewardNormalizer(2, gamma, statistic=statistic, restart_ratio=None)
    returns, seen, corrected = np.zeros(2), [], []
    for t, row in enumerate(r, start=1):
        out = norm(row)
        returns = gamma * returns + row  # forward in time, never reset
        seen += list(returns)
        corrected += list(returns / (1 - gamma**t))
        if statistic == "rms":
            scale = (1 - gamma) * np.sqrt(np.mean(np.square(corrected)))
        else:
            scale = np.std(seen) if len(seen) >= 64 else max(np.std(seen), abs(np.mean(seen)))
        np.testing.assert_allclose(out, row / max(scale, 1e-8), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(norm.returns, returns)


@given(level=st.floats(0.01, 100.0))
def test_normalizer_keeps_a_constant_reward_constant(level):
    """A stalled reward (constant raw value) must not turn into a growing normalized one."""
    rms, std = RewardNormalizer(4, 0.99), RewardNormalizer(4, 0.99, statistic="std")
    r = np.full(4, level)
    outs = {"rms": [], "std": []}
    for _ in range(3000):
        outs["rms"].append(float(rms(r).mean()))
        outs["std"].append(float(std(r).mean()))
    np.testing.assert_allclose(outs["rms"], 1.0, rtol=1e-6)
    assert np.mean(outs["std"][-100:]) > 1.3 * np.mean(outs["std"][1000:1100])  # RND's std drifts upward


@given(quiet=st.floats(0.0, 1e-4), steps=st.integers(1, 300), loud=st.floats(0.1, 100.0),
       num_envs=st.integers(1, 8), statistic=st.sampled_from(["rms", "std"]))
def test_normalizer_starts_calm_after_a_quiet_start(quiet, steps, loud, num_envs, statistic):
    """A reward near zero for its first steps, then a real one: no burst (was 391x on Paddle)."""
    norm = RewardNormalizer(num_envs, 0.99, statistic=statistic)
    for _ in range(steps):
        norm(np.full(num_envs, quiet))
    first = np.zeros(num_envs)
    first[0] = loud
    assert norm(first).max() <= max(norm.restart_ratio, np.sqrt(num_envs)) + 1e-4


def test_normalizer_without_the_calm_start_bursts_at_the_first_real_reward():
    """The harm the restart prevents: 37 silent steps of 4 envs, then SEMI's first sound on Paddle (13.6)."""
    first = np.array([13.6, 0.0, 0.0, 0.0])
    unchecked, calm = RewardNormalizer(4, 0.99, restart_ratio=None), RewardNormalizer(4, 0.99)
    for _ in range(37):
        unchecked(np.full(4, 1e-6))
        calm(np.full(4, 1e-6))
    assert unchecked(first).max() > 100 and calm(first).max() <= 2.0


def test_normalizer_settled_statistic_keeps_rare_events():
    """After ``settle`` updates a reward far above the statistic is a rare event, not a restart."""
    norm = RewardNormalizer(1, 0.99, settle=100)
    for _ in range(200):
        norm(np.array([1.0]))
    assert norm(np.array([50.0]))[0] > 40
    state = norm.state_dict()
    again = RewardNormalizer(1, 0.99, settle=100)
    again.load_state_dict(state)
    assert again.updates == norm.updates and again(np.array([50.0]))[0] > 30
    with pytest.raises(ValueError, match="restart_ratio"):
        RewardNormalizer(1, restart_ratio=0.5)


def test_readme_example_normalized_reward_has_no_early_spike():
    """The README's loop (SEMI(PA) at its defaults, clip=None) on Paddle: the first sound events get a
    normalized reward within the calm start's bound and within 5x the largest reward of steps
    300-600 (before the calm start: 391 at step 37 against about 1 later). Not against the median:
    at temperature 0.05 SEMI's reward is skewed (steps 300-600: median 0.10, 90th percentile 0.16,
    maximum 0.56; the first event at step 38 gets 2.31)."""
    import semi_envs  # noqa: F401  (the test's env, not the library's: semi_reward never imports it)
    from semi_reward import SEMI, VectorIntrinsicRewardWrapper

    envs = gym.make_vec("SEMI/Paddle-AV-v0", num_envs=4)
    envs = VectorIntrinsicRewardWrapper(envs, SEMI(envs.single_observation_space, envs.single_action_space,
                                                    metadata=envs.metadata, seed=0))
    envs.reset(seed=0)
    envs.action_space.seed(0)
    out = np.array([envs.step(envs.action_space.sample())[1] for _ in range(600)])
    envs.close()
    assert out.max() <= 10.0 and out.max() <= 5 * out[300:600].max(), (out.max(), out[300:600].max())


def test_normalizer_mask_and_frozen():
    norm = RewardNormalizer(2, 0.9, clip=3.0, warmup=0)
    norm(np.array([1.0, 5.0]))
    norm(np.array([2.0, 1.0]))
    state = norm.state_dict()
    out = norm(np.array([100.0, 70.0]), mask=np.array([False, True]), update=False)
    assert out[0] == 0.0 and out[1] == pytest.approx(3.0)  # clipped
    assert norm.state_dict()["rms"] == state["rms"]
    with pytest.raises(ValueError, match="gamma"):
        RewardNormalizer(1, 1.0)


# ------------------------------------------------------------------ single env
def make_cartpole():
    return gym.wrappers.AddRenderObservation(gym.make("CartPole-v1", render_mode="rgb_array"), render_only=False)


def test_single_wrapper_end_to_end(tmp_path):
    base = make_cartpole()
    semi = SEMI(base.observation_space, base.action_space, feature_dim=16, batch_size=8, learning_starts=8,
                train_freq=8, seed=0)
    env = IntrinsicRewardWrapper(base, semi, extrinsic_coef=1.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    trained = False
    for _ in range(12):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert r == pytest.approx(info["intrinsic_reward"] + info["extrinsic_reward"])
        assert info["extrinsic_reward"] == 1.0 and set(info["reward_components"]) == {"perceptual", "action", "total"}
        trained |= "reward_metrics" in info
        if term or trunc:
            env.reset()
    assert trained and env.metrics["semi/updates"] >= 1 and "normalizer/semi_scale" in env.metrics
    path = tmp_path / "w.pt"
    env.save(path)
    env.train = False
    n_obs = semi.num_observed
    scale = env.metrics["normalizer/semi_scale"]
    env.reset(seed=1)
    first = env.step(0)[4]["intrinsic_reward"]
    assert semi.num_observed == n_obs and env.metrics["normalizer/semi_scale"] == scale
    # a fresh wrapper loaded from the file gives the same reward for the same transition
    other = IntrinsicRewardWrapper(make_cartpole(), SEMI(base.observation_space, base.action_space, feature_dim=16,
                                                         batch_size=8, learning_starts=8, train_freq=8, seed=5),
                                   train=False)
    other.load(path)
    other.reset(seed=1)
    assert other.step(0)[4]["intrinsic_reward"] == pytest.approx(first, rel=1e-5)


def test_single_wrapper_errors():
    with pytest.raises(TypeError, match="Dict"):
        IntrinsicRewardWrapper(gym.make("CartPole-v1"), "semi")
    base = make_cartpole()
    env = IntrinsicRewardWrapper(base, spy_for(spaces.Dict({
        "state": base.observation_space["state"], "pixels": base.observation_space["pixels"]})))
    clock = Clock(length=1)
    with pytest.raises(ValueError, match="built for observation key"):
        IntrinsicRewardWrapper(clock, spy_for(base.observation_space))
    with pytest.raises(TypeError, match="IntrinsicReward"):
        IntrinsicRewardWrapper(clock, object())
    w = IntrinsicRewardWrapper(clock, spy_for(clock.observation_space), normalize=False)
    w.reset(seed=0)
    _, r, _, trunc, info = w.step(0)
    assert trunc and r == info["reward_components"]["t"] == 2.0  # t=1 -> 1 + 1
    with pytest.raises(RuntimeError, match="reset"):
        w.step(0)  # the episode ended: reset first
    env.close()


# ------------------------------------------------------------------ vector env
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_autoreset_never_scores_fake_transition(mode):
    envs = gym.vector.SyncVectorEnv([lambda: Clock(3), lambda: Clock(4)], autoreset_mode=mode)
    spy = spy_for(envs.single_observation_space)
    w = VectorIntrinsicRewardWrapper(envs, spy, normalize=False)
    w.reset(seed=0)
    real_steps = 0
    prev_done = np.zeros(2, bool)
    for _ in range(13):
        obs, r, term, trunc, infos = w.step(np.zeros(2, int))
        fake = prev_done if mode == AutoresetMode.NEXT_STEP else np.zeros(2, bool)
        np.testing.assert_array_equal(infos["_intrinsic_reward"], ~fake)
        assert np.all(r[fake] == 0.0) and np.all(r[~fake] > 0.0)
        if mode == AutoresetMode.SAME_STEP:
            done = term | trunc
            # the final step of an episode is scored on its true final observation (t = length)
            np.testing.assert_array_equal(infos["reward_components"]["t"][done], np.array([3, 4])[done] + 1)
        real_steps += int((~fake).sum())
        prev_done = term | trunc
    assert len(spy.scored) == len(spy.observed) == real_steps
    assert_real_transitions(spy.scored)
    assert_real_transitions(spy.observed)
    # both episode ends were seen and scored
    assert {t for (_, t) in [n for _, n in spy.scored]} == {1.0, 2.0, 3.0, 4.0}


def test_vector_disabled_autoreset_with_reset_mask():
    envs = gym.vector.SyncVectorEnv([lambda: Clock(2), lambda: Clock(5)], autoreset_mode=AutoresetMode.DISABLED)
    spy = spy_for(envs.single_observation_space)
    w = VectorIntrinsicRewardWrapper(envs, spy, normalize=False)
    w.reset(seed=0)
    for _ in range(6):
        _, _, term, trunc, _ = w.step(np.zeros(2, int))
        done = term | trunc
        if done.any():
            w.reset(options={"reset_mask": done})
    assert len(spy.scored) == 12
    assert_real_transitions(spy.scored)


def test_vector_wrapper_semi_three_modalities_and_errors():
    envs = gym.vector.SyncVectorEnv([GridAV, GridAV, GridAV])
    semi = SEMI(envs.single_observation_space, envs.single_action_space, metadata=envs.metadata, feature_dim=16,
                batch_size=16, learning_starts=16, train_freq=16, seed=0)
    w = VectorIntrinsicRewardWrapper(envs, semi)
    with pytest.raises(RuntimeError, match="reset"):
        w.step(np.zeros(3, int))
    w.reset(seed=0)
    for _ in range(8):
        obs, r, term, trunc, infos = w.step(w.action_space.sample())
        assert r.shape == (3,) and np.all(np.isfinite(r))
        assert set(infos["reward_components"]) == {"perceptual", "action", "total"}
    assert semi.num_observed == 24 and semi.num_updates >= 1


class Pair(IntrinsicReward):
    """Two weighted parts, to check per-term normalization and prefixed components."""

    name = "pair"
    component_names = ()

    def __init__(self, a, b):
        self.parts = [(a, 1.0), (b, 0.5)]
        self.observation_space, self.modality_keys = a.observation_space, a.modality_keys

    def terms(self):
        return [(f"{r.name}{i}", w, r) for i, (r, w) in enumerate(self.parts)]

    def observe(self, obs, actions, next_obs):
        for r, _ in self.parts:
            r.observe(obs, actions, next_obs)

    @property
    def metrics(self):
        return {}

    def _score(self, *a):  # pragma: no cover - the wrapper scores the terms
        raise NotImplementedError

    def _loss(self, batch):  # pragma: no cover
        raise NotImplementedError


def test_multi_term_components_prefixed_and_weighted():
    space = Clock().observation_space
    pair = Pair(spy_for(space), spy_for(space, scale=10.0))
    w = IntrinsicRewardWrapper(Clock(5), pair, normalize=False)
    w.reset(seed=0)
    _, r, _, _, info = w.step(0)
    comps = info["reward_components"]
    assert set(comps) == {"spy0/t", "spy0/total", "spy1/t", "spy1/total"}
    assert r == pytest.approx(comps["spy0/total"] + 0.5 * comps["spy1/total"]) and comps["spy1/t"] == 20.0
    normed = IntrinsicRewardWrapper(Clock(50), Pair(spy_for(space), spy_for(space, scale=10.0)))
    normed.reset(seed=0)
    for _ in range(20):
        _, r, _, _, info = normed.step(0)
    # each term divided by its own running std: the 10x scale cancels
    assert r == pytest.approx(1.5 * info["reward_components"]["spy0/total"] / normed.mixer.normalizers["spy0"].scale,
                              rel=1e-4)


# ------------------------------------------------------------------ SB3
def test_sb3_vec_wrapper_uses_terminal_observation(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from semi_reward.sb3 import VecIntrinsicReward

    venv = DummyVecEnv([lambda: Clock(3), lambda: Clock(4)])
    spy = spy_for(venv.observation_space)
    w = VecIntrinsicReward(venv, spy, normalize=False, extrinsic_coef=1.0)
    w.reset()
    for _ in range(10):
        obs, rew, dones, infos = w.step(np.zeros(2, int))
        for i in range(2):
            assert rew[i] == pytest.approx(infos[i]["intrinsic_reward"] + infos[i]["extrinsic_reward"])
            if dones[i]:
                assert infos[i]["reward_components"]["t"] == (3, 4)[i] + 1
    assert len(spy.scored) == 20
    assert_real_transitions(spy.scored)
    assert w.metrics["spy/observed"] == 20
    w.save(tmp_path / "r.pt")
    w.load(tmp_path / "r.pt")


class Glitch(Clock):
    """Emits one NaN observation at a given global step."""

    def __init__(self, at: int):
        super().__init__(length=100)
        self.at, self.count = at, 0

    def _obs(self):
        obs = super()._obs()
        self.count += 1
        if self.count == self.at:
            obs["state"][1] = np.nan
        return obs


def test_wrapper_nan_observation_raises_and_moves_on():
    env = Glitch(at=3)  # reset is obs 1; the second step emits NaN
    spy = spy_for(env.observation_space)
    w = IntrinsicRewardWrapper(env, spy, normalize=False)
    w.reset(seed=0)
    w.step(0)
    n = len(spy.observed)
    with pytest.raises(ValueError, match="NaN"):
        w.step(0)
    assert len(spy.observed) == n  # nothing stored
    with pytest.raises(ValueError, match="NaN"):
        w.step(0)  # the NaN observation is now O_t: this transition cannot be scored either
    w.step(0)  # clean again: a real transition between the two observations after the glitch
    assert len(spy.observed) == n + 1
    assert all(np.isfinite(o[1]) and np.isfinite(x[1]) for o, x in spy.observed)
    assert_real_transitions(spy.observed)


@pytest.mark.parametrize("spec", ["semi-pa", "rnd", "icm", "disagreement", "she", "noisy-agents", "e3b", "ride", "ngu"])
def test_frame_stacked_observations_below_the_wrapper(spec):
    """gymnasium's FrameStackObservation gives (K, H, W, C) images and (K, L) audio: both train."""
    import semi_envs  # noqa: F401
    from semi_reward import make_reward

    env = gym.wrappers.FrameStackObservation(gym.make("SEMI/MazeChase-AV-v0"), 3)
    reward = make_reward(spec, env.observation_space, env.action_space, metadata=env.metadata, batch_size=16,
                         learning_starts=16, train_freq=16, seed=0)
    wrapped = IntrinsicRewardWrapper(env, reward)
    obs, _ = wrapped.reset(seed=0)
    assert obs["image"].shape == (3, 64, 64, 3)
    rewards = [wrapped.step(wrapped.action_space.sample())[1] for _ in range(40)]
    assert np.isfinite(rewards).all() and reward.num_updates >= 2


def test_stacked_frames_are_channels_of_one_image():
    from semi_reward.nets.encoders import ConvEncoder

    stacked = ConvEncoder(spaces.Box(0, 255, (2, 16, 16, 3), np.uint8), 8)
    flat = ConvEncoder(spaces.Box(0, 255, (16, 16, 6), np.uint8), 8)
    flat.load_state_dict(stacked.state_dict())
    x = torch.randint(0, 256, (5, 2, 16, 16, 3), dtype=torch.uint8)
    joined = torch.cat([x[:, 0], x[:, 1]], dim=-1)  # frame 0's channels, then frame 1's
    torch.testing.assert_close(stacked(x), flat(joined))
