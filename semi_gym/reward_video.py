"""A video of where a reward fires: the episode (RGB beside depth where the env has depth) above
a strip chart of each reward component over the episode, a cursor at the current step, the
episode's events marked on the time axis, and the env's sound.

:func:`play_and_score` plays one episode (an agent's, or uniform random actions) and scores all of
its transitions with a reward in one call, without training it (so the chart shows what the reward
had learnt when the episode began); :func:`write_reward_video` draws the chart once and, per frame,
only the cursor, then writes the MP4 through :func:`semi_envs.recording.write_mp4`.

Events on the time axis, from the env's ``info`` (:func:`semi_gym.probe.record_flags`): a touch of
the object (Fetch), a sound event (the arcade games), a swapped sound (the incongruity knob).

Command line: ``semi-record --env ID --out PATH --reward SPEC_OR_FILE [--agent agent.zip]``
(:mod:`semi_gym.record`); ``semi-explore --video`` writes one at the end of a run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from semi_envs.recording import upscale, write_mp4
from semi_gym.probe import record_flags

__all__ = ["EVENT_STYLES", "ScoredEpisode", "chart", "compose_frames", "play_and_score", "write_reward_video"]

#: the silent track of an env without sound: a frame's worth of samples, and their rate
SILENT_WINDOW, SILENT_RATE = 1024, 16000
#: the events marked on the time axis: flag name -> (label, colour)
EVENT_STYLES = {"interaction": ("touch", "#d62728"), "event": ("sound event", "#2ca02c"),
                "incongruent": ("swapped sound", "#9467bd")}


@dataclasses.dataclass
class ScoredEpisode:
    """One episode: ``T + 1`` views (the reset's first), ``T`` steps' audio, the reward's ``T`` values per component."""

    views: np.ndarray  #: (T + 1, H, W, 3) uint8
    audio: np.ndarray  #: ((T + 1) * window,) or ((T + 1) * window, C) float32
    sample_rate: int
    window: int
    components: dict[str, np.ndarray]  #: {component: (T,)}, "total" included
    events: dict[str, np.ndarray]  #: {flag: (T,) bool}, the flags of EVENT_STYLES that occurred


def _view(obs: Mapping[str, np.ndarray], kinds: Mapping[str, str]) -> np.ndarray:
    """The env's images side by side: each ``image`` key as RGB, each ``depth`` key as grey (near = bright)."""
    parts = []
    for key, kind in sorted(kinds.items(), key=lambda kv: kv[1] != "image"):  # RGB first, depth beside it
        if kind == "image":
            image = np.asarray(obs[key])
            parts.append((image if image.shape[-1] == 3 else np.repeat(image[..., :1], 3, axis=-1)).astype(np.uint8))
        elif kind == "depth":
            depth = np.asarray(obs[key], np.float32)[..., 0]
            finite = depth[np.isfinite(depth)]
            lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            grey = np.uint8(255 * (1.0 - np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1)))
            parts.append(np.repeat(grey[..., None], 3, axis=-1))
    return np.concatenate(parts, axis=1)


def _audio_window(audio: np.ndarray, channels: int) -> np.ndarray:
    audio = np.asarray(audio, np.float32)
    if channels > 1:
        return audio[..., -1, :, :].T if audio.ndim == 3 else audio.T  # (C, L) -> (L, C)
    return audio[-1] if audio.ndim == 2 else audio


