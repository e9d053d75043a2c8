"""A random rollout of a Fetch RGB-D env as pictures: RGB beside depth (``semi-fetch-demo``'s library).

:func:`random_rollout` steps an env with random actions and keeps every frame as an RGB | depth
image (:func:`side_by_side`, depth grey-scaled by :func:`depth_to_gray` over the scene's depths in
the first frame), with the steps per second and the interaction statistics of the random policy.
The command that writes them to PNG and GIF is :mod:`semi_gym.fetch_demo`.

Example:
    >>> import gymnasium as gym
    >>> env = gym.make("SEMI/FetchPush-RGBD-v0", image_size=16)
    >>> result = random_rollout(env, steps=3, seed=0)
    >>> len(result.frames), result.frames[0].shape
    (4, (48, 96, 3))
    >>> env.close()
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from semi_envs.fetch.rgbd import InteractionRate

__all__ = ["RGBDRollout", "depth_to_gray", "random_rollout", "side_by_side"]


def depth_to_gray(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """Map depth (H, W, 1) in [near, far] to a uint8 RGB image, near = bright."""
    d = np.clip((depth[..., 0] - near) / max(far - near, 1e-9), 0.0, 1.0)
    g = ((1.0 - d) * 255).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=-1)


def side_by_side(obs: dict[str, np.ndarray], near: float, far: float, scale: int = 3) -> np.ndarray:
    """RGB beside depth, upscaled ``scale`` times (nearest neighbour)."""
    img = np.concatenate([obs["rgb"], depth_to_gray(obs["depth"], near, far)], axis=1)
    return img.repeat(scale, axis=0).repeat(scale, axis=1)


@dataclass
class RGBDRollout:
    """What :func:`random_rollout` returns.

    Attributes:
        frames: ``steps + 1`` RGB | depth images (the reset frame first).
        near, far: the depth range the grey scale spans, in metres.
        seconds: wall time of the steps (physics, contact sensing and RGB-D rendering).
        touch_steps: steps on which the gripper touched something.
        episodes: episodes finished.
        interaction_rate: fraction of the finished episodes with an interaction.
    """

    frames: list[np.ndarray]
    near: float
    far: float
    seconds: float
    touch_steps: int
    episodes: int
    interaction_rate: float


def random_rollout(env: gym.Env, steps: int, seed: int = 0) -> RGBDRollout:
    """Step a Fetch RGB-D ``env`` ``steps`` times with random actions (resetting at episode ends)."""
    if steps < 1:
        raise ValueError(f"steps must be at least 1, got {steps}")
    _, far_clip = env.unwrapped.depth_range
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    # Grey scale stretched over the scene's depths in the first frame (background excluded).
    scene = obs["depth"][obs["depth"] < far_clip]
    near, far = (float(scene.min()), float(scene.max())) if scene.size else env.unwrapped.depth_range
    frames = [side_by_side(obs, near, far)]
    rate = InteractionRate()
    touches = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(env.action_space.sample())
        touches += int(info["interaction"])
        rate.update(info, terminated, truncated)
        frames.append(side_by_side(obs, near, far))
        if terminated or truncated:
            obs, _ = env.reset()
    seconds = time.perf_counter() - t0
    return RGBDRollout(frames, near, far, seconds, touches, rate.episodes, rate.rate)
