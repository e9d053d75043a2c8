"""Throughput of the SEMI/Fetch*-RGBD-v0 environments against the naive path and physics only.

For every id and image size, five variants step the same task with the same random actions, in
interleaved rounds (the median round is reported, so a burst of load from other processes hits
all variants alike):

* ``fast``: ``gym.make(id, image_size=S)``: physics, contact sensing, one-pass RGB-D render from
  the simplified render copy (the state vector is not computed: it is not observed);
* ``fast_state``: the same with ``include_state=True`` (pays for gymnasium-robotics' state
  vector, as the two baselines do);
* ``sound``: the id's ``-RGBDA`` twin (``sound=True``): ``fast`` plus the contact sound, every
  substep's contacts read and the step's audio synthesized;
* ``naive``: the stock gymnasium-robotics ``Fetch*-v4`` env (Push3: its simulation without
  images) plus gymnasium's ``MujocoRenderer`` (what gymnasium-robotics renders with) on the same
  camera, RGB and depth in two ``render`` calls, goal marker placed by ``_render_callback``;
* ``physics``: the same env stepping with no rendering at all.

By default the process is pinned to one CPU core (Mesa's llvmpipe threads inherit the pinning),
so "steps/s on one core" is literal. The table reports steps per CPU second of the process (all
its threads), which other jobs sharing the machine disturb far less than wall-clock time; the
wall-clock medians are in the JSON. Then ``AsyncVectorEnv`` with 1 and 2 worker processes (no
pinning) measures scaling.

Usage:
    python benchmarks/bench_fetch.py                      # all ids, 64 and 84 px
    python benchmarks/bench_fetch.py --ids SEMI/FetchPush-RGBD-v0 --steps 100 --rounds 3
    python benchmarks/bench_fetch.py --vector-only --out benchmarks/results/bench_fetch_vector.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import semi_envs  # noqa: E402
from semi_envs.fetch import FETCH_IDS  # noqa: E402

RAW_IDS = {
    "reach": "FetchReach-v4",
    "push": "FetchPush-v4",
    "pick_and_place": "FetchPickAndPlace-v4",
    "slide": "FetchSlide-v4",
    "push3": None,  # no stock id: its simulation class is used directly
}


def _raw_env(task: str) -> gym.Env:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    if RAW_IDS[task] is None:
        from semi_envs.fetch.push3 import FetchPush3Sim

        return gym.wrappers.TimeLimit(FetchPush3Sim(), 50)
    return gym.make(RAW_IDS[task])


class _Naive:
    """Stock env + gymnasium's MujocoRenderer, RGB and depth in two calls."""

    def __init__(self, task: str, size: int, camera: str) -> None:
        import mujoco
        from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

        self.env = _raw_env(task)
        raw = self.env.unwrapped
        if mujoco.mj_name2id(raw.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            # a camera this package adds (Slide's, the table cameras): the task's simulation from
            # semi_envs, whose physics are the stock ones (a test checks it) plus that camera
            from semi_envs.fetch.rgbd import TASKS

            self.env = gym.wrappers.TimeLimit(TASKS[task](), 50)
            raw = self.env.unwrapped
        raw.model.vis.global_.offwidth = max(size, raw.model.vis.global_.offwidth)
        raw.model.vis.global_.offheight = max(size, raw.model.vis.global_.offheight)
        self.raw = raw
        self.renderer = MujocoRenderer(
            raw.model, raw.data, width=size, height=size, camera_name=camera
        )

    def reset(self, seed: int) -> None:
        self.env.reset(seed=seed)
        self.raw._render_callback()
        self._render()

    def _render(self) -> None:
        self.renderer.render("rgb_array")
        self.renderer.render("depth_array")

    def step(self, action: np.ndarray) -> bool:
        _, _, term, trunc, _ = self.env.step(action)
        self._render()
        return term or trunc

    def close(self) -> None:
        self.renderer.close()
        self.env.close()


class _Gym:
    def __init__(self, env: gym.Env) -> None:
        self.env = env

    def reset(self, seed: int) -> None:
        self.env.reset(seed=seed)

    def step(self, action: np.ndarray) -> bool:
        _, _, term, trunc, _ = self.env.step(action)
        return term or trunc

    def close(self) -> None:
        self.env.close()


def _run(runner, actions: np.ndarray, seed: int) -> tuple[float, float]:
    """Return (steps per wall second, steps per CPU second of this process, all threads)."""
    runner.reset(seed)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        if runner.step(a):
            runner.reset(seed)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return len(actions) / wall, len(actions) / max(cpu, 1e-9)


def bench_id(env_id: str, size: int, steps: int, rounds: int, seed: int, camera: str | None = None) -> dict:
    task = FETCH_IDS[env_id]
    options = {"image_size": size} if camera is None else {"image_size": size, "camera": camera}
    fast_env = gym.make(env_id, **options)
    camera = fast_env.unwrapped.camera
    variants = {
        "fast": _Gym(fast_env),
        "fast_state": _Gym(gym.make(env_id, include_state=True, **options)),
        "sound": _Gym(gym.make(env_id, sound=True, **options)),
        "naive": _Naive(task, size, camera),
        "physics": _Gym(_raw_env(task)),
    }
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 4)).astype(np.float32)
    rates: dict[str, list[float]] = {k: [] for k in variants}
    cpu_rates: dict[str, list[float]] = {k: [] for k in variants}
    for runner in variants.values():  # warm-up (GL contexts, caches)
        _run(runner, actions[:10], seed)
    for _ in range(rounds):
        for name, runner in variants.items():
            wall, cpu = _run(runner, actions, seed)
            rates[name].append(wall)
            cpu_rates[name].append(cpu)
    for runner in variants.values():
        runner.close()
    wall_med = {k: statistics.median(v) for k, v in rates.items()}
    med = {k: statistics.median(v) for k, v in cpu_rates.items()}
    return {
        "id": env_id,
        "size": size,
        "camera": camera,
        "metric": "steps per CPU second (median round); wall-clock medians in wall_steps_per_s",
        "wall_steps_per_s": {k: round(v, 1) for k, v in wall_med.items()},
        "wall_fast_over_naive": round(wall_med["fast"] / wall_med["naive"], 2),
        "wall_fast_over_physics": round(wall_med["fast"] / wall_med["physics"], 3),
        "fast_steps_per_s": round(med["fast"], 1),
        "fast_state_steps_per_s": round(med["fast_state"], 1),
        "sound_steps_per_s": round(med["sound"], 1),
        "sound_cost_over_fast": round(med["fast"] / med["sound"], 3),
        "naive_steps_per_s": round(med["naive"], 1),
        "physics_steps_per_s": round(med["physics"], 1),
        "fast_over_naive": round(med["fast"] / med["naive"], 2),
        "fast_over_physics": round(med["fast"] / med["physics"], 3),
        "fast_state_over_physics": round(med["fast_state"] / med["physics"], 3),
        "cpu_rounds": {k: [round(x, 1) for x in v] for k, v in cpu_rates.items()},
    }


