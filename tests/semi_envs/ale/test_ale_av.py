"""SEMI/<Game>-ALE-AV-v0: ale-py games with every emulated frame's sound."""

from __future__ import annotations

import math
import pickle
import sys

import gymnasium as gym
import numpy as np
import pytest

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.ale import ALE_GAMES

SKIP_REASON = 'ale-py is not installed (optional extra: pip install "semi-gym[ale]")'


@pytest.fixture
def ale_py():
    return pytest.importorskip("ale_py", reason=SKIP_REASON)


def _reference_frames(ale_py, game: str, actions: list[int], minimal: bool = True):
    """Per-frame sound and reward from a bare ALE at frameskip 1, no sticky actions."""
    ale = ale_py.ALEInterface()
    ale.setLoggerMode(ale_py.LoggerMode.Error)
    ale.setFloat("repeat_action_probability", 0.0)
    ale.setBool("sound_obs", True)
    ale.loadROM(ale_py.roms.get_rom_path(game))
    ale.reset_game()
    action_set = ale.getMinimalActionSet() if minimal else ale.getLegalActionSet()
    sounds, rewards = [], []
    for a in actions:
        rewards.append(ale.act(action_set[a]))
        sounds.append(ale.getAudio().copy())
    return np.stack(sounds), np.array(rewards)


def test_all_paper_games_registered():
    for name in (
        "MsPacman",
        "Assault",
        "AirRaid",
        "Alien",
        "SpaceInvaders",
        "Breakout",
        "BeamRider",
    ):
        assert f"SEMI/{name}-ALE-AV-v0" in gym.registry
    assert len(ALE_GAMES) == 7


def test_missing_ale_py_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ale_py", None)  # makes `import ale_py` raise ImportError
    with pytest.raises(gym.error.DependencyNotInstalled, match=r'pip install "semi-gym\[ale\]"'):
        gym.make("SEMI/Breakout-ALE-AV-v0")


@pytest.mark.parametrize("frameskip", [1, 3, 4])
def test_audio_is_every_frame_concatenated(ale_py, frameskip):
    """Audio of a step = the bare ALE's per-frame sound of those frames, in order, none lost."""
    env = gym.make("SEMI/MsPacman-ALE-AV-v0", frameskip=frameskip, repeat_action_probability=0.0)
    obs, _ = env.reset(seed=0)
    assert obs["audio"].shape == (frameskip * 512,) and obs["audio"].dtype == np.float32
    n_steps = 40
    rng = np.random.default_rng(1)
    actions = rng.integers(0, env.action_space.n, n_steps).tolist()
    audios, rewards = [], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        assert obs["audio"].shape == (frameskip * 512,)
        assert env.observation_space.contains(obs)
        audios.append(obs["audio"])
        rewards.append(r)
    ref_sound, ref_reward = _reference_frames(
        ale_py, "ms_pacman", np.repeat(actions, frameskip).tolist()
    )
    expected = (ref_sound.astype(np.float32) - 128.0) / 128.0
    np.testing.assert_array_equal(np.concatenate(audios), expected.reshape(-1))
    np.testing.assert_array_equal(rewards, ref_reward.reshape(n_steps, frameskip).sum(1))
    # MsPacman plays its start tune: sound is non-zero in steps where the game makes sound,
    # and exactly zero in steps where every frame is silent.
    per_step = expected.reshape(n_steps, frameskip * 512)
    sounding = np.abs(per_step).max(1) > 0
    assert sounding.any()
    for audio, loud in zip(audios, sounding, strict=True):
        assert (np.abs(audio).max() > 0) == loud


