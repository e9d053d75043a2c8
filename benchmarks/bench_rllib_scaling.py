"""Training throughput of ``semi-explore``: the SB3 backend against RLlib with 1 and 2 env runners.

The same job (PPO with an intrinsic reward, default ``SEMI/FetchPush-RGBD-v0`` with SEMI(PA)) is
run with ``--backend sb3`` (``--n-envs`` envs in one process) and with ``--backend rllib`` at each
``--runners`` count (the ``--n-envs`` envs split over the runners, or ``--envs-per-runner`` envs on
each runner, so that more runners step more envs: the way to scale out), in one invocation so that
machine load hits them alike. Reported per arm: env steps per second of the whole training
loop (sampling, reward scoring and training, PPO updates), measured from the end of the first
iteration to the end of the last (the first iteration holds start-up: Ray actors, env creation).

For the RLlib arms it also measures the env runners' sampling alone (all runners sampling one
fragment at once, no learning): the share of an iteration that more runners parallelise.

It also measures what crosses the network per iteration on a cluster: the sampled episodes
(env runners -> Learner), the policy weights (Learner -> every env runner) and the reward
module's checkpoint state (pickled sizes, the way Ray ships them).

``--learning`` instead trains each backend for ``--steps`` steps per seed (``--seeds``) and compares
what they learn: SEMI's alignment accuracy and the extrinsic return per iteration, the mean over
the last quarter of the iterations, and a figure of both curves.

Usage (the RLlib arms need ``.venv-rllib``: ``SEMI_RLLIB=1 bash scripts/install.sh``)::

    .venv-rllib/bin/python benchmarks/bench_rllib_scaling.py --iterations 5  # 4 envs split over the runners
    .venv-rllib/bin/python benchmarks/bench_rllib_scaling.py --iterations 5 --envs-per-runner 4 \
        --out benchmarks/results/rllib_scaling_4_per_runner.json
    .venv-rllib/bin/python benchmarks/bench_rllib_scaling.py --learning --env SEMI/Paddle-AV-v0 \
        --steps 16384 --seeds 0,1

Writes ``benchmarks/results/rllib_scaling.json`` (``--learning``: ``rllib_learning/`` there, with
each run's ``progress.csv``, ``summary.json`` and ``curves.png``).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import pickle
import platform
import tempfile
from pathlib import Path
from typing import Any

from _report import RESULTS  # benchmarks/_report.py: run as scripts


def _rate(rows: list[dict[str, float]]) -> float:
    """Steps per second from the end of the first iteration to the end of the last."""
    first, last = rows[0], rows[-1]
    return (last["timesteps"] - first["timesteps"]) / max(last["time_s"] - first["time_s"], 1e-9)


def learning(args: argparse.Namespace) -> None:
    """Train both backends on the same budget per seed; keep the CSVs, a summary and a figure."""
    import shutil

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from semi_gym.explore import ExploreConfig, run_explore

    out = RESULTS / "rllib_learning"
    out.mkdir(parents=True, exist_ok=True)
    for seed in (int(x) for x in args.seeds.split(",") if x):
        for backend in ("sb3", "rllib"):
            if (out / f"{backend}_s{seed}.csv").exists():  # kept from an earlier invocation
                continue
            with tempfile.TemporaryDirectory() as tmp:
                config = ExploreConfig(env=args.env, reward=args.reward, steps=args.steps, n_envs=args.n_envs,
                                       n_steps=args.n_steps, backend=backend, num_env_runners=1, seed=seed,
                                       out=tmp, progress=False, verbose=0)
                run_explore(config)
                shutil.copy(Path(tmp) / "progress.csv", out / f"{backend}_s{seed}.csv")
            print(f"{backend} seed {seed} done", flush=True)
    # the summary and the figure cover every seed run so far (runs of other seeds may be added later)
    runs: dict[str, list[list[dict[str, float]]]] = {"sb3": [], "rllib": []}
    summary: dict[str, Any] = {"env": args.env, "reward": args.reward, "steps": args.steps, "n_envs": args.n_envs,
                               "n_steps": args.n_steps, "runs": []}
    for backend in runs:
        for path in sorted(out.glob(f"{backend}_s*.csv")):
            with path.open(newline="") as fh:
                rows = [{k: float(v) if v != "" else float("nan") for k, v in r.items()} for r in csv.DictReader(fh)]
            runs[backend].append(rows)
            tail = rows[-max(1, len(rows) // 4):]
            entry = {"backend": backend, "seed": int(path.stem.rsplit("_s", 1)[1]), "wall_s": rows[-1]["time_s"],
                     "steps": rows[-1]["timesteps"]}
            for key in ("semi/alignment_accuracy", "semi/alignment_chance", "extrinsic_return"):
                vals = [r[key] for r in tail if key in r and r[key] == r[key]]
                entry[f"last_quarter/{key}"] = float(sum(vals) / len(vals)) if vals else None
            summary["runs"].append(entry)
            print(entry, flush=True)
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for backend, color in (("sb3", "tab:blue"), ("rllib", "tab:orange")):
        for i, rows in enumerate(runs[backend]):
            steps = [r["timesteps"] for r in rows]
            label = backend if i == 0 else None
            axes[0].plot(steps, [r.get("semi/alignment_accuracy", float("nan")) for r in rows], color=color,
                         alpha=0.8, label=label)
            axes[1].plot(steps, [r.get("extrinsic_return", float("nan")) for r in rows], "o-", color=color,
                         markersize=3, alpha=0.8, label=label)
    axes[0].set_ylabel("SEMI alignment accuracy")
    axes[1].set_ylabel("extrinsic return")
    axes[1].set_xlabel("environment steps")
    axes[0].set_title(f"{args.env} - {args.reward}: SB3 vs RLlib backend ({len(runs['sb3'])} seeds)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {out}/")


def _per_runner(args: argparse.Namespace, runners: int) -> int:
    return args.envs_per_runner or max(1, args.n_envs // max(1, runners))


def run_arm(args: argparse.Namespace, backend: str, runners: int) -> dict[str, Any]:
    from semi_gym.explore import ExploreConfig, run_explore

    per_runner = _per_runner(args, runners)
    rollout = (max(1, runners) * per_runner if backend == "rllib" else args.n_envs) * args.n_steps
    with tempfile.TemporaryDirectory() as out:
        config = ExploreConfig(env=args.env, reward=args.reward, steps=rollout * args.iterations, n_envs=args.n_envs,
                               n_steps=args.n_steps, backend=backend, num_env_runners=runners,
                               num_envs_per_runner=per_runner, seed=args.seed, out=out, progress=False, verbose=0)
        result = run_explore(config)
    rows = result.rows
    return {"backend": backend, "env_runners": runners if backend == "rllib" else None,
            "envs_per_runner": per_runner if backend == "rllib" else args.n_envs,
            "iterations": len(rows), "steps": rows[-1]["timesteps"], "wall_s": rows[-1]["time_s"],
            "steps_per_s": _rate(rows)}


def sampling_rate(args: argparse.Namespace, runners: int, rounds: int = 3) -> float:
    """Env steps per second of the env runners alone (policy inference and env steps, no learning).

    All runners sample one fragment (``--n-steps`` per env) at once, ``rounds`` times after a
    warm-up round: what adding env runners parallelises, without the Learner's fixed share.
    """
    import time

    import ray
    from ray.tune.registry import register_env

    from semi_gym.explore import ExploreConfig
    from semi_gym.ray_cluster import init_local_ray
    from semi_gym.rllib_backend import (
        ENV_NAME,
        build_algorithm_config,
        make_env,
        probe_env,
    )

    config = ExploreConfig(env=args.env, reward=args.reward, n_envs=args.n_envs, n_steps=args.n_steps,
                           backend="rllib", num_env_runners=runners, num_envs_per_runner=_per_runner(args, runners),
                           seed=args.seed)
    init_local_ray(runners)
    register_env(ENV_NAME, make_env)
    algo = build_algorithm_config(config, *probe_env(config)).build_algo()
    group = algo.env_runner_group
    local = runners == 0

    def sample(runner):
        return sum(len(e) for e in runner.sample())

    try:
        sum(group.foreach_env_runner(sample, local_env_runner=local))
        t0, steps = time.perf_counter(), 0
        for _ in range(rounds):
            steps += sum(group.foreach_env_runner(sample, local_env_runner=local))
        return steps / (time.perf_counter() - t0)
    finally:
        algo.stop()
        ray.shutdown()


def network_sizes(args: argparse.Namespace) -> dict[str, float]:
    """Pickled bytes per iteration: sampled episodes, policy weights, the reward module's state."""
    import ray
    from ray.tune.registry import register_env

    from semi_gym.explore import ExploreConfig
    from semi_gym.ray_cluster import init_local_ray
    from semi_gym.rllib_backend import (
        ENV_NAME,
        build_algorithm_config,
        local_reward_module,
        make_env,
        probe_env,
    )

    config = ExploreConfig(env=args.env, reward=args.reward, n_envs=args.n_envs, n_steps=args.n_steps,
                           backend="rllib", num_env_runners=0, seed=args.seed)
    init_local_ray(0)
    register_env(ENV_NAME, make_env)
    algo = build_algorithm_config(config, *probe_env(config)).build_algo()
    try:
        algo.train()
        episodes = algo.env_runner.sample(num_timesteps=args.n_envs * args.n_steps, force_reset=True)
        steps = sum(len(e) for e in episodes)
        weights = algo.learner_group.get_weights(module_ids=["default_policy"])
        reward_state = local_reward_module(algo).get_state()
        return {"episodes_bytes_per_step": len(pickle.dumps(episodes)) / steps,
                "episodes_bytes_per_iteration": len(pickle.dumps(episodes)) / steps * args.n_envs * args.n_steps,
                "policy_weights_bytes": len(pickle.dumps(weights)),
                "reward_state_bytes": len(pickle.dumps(reward_state))}
    finally:
        algo.stop()
        ray.shutdown()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="SEMI/FetchPush-RGBD-v0")
    p.add_argument("--reward", default="semi-pa")
    p.add_argument("--n-envs", type=int, default=4, help="SB3's envs (one process); RLlib: split over the runners "
                   "unless --envs-per-runner")
    p.add_argument("--envs-per-runner", type=int, default=None,
                   help="RLlib: envs per env runner (more runners then step more envs in all)")
    p.add_argument("--n-steps", type=int, default=128)
    p.add_argument("--iterations", type=int, default=4)
    p.add_argument("--runners", default="1,2", help="RLlib env-runner counts, comma-separated")
    p.add_argument("--no-sb3", dest="sb3", action="store_false", help="leave the SB3 arm out")
    p.add_argument("--no-sizes", dest="sizes", action="store_false", help="leave the network sizes out")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(RESULTS / "rllib_scaling.json"))
    p.add_argument("--learning", action="store_true", help="compare what the backends learn instead")
    p.add_argument("--steps", type=int, default=16384, help="--learning: env steps per run")
    p.add_argument("--seeds", default="0,1", help="--learning: seeds, comma-separated ('': only summarise the runs kept)")
    args = p.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.learning:
        learning(args)
        return

    arms = []
    if args.sb3:
        arms.append(run_arm(args, "sb3", 0))
        print(arms[-1], flush=True)
    for runners in (int(r) for r in args.runners.split(",")):
        arms.append(run_arm(args, "rllib", runners))
        arms[-1]["sampling_steps_per_s"] = sampling_rate(args, runners)
        print(arms[-1], flush=True)
    report: dict[str, Any] = {"env": args.env, "reward": args.reward, "n_envs": args.n_envs, "n_steps": args.n_steps,
                              "machine": {"cpus": os.cpu_count(), "platform": platform.platform()}, "arms": arms}
    if args.sizes:
        report["network"] = network_sizes(args)
        print(report["network"], flush=True)
    print("\n| backend | env runners x envs | training steps/s | sampling steps/s |\n|---|---|---|---|")
    for a in arms:
        layout = f"{a['env_runners']} x {a['envs_per_runner']}" if a["backend"] == "rllib" else f"1 process x {a['envs_per_runner']}"
        sampling = f"{a['sampling_steps_per_s']:.1f}" if "sampling_steps_per_s" in a else "-"
        print(f"| {a['backend']} | {layout} | {a['steps_per_s']:.1f} | {sampling} |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
