"""End-to-end training throughput: env steps per second of ``semi-explore`` (SB3 PPO) with and without
SEMI, against an older tree of the project and against the arithmetic floor.

Each run is ``semi-explore`` at the project's defaults (4 envs x 128 steps per iteration, PPO 4
epochs of 256, the reward's defaults, one torch thread) in its own process, importing the package
from one source tree: this one, and with ``--baseline COMMIT`` a git worktree of that commit. The
runs go round by round, every (tree, reward) once a round, so that the load of the machine drifts
over all alike; a run's rate is its env steps over the wall time of its iterations (rollouts,
reward scoring and training, PPO's updates; not the one-off build of envs and nets, reported
apart), and the figure is the best of ``--rounds``.

The **floor** of PPO + reward is PPO alone (the same run on no reward) plus the reward's own
arithmetic at its schedule: its scoring passes over every transition and its training steps,
each timed in isolation in the same run (``bench_passes.py``'s ``score`` and ``train`` parts, per
iteration). The benchmark prints the floor, PPO + reward over the floor, and the speed-up over the
baseline tree. Results go to ``benchmarks/results/bench_training[<suffix>].json`` with the load.

Usage::

    python benchmarks/bench_training.py --baseline 77283dc                     # FetchPush, 4,096 steps, best of 3
    python benchmarks/bench_training.py --env SEMI/MazeChase-AV-v0 --baseline 77283dc --steps 8192
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

ROOT = Path(__file__).resolve().parents[1]
RUN = """
import json, sys, time
sys.path.insert(0, {tree!r})
import torch
torch.set_num_threads(1)
from semi_gym.explore import ExploreConfig, run_explore
t0 = time.perf_counter()
res = run_explore(ExploreConfig(env={env!r}, reward={reward!r}, steps={steps}, out={out!r}, progress=False, verbose=0,
                                vec={vec!r}))
wall = time.perf_counter() - t0
print(json.dumps({{"loop_s": res.rows[-1]["time_s"], "wall_s": wall}}))
"""


def _run(tree: Path, env: str, reward: str, steps: int, out: Path, vec: str) -> dict[str, float]:
    code = RUN.format(tree=str(tree), env=env, reward=reward, steps=steps, out=str(out), vec=vec)
    environ = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environ, cwd=tree, check=False)
    if done.returncode:
        raise RuntimeError(f"run {reward} in {tree} failed:\n{done.stderr[-3000:]}")
    res = json.loads(done.stdout.strip().splitlines()[-1])
    return {"steps": steps, "loop_s": round(res["loop_s"], 2), "setup_s": round(res["wall_s"] - res["loop_s"], 2),
            "steps_per_s": round(steps / res["loop_s"], 1)}


def _reward_parts(env: str, reward: str, repeats: int) -> dict[str, float]:
    """The reward's scoring and training seconds per iteration, each timed in isolation."""
    code = f"""
import json, sys
sys.path.insert(0, {str(ROOT / 'benchmarks')!r})
import torch
torch.set_num_threads(1)
import bench_passes
bench_passes.ENV = {env!r}
parts = {{p["part"]: p for p in bench_passes.iteration_parts({repeats}, reward={reward!r})}}
print(json.dumps({{k: parts[k]["s_per_iteration"] for k in ("score", "train")}}))
"""
    environ = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environ, cwd=ROOT, check=False)
    if done.returncode:
        raise RuntimeError(f"timing the reward's passes failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="SEMI/FetchPush-RGBD-v0")
    p.add_argument("--reward", default="semi-pa", help="the reward run beside PPO alone ('none')")
    p.add_argument("--steps", type=int, default=4096)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--baseline", default=None, help="a git commit to compare with (a worktree of it is made)")
    p.add_argument("--vec", choices=("dummy", "subproc"), default="dummy")
    p.add_argument("--out", default="benchmarks/results/bench_training.json")
    args = p.parse_args(argv)
    iteration = 4 * 128
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT}
        if args.baseline:
            base = Path(tmp) / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base), args.baseline], check=True)
            trees[args.baseline] = base
        try:
            runs: dict[str, list[dict[str, float]]] = {}
            plan = [(t, r) for t in trees for r in (("none", args.reward) if t == "this tree" else (args.reward,))]
            for k in range(args.rounds):
                for tree, reward in plan:
                    res = _run(trees[tree], args.env, reward, args.steps, Path(tmp) / f"{tree}_{reward}_{k}".replace(" ", "_"), args.vec)
                    runs.setdefault(f"{tree}: {reward}", []).append(res)
                    print(f"round {k}: {tree:>10s} {reward:>10s}  {res['steps_per_s']:7.1f} env steps/s  "
                          f"(loop {res['loop_s']} s, setup {res['setup_s']} s)", flush=True)
        finally:
            if args.baseline:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(trees[args.baseline])], check=False)
    best = {name: max(r["steps_per_s"] for r in v) for name, v in runs.items()}
    parts = _reward_parts(args.env, args.reward, 5)
    alone = best["this tree: none"]
    floor_s = iteration / alone + parts["score"] + parts["train"]  # seconds per iteration
    floor = iteration / floor_s
    ours = best[f"this tree: {args.reward}"]
    payload = {"command": command("bench_training.py", argv), "env": args.env, "steps": args.steps, "rounds": args.rounds,
               "vec": args.vec, "best_steps_per_s": best, "reward_parts_s_per_iteration": parts,
               "floor_steps_per_s": round(floor, 1), "over_floor": round(floor / ours, 3), "runs": runs, "machine": machine()}
    for name, v in best.items():
        print(f"{args.env} {name}: {v:.1f} env steps/s (best of {args.rounds})")
    print(f"floor (PPO alone + the reward's scoring {parts['score']:.2f} s + training {parts['train']:.2f} s per "
          f"iteration of {iteration}): {floor:.1f} env steps/s; {args.reward} end to end is {floor / ours:.2f}x the floor's time")
    # the same ratios within each round (its own PPO alone and baseline run): what the load's drift
    # between rounds does to the best-of figures
    rounds = range(args.rounds)
    rate = lambda name, k: runs[name][k]["steps_per_s"]  # noqa: E731
    per_round = {"over_floor": [round((iteration / (iteration / rate("this tree: none", k) + parts["score"] + parts["train"]))
                                      / rate(f"this tree: {args.reward}", k), 3) for k in rounds]}
    if args.baseline:
        payload["speedup_over_baseline"] = round(ours / best[f"{args.baseline}: {args.reward}"], 3)
        per_round["speedup_over_baseline"] = [round(rate(f"this tree: {args.reward}", k) / rate(f"{args.baseline}: {args.reward}", k), 3)
                                              for k in rounds]
        print(f"speed-up over {args.baseline}: {payload['speedup_over_baseline']:.2f}x")
    payload["per_round"] = per_round
    for key, values in per_round.items():
        print(f"per round, {key.replace('_', ' ')}: " + ", ".join(f"{v:.2f}x" for v in values))
    write_result(args.out, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