def play_and_score(env: gym.Env, reward: Any, policy: Callable[[dict[str, np.ndarray]], Any] | None = None, *,
                   steps: int = 500, seed: int = 0) -> ScoredEpisode:
    """Play one episode of ``env`` (at most ``steps`` steps; ``policy(obs) -> action``, default
    uniform random actions seeded with ``seed``) and score its transitions with ``reward``."""
    from semi_envs.recording import env_audio_channels, env_sample_rate

    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}.")
    from semi_reward.modalities import resolve_modalities

    kinds = {k: v for k, v in resolve_modalities(env.observation_space, metadata=env.metadata, min_modalities=1).items()
             if v in ("image", "depth")}
    if not kinds:
        raise ValueError(f"a reward video needs an image or depth observation; {env.spec.id if env.spec else env} "
                         f"has {list(getattr(env.observation_space, 'spaces', {}))}.")
    channels = env_audio_channels(env) if "audio" in env.observation_space.spaces else 1
    if policy is None:
        env.action_space.seed(seed)

        def policy(_obs: dict[str, np.ndarray]) -> Any:
            return env.action_space.sample()

    obs, _ = env.reset(seed=seed)
    observations, actions = [obs], []
    flags: dict[str, np.ndarray] = {}
    for t in range(steps):
        action = policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(np.asarray(action))
        single = {k: [v] for k, v in info.items() if k in ("interaction", "incongruent")}
        if "events" in info:
            single["events"] = [info["events"]]
        record_flags(flags, single, t, steps, 1)
        if terminated or truncated:
            break
    n = len(actions)
    stacked = {k: np.stack([o[k] for o in observations]) for k in observations[0]}
    from semi_reward import Episodes
    from semi_reward.rewards.combined import score_part

    one_episode = Episodes(np.zeros(n, np.int64), np.arange(n) == 0)  # an episodic reward's memory runs over it
    scores = score_part(reward, {k: v[:-1] for k, v in stacked.items()}, np.stack(actions),
                        {k: v[1:] for k, v in stacked.items()}, one_episode)
    if "audio" in stacked:
        audio, rate = [_audio_window(o["audio"], channels) for o in observations], env_sample_rate(env)
    else:  # silence of a frame's length: 1,024 samples at 16 kHz, 15.6 frames a second
        audio, rate = [np.zeros(SILENT_WINDOW, np.float32)] * (n + 1), SILENT_RATE
    return ScoredEpisode(
        views=np.stack([_view(o, kinds) for o in observations]), audio=np.concatenate(audio), sample_rate=rate,
        window=len(audio[0]), components={k: np.asarray(v, float) for k, v in scores.items()},
        events={k: v[:n, 0] for k, v in flags.items() if k in EVENT_STYLES and v[:n].any()})


def chart(components: Mapping[str, np.ndarray], events: Mapping[str, np.ndarray], width: int,
          height: int = 200, title: str = "") -> tuple[np.ndarray, Callable[[float], int]]:
    """The strip chart as an RGB array, and ``x(t) -> pixel column`` of step ``t`` in it.

    Each component is drawn over the steps scaled to its own range (the legend gives it), so that
    a small term's shape shows beside a large one's; events are ticks under the curves.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.03, 0.2, 0.95, 0.6))
    steps = len(next(iter(components.values())))
    t = np.arange(steps)
    for name, values in components.items():
        values = np.asarray(values, float)
        finite = values[np.isfinite(values)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        ax.plot(t, (values - lo) / (hi - lo if hi > lo else 1.0), lw=1.4 if name == "total" else 1.0,
                label=f"{name} {lo:.3g}-{hi:.3g}")
    for i, (name, flag) in enumerate(events.items()):
        label, colour = EVENT_STYLES[name]
        where = np.flatnonzero(flag)
        ax.plot(where, np.full(where.size, -0.12 - 0.1 * i), "|", color=colour, ms=8, mew=1.5, label=label)
    ax.set_xlim(-0.5, max(steps - 0.5, 0.5))
    ax.set_ylim(-0.15 - 0.1 * len(events), 1.08)
    ax.set_yticks([])
    ax.set_xlabel("step", fontsize=7, labelpad=1)
    ax.tick_params(labelsize=6, pad=1)
    ax.legend(fontsize=6, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False, handlelength=1.2)
    if title:
        fig.text(0.01, 0.01, title, fontsize=6, color="#555555")
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def column(step: float) -> int:
        x, _ = ax.transData.transform((step, 0.0))
        return int(round(min(max(x, 0), width - 1)))

    return image, column


def compose_frames(episode: ScoredEpisode, width: int | None = None, title: str = "") -> np.ndarray:
    """Every output frame: the view (upscaled) above the chart with the cursor at the frame's step."""
    views = upscale(episode.views, min_side=256)
    width = max(width or 0, views.shape[2], 512) // 2 * 2
    if views.shape[2] != width:
        pad = width - views.shape[2]
        views = np.pad(views, ((0, 0), (0, 0), (pad // 2, pad - pad // 2), (0, 0)))
    strip, column = chart(episode.components, episode.events, width, title=title)
    strip = strip[: strip.shape[0] // 2 * 2]
    frames = np.empty((len(views), views.shape[1] + strip.shape[0], width, 3), np.uint8)
    frames[:, : views.shape[1]] = views
    for i in range(len(views)):
        frames[i, views.shape[1]:] = strip
        x = column(i - 0.5)  # frame i shows the state after step i - 1: the cursor sits between steps
        frames[i, views.shape[1]:, max(x - 1, 0): x + 1] = (0, 0, 0)
    return frames


def write_reward_video(path: str | Path, episode: ScoredEpisode, title: str = "") -> Path:
    """Write ``<path>.mp4``: :func:`compose_frames` with the episode's sound (needs ffmpeg)."""
    frames = compose_frames(episode, title=title)
    return write_mp4(path, frames, episode.audio, episode.sample_rate, episode.sample_rate / episode.window)
