"""Throughput of the procedurally generated arcade games against ale-py, measured in the same run.

Baseline: ``ALE/MsPacman-v5`` with ``sound_obs=True`` (frameskip 4, the usual v5 settings), random
actions. For every ``SEMI/<Name>-AV-v0`` arcade id:

* single env (``gymnasium.make``: the registered wrappers included), image + audio at the default
  64 x 64 and 16 kHz, random actions, resets included;
* batched (``gymnasium.make_vec(id, num_envs=64)``: the ``vector_entry_point``, all envs stepped as
  arrays, NEXT_STEP autoreset), aggregate env steps per second.

The games' rules are numba kernels compiled on first use and cached on disk. Compile warm-up is
reported apart from the rates: two fresh processes make, reset and step every game once (single
and batched) with ``NUMBA_CACHE_DIR`` set to a new empty folder, the first compiling everything
(first process), the second loading the first's cache (cached); the rates are measured after the
warm-up of this process.

The machine is shared, so every measurement is repeated in rounds that interleave ALE and the games,
rates are steps per CPU second of this process (``time.process_time``: other jobs' load changes wall
time far more than it changes CPU time; wall-clock rates are recorded too), and the medians are
compared; the ratios are what to quote. Every env runs in this one process on one core. Results go to
``benchmarks/results/bench_arcade.json``.

Usage::

    python benchmarks/bench_arcade.py                      # all arcade ids, 3 rounds
    python benchmarks/bench_arcade.py --games Paddle MazeChase --rounds 5 --seconds 1.5
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

import semi_envs

__all__ = ["main"]


def _time_single(env: gym.Env, seconds: float, rng: np.random.Generator) -> tuple[float, float]:
    """(steps per CPU second, steps per wall second) of one env with random actions."""
    env.reset(seed=int(rng.integers(2**31)))
    n_actions = int(env.action_space.n)
    actions = rng.integers(n_actions, size=200_000).tolist()
    steps, t0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        for _ in range(100):
            _, _, terminated, truncated, _ = env.step(actions[steps % len(actions)])
            steps += 1
            if terminated or truncated:
                env.reset()
        if time.process_time() - c0 >= seconds:
            break
    return steps / (time.process_time() - c0), steps / (time.perf_counter() - t0)


def _time_vector(env, seconds: float, rng: np.random.Generator) -> tuple[float, float]:
    """(env steps per CPU second, per wall second) of a vector env with random actions."""
    env.reset(seed=int(rng.integers(2**31)))
    n = int(env.single_action_space.n)
    batch = rng.integers(n, size=(256, env.num_envs))
    steps, t0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        for _ in range(10):
            env.step(batch[steps % len(batch)])
            steps += 1
        if time.process_time() - c0 >= seconds:
            break
    n_env_steps = steps * env.num_envs
    return n_env_steps / (time.process_time() - c0), n_env_steps / (time.perf_counter() - t0)


_WARMUP = """
import json, sys, time
t0 = time.perf_counter()
import gymnasium as gym, numpy as np, semi_envs

out = {"import_s": time.perf_counter() - t0}
for env_id in sys.argv[1:]:
    t = time.perf_counter()
    env = gym.make(env_id); env.reset(seed=0); env.step(0)
    vec = gym.make_vec(env_id, num_envs=2); vec.reset(seed=0); vec.step(np.zeros(2, np.int64))
    out[env_id] = time.perf_counter() - t
