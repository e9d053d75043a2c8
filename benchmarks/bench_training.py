"""End-to-end training throughput: env steps per second of ``semi-explore`` (SB3 PPO) with and without SEMI.

Runs ``semi-explore`` in this process on one env with each reward of ``--rewards`` (default: ``none``,
PPO alone on no reward, and ``semi-pa``, PPO + SEMI(PA)), ``--rounds`` times in turn so that the
load of the machine drifts over both alike, at the project's defaults (4 envs x 128 steps per
iteration, PPO 4 epochs of 256, the reward's defaults) and one torch thread. A run's rate is its
env steps over the wall time of its iterations (rollouts, reward scoring and training, PPO's
updates; not the one-off build of envs and nets, reported apart). The ratio is PPO alone over PPO
+ reward, the median over rounds. Results go to ``benchmarks/results/bench_training.json``, with
the load average (the rates are only comparable within one run).

It decides how much of the paper fits on a machine: a 16,384-step Fetch run of the Table 1
campaign takes ``16384 / rate`` seconds.

Usage::

    python benchmarks/bench_training.py                                    # FetchPush, 4,096 steps, 2 rounds
    python benchmarks/bench_training.py --env SEMI/MazeChase-AV-v0 --steps 8192 --rounds 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


def _run(env: str, reward: str, steps: int, out: Path, vec: str) -> dict[str, float]:
    from semi_gym.explore import ExploreConfig, run_explore

    t0 = time.perf_counter()
    result = run_explore(ExploreConfig(env=env, reward=reward, steps=steps, out=str(out), progress=False, verbose=0,
                                       vec=vec))
    wall = time.perf_counter() - t0
    loop = result.rows[-1]["time_s"]
    return {"steps": steps, "loop_s": round(loop, 2), "wall_s": round(wall, 2), "setup_s": round(wall - loop, 2),
            "steps_per_s": round(steps / loop, 1)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="SEMI/FetchPush-RGBD-v0")
    p.add_argument("--rewards", nargs="+", default=["none", "semi-pa"])
    p.add_argument("--steps", type=int, default=4096)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--vec", choices=("dummy", "subproc"), default="dummy")
    p.add_argument("--out", default="benchmarks/results/bench_training.json")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    runs: dict[str, list[dict[str, float]]] = {r: [] for r in args.rewards}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            for reward in args.rewards:
                res = _run(args.env, reward, args.steps, Path(tmp) / f"{reward}_{k}", args.vec)
                runs[reward].append(res)
                print(f"round {k}: {reward:>12s}  {res['steps_per_s']:7.1f} env steps/s  "
                      f"(loop {res['loop_s']} s, setup {res['setup_s']} s)", flush=True)
    rates = {r: statistics.median(x["steps_per_s"] for x in v) for r, v in runs.items()}
    base = args.rewards[0]
    ratios = {r: round(statistics.median(a["steps_per_s"] / b["steps_per_s"] for a, b in zip(runs[base], v, strict=True)), 2)
              for r, v in runs.items() if r != base}
    payload = {"command": command("bench_training.py", argv), "env": args.env, "steps": args.steps,
               "rounds": args.rounds, "vec": args.vec, "median_steps_per_s": rates,
               f"slowdown_vs_{base}": ratios, "runs": runs, "machine": machine()}
    for r, v in rates.items():
        print(f"{args.env} {r}: {v:.1f} env steps/s (median of {args.rounds})"
              + (f", {ratios[r]:.2f}x slower than {base}" if r in ratios else ""))
    write_result(args.out, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