def bench_vector(env_id: str, size: int, steps: int, procs: int, seed: int) -> float:
    fns = [lambda: gym.make("semi_envs:" + env_id, image_size=size)] * procs
    # "spawn": this process has rendered with EGL already, and EGL cannot be used after fork.
    envs = gym.vector.AsyncVectorEnv(fns, context="spawn")
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    for _ in range(10):
        envs.step(envs.action_space.sample())
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(envs.action_space.sample())
    rate = steps * procs / (time.perf_counter() - t0)
    envs.close()
    return rate


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--ids", nargs="+", default=list(FETCH_IDS), help="env ids (default: all Fetch ids)"
    )
    parser.add_argument("--sizes", nargs="+", type=int, default=[64, 84], help="image sizes")
    parser.add_argument("--camera", default=None, help="observation camera (default: each id's own)")
    parser.add_argument("--steps", type=int, default=100, help="steps per round and variant")
    parser.add_argument(
        "--rounds", type=int, default=7, help="interleaved rounds (median reported)"
    )
    parser.add_argument("--vector-id", default="SEMI/FetchPush-RGBD-v0")
    parser.add_argument("--vector-size", type=int, default=84)
    parser.add_argument("--vector-steps", type=int, default=300, help="steps per sub-env; 0 skips")
    parser.add_argument("--vector-rounds", type=int, default=3, help="interleaved vector rounds")
    parser.add_argument("--vector-only", action="store_true", help="only the AsyncVectorEnv part")
    parser.add_argument("--no-pin", action="store_true", help="do not pin to one CPU core")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="benchmarks/results/bench_fetch.json")
    args = parser.parse_args(argv)
    unknown = [i for i in args.ids if i not in FETCH_IDS]
    if unknown:
        parser.error(f"unknown ids {unknown}; choose from {list(FETCH_IDS)}")

    vector: dict[int, float] = {}
    vector_rounds: dict[int, list[float]] = {1: [], 2: []}
    if args.vector_steps > 0:  # before pinning: workers need their own cores
        for _ in range(args.vector_rounds):  # interleaved 1, 2, 1, 2, ...: median per count
            for procs in (1, 2):
                rate = bench_vector(
                    args.vector_id, args.vector_size, args.vector_steps, procs, args.seed
                )
                vector_rounds[procs].append(round(rate, 1))
        vector = {p: statistics.median(v) for p, v in vector_rounds.items()}
    if args.vector_only:
        args.ids = []
    pinned = None
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        pinned = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {pinned})

    rows = []
    header = (
        f"{'id':32s} {'px':>3s} {'fast/s':>8s} {'+state/s':>8s} {'naive/s':>8s} {'phys/s':>8s} "
        f"{'fast/naive':>10s} {'fast/phys':>9s} {'+state/phys':>11s} {'+sound/s':>8s} {'sound cost':>10s}"
    )
    print(header)
    print("-" * len(header))
    for env_id in args.ids:
        for size in args.sizes:
            row = bench_id(env_id, size, args.steps, args.rounds, args.seed, args.camera)
            rows.append(row)
            print(
                f"{env_id:32s} {size:3d} {row['fast_steps_per_s']:8.1f} {row['fast_state_steps_per_s']:8.1f} "
                f"{row['naive_steps_per_s']:8.1f} {row['physics_steps_per_s']:8.1f} "
                f"{row['fast_over_naive']:10.2f} {row['fast_over_physics']:9.3f} "
                f"{row['fast_state_over_physics']:11.3f} {row['sound_steps_per_s']:8.1f} "
                f"{row['sound_cost_over_fast']:10.3f}",
                flush=True,
            )
    if vector:
        print(
            f"\nAsyncVectorEnv {args.vector_id} {args.vector_size}px, total steps/s: "
            f"1 process {vector[1]:.1f}, 2 processes {vector[2]:.1f} (x{vector[2] / vector[1]:.2f})"
        )
    result = {
        "benchmark": "bench_fetch",
        "command": "python benchmarks/bench_fetch.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "pinned_cpu": pinned,
        "cpus": os.cpu_count(),
        "load_average_at_end": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "semi_envs": semi_envs.__version__,
        "steps_per_round": args.steps,
        "rounds": args.rounds,
        "rows": rows,
        "async_vector_env": {
            "id": args.vector_id,
            "size": args.vector_size,
            "steps_per_env": args.vector_steps,
            "total_steps_per_s": vector,
            "rounds": vector_rounds,
            "clock": "wall (workers are separate processes)",
        },
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
