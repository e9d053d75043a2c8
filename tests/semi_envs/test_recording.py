"""semi_envs.recording: episodes written as GIF + WAV or MP4 with their sound."""

from __future__ import annotations

import json
import shutil
import subprocess
import wave

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from PIL import Image

from semi_envs.recording import env_sample_rate, record_episode, rollout, upscale, write_wav


class Beeper(gym.Env):
    """A tiny env: a bright pixel walks right; each step's audio is a tone of that step's index."""

    metadata = {"render_modes": [], "modalities": {"image": "image", "audio": "audio"}}

    def __init__(self, window: int = 160, history: int | None = None, length: int = 12):
        self.sample_rate = 8000
        self.window = window
        self.history = history
        self.length = length
        shape = (window,) if history is None else (history, window)
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (8, 16, 3), np.uint8),
                "audio": spaces.Box(-1, 1, shape, np.float32),
            }
        )
        self.action_space = spaces.Discrete(2)

    def _obs(self):
        img = np.zeros((8, 16, 3), np.uint8)
        img[:, self.t % 16] = 255
        tone = (0.01 * self.t) * np.ones(self.window, np.float32)
        audio = (
            tone
            if self.history is None
            else np.stack([tone * 0 - 0.5] * (self.history - 1) + [tone])
        )
        return {"image": img, "audio": audio}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), 1.0, self.t >= self.length, False, {"t": self.t}


@pytest.mark.parametrize("history", [None, 3])
def test_gif_and_wav_match_the_audio_steps(tmp_path, history):
    env = Beeper(history=history, length=12)
    paths = record_episode(env, tmp_path / "ep", fmt="gif", seed=0, max_steps=100)
    n_frames = 13  # reset + 12 steps
    with wave.open(str(paths["wav"])) as w:
        assert w.getframerate() == 8000
        assert w.getnchannels() == 1 and w.getsampwidth() == 2
        assert w.getnframes() == n_frames * 160
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2").reshape(n_frames, 160)
    # each frame's window holds that step's own tone (the newest window under audio_history)
    np.testing.assert_allclose(pcm[:, 0] / 32767, 0.01 * np.arange(n_frames), atol=1e-4)
    with Image.open(paths["gif"]) as gif:
        assert gif.n_frames == n_frames
        total_ms = 0
        for k in range(gif.n_frames):
            gif.seek(k)
            total_ms += gif.info["duration"]
            assert np.asarray(gif.convert("RGB"))[:, k % 16].min() == 255  # the walking pixel
    assert abs(total_ms - 1000 * n_frames * 160 / 8000) <= 10  # the GIF lasts as long as the WAV


def test_rollout_stops_at_max_steps_and_keeps_rewards():
    episode = rollout(Beeper(length=50), max_steps=5, seed=1)
    assert episode.frames.shape == (6, 8, 16, 3)
    assert episode.audio.shape == (6 * 160,)
    assert episode.rewards == [1.0] * 5 and episode.fps == 8000 / 160


def test_sample_rate_discovery_and_errors(tmp_path):
    assert env_sample_rate(Beeper()) == 8000
    env = Beeper()
    del env.sample_rate
    with pytest.raises(ValueError, match="sample_rate="):
        env_sample_rate(env)
    with pytest.raises(ValueError, match="fmt"):
        record_episode(Beeper(), tmp_path / "x", fmt="avi")
    with pytest.raises(ValueError, match="max_steps"):
        rollout(Beeper(), max_steps=0)


def test_wav_clips_and_upscale_is_even(tmp_path):
    path = write_wav(tmp_path / "a.wav", np.array([2.0, -2.0, 0.5], np.float32), 16000)
    with wave.open(str(path)) as w:
        np.testing.assert_array_equal(np.frombuffer(w.readframes(3), "<i2"), [32767, -32767, 16384])
    big = upscale(np.zeros((2, 63, 21, 3), np.uint8), min_side=100)
    assert big.shape[1] % 2 == 0 and big.shape[2] % 2 == 0 and min(big.shape[1:3]) >= 100


@pytest.mark.skipif(
    shutil.which("ffprobe") is None, reason="ffmpeg/ffprobe not on PATH (apt-get install ffmpeg)"
)
def test_mp4_has_video_and_audio_of_the_same_length(tmp_path):
    paths = record_episode(Beeper(length=30), tmp_path / "ep", fmt="mp4", seed=0)
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-show_streams", "-of", "json", str(paths["mp4"])],
        capture_output=True,
        check=True,
    )
    streams = {s["codec_type"]: s for s in json.loads(probe.stdout)["streams"]}
    assert set(streams) == {"video", "audio"}
    assert int(streams["video"]["nb_frames"]) == 31
    expected = 31 * 160 / 8000
    assert abs(float(streams["video"]["duration"]) - expected) < 0.05
    assert abs(float(streams["audio"]["duration"]) - expected) < 0.1


def test_records_an_ale_episode_with_sound(tmp_path):
    pytest.importorskip("ale_py", reason='ale-py is not installed (pip install "semi-gym[ale]")')
    import semi_envs  # noqa: F401

    env = gym.make(
        "SEMI/Breakout-ALE-AV-v0", render_mode="rgb_array", repeat_action_probability=0.0
    )
    paths = record_episode(
        env, tmp_path / "breakout", fmt="gif", seed=0, max_steps=40, policy=lambda o: 1
    )
    with wave.open(str(paths["wav"])) as w:
        assert w.getframerate() == 30720
        assert w.getnframes() == 41 * 2048
        assert np.abs(np.frombuffer(w.readframes(w.getnframes()), "<i2")).max() > 0
    frames = rollout(
        gym.make("SEMI/Breakout-ALE-AV-v0", render_mode="rgb_array", repeat_action_probability=0.0),
        lambda o: 1,
        seed=0,
        max_steps=40,
    ).frames
    changes = 1 + sum(
        not np.array_equal(a, b) for a, b in zip(frames[:-1], frames[1:], strict=True)
    )
    with Image.open(paths["gif"]) as gif:
        # identical consecutive frames are merged by the GIF writer, durations added
        assert gif.n_frames == changes and gif.size == (160, 210)
        total_ms = 0
        for k in range(gif.n_frames):
            gif.seek(k)
            total_ms += gif.info["duration"]
    assert abs(total_ms - 1000 * 41 / 15) <= 10


def test_stereo_env_is_recorded_in_stereo(tmp_path):
    """``metadata["audio_channels"] = 2``: ``(2, L)`` audio is left/right, not stacked windows."""
    env = Beeper(history=2, length=4)
    env.metadata = {**env.metadata, "audio_channels": 2}  # rows: left (-0.5), right (the tone)
    episode = rollout(env, seed=0)
    assert episode.audio.shape == (5 * 160, 2) and episode.window == 160
    np.testing.assert_array_equal(episode.audio[:, 0], -0.5)
    paths = record_episode(env, tmp_path / "ep", fmt="gif", seed=0)
    with wave.open(str(paths["wav"])) as w:
        assert (w.getnchannels(), w.getnframes()) == (2, 5 * 160)
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2").reshape(5, 160, 2)
    assert (pcm[..., 0] == -16384).all()
    np.testing.assert_allclose(pcm[:, 0, 1] / 32767, 0.01 * np.arange(5), atol=1e-4)
    env.metadata = {**env.metadata, "audio_channels": 3}
    with pytest.raises(ValueError, match="3 audio channels"):
        rollout(env, seed=0)
