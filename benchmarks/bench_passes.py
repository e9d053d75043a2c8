"""Every network pass of one PPO + SEMI(PA) iteration, timed and counted against the machine's matmul.

One iteration of ``semi-explore`` at its defaults (FetchPush-RGBD, 4 envs x 128 steps, PPO 4
epochs of 256, SEMI(PA) with the agent's policy as ``pi_r``, the reward's schedule of 4
gradient steps of 256 per 256 new transitions) is made of these passes, each timed here in
isolation (best of ``--repeats``, one torch thread) on real observations of the env:

* ``act``: the agent's forward for acting, one batch of 4 per vector step (128 a rollout);
* ``ppo``: PPO's forward and backward on a minibatch of 256 (8 a rollout);
* ``score``: the reward's scoring of a rollout, in chunks of 256 (2 a rollout), ``pi_r`` included;
* ``pi_r``: of that, the agent's features once and its heads on the 2^M - 1 = 3 fusions;
* ``train``: one gradient step of the reward on 256 (8 a rollout).

For each: milliseconds per call and per sample, FLOPs per call (``torch.utils.flop_counter``:
convolutions and matmuls, forward and backward) and the achieved GFLOP/s as a share of a
1024 x 1024 fp32 matmul measured in the same run: how far each part is from the arithmetic limit;
and its page faults and system time per call (``--malloc default`` measures them without the
commands' :func:`semi_gym.allocator.reuse_freed_memory`). Then the reward's cost per transition
(scoring plus its share of training at the schedule) as its work grows: modalities (2, 3, 4:
image, depth, audio, vector), image size (64, 84, 128) and the scoring batch (1 to 64 envs), as a
table and a log-log plot.

    python benchmarks/bench_passes.py                 # writes results/bench_passes.json and .png
    python benchmarks/bench_passes.py --malloc default --out benchmarks/results/bench_passes_malloc_default.json
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

ENV = "SEMI/FetchPush-RGBD-v0"
N_ENVS, N_STEPS, BATCH, EPOCHS = 4, 128, 256, 4


def best_time(fn: Callable[[], Any], repeats: int) -> float:
    fn()  # warm-up (oneDNN picks its kernels on the first call)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def faults_and_system_ms(fn: Callable[[], Any], calls: int = 3) -> tuple[float, float]:
    """Minor page faults and milliseconds of system time per call of ``fn`` (warm)."""
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF)
    for _ in range(calls):
        fn()
    after = resource.getrusage(resource.RUSAGE_SELF)
    return (after.ru_minflt - before.ru_minflt) / calls, 1e3 * (after.ru_stime - before.ru_stime) / calls


def flops(fn: Callable[[], Any]) -> float:
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return float(counter.get_total_flops())


def matmul_gflops(repeats: int) -> float:
    import torch

    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    return 2 * 1024**3 / best_time(lambda: a @ b, repeats) / 1e9


def rollout_obs(n: int, seed: int = 0) -> tuple[dict, np.ndarray, dict]:
    """``n`` random-action transitions of the env: (O_t, a_t, O_t+1) batches as the env emits them."""
    import gymnasium as gym

    import semi_envs  # noqa: F401

    env = gym.make(ENV)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    rows, acts, nxt = [], [], []
    for _ in range(n):
        a = env.action_space.sample()
        o2, _, term, trunc, _ = env.step(a)
        rows.append(obs)
        acts.append(a)
        nxt.append(o2)
        obs = env.reset()[0] if term or trunc else o2
    env.close()
    stack = lambda r: {k: np.stack([x[k] for x in r]) for k in r[0]}  # noqa: E731
    return stack(rows), np.stack(acts), stack(nxt)


def iteration_parts(repeats: int, reward: str = "semi-pa", reuse_memory: bool = True) -> list[dict[str, Any]]:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    import semi_envs  # noqa: F401
    from semi_gym.allocator import reuse_freed_memory
    from semi_gym.policies import BoundedMeanPolicy
    from semi_reward import make_reward
    from semi_reward.modalities import resolve_modalities
    from semi_reward.sb3 import lagged_policy_fn, multimodal_policy_kwargs

    if reuse_memory:
        reuse_freed_memory()  # as the commands run
    venv = make_vec_env(ENV, n_envs=N_ENVS, seed=0)
    modalities = resolve_modalities(venv.observation_space, metadata=venv.get_attr("metadata", [0])[0])
    model = PPO(BoundedMeanPolicy, venv, n_steps=N_STEPS, batch_size=BATCH, n_epochs=EPOCHS, seed=0, device="cpu",
                policy_kwargs={**multimodal_policy_kwargs(modalities, feature_dim=128, modality_dropout=0.25),
                               "log_std_init": math.log(1 / math.sqrt(3))})
    policy = model.policy
    spec = reward
    reward = make_reward(spec, venv.observation_space, venv.action_space, modalities=modalities, seed=0)
    o, a, n = rollout_obs(N_STEPS * N_ENVS)
    reward.observe(o, a, n)  # a full buffer of 512 to train from
    fn = lagged_policy_fn(policy, tuple(modalities))
    if callable(getattr(reward, "set_policy", None)):
        reward.set_policy(fn)
    chunk = {k: v[:BATCH] for k, v in n.items()}
    obs_t = policy.obs_to_tensor({k: v[:N_ENVS] for k, v in o.items()})[0]
    batch_t = policy.obs_to_tensor({k: v[:BATCH] for k, v in o.items()})[0]
    act_t = torch.as_tensor(a[:BATCH])

    def act() -> None:
        with torch.no_grad():
            policy(obs_t)

    def ppo() -> None:
        values, log_prob, entropy = policy.evaluate_actions(batch_t, act_t)
        (values.sum() + log_prob.sum()).backward()
        policy.optimizer.zero_grad(set_to_none=True)

    def score() -> None:
        reward.score({k: v[:BATCH] for k, v in o.items()}, a[:BATCH], chunk)

    def pi_r() -> None:
        tensors = {k: torch.as_tensor(v) for k, v in chunk.items()}
        fn(tensors, torch.ones(len(modalities), dtype=torch.bool))  # all 2^M - 1 fusions, cached after

    def train() -> None:
        reward.update(1)

    per_iteration = {"act": N_STEPS, "ppo": EPOCHS * N_STEPS * N_ENVS // BATCH,
                     "score": N_STEPS * N_ENVS // BATCH, "pi_r": N_STEPS * N_ENVS // BATCH,
                     "train": reward.gradient_steps * N_STEPS * N_ENVS // reward.train_freq}
    samples = {"act": N_ENVS, "ppo": BATCH, "score": BATCH, "pi_r": BATCH, "train": reward.batch_size}
    parts = []
    for name, call in (("act", act), ("ppo", ppo), ("score", score), ("pi_r", pi_r), ("train", train)):
        t = best_time(call, repeats)
        faults, system_ms = faults_and_system_ms(call)
        f = flops(call)
        parts.append({"part": name, "calls_per_iteration": per_iteration[name], "samples_per_call": samples[name],
                      "ms_per_call": round(1e3 * t, 3), "ms_per_sample": round(1e3 * t / samples[name], 4),
                      "s_per_iteration": round(t * per_iteration[name], 3), "gflop_per_call": round(f / 1e9, 4),
                      "gflops": round(f / t / 1e9, 2), "page_faults_per_call": round(faults),
                      "system_ms_per_call": round(system_ms, 2)})
    venv.close()
    return parts


def _space(modalities: int, side: int):
    from gymnasium import spaces

    keys = {"rgb": (spaces.Box(0, 255, (side, side, 3), np.uint8), "image"),
            "depth": (spaces.Box(0.0, 10.0, (side, side), np.float32), "depth"),
            "audio": (spaces.Box(-1.0, 1.0, (2048,), np.float32), "audio"),
            "state": (spaces.Box(-1.0, 1.0, (10,), np.float32), "vector")}
    chosen = list(keys)[:modalities]
    return spaces.Dict({k: keys[k][0] for k in chosen}), {k: keys[k][1] for k in chosen}


def reward_cost(modalities: int, side: int, envs: int, repeats: int) -> dict[str, float]:
    """SEMI(PA)'s (own head) ms per transition: scoring in batches of ``envs`` plus training at its schedule."""
    from gymnasium import spaces

    from semi_reward import make_reward

    space, kinds = _space(modalities, side)
    reward = make_reward("semi-pa", space, spaces.Box(-1, 1, (4,), np.float32), modalities=kinds, seed=0)
    rng = np.random.default_rng(0)
    obs = {k: (rng.integers(0, 256, (256, *s.shape), dtype=np.uint8) if s.dtype == np.uint8
               else rng.uniform(s.low.min(), s.high.max(), (256, *s.shape)).astype(np.float32)) for k, s in space.spaces.items()}
    acts = rng.uniform(-1, 1, (256, 4)).astype(np.float32)
    reward.observe(obs, acts, obs)
    batch = {k: v[:envs] for k, v in obs.items()}
    score = best_time(lambda: reward.score(batch, acts[:envs], batch), repeats) / envs
    train = best_time(lambda: reward.update(1), max(1, repeats // 2)) * reward.gradient_steps / reward.train_freq
    return {"modalities": modalities, "side": side, "envs": envs, "score_ms": round(1e3 * score, 4),
            "train_ms": round(1e3 * train, 4), "total_ms": round(1e3 * (score + train), 4)}


def plot(scaling: list[dict[str, float]], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for ax, (key, fixed, label) in zip(axes, (("modalities", {"side": 64, "envs": 4}, "modalities"),
                                                 ("side", {"modalities": 2, "envs": 4}, "image side (px)"),
                                                 ("envs", {"modalities": 2, "side": 64}, "envs (scoring batch)")), strict=True):
        rows = sorted((r for r in scaling if all(r[k] == v for k, v in fixed.items())), key=lambda r: r[key])
        x = [r[key] for r in rows]
        for part, style in (("score_ms", "o-"), ("train_ms", "s--"), ("total_ms", "k^-")):
            ax.loglog(x, [r[part] for r in rows], style, label=part.removesuffix("_ms"), base=2)
        ax.set_xlabel(label)
        ax.set_ylabel("ms per transition")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("SEMI(PA)'s cost per transition (one CPU thread)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    global ENV
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="SEMI/FetchPush-RGBD-v0", help="a Dict-observation env id (the iteration's passes run on it)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default="benchmarks/results/bench_passes.json")
    p.add_argument("--malloc", choices=("reuse", "default"), default="reuse",
                   help="reuse: keep freed memory on the heap, as the commands do (semi_gym.allocator); "
                        "default: glibc's own settings, to measure what that saves")
    args = p.parse_args(argv)
    ENV = args.env
    import torch

    from semi_gym.allocator import reuse_freed_memory

    torch.set_num_threads(1)
    if args.malloc == "reuse":
        reuse_freed_memory()  # as the commands run
    peak = matmul_gflops(args.repeats)
    parts = iteration_parts(args.repeats, reuse_memory=args.malloc == "reuse")
    print(f"matmul 1024x1024 fp32: {peak:.1f} GFLOP/s")
    print(f"{'part':>6} {'calls/it':>8} {'batch':>5} {'ms/call':>8} {'ms/sample':>9} {'s/it':>6} {'GFLOP/call':>10} "
          f"{'GFLOP/s':>7} {'of matmul':>9} {'faults':>7} {'sys ms':>6}")
    for r in parts:
        r["share_of_matmul"] = round(r["gflops"] / peak, 3)
        print(f"{r['part']:>6} {r['calls_per_iteration']:>8} {r['samples_per_call']:>5} {r['ms_per_call']:>8.2f} "
              f"{r['ms_per_sample']:>9.4f} {r['s_per_iteration']:>6.2f} {r['gflop_per_call']:>10.4f} "
              f"{r['gflops']:>7.1f} {r['share_of_matmul']:>9.0%} {r['page_faults_per_call']:>7} {r['system_ms_per_call']:>6.1f}")
    scaling = [reward_cost(m, 64, 4, args.repeats) for m in (2, 3, 4)]
    scaling += [reward_cost(2, s, 4, args.repeats) for s in (84, 128)]
    scaling += [reward_cost(2, 64, e, args.repeats) for e in (1, 2, 8, 16, 32, 64)]
    print(f"{'modalities':>10} {'side':>4} {'envs':>4} {'score ms':>8} {'train ms':>8} {'total ms':>8}  (per transition)")
    for r in scaling:
        print(f"{r['modalities']:>10} {r['side']:>4} {r['envs']:>4} {r['score_ms']:>8.3f} {r['train_ms']:>8.3f} {r['total_ms']:>8.3f}")
    png = str(args.out).removesuffix(".json") + ".png"
    plot(scaling, png)
    write_result(args.out, {"command": command("bench_passes.py", argv), "env": ENV, "malloc": args.malloc,
                            "matmul_gflops": round(peak, 1),
                            "iteration": parts, "scaling": scaling, "plot": png, "machine": machine()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
