"""Record an episode of an audio-visual env so a person can watch it and listen to it.

:func:`rollout` plays one episode and keeps every frame and every step's audio window;
:func:`record_episode` writes it as an MP4 with its sound (through the ``ffmpeg`` program, when it
is on ``PATH``) or as a GIF plus a WAV of the same duration. Each frame is shown for exactly one
step's audio, so the frame rate is ``sample_rate / window``: 15.625 fps for the arcade games
(1,024 samples at 16 kHz), 15 fps for the ALE games at frameskip 4 (2,048 samples at 30,720 Hz).

The audio of a step is the env's ``audio`` observation: shape ``(L,)``, or ``(K, L)`` with
``audio_history=K``, of which the newest window (the last row) is the step's own sound. An env
whose ``metadata["audio_channels"]`` is ``C > 1`` has channels-first audio ``(C, L)`` (the ViZDoom
ids: ``(2, L)``, left then right): it is recorded with all its channels (a stereo WAV, a stereo
AAC track), see :func:`env_audio_channels`.

Command line (:mod:`semi_gym.record`)::

    semi-record --env SEMI/Breakout-ALE-AV-v0 --out runs/breakout --steps 300

Example:
    >>> import numpy as np, pathlib, tempfile, wave
    >>> frames = np.zeros((3, 8, 8, 3), np.uint8)
    >>> audio = np.zeros(3 * 100, np.float32)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     paths = write_gif_wav(pathlib.Path(tmp) / "ep", frames, audio, 1000)
    ...     with wave.open(str(paths["wav"])) as w:
    ...         (w.getframerate(), w.getnframes())
    (1000, 300)
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import wave
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "Episode",
    "env_audio_channels",
    "env_sample_rate",
    "record_episode",
    "rollout",
    "upscale",
    "write_gif_wav",
    "write_mp4",
    "write_wav",
]


@dataclass
class Episode:
    """One recorded episode: ``T`` frames, and ``T`` audio windows of ``window`` samples each.

    Frame ``t`` (``t = 0`` is the reset observation) is shown while audio window ``t`` plays.
    """

    frames: np.ndarray  #: (T, H, W, 3) uint8
    audio: np.ndarray  #: (T * window,) float32 in [-1, 1]; (T * window, C) for C channels
    sample_rate: int
    window: int
    rewards: list[float] = field(default_factory=list)  #: the T - 1 step rewards
    infos: list[dict[str, Any]] = field(default_factory=list)  #: the T - 1 step infos

    @property
    def fps(self) -> float:
        """Frames per second that keep picture and sound in step: ``sample_rate / window``."""
        return self.sample_rate / self.window


def env_sample_rate(env: gym.Env) -> int:
    """The audio sample rate of ``env``: its ``sample_rate``, its game's, or its metadata's."""
    base = env.unwrapped
    for owner in (base, getattr(base, "game", None)):
        rate = getattr(owner, "sample_rate", None)
        if isinstance(rate, (int, np.integer)) and rate > 0:
            return int(rate)
    rate = base.metadata.get("audio_sample_rate")
    if rate:
        return int(rate)
    raise ValueError(
        f"cannot tell the audio sample rate of {base}: pass sample_rate= explicitly "
        "(the env has no sample_rate attribute and no metadata['audio_sample_rate'])"
    )


def env_audio_channels(env: gym.Env) -> int:
    """Channels of ``env``'s audio observation: ``metadata["audio_channels"]``, else 1.

    With ``C > 1`` the observation is channels first, ``(C, L)``; with 1 it is ``(L,)`` or, with
    ``audio_history=K``, ``(K, L)`` stacked windows (the newest last).
    """
    channels = env.unwrapped.metadata.get("audio_channels", 1)
    if isinstance(channels, bool) or not isinstance(channels, (int, np.integer)) or channels < 1:
        raise ValueError(f"metadata['audio_channels'] must be an int >= 1, got {channels!r}")
    return int(channels)


def _step_audio(audio: np.ndarray, channels: int = 1) -> np.ndarray:
    """One step's sound: ``(L,)`` for mono, ``(L, C)`` (sample-major, as in a WAV) for ``C > 1``."""
    audio = np.asarray(audio, np.float32)
    if channels > 1:
        if audio.ndim != 2 or audio.shape[0] != channels:
            raise ValueError(
                f"the env declares {channels} audio channels: expected audio of shape "
                f"({channels}, L), got {audio.shape}"
            )
        return audio.T
    if audio.ndim == 2:  # audio_history=K: (K, L), the newest window last
        return audio[-1]
    if audio.ndim != 1:
        raise ValueError(f"audio observation must have shape (L,) or (K, L), got {audio.shape}")
    return audio


