"""The first normalized rewards of a run: does the normalizer start calm?

The README's loop (a random agent on 4 envs through ``VectorIntrinsicRewardWrapper`` with the
reward at its defaults, ``clip=None``) for ``--steps`` steps on each game and reward; prints and
writes the largest normalized reward, where it happened, and the median of steps 300-600.

    python benchmarks/normalized_start.py
"""

from __future__ import annotations

import argparse

import numpy as np
from _report import command, machine, write_result


def first_rewards(env_id: str, spec: str, steps: int, seed: int = 0) -> np.ndarray:
    """``(steps, 4)`` normalized rewards of a random agent, the reward training online."""
    import gymnasium as gym

    import semi_envs  # noqa: F401
    from semi_reward import VectorIntrinsicRewardWrapper, make_reward

    vec = gym.make_vec(env_id, num_envs=4)
    reward = make_reward(spec, vec.single_observation_space, vec.single_action_space, metadata=vec.metadata, seed=seed)
    envs = VectorIntrinsicRewardWrapper(vec, reward)
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    out = np.array([envs.step(envs.action_space.sample())[1] for _ in range(steps)])
    envs.close()
    return out


def main(argv: list[str] | None = None) -> dict:
    import torch

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", default="SEMI/Paddle-AV-v0,SEMI/MazeChase-AV-v0,SEMI/WaveShooter-AV-v0")
    p.add_argument("--rewards", default="semi-pa,semi-p,icm,disagreement,rnd,semi-pa+disagreement")
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--out", default="benchmarks/results/normalized_start.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    for env_id in args.envs.split(","):
        for spec in args.rewards.split(","):
            r = first_rewards(env_id, spec, args.steps)
            median = float(np.median(r[300:600]))
            step, env = np.unravel_index(int(r.argmax()), r.shape)
            row = {"env": env_id, "reward": spec, "max": float(r.max()), "max_step": int(step),
                   "median_300_600": median, "max_over_median": float(r.max() / median) if median > 0 else float("nan")}
            rows.append(row)
            print(f"{env_id:24s} {spec:22s} max {row['max']:7.2f} at step {step:4d}  median {median:.3f}  "
                  f"ratio {row['max_over_median']:.1f}", flush=True)
    result = {"command": command("normalized_start.py", argv), "machine": machine(), "rows": rows}
    write_result(args.out, result)
    return result


if __name__ == "__main__":
    main()
