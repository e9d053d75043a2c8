"""``semi-record``: record an episode of an env with its sound (:func:`semi_envs.recording.record_episode`).

Usage::

    semi-record SEMI/Breakout-ALE-AV-v0 runs/breakout --steps 300   # MP4 with sound (ffmpeg on PATH)
    semi-record SEMI/Paddle-AV-v0 runs/paddle --fmt gif            # GIF + WAV

Example:
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     paths = main(["SEMI/Paddle-AV-v0", f"{d}/ep", "--steps", "3", "--fmt", "gif", "--quiet"])
    >>> sorted(paths)
    ['gif', 'wav']
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

import semi_envs  # noqa: F401  (registers the SEMI/ ids)
from semi_envs.recording import record_episode

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``semi-record``."""
    parser = argparse.ArgumentParser(prog="semi-record", description="Record an episode of a SEMI env with its sound.")
    parser.add_argument("env_id", help="e.g. SEMI/Breakout-ALE-AV-v0")
    parser.add_argument("out", help="output path without suffix")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fmt", choices=("auto", "mp4", "gif"), default="auto")
    parser.add_argument("--quiet", action="store_true", help="do not print the paths written")
    return parser


def main(argv: list[str] | None = None) -> dict[str, Path]:
    """``semi-record ENV_ID OUT [--steps N] [--seed S] [--fmt auto|mp4|gif]``; returns the paths written."""
    args = build_parser().parse_args(argv)
    env = gym.make(args.env_id, render_mode="rgb_array")
    try:
        paths = record_episode(env, args.out, max_steps=args.steps, seed=args.seed, fmt=args.fmt)
    finally:
        env.close()
    if not args.quiet:
        for kind, p in paths.items():
            print(f"{kind}: {p}")
    return paths


if __name__ == "__main__":
    main()
