"""``semi-fetch-demo``: a short random rollout of a Fetch RGB-D env to PNG and GIF (RGB beside depth).

Usage::

    semi-fetch-demo                                   # SEMI/FetchPush-RGBD-v0, 50 steps
    semi-fetch-demo --env SEMI/FetchPush3-RGBD-v0 --steps 100 --image-size 84

Writes ``<out>/<name>_rgbd.png`` (first frame) and ``<out>/<name>_rgbd.gif`` (every step; RGB
left, depth right, each labelled), by default into ``runs/fetch-demo/``, and
prints the measured steps/s (physics + contact sensing + RGB-D rendering, one process) and the
episode interaction rate of the random policy (:func:`semi_envs.fetch.demo.random_rollout`).

Exit status 0 on success, 2 with one line naming the fix for a mistake.

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as d:
    ...     rc = main(["--steps", "3", "--image-size", "16", "--out", d, "--quiet"])
    ...     written = sorted(p.name for p in Path(d).iterdir())
    >>> rc, written
    (0, ['FetchPush-RGBD-v0_rgbd.gif', 'FetchPush-RGBD-v0_rgbd.png'])
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw

from semi_envs.fetch.demo import random_rollout
from semi_gym.envs import check_env_id

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``semi-fetch-demo``."""
    parser = argparse.ArgumentParser(prog="semi-fetch-demo", description="Random rollout of a Fetch RGB-D env to PNG + GIF.")
    parser.add_argument("--env", default="SEMI/FetchPush-RGBD-v0", help="a SEMI/Fetch*-RGBD-v0 id")
    parser.add_argument("--steps", type=int, default=50, help="environment steps (default 50 = 1 episode)")
    parser.add_argument("--image-size", type=int, default=64, help="observation image size in pixels (the env's default)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/fetch-demo", help="output directory")
    parser.add_argument("--quiet", action="store_true")
    return parser


def _labelled(frame: np.ndarray) -> Image.Image:
    """The RGB | depth frame of :func:`random_rollout` under a band naming each half."""
    image = Image.fromarray(frame)
    out = Image.new("RGB", (image.width, image.height + 14), "white")
    out.paste(image, (0, 14))
    draw = ImageDraw.Draw(out)
    draw.text((4, 1), "RGB", fill="black")
    draw.text((image.width // 2 + 4, 1), "depth (near = bright)", fill="black")
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the demo, write the PNG and the GIF, print what was measured (unless ``--quiet``)."""
    args = build_parser().parse_args(argv)
    try:
        if args.steps < 1:
            raise ValueError(f"--steps must be at least 1, got {args.steps}.")
        check_env_id(args.env)
        if not args.env.startswith("SEMI/Fetch"):
            raise ValueError(f"{args.env} is not a Fetch id. Fix: pass --env SEMI/FetchPush-RGBD-v0 or another SEMI/Fetch*-RGBD-v0.")
        env = gym.make(args.env, image_size=args.image_size)
    except ValueError as exc:
        print(f"semi-fetch-demo: error: {exc}", file=sys.stderr)
        return 2
    try:
        result = random_rollout(env, args.steps, args.seed)
    finally:
        env.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = args.env.split("/")[-1]
    png, gif = out / f"{name}_rgbd.png", out / f"{name}_rgbd.gif"
    images = [_labelled(f) for f in result.frames]
    images[0].save(png)
    images[0].save(gif, save_all=True, append_images=images[1:], duration=40, loop=0)
    if not args.quiet:
        size = args.image_size
        print(f"{args.env}: {args.steps} steps at {size}x{size} in {result.seconds:.2f} s = "
              f"{args.steps / result.seconds:.1f} steps/s (physics + contacts + RGB-D, one process); steps with a touch: "
              f"{result.touch_steps}; episodes: {result.episodes}, interaction rate: {result.interaction_rate:.2f}")
        print(f"wrote {png} and {gif} (RGB left, depth right: near = bright, {result.near:.2f}-{result.far:.2f} m)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
