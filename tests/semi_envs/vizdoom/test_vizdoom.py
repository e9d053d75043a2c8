"""SEMI/<Scenario>-VizDoom-AV-v0: ViZDoom scenarios with the stereo sound of every tic."""

from __future__ import annotations

import os
import pickle
import sys
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest

import semi_envs  # noqa: F401  (registers the ids where vizdoom is installed)
from semi_envs.vizdoom import SCENARIOS, env_id
from semi_envs.vizdoom.doom_av import DoomAVEnv

SKIP_REASON = 'vizdoom is not installed (optional extra: pip install "semi-gym[vizdoom]")'
BASIC = "SEMI/BasicAudio-VizDoom-AV-v0"
ACTIONS = {
    "BasicAudio": ["NOOP", "MOVE_LEFT", "MOVE_RIGHT", "ATTACK"],
    "MyWayHome": ["NOOP", "TURN_LEFT", "TURN_RIGHT", "MOVE_FORWARD", "MOVE_LEFT", "MOVE_RIGHT"],
    "HealthGathering": ["NOOP", "TURN_LEFT", "TURN_RIGHT", "MOVE_FORWARD"],
    "DefendTheCenter": ["NOOP", "TURN_LEFT", "TURN_RIGHT", "ATTACK"],
    "DeadlyCorridor": [
        "NOOP", "MOVE_LEFT", "MOVE_RIGHT", "ATTACK",
        "MOVE_FORWARD", "MOVE_BACKWARD", "TURN_LEFT", "TURN_RIGHT",
    ],
}  # fmt: skip


@pytest.fixture
def vizdoom():
    return pytest.importorskip("vizdoom", reason=SKIP_REASON)


def _rms(audio: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(audio, dtype=np.float64))))