def _rgb(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image, np.uint8)
    if image.ndim == 2:
        image = image[..., None]
    if image.shape[-1] == 1:
        image = np.repeat(image, 3, axis=-1)
    return image


def rollout(
    env: gym.Env,
    policy: Callable[[dict[str, np.ndarray]], Any] | None = None,
    *,
    max_steps: int = 1000,
    seed: int | None = None,
    sample_rate: int | None = None,
) -> Episode:
    """Play one episode (or ``max_steps`` steps) and keep every frame and audio window.

    Frames are ``env.render()`` when the env renders ``rgb_array`` (the upscaled frame), else the
    ``image`` observation. ``policy(obs) -> action``; default: uniform random actions from the
    action space (seeded with ``seed``). The audio keeps every channel the env declares
    (:func:`env_audio_channels`): ``(T * window,)`` mono, ``(T * window, C)`` otherwise.
    """
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    rate = int(sample_rate) if sample_rate is not None else env_sample_rate(env)
    channels = env_audio_channels(env)
    use_render = getattr(env, "render_mode", None) == "rgb_array"
    if policy is None:
        env.action_space.seed(seed)

        def policy(_obs: dict[str, np.ndarray]) -> Any:
            return env.action_space.sample()

    obs, _ = env.reset(seed=seed)
    frames = [_rgb(env.render() if use_render else obs["image"])]
    audio = [_step_audio(obs["audio"], channels)]
    rewards: list[float] = []
    infos: list[dict[str, Any]] = []
    for _ in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        frames.append(_rgb(env.render() if use_render else obs["image"]))
        audio.append(_step_audio(obs["audio"], channels))
        rewards.append(float(reward))
        infos.append(info)
        if terminated or truncated:
            break
    return Episode(
        frames=np.stack(frames),
        audio=np.concatenate(audio),
        sample_rate=rate,
        window=len(audio[0]),
        rewards=rewards,
        infos=infos,
    )


