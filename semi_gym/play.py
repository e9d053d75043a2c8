"""``semi-play``: play an audio-visual env with the keyboard (:func:`semi_envs.play.play`).

Usage::

    semi-play --env SEMI/Paddle-AV-v0                # or python -m semi_gym.play ...
    semi-play --env SEMI/MsPacman-ALE-AV-v0 --scale 4 --mute

Needs pygame (``pip install "semi-gym[play]"``) and a display; without one it exits with status 2
and a message naming the fix.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym

from semi_envs.play import NoDisplayError, play
from semi_gym.envs import check_env_id

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``semi-play``."""
    parser = argparse.ArgumentParser(prog="semi-play", description="Play a SEMI audio-visual env with the keyboard.")
    parser.add_argument("--env", required=True, help="env id, e.g. SEMI/Breakout-ALE-AV-v0")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--scale", type=int, default=None, help="window scale factor")
    parser.add_argument("--fps", type=float, default=None, help="steps per second")
    parser.add_argument("--mute", action="store_true", help="no sound")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``semi-play --env ID [--seed S] [--scale N] [--fps F] [--mute]``."""
    args = build_parser().parse_args(argv)
    try:
        check_env_id(args.env, "--env")
        if args.scale is not None and args.scale < 1 or args.fps is not None and not args.fps > 0:
            raise ValueError(f"--scale must be >= 1 and --fps > 0, got {args.scale} and {args.fps}.")
        result = play(args.env, seed=args.seed, scale=args.scale, fps=args.fps, sound=not args.mute)
    except (ValueError, NoDisplayError, gym.error.DependencyNotInstalled) as exc:
        print(f"semi-play: error: {exc}", file=sys.stderr)
        return 2
    print(f"steps {result['steps']}, episodes {result['episodes']}, returns {result['returns']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
