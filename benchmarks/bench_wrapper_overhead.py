"""Wall-time overhead of the intrinsic-reward wrapper on SB3 PPO (target: at most 1.3x), and per step.

SB3 PPO (``MultiInputPolicy``) on a 64x64 image + audio env (default ``SEMI/Paddle-AV-v0``), the
same number of steps with and without ``semi_reward.sb3.VecIntrinsicReward`` (reward training
on, normalisation on), in the same process, arms alternated ``--repeats`` times so that machine
load hits both alike. Reported: median wall time of ``model.learn`` per arm, steps per second, and
the ratio wrapped / plain. Both arms use the same policy (``--policy sb3``: SB3's default
``CombinedExtractor``; ``--policy multimodal``: :class:`semi_reward.sb3.MultiModalExtractor`, the
one SEMI's pi_r hook needs) and the same seed.

``--agent random`` leaves PPO out: the same ``DummyVecEnv`` is stepped with random actions, with
and without the wrapper, and the wrapper's cost per vector step (milliseconds, scoring, storing
and training included) is reported; ``--reward-kwargs '{"learning_starts": 1000000000}'`` keeps
the reward from training, leaving what the wrapper does on every step.

Usage::

    python benchmarks/bench_wrapper_overhead.py                      # default: 2048 steps x 3 repeats
    python benchmarks/bench_wrapper_overhead.py --policy multimodal --policy-sync
    python benchmarks/bench_wrapper_overhead.py --agent random --repeats 3

Writes ``benchmarks/results/wrapper_overhead.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from _report import RESULTS  # benchmarks/_report.py: run as scripts
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import semi_envs  # noqa: F401
import semi_reward
from semi_reward.modalities import resolve_modalities
from semi_reward.sb3.callbacks import PolicySyncCallback
from semi_reward.sb3.extractor import multimodal_policy_kwargs


class _Timer:
    """Accumulates the wall time spent in a reward's entry points (training included)."""

    def __init__(self, reward: Any) -> None:
        self.seconds = {"score": 0.0, "observe": 0.0, "score_and_observe": 0.0}
        for name in self.seconds:
            setattr(reward, name, self._timed(name, getattr(reward, name)))

    def _timed(self, name: str, fn: Any) -> Any:
        def inner(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.seconds[name] += time.perf_counter() - t0

        return inner


def build_venv(args: argparse.Namespace, wrapped: bool) -> tuple[Any, Any, _Timer | None]:
    """The benchmark's VecEnv (wrapped or not), the reward (``None`` unwrapped) and its timer."""
    venv = DummyVecEnv([lambda: gym.make(args.env)] * args.n_envs)
    venv.seed(args.seed)
    venv = VecMonitor(venv)
    if not wrapped:
        return venv, None, None
    from semi_reward.sb3 import VecIntrinsicReward

    meta = venv.get_attr("metadata", indices=[0])[0]
    modalities = resolve_modalities(venv.observation_space, metadata=meta)
    reward = semi_reward.make_reward(args.reward, venv.observation_space, venv.action_space,
                                     modalities=modalities, seed=args.seed, **json.loads(args.reward_kwargs))
    timer = _Timer(reward)
    return VecIntrinsicReward(venv, reward), reward, timer


def build(args: argparse.Namespace, wrapped: bool) -> tuple[PPO, list[Any], _Timer | None]:
    venv, reward, timer = build_venv(args, wrapped)
    meta = venv.get_attr("metadata", indices=[0])[0]
    modalities = resolve_modalities(venv.observation_space, metadata=meta)
    callbacks: list[Any] = []
    if wrapped and args.policy_sync:
        callbacks.append(PolicySyncCallback(reward=reward))
    policy_kwargs = multimodal_policy_kwargs(modalities) if args.policy == "multimodal" else None
    model = PPO("MultiInputPolicy", venv, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.n_epochs,
                policy_kwargs=policy_kwargs, seed=args.seed, device="cpu", verbose=0)
    return model, callbacks, timer


def timed_random(args: argparse.Namespace, wrapped: bool, inside: dict[str, list[float]] | None = None,
                 ) -> tuple[float, float]:
    """Wall and CPU seconds to step the VecEnv ``args.steps`` env steps with random actions (no agent)."""
    venv, _, timer = build_venv(args, wrapped)
    rng = np.random.default_rng(args.seed)
    n = venv.action_space.n
    venv.reset()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(args.steps // args.n_envs):
        venv.step(rng.integers(0, n, size=args.n_envs))
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    venv.close()
    if timer is not None and inside is not None:
        for name, sec in timer.seconds.items():
            inside.setdefault(name, []).append(sec)
    return elapsed, cpu


def timed_learn(args: argparse.Namespace, wrapped: bool, inside: dict[str, list[float]] | None = None,
                ) -> tuple[float, float]:
    """Wall and CPU seconds of ``model.learn(args.steps)``."""
    model, callbacks, timer = build(args, wrapped)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(args.steps, callback=callbacks or None)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    model.get_env().close()
    if timer is not None and inside is not None:
        for name, sec in timer.seconds.items():
            inside.setdefault(name, []).append(sec)
    return elapsed, cpu


def main() -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="SEMI/Paddle-AV-v0")
    p.add_argument("--reward", default="semi-pa")
    p.add_argument("--reward-kwargs", default="{}", help="JSON keyword arguments for make_reward")
    p.add_argument("--agent", choices=("ppo", "random"), default="ppo",
                   help="ppo: time model.learn; random: time venv.step with random actions (the wrapper alone)")
    p.add_argument("--steps", type=int, default=2048)
    p.add_argument("--n-envs", type=int, default=4)
    p.add_argument("--n-steps", type=int, default=128)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--n-epochs", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--policy", choices=("sb3", "multimodal"), default="sb3")
    p.add_argument("--policy-sync", action="store_true", help="pi_r = the agent's lagged policy (needs --policy multimodal)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1: steadier on a shared 2-core machine)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(RESULTS / "wrapper_overhead.json"))
    args = p.parse_args()
    if args.policy_sync and args.policy != "multimodal":
        p.error("--policy-sync needs --policy multimodal (pi_r must be able to drop modalities)")
    torch.set_num_threads(args.threads)

    timed = timed_random if args.agent == "random" else timed_learn
    timed(argparse.Namespace(**{**vars(args), "steps": args.n_envs * args.n_steps}), True)  # warm-up
    times: dict[str, list[float]] = {"plain": [], "wrapped": []}
    cpu_times: dict[str, list[float]] = {"plain": [], "wrapped": []}
    inside: dict[str, list[float]] = {}
    for r in range(args.repeats):
        order = ("plain", "wrapped") if r % 2 == 0 else ("wrapped", "plain")
        for arm in order:
            wall, cpu = timed(args, arm == "wrapped", inside)
            times[arm].append(wall)
            cpu_times[arm].append(cpu)
            print(f"repeat {r + 1}/{args.repeats} {arm:8s} {wall:7.2f} s wall, {cpu:7.2f} s CPU", flush=True)

    med = {arm: statistics.median(v) for arm, v in times.items()}
    ratio = med["wrapped"] / med["plain"]
    per_repeat = [w / b for w, b in zip(times["wrapped"], times["plain"], strict=True)]
    print()
    print(f"{'arm':10s} {'median s':>9s} {'steps/s':>9s}")
    for arm in ("plain", "wrapped"):
        print(f"{arm:10s} {med[arm]:9.2f} {args.steps / med[arm]:9.1f}")
    in_reward = {k: statistics.median(v) for k, v in inside.items() if any(v)}
    print("inside the reward (wrapped arm, median s): "
          + ", ".join(f"{k} {v:.2f}" for k, v in in_reward.items()) + " (training included)")
    vector_steps = args.steps // args.n_envs
    med_cpu = {arm: statistics.median(v) for arm, v in cpu_times.items()}
    per_step_ms = 1e3 * (med["wrapped"] - med["plain"]) / vector_steps
    per_step_cpu_ms = 1e3 * (med_cpu["wrapped"] - med_cpu["plain"]) / vector_steps
    print(f"wrapper cost per vector step ({args.n_envs} envs): {per_step_ms:.2f} ms wall, "
          f"{per_step_cpu_ms:.2f} ms CPU")
    print(f"ratio wrapped/plain: {ratio:.3f} (per repeat: {', '.join(f'{x:.3f}' for x in per_repeat)}); target <= 1.3")
    result = {
        "benchmark": "wrapper_overhead",
        "config": vars(args),
        "times_s": times,
        "median_s": med,
        "steps_per_s": {arm: args.steps / t for arm, t in med.items()},
        "reward_time_s": in_reward,
        "ratio": ratio,
        "cpu_s": cpu_times,
        "wrapper_ms_per_vector_step": per_step_ms,
        "wrapper_cpu_ms_per_vector_step": per_step_cpu_ms,
        "ratio_per_repeat": per_repeat,
        "target": 1.3,
        "machine": {"python": platform.python_version(), "torch": torch.__version__, "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads()},
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