def _engine_pids(workdir: str) -> list[int]:
    """Pids of processes whose command line names ``workdir`` (the engine's private folder)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmdline = f.read()
        except OSError:
            continue
        if workdir.encode() in cmdline:
            pids.append(int(entry))
    return pids


def _play(env: gym.Env, actions: list[int], seed: int) -> list[tuple]:
    obs, _ = env.reset(seed=seed)
    trace = [(obs, 0.0, False, False, None)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        trace.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return trace


def _assert_same(t1: list[tuple], t2: list[tuple]) -> None:
    assert len(t1) == len(t2)
    for (o1, *rest1), (o2, *rest2) in zip(t1, t2, strict=True):
        np.testing.assert_array_equal(o1["image"], o2["image"])
        np.testing.assert_array_equal(o1["audio"], o2["audio"])
        assert rest1[:3] == rest2[:3]


# ---------------------------------------------------------------------- without vizdoom too
def test_missing_vizdoom_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "vizdoom", None)  # makes `import vizdoom` raise ImportError
    with pytest.raises(
        gym.error.DependencyNotInstalled, match=r'pip install "semi-gym\[vizdoom\]"'
    ):
        DoomAVEnv("BasicAudio")


def test_registered_only_where_vizdoom_imports():
    from semi_envs import vizdoom as family

    ids = {env_id(name) for name in SCENARIOS}
    assert len(ids) == 5
    if family.available():
        assert ids <= set(gym.registry)
    else:
        assert not ids & set(gym.registry)


def _area_matrix(src: int, dst: int) -> np.ndarray:
    m = np.zeros((dst, src))
    scale = src / dst
    for i in range(dst):
        lo, hi = i * scale, (i + 1) * scale
        for j in range(int(np.floor(lo)), int(np.ceil(hi))):
            m[i, j] = max(0.0, min(hi, j + 1) - max(lo, j)) / scale
    return m


@pytest.mark.parametrize("dst", [(64, 64), (84, 84), (120, 160), (30, 40), (200, 300), (64, 160)])
def test_area_resize_matches_a_dense_reference(dst):
    from semi_envs.vizdoom.image import AreaResize

    img = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    resize = AreaResize((120, 160), dst)
    rows, cols = _area_matrix(120, dst[0]), _area_matrix(160, dst[1])
    ref = np.einsum("ih,hwc->iwc", rows, img.astype(np.float64))
    ref = np.einsum("iwc,jw->ijc", ref, cols)
    out = resize(img)
    assert out.shape == (*dst, 3) and out.dtype == np.uint8
    assert np.abs(out.astype(np.float64) - ref).max() <= 0.5 + 1e-3  # rounding only


def test_step_audio_keeps_tones_and_length():
    from semi_envs.vizdoom.audio import StepAudio

    for tics, source, rate in [(4, 22050, 16000), (1, 11025, 8000), (3, 44100, 48000)]:
        conv = StepAudio(tics, source, rate)
        assert conv.n_out == round(tics * rate / 35)
        t = np.arange(conv.n_in) / source
        tone = (np.sin(2 * np.pi * 500 * t) * 16000).astype(np.int16)
        out = conv(np.stack([tone, -tone], axis=1))
        assert out.shape == (2, conv.n_out) and out.dtype == np.float32
        t_out = (np.arange(conv.n_out) + 0.5) / conv.n_out * (conv.n_in / source) - 0.5 / source
        expected = np.sin(2 * np.pi * 500 * t_out) * 16000 / 32768
        np.testing.assert_allclose(out[0, 2:-2], expected[2:-2], atol=0.01)
        np.testing.assert_allclose(out[1], -out[0], atol=1e-6)
    with pytest.raises(ValueError, match="audio buffer of shape"):
        StepAudio(4, 22050, 16000)(np.zeros((100, 2), np.int16))


# ---------------------------------------------------------------------- spaces and options
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_spaces_and_actions(vizdoom, name):
    env = gym.make(env_id(name))
    try:
        base = env.unwrapped
        assert env.observation_space["image"] == gym.spaces.Box(0, 255, (64, 64, 3), np.uint8)
        assert env.observation_space["audio"] == gym.spaces.Box(-1.0, 1.0, (2, 1829), np.float32)
        assert env.action_space == gym.spaces.Discrete(len(ACTIONS[name]))
        assert base.get_action_meanings() == ACTIONS[name]
        assert base.metadata["modalities"] == {"image": "image", "audio": "audio"}
        assert base.metadata["audio_sample_rate"] == base.sample_rate == 16000
        assert base._audio.effective_rate == pytest.approx(16003.75)
        assert "+snd_efx 0" in base.game.get_game_args()
        assert "+snd_musicvolume 0" in base.game.get_game_args()
    finally:
        env.close()


def test_option_shapes(vizdoom):
    cases = [
        ({"audio_channels": 1}, (64, 64, 3), (1, 1829)),
        ({"sample_rate": 22050}, (64, 64, 3), (2, 2520)),  # ViZDoom's own rate: no resampling
        ({"sample_rate": 44100, "frame_skip": 1}, (64, 64, 3), (2, 1260)),
        ({"frame_skip": 2, "sample_rate": 8000}, (64, 64, 3), (2, 457)),
        ({"image_size": (48, 80)}, (48, 80, 3), (2, 1829)),
        ({"image_size": None}, (120, 160, 3), (2, 1829)),
        ({"image_size": 200}, (200, 200, 3), (2, 1829)),
    ]
    for kwargs, image_shape, audio_shape in cases:
        env = gym.make(BASIC, **kwargs)
        try:
            assert env.observation_space["image"].shape == image_shape, kwargs
            assert env.observation_space["audio"].shape == audio_shape, kwargs
        finally:
            env.close()
    env = gym.make(BASIC, image_size=200, frame_skip=2, sample_rate=8000, render_mode="rgb_array")
    try:
        assert env.unwrapped.resolution == "RES_320X240"  # the smallest 4:3 one covering 200x200
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(0)
        assert env.observation_space.contains(obs)
        assert env.render().shape == (240, 320, 3)
    finally:
        env.close()


def test_mono_is_the_mix_of_stereo(vizdoom):
    actions = [0, 3, 0, 0, 1, 1, 3, 0]
    stereo = gym.make(BASIC, sample_rate=22050)
    mono = gym.make(BASIC, sample_rate=22050, audio_channels=1)
    try:
        t_stereo, t_mono = _play(stereo, actions, 5), _play(mono, actions, 5)
        for (s, *_), (m, *_) in zip(t_stereo, t_mono, strict=True):
            np.testing.assert_allclose(m["audio"][0], s["audio"].mean(axis=0), atol=1e-6)
    finally:
        stereo.close()
        mono.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scenario": "NoSuchScenario"}, "unknown scenario"),
        ({"frame_skip": 0}, "frame_skip"),
        ({"frame_skip": 2.5}, "frame_skip"),
        ({"image_size": (64,)}, "image_size"),
        ({"image_size": 4}, "image_size"),
        ({"sample_rate": 1000}, "sample_rate"),
        ({"audio_channels": 3}, "audio_channels"),
        ({"music": "yes"}, "music"),
        ({"resolution": "RES_1X1"}, "resolution"),
        ({"render_mode": "human"}, "render_mode"),
        ({"start": "sparse"}, "no start variants"),
        ({"scenario": "MyWayHome", "start": "far"}, "unknown start"),
        ({"episode_timeout": 0}, "episode_timeout"),
    ],
)
def test_bad_options_raise(vizdoom, kwargs, match):
    kwargs = {"scenario": "BasicAudio", **kwargs}
    with pytest.raises(ValueError, match=match):
        DoomAVEnv(**kwargs)


def test_bad_actions_and_order_raise(vizdoom):
    env = DoomAVEnv("BasicAudio")
    try:
        with pytest.raises(RuntimeError, match="reset"):
            env.step(0)
        env.reset(seed=0)
        for bad in (4, -1, 1.5, None):
            with pytest.raises(ValueError, match="invalid action"):
                env.step(bad)
        with pytest.raises(ValueError, match="reset options"):
            env.reset(options={"x": 1})
    finally:
        env.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()


def test_missing_openal_names_the_package(vizdoom, monkeypatch):
    from semi_envs.vizdoom import game

    monkeypatch.setattr(game, "openal_available", lambda: False)
    with pytest.raises(gym.error.DependencyNotInstalled, match="apt-get install libopenal1"):
        DoomAVEnv("BasicAudio")


def test_sb3_check_env(vizdoom):
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(BASIC)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            env_checker.check_env(env.unwrapped)
        # SB3 advises flattening any 2-D Box; (channels, samples) audio is 2-D by design.
        other = [str(w.message) for w in caught if "unconventional shape" not in str(w.message)]
        assert other == []
    finally:
        env.close()


# ---------------------------------------------------------------------- determinism
def test_seeded_episodes_repeat_across_processes_and_history(vizdoom):
    """reset(seed) gives the same episode in a fresh env, after other episodes, and in a clone."""
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 8, 30).tolist()
    env = gym.make("SEMI/DeadlyCorridor-VizDoom-AV-v0")
    other = gym.make("SEMI/DeadlyCorridor-VizDoom-AV-v0")
    try:
        reference = _play(env, actions, 11)
        assert any(_rms(step[0]["audio"]) > 0.05 for step in reference)  # gunfire is heard
        _play(env, actions[::-1], 3)  # another episode in between (weapon state changes)
        env.reset()
        env.step(3)
        _assert_same(_play(env, actions, 11), reference)
        _assert_same(_play(other, actions, 11), reference)
        clone = pickle.loads(pickle.dumps(env))
        try:
            _assert_same(_play(clone, actions, 11), reference)
        finally:
            clone.close()
        assert [s[0]["image"].tobytes() for s in _play(other, actions, 12)] != [
            s[0]["image"].tobytes() for s in reference
        ]
    finally:
        env.close()
        other.close()


def test_async_vector_env_with_two_workers(vizdoom):
    # spawn: a forked worker would inherit the GL state that earlier tests of this process created
    # (and a spawned worker imports semi_envs through the "module:id" form)
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(f"semi_envs:{BASIC}") for _ in range(2)], context="spawn")
    try:
        obs, infos = envs.reset(seed=[4, 4])
        assert obs["audio"].shape == (2, 2, 1829) and obs["image"].shape == (2, 64, 64, 3)
        for _ in range(6):
            obs, rewards, term, trunc, infos = envs.step(np.array([3, 3]))
            np.testing.assert_array_equal(obs["audio"][0], obs["audio"][1])  # same seed
        assert set(infos) >= {"health", "ammo", "position_x"}
    finally:
        envs.close()


# ---------------------------------------------------------------------- what is heard
def test_the_shot_is_heard_in_the_step_after_attack(vizdoom):
    """Music off: the shot is the only difference between two otherwise identical episodes.

    BasicAudio's idle steps are not silent: its invisible target plays its sight sound in a
    loop (the scenario's cue). The pistol fires 4 tics after ATTACK is pressed, so the shot lands
    in the step after the press.
    """
    press = 5
    idle_env, shot_env = gym.make(BASIC), gym.make(BASIC)
    try:
        idle = _play(idle_env, [0] * 10, 21)
        shot = _play(shot_env, [3 if i == press else 0 for i in range(10)], 21)
        for step in range(press + 1):  # up to and including the press: the same sound
            np.testing.assert_array_equal(idle[step][0]["audio"], shot[step][0]["audio"])
        idle_levels = [_rms(s[0]["audio"]) for s in idle[1:]]
        assert 0.0 < min(idle_levels) and max(idle_levels) < 0.15  # the target's loop
        fired = shot[press + 2]  # trace[0] is the reset observation
        assert fired[1] == -9.0 and fired[4]["ammo"] == 49  # -4 per step, -5 for the shot
        assert idle[press + 2][4]["ammo"] == 50
        assert _rms(fired[0]["audio"]) > 2.5 * max(idle_levels)
        assert _rms(fired[0]["audio"] - idle[press + 2][0]["audio"]) > 0.2
    finally:
        idle_env.close()
        shot_env.close()


def test_info_events_mark_the_shot_and_the_damage(vizdoom):
    env = gym.make(BASIC)
    try:
        _, info = env.reset(seed=21)
        assert info["events"] == frozenset()
        events = [env.step(3 if i == 5 else 0)[4]["events"] for i in range(10)]
        assert events == [set()] * 6 + [{"shot"}] + [set()] * 3  # the step after the press, as the sound
    finally:
        env.close()
    env = gym.make("SEMI/HealthGathering-VizDoom-AV-v0")
    try:
        _, info = env.reset(seed=0)
        health = [info["health"]]
        for _ in range(20):  # standing on the acid floor
            _, _, _, _, info = env.step(0)
            assert ("hurt" in info["events"]) == (info["health"] < health[-1])
            health.append(info["health"])
        assert health[-1] < health[0]
    finally:
        env.close()


def test_idle_steps_are_silent_with_music_off(vizdoom):
    env = gym.make("SEMI/MyWayHome-VizDoom-AV-v0")
    try:
        trace = _play(env, [0] * 12, 2)
        assert all(not np.any(step[0]["audio"]) for step in trace)
        trace = _play(env, [3] * 12, 2)  # walking makes no sound in Doom either
        assert all(_rms(step[0]["audio"]) < 1e-3 for step in trace)
    finally:
        env.close()


def test_stereo_channels_differ_for_a_sound_off_centre(vizdoom):
    env = gym.make(BASIC)
    try:
        trace = _play(env, [0] * 6, 21)
        left, right = (np.mean([_rms(s[0]["audio"][c]) for s in trace[1:]]) for c in (0, 1))
        assert max(left, right) > 1.3 * min(left, right)  # the target is heard to one side
    finally:
        env.close()


# ---------------------------------------------------------------------- start variants
def test_my_way_home_start_variants(vizdoom):
    spawns: dict[str, set] = {}
    for start in ("dense", "sparse", "very_sparse"):
        env = gym.make("SEMI/MyWayHome-VizDoom-AV-v0", start=start)
        try:
            seen = set()
            for k in range(5):
                _, info = env.reset(seed=100) if k == 0 else env.reset()
                seen.add((round(info["position_x"]), round(info["position_y"])))
            spawns[start] = seen
        finally:
            env.close()
    assert spawns["sparse"] == {(240, -176)}
    assert spawns["very_sparse"] == {(544, -672)}
    assert len(spawns["dense"]) >= 3  # random spawn spots of the scenario itself


# ---------------------------------------------------------------------- lifecycle
def test_close_ends_the_engine_and_leaves_no_files(vizdoom, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    env = gym.make(BASIC)
    base = env.unwrapped
    workdir = base._workdir
    env.reset(seed=0)
    env.step(0)
    pids = _engine_pids(workdir)
    assert len(pids) == 1
    env.reset(seed=1)  # a seeded reset restarts the engine: still one process
    assert len(_engine_pids(workdir)) == 1
    env.close()
    env.close()  # idempotent
    deadline = time.monotonic() + 10
    while _engine_pids(workdir) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _engine_pids(workdir) == []
    assert not os.path.exists(workdir)
    assert os.listdir(tmp_path) == []  # no _vizdoom.ini or _vizdoom/ in the working directory


# ---------------------------------------------------------------------- semi-explore, recording
def test_semi_explore_runs_on_my_way_home(vizdoom, tmp_path):
    """``semi-explore`` (PPO + SEMI(PA)) end to end on a ViZDoom id, on a tiny budget."""
    pytest.importorskip("stable_baselines3")
    import csv
    import json
    import math

    from semi_gym.explore import main

    out = tmp_path / "run"
    argv = [
        "--env", "SEMI/MyWayHome-VizDoom-AV-v0", "--out", str(out), "--steps", "256",
        "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
        "--feature-dim", "16", "--no-progress", "--quiet",
        "--reward-kwargs", json.dumps({"batch_size": 32, "learning_starts": 32, "train_freq": 32}),
    ]  # fmt: skip
    assert main(argv) == 0
    for name in ("progress.csv", "curve.png", "agent.zip", "reward.pt", "config.json"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "progress.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(float(r["timesteps"])) for r in rows] == [128, 256]
    for col in (
        "reward/intrinsic_reward",
        "reward/action",
        "reward/perceptual",
        "train/value_loss",
    ):
        assert math.isfinite(float(rows[-1][col])), col


def test_recording_keeps_the_stereo_sound(vizdoom, tmp_path):
    """``semi_envs.recording``: the rendered screen, and a stereo WAV (and AAC track) of the steps."""
    import shutil
    import subprocess
    import wave

    from PIL import Image

    from semi_envs.recording import env_audio_channels, record_episode

    actions = [3 if i == 5 else 0 for i in range(20)]  # one shot, heard in the step after the press
    env, ref_env = gym.make(BASIC, render_mode="rgb_array"), gym.make(BASIC)
    try:
        assert env_audio_channels(env) == 2
        script = iter(actions)
        paths = record_episode(env, tmp_path / "basic", lambda _obs: next(script), seed=21,
                               max_steps=len(actions), fmt="gif")  # fmt: skip
        reference = _play(ref_env, actions, 21)
    finally:
        env.close()
        ref_env.close()
    n = len(reference)  # the reset and 20 steps
    with wave.open(str(paths["wav"])) as w:
        assert (w.getnchannels(), w.getframerate(), w.getnframes()) == (2, 16000, n * 1829)
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2").reshape(n, 1829, 2)
    want = np.stack(
        [np.round(np.clip(s[0]["audio"].T.astype(np.float64), -1, 1) * 32767) for s in reference]
    )
    np.testing.assert_array_equal(pcm, want)  # every step's left and right, in step with the frames
    assert not np.array_equal(pcm[..., 0], pcm[..., 1])  # the target is heard to one side
    loud = [_rms(step / 32767) for step in pcm]
    assert int(np.argmax(loud)) == 7  # the shot (trace index: reset + press + 1)
    with Image.open(paths["gif"]) as gif:
        assert gif.size == (160, 120)  # the rendered screen
    if shutil.which("ffmpeg") and shutil.which("ffprobe"):
        env = gym.make(BASIC, render_mode="rgb_array")
        try:
            mp4 = record_episode(env, tmp_path / "basic", seed=21, max_steps=10, fmt="mp4")["mp4"]
        finally:
            env.close()
        probe = subprocess.run(
            ["ffprobe", "-v", "error", "-show_entries", "stream=codec_type,channels", "-of", "csv=p=0",
             str(mp4)], capture_output=True, text=True, check=True,
        )  # fmt: skip
        assert sorted(probe.stdout.split()) == ["audio,2", "video"]


def test_play_session_in_stereo(vizdoom, monkeypatch):
    """``semi_envs.play`` on an id, headless (SDL dummy drivers): a stereo mixer, the engine closed."""
    pytest.importorskip("pygame", reason='pygame is not installed (pip install "semi-gym[play]")')
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    import pygame

    from semi_envs.play import play

    mixers, made = [], []
    real_make = gym.make

    def make(*args, **kwargs):
        made.append(real_make(*args, **kwargs))
        return made[-1]

    def keys():
        mixers.append(pygame.mixer.get_init())
        return {"fire"}

    monkeypatch.setattr(gym, "make", make)
    result = play(BASIC, seed=0, max_steps=8, fps=1000, key_source=keys)
    assert result["steps"] == 8 and result["episodes"] == 0
    assert result["returns"][0] < -8 * 4  # the living reward and the shots' -5
    assert mixers[0] is not None and mixers[0][0] == 16000 and mixers[0][2] == 2  # stereo
    assert made[0].unwrapped.game is None  # play closed the env it made
