"""Reward videos (semi_gym.reward_video, ``semi-record --reward``, ``semi-explore --video``): the
chart follows the reward, the cursor follows the frame, both streams are in the file, and the
command's mistakes get one clear line."""

from __future__ import annotations

import json
import shutil
import subprocess

import gymnasium as gym
import numpy as np
import pytest

import semi_envs  # noqa: F401
from semi_gym.explore import ExploreConfig
from semi_gym.record import main as record
from semi_gym.reward_video import ScoredEpisode, compose_frames, play_and_score
from semi_reward import make_reward

FFMPEG = shutil.which("ffmpeg") is not None and shutil.which("ffprobe") is not None


def _episode(values: dict[str, np.ndarray], steps: int = 20) -> ScoredEpisode:
    views = np.zeros((steps + 1, 16, 16, 3), np.uint8)
    views[:, 4:12, 4:12] = 200
    return ScoredEpisode(views=views, audio=np.zeros((steps + 1) * 100, np.float32), sample_rate=1500, window=100,
                         components=values, events={"event": np.arange(steps) % 5 == 0})


def test_two_reward_series_draw_different_charts_under_the_same_frame():
    rising, falling = np.linspace(0, 1, 20), np.linspace(1, 0, 20)
    a = compose_frames(_episode({"total": rising}))
    b = compose_frames(_episode({"total": falling}))
    view_rows = 256  # the 16 px view upscaled to at least 256 px
    assert a.shape == b.shape and a.shape[1] > view_rows
    assert np.array_equal(a[5, :view_rows], b[5, :view_rows])  # the same picture
    assert not np.array_equal(a[5, view_rows:], b[5, view_rows:])  # another curve under it


def test_the_cursor_moves_with_the_frame():
    frames = compose_frames(_episode({"total": np.ones(20)}))
    chart_part = frames[:, 260:]
    black = [set(np.flatnonzero((chart_part[i] == 0).all(axis=-1).all(axis=0))) for i in (2, 15)]
    assert black[0] and black[1] and max(black[0]) < min(black[1])


def test_play_and_score_scores_every_step_and_flags_sound_events():
    env = gym.make("SEMI/MazeChase-AV-v0")
    reward = make_reward("rnd", env.observation_space, env.action_space, metadata=env.metadata, seed=0)
    episode = play_and_score(env, reward, steps=60, seed=0)
    steps = len(episode.views) - 1
    assert set(episode.components) >= {"total"} and all(len(v) == steps for v in episode.components.values())
    assert len(episode.audio) == (steps + 1) * episode.window and episode.events.get("event") is not None
    direct = reward.score(*_transitions(env, episode_steps=steps))
    np.testing.assert_allclose(episode.components["total"], direct["total"], rtol=1e-5)


def _transitions(env: gym.Env, episode_steps: int):
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    seen, actions = [obs], []
    for _ in range(episode_steps):
        action = env.action_space.sample()
        obs, *_ = env.step(action)
        seen.append(obs)
        actions.append(action)
    stacked = {k: np.stack([o[k] for o in seen]) for k in seen[0]}
    return {k: v[:-1] for k, v in stacked.items()}, np.stack(actions), {k: v[1:] for k, v in stacked.items()}


@pytest.mark.skipif(not FFMPEG, reason="needs ffmpeg and ffprobe")
def test_semi_record_writes_video_and_sound_for_fetch_and_games(tmp_path):
    for env_id in ("SEMI/MazeChase-AV-v0", "SEMI/FetchPush-RGBD-v0"):
        out = tmp_path / env_id.split("/")[1]
        assert record(["--env", env_id, "--out", str(out), "--reward", "semi-pa", "--steps", "20", "--quiet"]) == 0
        probe = subprocess.run(["ffprobe", "-v", "error", "-show_entries", "stream=codec_type", "-of", "json",
                                str(out.with_suffix(".mp4"))], capture_output=True, text=True, check=True)
        kinds = sorted(s["codec_type"] for s in json.loads(probe.stdout)["streams"])
        assert kinds == ["audio", "video"], env_id


def test_semi_record_mistakes_are_one_clear_line(tmp_path, capsys):
    base = ["--env", "SEMI/Paddle-AV-v0", "--out", str(tmp_path / "x"), "--steps", "3"]
    assert record([*base, "--agent", str(tmp_path / "agent.zip")]) == 2
    assert "--agent draws a reward's video: add --reward" in capsys.readouterr().err
    assert record([*base, "--reward", "semi-pa", "--fmt", "gif"]) == 2
    assert "drop --fmt gif" in capsys.readouterr().err
    assert record([*base, "--reward", "semi-pa", "--agent", str(tmp_path / "none.zip")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_explore_video_needs_a_learned_reward_on_sb3():
    with pytest.raises(ValueError, match="--video draws the run's reward"):
        ExploreConfig(env="SEMI/Paddle-AV-v0", reward="random", video=True).validate()
