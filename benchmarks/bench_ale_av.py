"""Cost of keeping every frame's sound: SEMI/<Game>-ALE-AV-v0 against ale-py's own sound_obs.

ale-py's ``ALE/<Game>-v5`` with ``sound_obs=True`` (frameskip 4) returns only the last emulated
frame's 512 samples; ``SEMI/<Game>-ALE-AV-v0`` steps the ALE one frame at a time and returns all
``4 * 512``, plus the usual resize to 84 x 84. Both run with random actions, resets included, in
this one process, interleaved in rounds; rates are steps per CPU second of the process
(``time.process_time``: the machine is shared) and the medians are compared. Results go to
``benchmarks/results/bench_ale_av.json``.

Usage::

    python benchmarks/bench_ale_av.py                         # MsPacman and Breakout, 3 rounds
    python benchmarks/bench_ale_av.py --games MsPacman --rounds 5 --seconds 2
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

import semi_envs  # noqa: F401  (registers the ids)

__all__ = ["main"]


def _rate(env: gym.Env, seconds: float, rng: np.random.Generator) -> float:
    """Steps per CPU second with random actions (resets included)."""
    env.reset(seed=int(rng.integers(2**31)))
    n = int(env.action_space.n)
    actions = rng.integers(n, size=100_000).tolist()
    steps, c0 = 0, time.process_time()
    while time.process_time() - c0 < seconds:
        for _ in range(50):
            _, _, terminated, truncated, _ = env.step(actions[steps % len(actions)])
            steps += 1
            if terminated or truncated:
                env.reset()
    return steps / (time.process_time() - c0)


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark, print a table, write the JSON; return the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--games", nargs="*", default=["MsPacman", "Breakout"])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=1.0, help="CPU seconds per measurement")
    parser.add_argument(
        "--out", default=str(Path(__file__).parent / "results" / "bench_ale_av.json")
    )
    args = parser.parse_args(argv)
    import ale_py

    gym.register_envs(ale_py)
    rng = np.random.default_rng(0)
    variants = {
        "ALE/{g}-v5 sound_obs (last frame's sound)": lambda g: gym.make(
            f"ALE/{g}-v5", sound_obs=True
        ),
        "SEMI/{g}-ALE-AV-v0 (all frames, 84x84)": lambda g: gym.make(f"SEMI/{g}-ALE-AV-v0"),
        "SEMI/{g}-ALE-AV-v0 image_size=None": lambda g: gym.make(
            f"SEMI/{g}-ALE-AV-v0", image_size=None
        ),
    }
    rows = []
    for game in args.games:
        envs = {name.format(g=game): make(game) for name, make in variants.items()}
        rates: dict[str, list[float]] = {name: [] for name in envs}
        for _ in range(args.rounds):
            for name, env in envs.items():
                rates[name].append(_rate(env, args.seconds, rng))
        base = statistics.median(rates[next(iter(envs))])
        for name, values in rates.items():
            med = statistics.median(values)
            rows.append(
                {
                    "game": game,
                    "env": name,
                    "steps_per_cpu_s": med,
                    "ratio_to_ale": med / base,
                    "rounds": values,
                }
            )
        for env in envs.values():
            env.close()
    print(f"{'env':48s} {'steps/CPU s':>12s} {'x ALE':>7s}")
    for row in rows:
        print(f"{row['env']:48s} {row['steps_per_cpu_s']:12,.0f} {row['ratio_to_ale']:7.2f}")
    result = {"command": command("bench_ale_av.py", argv), "args": vars(args), "machine": machine(), "rows": rows}
    write_result(args.out, result)
    return result


if __name__ == "__main__":
    main()