def test_frameskip4_keeps_sound_ale_sound_obs_drops(ale_py):
    """Against ale-py's own sound_obs at frameskip 4: ours holds its last frame plus three more."""
    gym.register_envs(ale_py)
    ref = gym.make("ALE/Breakout-v5", sound_obs=True, frameskip=4, repeat_action_probability=0.0)
    ours = gym.make("SEMI/Breakout-ALE-AV-v0", frameskip=4, repeat_action_probability=0.0)
    ref.reset(seed=0)
    ours.reset(seed=0)
    extra_sound_steps = 0
    for t in range(150):
        a = 1 if t % 20 == 0 else int(t // 7 % 4)  # FIRE to serve, then move about
        ro = ref.step(a)[0]
        oo = ours.step(a)[0]
        last = (ro["sound"].astype(np.float32) - 128.0) / 128.0
        np.testing.assert_array_equal(oo["audio"][-512:], last)
        if np.abs(oo["audio"][:-512]).max() > 0 and np.abs(last).max() == 0:
            extra_sound_steps += 1
    assert extra_sound_steps > 0, "no step had sound in frames ale-py's sound_obs drops"


def test_seeded_reset_is_deterministic_audio_included(ale_py):
    env_a = gym.make("SEMI/SpaceInvaders-ALE-AV-v0", noop_max=5)
    env_b = gym.make("SEMI/SpaceInvaders-ALE-AV-v0", noop_max=5)
    actions = np.random.default_rng(0).integers(0, env_a.action_space.n, 60)

    def rollout(env, seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            out.append(env.step(int(a))[0])
        return out

    first = rollout(env_a, 7)
    rollout(env_a, 8)  # play on, then reseed the same env
    for ra, rb, rc in zip(first, rollout(env_b, 7), rollout(env_a, 7), strict=True):
        for key in ("image", "audio"):
            np.testing.assert_array_equal(ra[key], rb[key])
            np.testing.assert_array_equal(ra[key], rc[key])
    assert any(np.abs(o["audio"]).max() > 0 for o in first)


def test_preprocessing_options_and_pickle(ale_py):
    env = gym.make("SEMI/AirRaid-ALE-AV-v0", image_size=(64, 48), grayscale=True, frameskip=2)
    assert env.observation_space["image"].shape == (64, 48, 1)
    assert env.unwrapped.metadata["modalities"] == {"image": "image", "audio": "audio"}
    assert env.unwrapped.sample_rate == 30_720
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (64, 48, 1)
    native = gym.make("SEMI/AirRaid-ALE-AV-v0", image_size=None)
    assert native.observation_space["image"].shape == (250, 160, 3)
    full = gym.make("SEMI/Breakout-ALE-AV-v0", full_action_space=True)
    assert full.action_space.n == 18
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    o1, _ = clone.reset(seed=3)
    o2, _ = env.unwrapped.reset(seed=3)
    np.testing.assert_array_equal(o1["image"], o2["image"])


def test_check_env(ale_py):
    from gymnasium.utils.env_checker import check_env

    env = gym.make("SEMI/Breakout-ALE-AV-v0", render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=0)
    assert env.render().shape == (210, 160, 3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"frameskip": 0}, "frameskip"),
        ({"repeat_action_probability": 1.5}, "repeat_action_probability"),
        ({"image_size": 2}, r"each side in \[8, 1024\] pixels"),
        ({"image_size": "big"}, "image_size"),
        ({"noop_max": -1}, "noop_max"),
        ({"render_mode": "human"}, "render_mode"),
        ({"game": "pac_man_3000"}, "unknown ALE game"),
    ],
)
def test_bad_options_raise_clear_errors(ale_py, kwargs, match):
    kwargs = {"game": "breakout", **kwargs}
    from semi_envs.ale.atari_av import AtariAVEnv

    with pytest.raises(ValueError, match=match):
        AtariAVEnv(**kwargs)


def test_invalid_action_is_rejected(ale_py):
    env = gym.make("SEMI/Breakout-ALE-AV-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        env.unwrapped.step(4)


def test_audio_history_stacks_the_last_steps(ale_py):
    plain = gym.make("SEMI/MsPacman-ALE-AV-v0", repeat_action_probability=0.0, frameskip=2)
    stacked = gym.make(
        "SEMI/MsPacman-ALE-AV-v0", repeat_action_probability=0.0, frameskip=2, audio_history=3
    )
    assert stacked.observation_space["audio"].shape == (3, 1024)
    plain.reset(seed=0)
    obs, _ = stacked.reset(seed=0)
    assert obs["audio"].shape == (3, 1024) and not obs["audio"].any()
    windows = [np.zeros(1024, np.float32)] * 3
    for t in range(12):
        windows.append(plain.step(t % 5)[0]["audio"])
        obs = stacked.step(t % 5)[0]
        np.testing.assert_array_equal(obs["audio"], np.stack(windows[-3:]))
    assert np.abs(obs["audio"]).max() > 0
    with pytest.raises(ValueError, match="audio_history"):
        gym.make("SEMI/MsPacman-ALE-AV-v0", audio_history=0)


@pytest.mark.parametrize(
    "src, dst", [((210, 160), (84, 84)), ((250, 160), (100, 64)), ((21, 16), (30, 20))]
)
def test_area_resize_is_the_exact_area_average(src, dst):
    from semi_envs.ale.atari_av import _area_weights

    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (*src, 3)).astype(np.float64)
    (ri, rw), (ci, cw) = _area_weights(src[0], dst[0]), _area_weights(src[1], dst[1])
    rows = sum(frame[ri[:, k]] * rw[:, k, None, None] for k in range(ri.shape[1]))
    out = sum(rows[:, ci[:, k]] * cw[:, k, None] for k in range(ci.shape[1]))
    # exact: upsample by dst / gcd, then average blocks of src / gcd pixels
    gy, gx = math.gcd(src[0], dst[0]), math.gcd(src[1], dst[1])
    up = np.repeat(np.repeat(frame, dst[0] // gy, 0), dst[1] // gx, 1)
    exact = up.reshape(dst[0], src[0] // gy, dst[1], src[1] // gx, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(out, exact, atol=1e-3)
