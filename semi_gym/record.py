"""``semi-record``: record an episode of an env with its sound (:func:`semi_envs.recording.record_episode`).

Usage::

    semi-record --env SEMI/Breakout-ALE-AV-v0 --out runs/breakout --steps 300   # MP4 with sound (ffmpeg)
    semi-record --env SEMI/Paddle-AV-v0 --out runs/paddle --fmt gif            # GIF + WAV

Exit status 0 on success, 2 with one line naming the fix for a mistake (an unknown id or
option, a bad number).

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as d:
    ...     rc = main(["--env", "SEMI/Paddle-AV-v0", "--out", f"{d}/ep", "--steps", "3", "--fmt", "gif", "--quiet"])
    ...     written = sorted(p.name for p in Path(d).iterdir())
    >>> rc, written
    (0, ['ep.gif', 'ep.wav'])
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym

from semi_envs.recording import record_episode
from semi_gym.cli import json_object
from semi_gym.envs import check_env_id, check_env_kwargs

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``semi-record``."""
    parser = argparse.ArgumentParser(prog="semi-record", description="Record an episode of a SEMI env with its sound.")
    parser.add_argument("--env", required=True, help="env id, e.g. SEMI/Breakout-ALE-AV-v0")
    parser.add_argument("--out", required=True, help="output path without suffix")
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fmt", choices=("auto", "mp4", "gif"), default="auto")
    parser.add_argument("--env-kwargs", type=json_object, default={}, help="JSON object passed to gym.make")
    parser.add_argument("--quiet", action="store_true", help="do not print the paths written")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``semi-record --env ID --out PATH [--steps N] [--seed S] [--fmt auto|mp4|gif] [--env-kwargs JSON]``."""
    args = build_parser().parse_args(argv)
    try:
        if args.steps < 1:
            raise ValueError(f"--steps must be at least 1, got {args.steps}.")
        check_env_id(args.env, "--env")
        check_env_kwargs(args.env, args.env_kwargs)
        env = gym.make(args.env, render_mode="rgb_array", **args.env_kwargs)
    except (ValueError, TypeError) as exc:
        print(f"semi-record: error: {exc}", file=sys.stderr)
        return 2
    try:
        paths = record_episode(env, args.out, max_steps=args.steps, seed=args.seed, fmt=args.fmt)
    finally:
        env.close()
    if not args.quiet:
        for kind, p in paths.items():
            print(f"{kind}: {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