def upscale(frames: np.ndarray, min_side: int = 256) -> np.ndarray:
    """Nearest-neighbour upscale ``(T, H, W, 3)`` frames by an integer factor to ``min_side``.

    The result has even height and width (H.264's yuv420p needs them).
    """
    frames = np.asarray(frames, np.uint8)
    factor = max(1, -(-min_side // min(frames.shape[1:3])))
    out = frames.repeat(factor, axis=1).repeat(factor, axis=2)
    return out[:, : out.shape[1] // 2 * 2, : out.shape[2] // 2 * 2]


def write_wav(path: str | Path, audio: np.ndarray, sample_rate: int) -> Path:
    """Write float audio in [-1, 1] as 16-bit PCM WAV; return the path.

    ``audio`` is ``(n,)`` (mono) or ``(n, C)`` (``C`` channels, e.g. left and right).
    """
    path = Path(path)
    audio = np.asarray(audio, np.float64)
    if audio.ndim not in (1, 2) or (audio.ndim == 2 and audio.shape[1] < 1):
        raise ValueError(f"audio must have shape (n,) or (n, channels), got {audio.shape}")
    channels = 1 if audio.ndim == 1 else audio.shape[1]
    pcm = np.round(np.clip(audio, -1.0, 1.0) * 32767).astype("<i2")  # C order: interleaved
    with wave.open(str(path), "wb") as out:
        out.setnchannels(channels)
        out.setsampwidth(2)
        out.setframerate(int(sample_rate))
        out.writeframes(pcm.tobytes())
    return path


def write_gif_wav(
    stem: str | Path,
    frames: np.ndarray,
    audio: np.ndarray,
    sample_rate: int,
    fps: float | None = None,
) -> dict[str, Path]:
    """Write ``<stem>.gif`` (one frame per step) and ``<stem>.wav`` (the same duration).

    GIF frame durations are whole centiseconds (the format's unit); the rounding is spread over the
    frames, so the GIF's total duration matches the WAV's to within 10 ms. A frame identical to the
    one before is merged into it by the GIF writer (its duration is added), so a GIF has one frame
    per run of identical steps; the WAV always has ``len(frames) * window`` samples.
    """
    from PIL import Image

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    frames = np.asarray(frames, np.uint8)
    if fps is None:
        fps = sample_rate / (len(audio) / len(frames))
    edges = np.round(np.arange(len(frames) + 1) * 100.0 / fps).astype(int)
    durations = (10 * np.maximum(np.diff(edges), 1)).tolist()
    images = [Image.fromarray(f) for f in frames]
    gif = stem.with_suffix(".gif")
    images[0].save(
        gif, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=False
    )
    wav = write_wav(stem.with_suffix(".wav"), audio, sample_rate)
    return {"gif": gif, "wav": wav}


def write_mp4(
    path: str | Path,
    frames: np.ndarray,
    audio: np.ndarray,
    sample_rate: int,
    fps: float | None = None,
    *,
    ffmpeg: str | None = None,
) -> Path:
    """Write an H.264/AAC MP4 of ``frames`` with ``audio`` through the ``ffmpeg`` program."""
    exe = ffmpeg or shutil.which("ffmpeg")
    if exe is None:
        raise FileNotFoundError(
            "ffmpeg is not on PATH: install it (Debian: apt-get install ffmpeg) "
            "or write a GIF + WAV with record_episode(..., fmt='gif')"
        )
    path = Path(path).with_suffix(".mp4")
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = upscale(frames)
    if fps is None:
        fps = sample_rate / (len(audio) / len(frames))
    _, height, width, _ = frames.shape
    with tempfile.TemporaryDirectory() as tmp:
        wav = write_wav(Path(tmp) / "audio.wav", audio, sample_rate)
        cmd = [
            exe, "-y", "-loglevel", "error",
            "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", f"{fps:.6f}",
            "-i", "-", "-i", str(wav),
            "-c:v", "libx264", "-pix_fmt", "yuv420p", "-c:a", "aac", "-b:a", "128k",
            str(path),
        ]  # fmt: skip
        proc = subprocess.run(
            cmd, input=np.ascontiguousarray(frames).tobytes(), capture_output=True
        )
        if proc.returncode != 0:
            raise RuntimeError(
                f"ffmpeg failed ({proc.returncode}): {proc.stderr.decode(errors='replace')[-2000:]}"
            )
    return path


def record_episode(
    env: gym.Env,
    path: str | Path,
    policy: Callable[[dict[str, np.ndarray]], Any] | None = None,
    *,
    max_steps: int = 1000,
    seed: int | None = None,
    fmt: str = "auto",
    sample_rate: int | None = None,
) -> dict[str, Path]:
    """Play an episode and write it with its sound; return the written paths by kind.

    Args:
        env: an env with ``image`` and ``audio`` observations.
        path: output path without (or with, ignored) suffix.
        policy: ``policy(obs) -> action``; default random actions.
        max_steps: step limit of the recording.
        seed: reset seed (and the random policy's seed).
        fmt: ``"mp4"`` (needs ffmpeg), ``"gif"`` (GIF + WAV), or ``"auto"`` (MP4 if ffmpeg is
            on PATH, else GIF + WAV).
        sample_rate: the audio rate, when the env does not say it.
    """
    if fmt not in ("auto", "mp4", "gif"):
        raise ValueError(f"fmt must be 'auto', 'mp4' or 'gif', got {fmt!r}")
    episode = rollout(env, policy, max_steps=max_steps, seed=seed, sample_rate=sample_rate)
    stem = Path(path).with_suffix("")
    if fmt == "mp4" or (fmt == "auto" and shutil.which("ffmpeg")):
        return {
            "mp4": write_mp4(stem, episode.frames, episode.audio, episode.sample_rate, episode.fps)
        }
    return write_gif_wav(stem, episode.frames, episode.audio, episode.sample_rate, episode.fps)
