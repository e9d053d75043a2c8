"""Summarise the Fetch policy check (``bash benchmarks/policy_check.sh``): does a trained agent stay near the block?

For every run folder in ``benchmarks/results/policy_check/``: the interaction rate per quarter of
the run (episodes with a touch / episodes, from ``progress.csv``), and, for the trained agents,
16 episodes of the final policy (stochastic, as it acted in training) scored for the share of
steps with the gripper out of the camera's view, the interaction rate, the mean action and the
deterministic mean action, plus a strip of frames (``frames_<run>.png``). The random policy is
rolled out the same way. Writes ``summary.md`` and ``summary.json`` there.

    python benchmarks/policy_check.py
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from _report import RESULTS  # benchmarks/_report.py: run as scripts

OUT = RESULTS / "policy_check"
ENV = "SEMI/FetchPush-RGBD-v0"


def quarters(path: Path) -> list[float]:
    rows = list(csv.DictReader(path.open()))
    eps = np.array([float(r["episodes"]) for r in rows])
    rate = np.array([float(r["interaction_rate"]) if r["interaction_rate"] else 0.0 for r in rows])
    out = []
    for part in np.array_split(np.arange(len(rows)), 4):
        out.append(float((rate[part] * eps[part]).sum() / max(1.0, eps[part].sum())))
    return out


def rollout(agent_path: Path | None, seed: int, env_kwargs: dict, episodes: int = 16, env_id: str = ENV) -> dict:
    """Episodes of the trained agent (or of uniform random actions) on the run's env: view, touches, actions, frames."""
    import gymnasium as gym

    import semi_envs  # noqa: F401

    env = gym.make(env_id, **env_kwargs)
    model = None
    if agent_path is not None:
        from stable_baselines3 import PPO

        model = PPO.load(agent_path, device="cpu")
    env.action_space.seed(seed)
    out_of_view = steps = touched = 0
    actions, greedy, frames = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=10_000 + seed * 100 + ep)
        done, touch = False, False
        while not done:
            if model is None:
                act = env.action_space.sample()
            else:
                act, _ = model.predict(obs, deterministic=False)
                greedy.append(model.predict(obs, deterministic=True)[0])
            actions.append(np.asarray(act, np.float64))
            obs, _, term, trunc, info = env.step(act)
            done = term or trunc
            steps += 1
            out_of_view += not info["gripper_in_view"]
            touch |= bool(info["interaction"])
            if ep == 0 and steps % 10 == 0:
                frames.append(obs["rgb"])
        touched += touch
    env.close()
    res = {"out_of_view": out_of_view / steps, "interaction_rate": touched / episodes,
           "mean_action": np.mean(actions, 0)[:3].round(2).tolist(), "frames": frames}
    if greedy:
        res["deterministic_action"] = np.mean(greedy, 0)[:3].round(2).tolist()
    return res


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {}
    for run in sorted(p for p in OUT.iterdir() if (p / "progress.csv").exists()):
        reward, seed = run.name.rsplit("_s", 1)
        q = quarters(run / "progress.csv")
        agent = run / "agent.zip"
        config = json.loads((run / "config.json").read_text())
        env_kwargs = config.get("env_kwargs", {})
        r = rollout(agent if agent.exists() else None, int(seed), env_kwargs, env_id=config.get("env", ENV))
        frames = r.pop("frames")
        if frames:
            fig, axes = plt.subplots(1, len(frames), figsize=(1.6 * len(frames), 1.8))
            for ax, f in zip(np.atleast_1d(axes), frames, strict=True):
                ax.imshow(f)
                ax.axis("off")
            fig.suptitle(f"{run.name}: steps 10, 20, ... of an episode of the final policy", fontsize=8)
            fig.savefig(OUT / f"frames_{run.name}.png", dpi=90)
            plt.close(fig)
        runs[run.name] = {"reward": reward, "seed": int(seed), "env_kwargs": env_kwargs, "quarters": q, "iterations": sum(1 for _ in (run / "progress.csv").open()) - 1, **r}
    lines = ["# Fetch policy check (`bash benchmarks/policy_check.sh`, then `python benchmarks/policy_check.py`)", "",
             f"`{ENV}` (`-rgbda` runs: `SEMI/FetchPush-RGBDA-v0`, with contact sound) at its defaults, `semi-explore` defaults, 65,536 steps a run. Interaction rate per quarter of "
             "training; then 16 episodes of the final policy: interaction rate, steps with the gripper out of view, "
             "mean action (x, y, z) sampled and deterministic.", "",
             "| run | iterations | rate per quarter | final policy: rate | out of view | mean action | deterministic |",
             "|---|---:|---|---:|---:|---|---|"]
    for name, r in runs.items():
        lines.append(f"| {name} | {r['iterations']} | {' / '.join(f'{v:.3f}' for v in r['quarters'])} | "
                     f"{r['interaction_rate']:.3f} | {r['out_of_view']:.1%} | {r['mean_action']} | {r.get('deterministic_action', '-')} |")
    (OUT / "summary.md").write_text("\n".join(lines) + "\n")
    (OUT / "summary.json").write_text(json.dumps(runs, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
