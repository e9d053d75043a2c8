"""Time from ``semi-explore`` starting to its first env step (imports, env and net building).

Each measurement is a fresh interpreter that runs ``semi_gym.explore.main`` from one source tree
(this one; with ``--baseline COMMIT`` also a git worktree of that commit) and stops at the first
``step_async`` of the run's vector env: the seconds from launching the interpreter to there.
Best of ``--rounds``, the trees interleaved.

    python benchmarks/bench_startup.py --baseline 77283dc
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

ROOT = Path(__file__).resolve().parents[1]
PROBE = """
import os, sys, time
sys.path.insert(0, {tree!r})
import semi_gym.vec_wrappers as vw
def first_step(self, actions):
    print(time.time(), flush=True)
    os._exit(0)
vw.ActionRecorder.step_async = first_step
from semi_gym.explore import main
main(["--env", {env!r}, "--reward", {reward!r}, "--steps", "512", "--out", {out!r}, "--no-progress", "--quiet"])
"""


def measure(tree: Path, env: str, reward: str, out: str) -> float:
    environ = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    start = time.time()
    done = subprocess.run([sys.executable, "-c", PROBE.format(tree=str(tree), env=env, reward=reward, out=out)],
                          capture_output=True, text=True, env=environ, cwd=tree, check=False)
    if done.returncode:
        raise RuntimeError(f"{tree}: {done.stderr[-2000:]}")
    return float(done.stdout.strip().splitlines()[-1]) - start


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="SEMI/FetchPush-RGBD-v0")
    p.add_argument("--reward", default="semi-pa")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--baseline", default=None)
    p.add_argument("--out", default="benchmarks/results/bench_startup.json")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT}
        if args.baseline:
            trees[args.baseline] = Path(tmp) / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(trees[args.baseline]),
                            args.baseline], check=True)
        try:
            times: dict[str, list[float]] = {name: [] for name in trees}
            for k in range(args.rounds):
                for name, tree in trees.items():
                    t = measure(tree, args.env, args.reward, str(Path(tmp) / f"run_{k}_{len(times[name])}"))
                    times[name].append(round(t, 2))
                    print(f"round {k}: {name:>10s} first env step after {t:.2f} s", flush=True)
        finally:
            if args.baseline:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(trees[args.baseline])],
                               check=False)
    best = {name: min(v) for name, v in times.items()}
    for name, v in best.items():
        print(f"{name}: {v:.2f} s to the first env step (best of {args.rounds})")
    write_result(args.out, {"command": command("bench_startup.py", argv), "env": args.env, "reward": args.reward,
                            "best_s": best, "runs": times, "machine": machine()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
