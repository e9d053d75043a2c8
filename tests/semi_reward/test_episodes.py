"""Episodes in the reward contract: every wrapper tells an episodic reward where each env's episode begins.

A recording episodic reward notes, for every scored row, its stream and whether the wrapper
flagged it as an episode start; each test derives the true first transitions of every episode
from the env itself (its own step counter in the observation) and asks for exactly those. A
boundary one step early or late fails.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from hypothesis import given, settings
from hypothesis import strategies as st

from semi_reward import Episodes, IntrinsicReward, VectorIntrinsicRewardWrapper, make_reward
from semi_reward.episodes import EpisodicMemory, check_episodes
from semi_reward.wrappers import IntrinsicRewardWrapper

EPISODE = 5


class Counter(gym.Env):
    """Observation ``{"t": steps since reset, "v": noise}``; episodes end after ``EPISODE`` steps."""

    observation_space = spaces.Dict({"t": spaces.Box(0, 100, (1,), np.float32), "v": spaces.Box(-1, 1, (2,), np.float32)})
    action_space = spaces.Discrete(2)

    def __init__(self, length: int = EPISODE):
        self.length, self.t = length, 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {"t": np.array([self.t], np.float32), "v": self.np_random.uniform(-1, 1, 2).astype(np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), 0.0, False, self.t >= self.length, {}


class Recorder(IntrinsicReward):
    """An episodic reward that scores 0 and records ``(stream, start, O_t's step)`` of every row."""

    name, component_names, episodic, min_modalities = "recorder", ("zero",), True, 1

    def __init__(self, observation_space, action_space, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        self.rows: list[tuple[Any, bool, int]] = []

    def _score(self, obs, actions, next_obs, episodes=None):
        assert episodes is not None
        for sid, start, t in zip(episodes.ids.tolist(), episodes.starts.tolist(), obs["t"][:, 0].tolist(), strict=True):
            self.rows.append((sid, bool(start), int(t)))
        return {"zero": torch.zeros(obs["t"].shape[0])}

    def _loss(self, batch):
        return batch["obs"]["t"].sum() * 0.0, {}


def recorder(env) -> Recorder:
    space = env.single_observation_space if hasattr(env, "single_observation_space") else env.observation_space
    return Recorder(space, spaces.Discrete(2), modalities={"t": "vector", "v": "vector"}, batch_size=4,
                    learning_starts=10**6)


def assert_starts_exactly_at_first_steps(rows: list[tuple[Any, bool, int]]) -> None:
    assert rows and any(start for _, start, _ in rows) and not all(start for _, start, _ in rows)
    for sid, start, t in rows:
        assert start == (t == 0), (sid, start, t)  # O_t is the reset observation exactly where flagged


def test_single_env_flags_the_step_after_reset():
    env = IntrinsicRewardWrapper(Counter(), rec := recorder(Counter()))
    env.reset(seed=0)
    for _ in range(3 * EPISODE):
        *_, term, trunc, _ = env.step(0)
        if term or trunc:
            env.reset()
    assert_starts_exactly_at_first_steps(rec.rows)


def test_single_env_over_autoreset_flags_the_step_after_the_reset_step():
    env = IntrinsicRewardWrapper(gym.wrappers.Autoreset(Counter()), rec := recorder(Counter()))
    env.reset(seed=0)
    for _ in range(3 * EPISODE + 2):
        env.step(0)
    assert_starts_exactly_at_first_steps(rec.rows)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_autoreset_modes(mode):
    lengths = [EPISODE, EPISODE + 2, EPISODE - 2]  # episodes of each env end at other steps
    envs = gym.vector.SyncVectorEnv([lambda n=n: Counter(n) for n in lengths], autoreset_mode=mode)
    rec = recorder(envs)
    wrapped = VectorIntrinsicRewardWrapper(envs, rec)
    wrapped.reset(seed=0)
    for _ in range(4 * EPISODE):
        wrapped.step(np.zeros(3, dtype=np.int64))
    assert_starts_exactly_at_first_steps(rec.rows)
    assert {sid for sid, _, _ in rec.rows} == {0, 1, 2}


def test_vector_disabled_mode_flags_a_masked_reset():
    envs = gym.vector.SyncVectorEnv([Counter, Counter], autoreset_mode=AutoresetMode.DISABLED)
    rec = recorder(envs)
    wrapped = VectorIntrinsicRewardWrapper(envs, rec)
    wrapped.reset(seed=0)
    for _ in range(3 * EPISODE):
        _, _, term, trunc, _ = wrapped.step(np.zeros(2, dtype=np.int64))
        if (term | trunc).any():
            wrapped.reset(options={"reset_mask": term | trunc})
    assert_starts_exactly_at_first_steps(rec.rows)


@pytest.mark.parametrize("deferred", [False, True])
def test_sb3_vec_env_and_rollout_scoring(deferred):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from semi_reward.sb3 import RolloutIntrinsicReward, VecIntrinsicReward

    venv = DummyVecEnv([lambda: Counter(EPISODE), lambda: Counter(EPISODE + 1)])
    rec = recorder(venv.envs[0])
    wrapped = (RolloutIntrinsicReward if deferred else VecIntrinsicReward)(venv, rec)
    wrapped.reset()
    for _ in range(3 * EPISODE):
        wrapped.step(np.zeros(2, dtype=np.int64))
    if deferred:
        assert not rec.rows
        wrapped.score_rollout()
    assert_starts_exactly_at_first_steps(rec.rows)


def test_sb3_resume_at_goes_on_with_the_saved_starts():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from semi_reward.sb3 import VecIntrinsicReward

    wrapped = VecIntrinsicReward(DummyVecEnv([Counter]), rec := recorder(Counter()))
    obs = wrapped.reset()
    wrapped.resume_at(obs, np.array([True]))
    wrapped.step(np.zeros(1, dtype=np.int64))
    wrapped.resume_at(obs)  # default: the episode goes on
    wrapped.step(np.zeros(1, dtype=np.int64))
    assert [start for _, start, _ in rec.rows] == [True, False]


def test_non_episodic_rewards_get_the_call_they_always_had():
    seen = []

    class Plain(IntrinsicReward):
        name, component_names, min_modalities = "plain", ("zero",), 1

        def __init__(self, *a, **k):
            super().__init__(*a, **k)

        def _score(self, obs, actions, next_obs):  # no episodes keyword
            seen.append(1)
            return {"zero": torch.zeros(obs["t"].shape[0])}

        def _loss(self, batch):
            return batch["obs"]["t"].sum() * 0.0, {}

    envs = gym.vector.SyncVectorEnv([Counter, Counter])
    reward = Plain(envs.single_observation_space, envs.single_action_space, batch_size=4, learning_starts=10**6)
    wrapped = VectorIntrinsicRewardWrapper(envs, reward)
    wrapped.reset(seed=0)
    for _ in range(EPISODE):
        wrapped.step(np.zeros(2, dtype=np.int64))
    assert len(seen) == EPISODE


@pytest.mark.parametrize("name", ["e3b", "ride", "ngu", "pseudo-counts-episodic"])
def test_an_episode_start_resets_the_episodic_memory_exactly(name):
    """Scoring an episode again after itself equals scoring it first: nothing of the old episode remains.

    NGU's running mean of neighbour distances is not episodic; it is held fixed here."""
    space = Counter.observation_space
    reward = make_reward(name, space, spaces.Discrete(2), feature_dim=8, seed=0)
    rng = np.random.default_rng(0)

    def episode(n: int) -> list[np.ndarray]:
        frames = {"t": np.arange(n + 1, dtype=np.float32)[:, None], "v": rng.uniform(-1, 1, (n + 1, 2)).astype(np.float32)}
        out = []
        for t in range(n):
            o = {k: v[t:t + 1] for k, v in frames.items()}
            nx = {k: v[t + 1:t + 2] for k, v in frames.items()}
            out.append((o, nx))
        return out

    held = copy.deepcopy(getattr(reward, "mean_sq", None))

    def score(steps, first_start: bool = True) -> list[float]:
        if held is not None:
            reward.mean_sq = copy.deepcopy(held)
        return [float(reward.score(o, np.zeros(1, int), nx, episodes=Episodes.of_envs([i == 0 and first_start]))["total"][0])
                for i, (o, nx) in enumerate(steps)]

    steps = episode(6)
    alone = score(steps)
    after = score(steps)
    np.testing.assert_allclose(after, alone, rtol=1e-6)
    late = score(steps, first_start=False)  # the boundary missed by one step: the old episode leaks in
    assert not np.allclose(late, alone, rtol=1e-6)


@given(starts=st.lists(st.booleans(), min_size=1, max_size=30), streams=st.integers(1, 3))
@settings(max_examples=40, deadline=None)
def test_memory_runs_each_stream_from_its_last_start(starts, streams):
    ids = np.arange(len(starts)) % streams
    memory = EpisodicMemory()
    lengths = memory.run(Episodes(ids, np.asarray(starts)), len(starts), begin=lambda i: [],
                         step=lambda seen, i: seen.append(i) or len(seen))
    for i, got in enumerate(lengths):  # rows of the stream since (and with) its latest start
        own = [j for j in range(i + 1) if ids[j] == ids[i]]
        begun = max([j for j in own if starts[j]], default=own[0])
        assert got == len([j for j in own if j >= begun])
    assert list(memory.fresh_rows(Episodes(ids, np.zeros(len(ids), bool)), len(ids))) == []


def test_bad_episodes_are_clear_errors():
    reward = make_reward("e3b", Counter.observation_space, spaces.Discrete(2), feature_dim=8, seed=0)
    o = {"t": np.zeros((2, 1), np.float32), "v": np.zeros((2, 2), np.float32)}
    with pytest.raises(ValueError, match="episodes for 1 rows but the batch has 2.*Fix"):
        reward.score(o, np.zeros(2, int), o, episodes=Episodes.of_envs([True]))
    with pytest.raises(TypeError, match="Episodes.of_envs"):
        reward.score(o, np.zeros(2, int), o, episodes=[True, True])
    assert check_episodes(None, 3, "x") is None


def _scores_of(reward, batches: list[Mapping[str, Any]]) -> list[np.ndarray]:
    return [reward.score(b["o"], np.zeros(len(b["s"]), int), b["n"], episodes=Episodes.of_envs(b["s"]))["total"]
            for b in batches]


@pytest.mark.parametrize("name", ["e3b", "ride", "ngu", "pseudo-counts-episodic"])
def test_episodic_state_saves_and_loads_mid_episode(name, tmp_path):
    space = Counter.observation_space
    rng = np.random.default_rng(1)
    batch = lambda s: {"o": {"t": rng.uniform(0, 9, (2, 1)).astype(np.float32), "v": rng.uniform(-1, 1, (2, 2)).astype(np.float32)},  # noqa: E731
                       "n": {"t": rng.uniform(0, 9, (2, 1)).astype(np.float32), "v": rng.uniform(-1, 1, (2, 2)).astype(np.float32)},
                       "s": s}
    before = [batch([True, True]), batch([False, False])]
    after = [batch([False, True]), batch([False, False])]
    a = make_reward(name, space, spaces.Discrete(2), feature_dim=8, seed=0)
    _scores_of(a, before)
    a.save(tmp_path / "r.pt", include_buffer=True)
    b = IntrinsicReward.load(tmp_path / "r.pt")
    for x, y in zip(_scores_of(a, after), _scores_of(b, after), strict=True):
        np.testing.assert_array_equal(x, y)
    fresh = make_reward(name, space, spaces.Discrete(2), feature_dim=8, seed=0)
    assert not np.array_equal(_scores_of(fresh, after)[1], _scores_of(a, after)[1])