print(json.dumps(out))
"""


def _warmup(ids: list[str]) -> dict[str, dict[str, float]]:
    """Seconds to make, reset and step each game once in a new process: compiling, then cached."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = {}
        for kind in ("first_process", "cached"):
            done = subprocess.run([sys.executable, "-c", _WARMUP, *ids], env=env, capture_output=True, text=True, check=True)
            runs[kind] = json.loads(done.stdout.strip().splitlines()[-1])
    return runs


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark; print a table and write the JSON results."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--games", nargs="*", default=None, help="arcade game names (default: all registered)")
    parser.add_argument("--num-envs", type=int, default=64, help="envs of the batched measurement")
    parser.add_argument("--seconds", type=float, default=1.0, help="seconds per measurement")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians are reported)")
    parser.add_argument("--no-ale", action="store_true", help="skip the ALE baseline (no ratios)")
    parser.add_argument("--no-warmup", action="store_true", help="skip the compile warm-up measurement")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "bench_arcade.json"))
    args = parser.parse_args(argv)

    from semi_envs.arcade import GAMES

    ids = [f"SEMI/{name}-AV-v0" for name, *_ in GAMES]  # the arcade games only (not the other -AV- ids)
    if args.games:
        ids = [f"SEMI/{g}-AV-v0" for g in args.games]
        missing = [i for i in ids if i not in gym.registry]
        if missing:
            parser.error(f"unknown games {missing}; registered: {semi_envs.registered_ids()}")
    rng = np.random.default_rng(0)
    warmup = None if args.no_warmup else _warmup(ids)

    ale = None
    if not args.no_ale:
        import ale_py

        gym.register_envs(ale_py)
        ale = gym.make("ALE/MsPacman-v5", sound_obs=True)
    singles = {i: gym.make(i) for i in ids}
    vectors = {i: gym.make_vec(i, num_envs=args.num_envs) for i in ids}
    for i in ids:  # this process's warm-up (compiled or loaded kernels), outside the timings
        singles[i].reset(seed=0)
        singles[i].step(0)
        vectors[i].reset(seed=0)
        vectors[i].step(np.zeros(args.num_envs, np.int64))

    samples: dict[str, list[float]] = {"ale": []}
    wall: dict[str, list[float]] = {"ale": []}
    for i in ids:
        for kind in ("single", "vector"):
            samples[f"{i}/{kind}"] = []
            wall[f"{i}/{kind}"] = []

    def record(key: str, rates: tuple[float, float]) -> None:
        samples[key].append(rates[0])
        wall[key].append(rates[1])

    for _ in range(args.rounds):
        if ale is not None:
            record("ale", _time_single(ale, args.seconds, rng))
        for i in ids:
            record(f"{i}/single", _time_single(singles[i], args.seconds, rng))
            record(f"{i}/vector", _time_vector(vectors[i], args.seconds, rng))

    med = {k: statistics.median(v) for k, v in samples.items() if v}
    ale_sps = med.get("ale")
    rows = []
    print(f"{'env':34s} {'single steps/s':>15s} {'x ALE':>7s} {f'{args.num_envs} envs steps/s':>16s} {'x ALE':>7s}")
    if ale_sps:
        print(f"{'ALE/MsPacman-v5 sound_obs=True':34s} {ale_sps:15,.0f} {1.0:7.2f}")
    for i in ids:
        s, v = med[f"{i}/single"], med[f"{i}/vector"]
        rs = s / ale_sps if ale_sps else None
        rv = v / ale_sps if ale_sps else None
        rows.append({"id": i, "single_steps_per_s": s, "vector_steps_per_s": v, "single_x_ale": rs, "vector_x_ale": rv})
        print(f"{i:34s} {s:15,.0f} {rs or float('nan'):7.2f} {v:16,.0f} {rv or float('nan'):7.2f}")

    if warmup is not None:
        print("compile warm-up (make, reset, one step of the single and a 2-env batched env, new process):")
        print(f"{'env':34s} {'first process s':>16s} {'cached s':>9s}")
        print(f"{'import gymnasium, semi_envs':34s} {warmup['first_process']['import_s']:16.2f} {warmup['cached']['import_s']:9.2f}")
        for i in ids:
            print(f"{i:34s} {warmup['first_process'][i]:16.2f} {warmup['cached'][i]:9.2f}")

    result = {
        "command": command("bench_arcade.py", argv),
        "baseline": "ALE/MsPacman-v5 sound_obs=True (frameskip 4), random actions",
        "ale_steps_per_s": ale_sps,
        "num_envs": args.num_envs,
        "seconds": args.seconds,
        "rounds": args.rounds,
        "rate_unit": "env steps per CPU second of the benchmark process (medians over rounds)",
        "samples": samples,
        "wall_samples": wall,
        "games": rows,
        "warmup_s": warmup,
        "machine": {**machine(), "numpy": np.__version__},
    }
    write_result(args.out, result)
    return result


if __name__ == "__main__":
    main()
