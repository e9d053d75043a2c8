"""``semi-record``: record an episode of an env with its sound (:func:`semi_envs.recording.record_episode`).

Usage::

    semi-record --env SEMI/Breakout-ALE-AV-v0 --out runs/breakout --steps 300   # MP4 with sound (ffmpeg)
    semi-record --env SEMI/Paddle-AV-v0 --out runs/paddle --fmt gif            # GIF + WAV
    # where a reward fires (semi_gym.reward_video): the episode above each component's curve
    semi-record --env SEMI/MazeChase-AV-v0 --out runs/maze --reward runs/maze_run/reward.pt \
        --agent runs/maze_run/agent.zip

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
from pathlib import Path
from typing import Any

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
    parser.add_argument("--reward", default=None,
                        help="draw this reward over the episode: a reward.pt (a trained model) or a spec such as "
                        "semi-pa (an untrained one); writes an MP4 (needs ffmpeg)")
    parser.add_argument("--agent", default=None, help="act with this semi-explore agent.zip (default: random actions)")
    parser.add_argument("--quiet", action="store_true", help="do not print the paths written")
    return parser


def load_agent(path: str) -> Any:
    """A ``semi-explore`` agent (SB3 PPO) from its ``agent.zip``."""
    from stable_baselines3 import PPO

    if not Path(path).is_file():
        raise ValueError(f"--agent {path}: no such file. Fix: pass the agent.zip of a semi-explore run.")
    return PPO.load(path, device="cpu")


def reward_for(spec_or_file: str, env: gym.Env, agent: Any = None) -> Any:
    """The reward a ``--reward`` names, with the agent as SEMI's pi_r when one is given."""
    from semi_reward import IntrinsicReward, make_reward

    if Path(spec_or_file).is_file():
        from semi_reward.persistence import read_file

        try:
            reward = IntrinsicReward.load(spec_or_file, device="cpu", observation_space=env.observation_space)
        except ValueError:  # a run's reward.pt is its wrapper's file: the reward, with its normalizers
            state = read_file(spec_or_file, "wrapper", "semi-record --reward")["reward"]
            reward = IntrinsicReward.from_state(state, "cpu", what=repr(spec_or_file))
    else:
        reward = make_reward(spec_or_file, env.observation_space, env.action_space, metadata=env.metadata)
    if agent is not None:
        from semi_reward.sb3.callbacks import lagged_policy_fn

        for _, _, term in reward.terms():
            if callable(getattr(term, "set_policy", None)):
                term.set_policy(lagged_policy_fn(agent.policy, tuple(term.modality_keys)))
    return reward


def main(argv: list[str] | None = None) -> int:
    """``semi-record --env ID --out PATH [--steps N] [--seed S] [--fmt auto|mp4|gif] [--env-kwargs JSON]
    [--reward SPEC_OR_FILE [--agent agent.zip]]``."""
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
        if args.reward is None:
            if args.agent is not None:
                raise ValueError("--agent draws a reward's video: add --reward (a reward.pt or a spec).")
            paths = record_episode(env, args.out, max_steps=args.steps, seed=args.seed, fmt=args.fmt)
        else:
            from semi_gym.reward_video import play_and_score, write_reward_video

            if args.fmt == "gif":
                raise ValueError("--reward writes an MP4 (the chart under the frames): drop --fmt gif.")
            agent = load_agent(args.agent) if args.agent else None
            reward = reward_for(args.reward, env, agent)
            policy = None if agent is None else (lambda obs: agent.predict(obs, deterministic=False)[0])
            episode = play_and_score(env, reward, policy, steps=args.steps, seed=args.seed)
            title = f"{args.env}  reward {args.reward}  {'agent ' + args.agent if args.agent else 'random actions'}"
            paths = {"mp4": write_reward_video(args.out, episode, title=title)}
    except (ValueError, TypeError, FileNotFoundError) as exc:
        print(f"semi-record: error: {exc}", file=sys.stderr)
        return 2
    finally:
        env.close()
    if not args.quiet:
        for kind, p in paths.items():
            print(f"{kind}: {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
