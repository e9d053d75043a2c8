"""Engine-level tests of the arcade family: spaces, options, bad input, seeding, vector semantics."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.arcade import GAMES
from semi_envs.arcade.audio import SoundRange, mix, synthesize
from semi_envs.arcade.engine import STEP_SECONDS

# The engine engineer's games (the others are covered by their own tests and tests/test_envs.py).
OWN_GAMES = ("Paddle", "MazeChase", "FormationShooter")
ARCADE_IDS = [f"SEMI/{name}-AV-v0" for name, *_ in GAMES if name in OWN_GAMES and f"SEMI/{name}-AV-v0" in gym.registry]


def _rollout(env, seed, n, actions):
    obs, info = env.reset(seed=seed)
    frames = [(obs["image"].copy(), obs["audio"].copy(), 0.0, info["events"])]
    for k in range(n):
        obs, reward, term, trunc, info = env.step(int(actions[k]))
        frames.append((obs["image"].copy(), obs["audio"].copy(), reward, info["events"]))
        if term or trunc:
            obs, info = env.reset()
    return frames


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_check_env_spaces_and_metadata(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs["image"].shape == (64, 64, 3) and obs["image"].dtype == np.uint8
    assert obs["audio"].shape == (round(16000 * STEP_SECONDS),) and obs["audio"].dtype == np.float32
    assert env.unwrapped.metadata["modalities"] == {"image": "image", "audio": "audio"}
    assert set(info) >= {"score", "lives", "events"}
    assert isinstance(env.action_space, gym.spaces.Discrete)
    env.close()


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_seeded_rollouts_are_deterministic_audio_included(env_id):
    env = gym.make(env_id)
    actions = np.random.default_rng(0).integers(env.action_space.n, size=120)
    a = _rollout(env, 7, 120, actions)
    b = _rollout(gym.make(env_id), 7, 120, actions)
    for (ia, aa, ra, ea), (ib, ab, rb, eb) in zip(a, b, strict=True):
        assert np.array_equal(ia, ib) and np.array_equal(aa, ab) and ra == rb and ea == eb
    c = _rollout(env, 8, 5, actions)
    assert not np.array_equal(a[0][0], c[0][0]), "another seed should draw another level/palette"


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_procedural_sound_design_changes_per_reset_and_fixed_level_freezes_it(env_id):
    env = gym.make(env_id, sound_design="per_seed")  # the default shares one design across seeds
    env.reset(seed=1)
    bank1 = env.unwrapped.game.bank.copy()
    env.reset(seed=2)
    assert not np.array_equal(bank1, env.unwrapped.game.bank)
    fixed = gym.make(env_id, fixed_level=True, level_seed=5)
    o1, _ = fixed.reset(seed=1)
    b1 = fixed.unwrapped.game.bank.copy()
    o2, _ = fixed.reset(seed=2)
    assert np.array_equal(b1, fixed.unwrapped.game.bank)
    assert np.array_equal(o1["image"], o2["image"])


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_pickle_round_trip_continues_identically(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    for k in range(10):
        env.step(k % env.action_space.n)
    clone = pickle.loads(pickle.dumps(env))
    for k in range(30):
        a = k % env.action_space.n
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        assert np.array_equal(o1["image"], o2["image"]) and np.array_equal(o1["audio"], o2["audio"])
    # And after a new reset (palettes are redrawn: every view of them must follow in the clone).
    o1, _ = env.reset(seed=11)
    o2, _ = clone.reset(seed=11)
    for k in range(20):
        o1, *_ = env.step(k % env.action_space.n)
        o2, *_ = clone.step(k % env.action_space.n)
        assert np.array_equal(o1["image"], o2["image"])


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_render_is_upscaled_frame(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    assert np.array_equal(frame[::4, ::4], obs["image"])


def test_size_and_audio_history_options():
    env = gym.make("SEMI/Paddle-AV-v0", image_size=(96, 128), audio_history=5)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (96, 128, 3)
    assert obs["audio"].shape == (5, 1024)
    assert env.observation_space.contains(obs)
    one = gym.make("SEMI/Paddle-AV-v0", audio_history=1, sample_rate=8000)
    o, _ = one.reset(seed=0)
    assert o["audio"].shape == (1, 512)
    # History is a sliding window: the newest window is last, the previous ones shift left.
    prev = obs["audio"]
    for k in range(40):
        obs, *_ = env.step(1 if k == 0 else 2 + k % 2)
        assert np.array_equal(obs["audio"][:-1], prev[1:])
        prev = obs["audio"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"image_size": 32}, r"each side in \[\d+, 1024\].*sprites live on a \d+x\d+ canvas.*ResizeObservation"),
        ({"image_size": (64, 5000)}, "each side in"),
        ({"image_size": "big"}, "must be an int"),
        ({"audio_history": 0}, "audio_history"),
        ({"audio_history": -2}, "audio_history"),
        ({"audio_history": 2.5}, "audio_history"),
        ({"sample_rate": 100}, "sample_rate"),
        ({"no_such_option": 1}, "unknown option"),
        ({"fixed_level": "yes"}, "fixed_level"),
        ({"render_mode": "ansi"}, "render_mode"),
    ],
)
def test_bad_options_raise_clear_errors(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make("SEMI/Paddle-AV-v0", **kwargs)


@pytest.mark.parametrize("action", [-1, 4, 1.5, "left", None, np.array([1, 2])])
def test_invalid_actions_raise(action):
    env = gym.make("SEMI/Paddle-AV-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Discrete"):
        env.step(action)


def test_step_before_reset_and_bad_reset_options():
    env = gym.make("SEMI/Paddle-AV-v0").unwrapped
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    with pytest.raises(ValueError, match="unknown option"):
        env.reset(options={"level": 3})


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_vector_env_replays_single_envs_through_autoresets(env_id):
    n, seed, limit = 3, 10, 60
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=limit)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    singles = [gym.make(env_id, max_episode_steps=limit) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(obs["image"][i], s.reset(seed=seed + i)[0]["image"])
    rng = np.random.default_rng(0)
    pending = np.zeros(n, bool)
    ends = 0
    for _ in range(150):
        a = rng.integers(vec.single_action_space.n, size=n)
        obs, rew, term, trunc, info = vec.step(a)
        for i, s in enumerate(singles):
            if pending[i]:  # NEXT_STEP: this step is env i's reset (its action is ignored)
                so, si = s.reset()
                sr = 0.0
                assert not term[i] and not trunc[i]
            else:
                so, sr, st_, sx, si = s.step(int(a[i]))
                assert (bool(term[i]), bool(trunc[i])) == (st_, sx)
            np.testing.assert_array_equal(obs["image"][i], so["image"])
            np.testing.assert_array_equal(obs["audio"][i], so["audio"])
            assert rew[i] == sr and info["score"][i] == si["score"] and info["events"][i] == si["events"]
        pending = term | trunc
        ends += int(pending.sum())
    assert ends >= n, "every env should have crossed an autoreset"


def test_vector_render_returns_one_frame_per_env():
    vec = gym.make_vec("SEMI/Paddle-AV-v0", num_envs=2, render_mode="rgb_array")
    obs, _ = vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape == (256, 256, 3)
    np.testing.assert_array_equal(frames[1][::4, ::4], obs["image"][1])


def _run_until_done(vec, max_steps=3000):
    rng = np.random.default_rng(1)
    for t in range(max_steps):
        obs, rew, term, trunc, info = vec.step(rng.integers(vec.single_action_space.n, size=vec.num_envs))
        if (term | trunc).any():
            return t, obs, rew, term, trunc, info
    raise AssertionError("no episode ended")


def test_vector_next_step_autoreset_semantics():
    vec = gym.make_vec("SEMI/Paddle-AV-v0", num_envs=4, max_episode_steps=50)
    vec.reset(seed=0)
    t, obs, rew, term, trunc, info = _run_until_done(vec)
    done = term | trunc
    assert t == 49 and trunc.all()
    obs2, rew2, term2, trunc2, info2 = vec.step(np.zeros(4, np.int64))
    assert (rew2[done] == 0).all() and not term2[done].any() and not trunc2[done].any()
    assert (info2["score"][done] == 0).all() and (info2["lives"][done] == 3).all()
    assert (obs2["audio"][done] == 0).all(), "a reset observation carries no event sound"


def test_vector_same_step_autoreset_gives_final_obs_and_info():
    vec = gym.make_vec("SEMI/Paddle-AV-v0", num_envs=4, max_episode_steps=30, autoreset_mode="SameStep")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    vec.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(29):
        last, *_ = vec.step(rng.integers(4, size=4))
    obs, rew, term, trunc, info = vec.step(np.ones(4, np.int64))
    assert trunc.all() and info["_final_obs"].all()
    for i in range(4):
        final = info["final_obs"][i]
        assert final["image"].shape == (64, 64, 3)
        assert not np.array_equal(final["image"], obs["image"][i]), "next episode draws a new level"
    assert (info["score"] == 0).all() and (info["final_info"]["_score"]).all()
    assert (obs["audio"] == 0).all()


def test_vector_bad_actions_and_reset_mask():
    vec = gym.make_vec("SEMI/Paddle-AV-v0", num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=0)
    for bad in (np.array([0, 9]), np.array([0]), np.array([0.5, 1.0])):
        with pytest.raises(ValueError, match="actions must be"):
            vec.step(bad)
    for _ in range(20):
        vec.step(np.array([1, 1]))
    before = vec.game.steps.copy()
    vec.reset(options={"reset_mask": np.array([True, False])})
    assert vec.game.steps[0] == 0 and vec.game.steps[1] == before[1]
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([1, 0])})


@given(seed=st.integers(0, 2**31 - 1), kind=st.sampled_from(["tone", "square", "chirp", "noise", "click"]))
def test_synthesized_sounds_fit_the_window_and_range(seed, kind):
    spec = SoundRange(kinds=(kind,), duration=(0.01, 0.05))
    wave = synthesize(spec, np.random.default_rng(seed), 16000, 1024)
    assert wave.shape == (1024,) and wave.dtype == np.float32
    assert np.abs(wave).max() <= 1.0 and np.abs(wave).max() > 0.05
    assert np.all(wave[int(0.05 * 16000) + 2 :] == 0), "the sound must end inside its window"


def test_sustained_sound_loops_seamlessly_and_mix_clips():
    wave = synthesize(SoundRange(kinds=("tone",), sustain=True, attack=(0.0001, 0.0001)), np.random.default_rng(0), 16000, 1024)
    loop = np.concatenate([wave, wave])
    assert np.abs(np.diff(loop)[1000:1100]).max() < 0.2
    bank = np.stack([wave, -wave])[None]
    assert np.allclose(mix(np.array([[1, 1]]), bank), 0.0)
    loud = mix(np.array([[3, 0]]), np.stack([wave, wave])[None] * 3)
    assert loud.max() <= 1.0 and loud.min() >= -1.0


def test_bad_sound_range_raises():
    with pytest.raises(ValueError, match="unknown kinds"):
        SoundRange(kinds=("laser",))
    with pytest.raises(ValueError, match="low <= high"):
        SoundRange(freq=(900.0, 300.0))


def test_every_landed_game_is_registered_with_a_vector_entry_point():
    import importlib.util

    for name, module, env_cls, vec_cls in GAMES:
        if importlib.util.find_spec(f"semi_envs.arcade.games.{module}") is None:
            continue
        spec = gym.spec(f"SEMI/{name}-AV-v0")
        assert spec.entry_point.endswith(env_cls) and spec.vector_entry_point.endswith(vec_cls)
    assert {"SEMI/Paddle-AV-v0", "SEMI/MazeChase-AV-v0"} <= set(ARCADE_IDS)


@pytest.mark.parametrize("env_id", ARCADE_IDS)
@settings(max_examples=5)
@given(data=st.data())
def test_any_action_sequence_keeps_observations_in_space_and_reward_equal_to_score_change(env_id, data):
    env = gym.make(env_id, audio_history=3)
    n = env.action_space.n
    actions = data.draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=80))
    obs, info = env.reset(seed=data.draw(st.integers(0, 2**16)))
    score = info["score"]
    for a in actions:
        obs, reward, term, trunc, info = env.step(a)
        assert env.observation_space.contains(obs)
        assert reward == info["score"] - score
        assert set(info["events"]) <= set(env.unwrapped.game.events)
        score = info["score"]
        if term or trunc:
            obs, info = env.reset()
            score = info["score"]


@settings(max_examples=10)
@given(seed=st.integers(0, 2**63), draws=st.lists(st.tuples(st.integers(1, 40), st.booleans()), min_size=1, max_size=60))
def test_single_env_random_stream_equals_the_batched_one(seed, draws):
    from semi_envs.arcade.games.paddle import PaddleGame

    single, batch = PaddleGame(1), PaddleGame(3)
    single._rstate[0] = batch._rstate[1] = np.uint64(seed)
    for k, use in draws:
        a = single.rand(k, np.array([use]))
        b = batch.rand(k, np.array([not use, use, True]))
        assert a.shape == (1, k) and b.shape == (3, k)
        if use:
            np.testing.assert_array_equal(a[0], b[1])
            assert ((0 <= a) & (a < 1)).all()


def test_a_listed_game_without_its_module_is_an_error(monkeypatch):
    import gymnasium as gym

    import semi_envs.arcade as arcade

    monkeypatch.setattr(arcade, "GAMES", [*arcade.GAMES, ("Ghost", "ghost", "GhostEnv", "GhostVectorEnv")])
    with pytest.raises(ImportError, match="games/ghost.py does not exist. Fix"):
        arcade.register_envs()
    assert "SEMI/Ghost-AV-v0" not in gym.registry
