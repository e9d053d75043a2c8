"""What running a campaign as Ray tasks costs: the same campaign's wall time on a loopback Ray
cluster (a head without CPUs and two worker nodes of one CPU each, :mod:`semi_gym.loopback_cluster`)
against ``--jobs 2`` local processes, the same two cores. Not a speed-up: the overhead of the tasks
(a Ray worker per run, its files and checkpoints streamed to the head) on top of the runs themselves.

Each round runs both ways into fresh folders, interleaved; the report is the best of ``--rounds``.
Run it in the RLlib environment (it needs Ray):

    .venv-rllib/bin/python benchmarks/bench_ray_campaign.py
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

CAMPAIGN = """
name = "bench-ray-campaign"
seeds = [0, 1]
[defaults]
steps = {steps}
checkpoint_every = 4
[[group]]
name = "g"
envs = ["{env}"]
rewards = ["semi-pa", "rnd"]
"""


def timed(cmd: list[str], env: dict[str, str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed: {done.stdout[-2000:]}{done.stderr[-2000:]}")
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    from semi_gym.loopback_cluster import LoopbackCluster

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="SEMI/Paddle-AV-v0")
    p.add_argument("--steps", type=int, default=4096, help="env steps a run (4 runs: SEMI(PA) and RND, 2 seeds)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--out", default="benchmarks/results/bench_ray_campaign.json")
    args = p.parse_args(argv)
    times: dict[str, list[float]] = {"local --jobs 2": [], "Ray tasks, 2 worker nodes": []}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "campaign.toml"
        path.write_text(CAMPAIGN.format(steps=args.steps, env=args.env))
        base = [sys.executable, "-m", "semi_gym", "campaign", str(path)]
        with LoopbackCluster(Path(tmp) / "logs", head_cpus=0, workers=("127.0.0.3", "127.0.0.4")) as cluster:
            for k in range(args.rounds):
                local = timed([*base, "--out", f"{tmp}/local{k}", "--jobs", "2"], {**os.environ, "MUJOCO_GL": "egl"})
                times["local --jobs 2"].append(round(local, 1))
                ray = timed([*base, "--out", f"{tmp}/ray{k}", "--ray-address", cluster.address], cluster.env)
                times["Ray tasks, 2 worker nodes"].append(round(ray, 1))
                print(f"round {k}: local {local:.1f} s, Ray tasks {ray:.1f} s ({ray / local:.2f}x)", flush=True)
    best = {name: min(v) for name, v in times.items()}
    ratio = best["Ray tasks, 2 worker nodes"] / best["local --jobs 2"]
    print(f"best of {args.rounds}: local {best['local --jobs 2']:.1f} s, Ray tasks "
          f"{best['Ray tasks, 2 worker nodes']:.1f} s: {ratio:.2f}x")
    write_result(args.out, {"command": command("bench_ray_campaign.py", argv), "env": args.env, "steps": args.steps,
                            "runs": 4, "best_s": best, "ratio": round(ratio, 3), "rounds": times,
                            "machine": machine()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
