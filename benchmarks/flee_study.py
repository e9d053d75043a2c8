"""Why does PPO + SEMI(PA) leave the block? The trained reward scored on the states each policy visits.

For each PPO + SEMI(PA) run of the Fetch policy check (``benchmarks/results/policy_check/semi-pa*_s*``,
its ``agent.zip`` and ``reward.pt``), three sets of 16 episodes on the run's env, new seeds:

* ``agent``: the trained agent acting as in training (stochastic);
* ``random``: uniform random actions;
* ``push``: the reward probe's scripted reach into the block.

Each set is scored by the run's final reward model, with the final agent as ``pi_r`` (what the
agent's last rollouts were paid by): the raw perceptual (``r^p``) and action (``r^a``) terms, and
the total as the reward weighs them (each term over its running scale); held-out alignment
accuracy of the set; the share of steps whose mean action sits at a bound on some axis (where the
modality subsets cannot disagree); and the gripper's mean position. Then the same along each
run: ``progress.csv``'s per-rollout means of both terms and the alignment, per quarter.
Writes ``benchmarks/results/policy_check/flee.md`` and ``flee.json``.

    python benchmarks/flee_study.py
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from _report import RESULTS  # benchmarks/_report.py: run as scripts

OUT = RESULTS / "policy_check"
ENV = "SEMI/FetchPush-RGBD-v0"
EPISODES = 16


def rollouts(env_kwargs: dict, seed: int, kind: str, model=None) -> dict[str, np.ndarray]:
    """``EPISODES`` episodes of one policy: observations, actions, next observations, gripper positions."""
    import gymnasium as gym

    import semi_envs  # noqa: F401
    from semi_gym.probe import fetch_scripted_action

    env = gym.make(ENV, **env_kwargs)
    env.action_space.seed(seed)
    rng = np.random.default_rng(seed)
    obs_l, act_l, nxt_l, grip_l = [], [], [], []
    for ep in range(EPISODES):
        obs, _ = env.reset(seed=50_000 + 100 * seed + ep)
        phase = rng.normal(0.0, 0.02, 3)
        done = False
        while not done:
            if kind == "agent":
                act = model.predict(obs, deterministic=False)[0]
            elif kind == "push":
                act = fetch_scripted_action(env, rng, phase)
            else:
                act = env.action_space.sample()
            nxt, _, term, trunc, info = env.step(act)
            sim = env.unwrapped.sim
            grip_l.append(sim._utils.get_site_xpos(sim.model, sim.data, "robot0:grip").copy())
            obs_l.append(obs)
            act_l.append(np.asarray(act, np.float32))
            nxt_l.append(nxt)
            obs, done = nxt, term or trunc
    env.close()
    stack = lambda rows: {k: np.stack([r[k] for r in rows]) for k in rows[0]}  # noqa: E731
    return {"obs": stack(obs_l), "actions": np.stack(act_l), "next_obs": stack(nxt_l), "grip": np.stack(grip_l)}


def score_set(reward, data: dict[str, np.ndarray], fn) -> dict[str, float]:
    import torch

    comps = reward.score(data["obs"], data["actions"], data["next_obs"])
    scale = reward.nets["term_scale"].scale.tolist()
    total = comps["perceptual"] / scale[0] + reward.action_weight * comps["action"] / scale[1]
    acc, chance = reward.alignment_accuracy(data["next_obs"])
    nxt = {k: torch.as_tensor(v) for k, v in data["next_obs"].items() if k in reward.modality_keys}
    full = fn(nxt, torch.ones(len(reward.modality_keys), dtype=torch.bool)).numpy()
    return {"r_p": float(np.mean(comps["perceptual"])), "r_a": float(np.mean(comps["action"])),
            "r_a_median": float(np.median(comps["action"])), "total": float(np.mean(total)),
            "alignment": acc, "chance": chance, "at_bound": float(np.mean((np.abs(full[:, :3]) > 0.999).any(1))),
            "grip_xyz": np.round(data["grip"].mean(0), 3).tolist()}


def run_quarters(path: Path) -> list[dict[str, float]]:
    rows = list(csv.DictReader(path.open()))
    out = []
    for part in np.array_split(np.arange(len(rows)), 4):
        col = {k: np.array([float(rows[i][k]) for i in part if rows[i].get(k)])
               for k in ("reward/perceptual", "reward/action", "semi/alignment_accuracy", "semi/action_scale")}
        ra = col["reward/action"]
        out.append({"r_p": float(col["reward/perceptual"].mean()), "r_a_mean": float(ra.mean()),
                    "r_a_median": float(np.median(ra)), "alignment": float(col["semi/alignment_accuracy"].mean()),
                    "action_scale": float(col["semi/action_scale"].mean())})
    return out


def main() -> None:
    import torch
    from stable_baselines3 import PPO

    from semi_reward.base import IntrinsicReward
    from semi_reward.persistence import read_file, rebuild_reward
    from semi_reward.sb3 import lagged_policy_fn

    torch.set_num_threads(1)
    results: dict[str, dict] = {}
    for run in sorted(OUT.glob("semi-pa*_s*")):
        if not (run / "reward.pt").exists() or not (run / "agent.zip").exists():
            continue
        config = json.loads((run / "config.json").read_text())
        seed = int(config["seed"])
        model = PPO.load(run / "agent.zip", device="cpu")
        # rebuilt at the options it was trained with (a default may have changed since)
        state = read_file(run / "reward.pt", "wrapper", "flee_study")["reward"]
        reward = rebuild_reward(state, IntrinsicReward, "cpu")
        reward.load_state_dict(state)
        fn = lagged_policy_fn(model.policy, reward.modality_keys)
        reward.set_policy(fn)
        sets = {kind: score_set(reward, rollouts(config["env_kwargs"], 1000 + seed, kind, model), fn)
                for kind in ("agent", "random", "push")}
        results[run.name] = {"sets": sets, "quarters": run_quarters(run / "progress.csv")}
        print(run.name, json.dumps(results[run.name]), flush=True)
    lines = ["# Why PPO + SEMI(PA) leaves the block (`python benchmarks/flee_study.py`)", "",
             f"The final reward model of each policy-check run (its final agent as `pi_r`) on {EPISODES} new episodes "
             "of three policies: raw `r^p` and `r^a` (mean, and `r^a`'s median), the total as the reward weighs them, "
             "held-out alignment (chance), the share of steps where the agent's mean action is at a bound on an axis, "
             "and the gripper's mean position (m).", "",
             "| run | states | r^p | r^a mean | r^a median | total | alignment | mean action at a bound | gripper x, y, z |",
             "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for name, r in results.items():
        for kind, s in r["sets"].items():
            lines.append(f"| {name} | {kind} | {s['r_p']:.3f} | {s['r_a']:.2e} | {s['r_a_median']:.2e} | {s['total']:.2f} | "
                         f"{s['alignment']:.3f} ({s['chance']:.4f}) | {s['at_bound']:.0%} | {s['grip_xyz']} |")
    lines += ["", "Along each run (`progress.csv`, per quarter: the rollouts' mean raw `r^p`, mean and median of the "
              "rollouts' mean `r^a`, training alignment, `r^a`'s running scale):", "",
              "| run | quarter | r^p | r^a mean | r^a median | alignment | r^a scale |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, r in results.items():
        for i, q in enumerate(r["quarters"], 1):
            lines.append(f"| {name} | {i} | {q['r_p']:.3f} | {q['r_a_mean']:.2e} | {q['r_a_median']:.2e} | "
                         f"{q['alignment']:.3f} | {q['action_scale']:.2e} |")
    (OUT / "flee.md").write_text("\n".join(lines) + "\n")
    (OUT / "flee.json").write_text(json.dumps(results, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
