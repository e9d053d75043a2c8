"""``semi-play``: play an audio-visual env with the keyboard (:func:`semi_envs.play.play`).

Usage::

    semi-play SEMI/Paddle-AV-v0                      # or python -m semi_gym.play ...
    semi-play SEMI/MsPacman-ALE-AV-v0 --scale 4 --mute

Needs pygame (``pip install "semi-gym[play]"``) and a display; without one it exits with status 2
and a message naming the fix.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym

from semi_envs.play import NoDisplayError, play

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``semi-play``."""
    parser = argparse.ArgumentParser(prog="semi-play", description="Play a SEMI audio-visual env with the keyboard.")
    parser.add_argument("env_id", help="e.g. SEMI/Breakout-ALE-AV-v0")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--scale", type=int, default=None, help="window scale factor")
    parser.add_argument("--fps", type=float, default=None, help="steps per second")
    parser.add_argument("--mute", action="store_true", help="no sound")
    return parser


def main(argv: list[str] | None = None) -> None:
    """``semi-play ENV_ID [--seed S] [--scale N] [--fps F] [--mute]``."""
    args = build_parser().parse_args(argv)
    try:
        result = play(args.env_id, seed=args.seed, scale=args.scale, fps=args.fps, sound=not args.mute)
    except (NoDisplayError, gym.error.DependencyNotInstalled) as exc:
        print(f"semi-play: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"steps {result['steps']}, episodes {result['episodes']}, returns {result['returns']}")


if __name__ == "__main__":
    main()
