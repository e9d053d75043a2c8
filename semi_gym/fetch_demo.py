"""``semi-fetch-demo``: a short random rollout of a Fetch RGB-D env to PNG and GIF (RGB beside depth).

Usage::

    semi-fetch-demo                                   # SEMI/FetchPush-RGBD-v0, 50 steps
    semi-fetch-demo --env-id SEMI/FetchPush3-RGBD-v0 --steps 100 --size 84

Writes ``<out>/<name>_rgbd.png`` (first frame) and ``<out>/<name>_rgbd.gif`` (every step), and
prints the measured steps/s (physics + contact sensing + RGB-D rendering, one process) and the
episode interaction rate of the random policy (:func:`semi_envs.fetch.demo.random_rollout`).

Example:
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     summary = main(["--steps", "3", "--size", "16", "--out", d, "--quiet"])
    >>> summary["steps"], summary["png"].endswith("FetchPush-RGBD-v0_rgbd.png")
    (3, True)
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import gymnasium as gym
from PIL import Image

import semi_envs  # noqa: F401  (registers the SEMI/ ids)
from semi_envs.fetch.demo import random_rollout

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``semi-fetch-demo``."""
    parser = argparse.ArgumentParser(prog="semi-fetch-demo", description="Random rollout of a Fetch RGB-D env to PNG + GIF.")
    parser.add_argument("--env-id", default="SEMI/FetchPush-RGBD-v0")
    parser.add_argument("--steps", type=int, default=50, help="environment steps (default 50 = 1 episode)")
    parser.add_argument("--size", type=int, default=84, help="image size in pixels")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="outputs", help="output directory")
    parser.add_argument("--quiet", action="store_true")
    return parser


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the demo; return a summary dict (also printed)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be at least 1")
    env = gym.make(args.env_id, image_size=args.size)
    try:
        result = random_rollout(env, args.steps, args.seed)
    finally:
        env.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = args.env_id.split("/")[-1]
    png, gif = out / f"{name}_rgbd.png", out / f"{name}_rgbd.gif"
    images = [Image.fromarray(f) for f in result.frames]
    images[0].save(png)
    images[0].save(gif, save_all=True, append_images=images[1:], duration=40, loop=0)
    summary = {
        "env_id": args.env_id,
        "steps": args.steps,
        "size": args.size,
        "steps_per_s": round(args.steps / result.seconds, 1),
        "touch_steps": result.touch_steps,
        "episodes": result.episodes,
        "interaction_rate": result.interaction_rate,
        "png": str(png),
        "gif": str(gif),
    }
    if not args.quiet:
        print(f"{args.env_id}: {args.steps} steps at {args.size}x{args.size} in {result.seconds:.2f} s = "
              f"{summary['steps_per_s']} steps/s (physics + contacts + RGB-D, one process); steps with a touch: "
              f"{result.touch_steps}; episodes: {result.episodes}, interaction rate: {result.interaction_rate:.2f}")
        print(f"wrote {png} and {gif} (RGB left, depth right: near = bright, {result.near:.2f}-{result.far:.2f} m)")
    return summary


if __name__ == "__main__":
    main()
