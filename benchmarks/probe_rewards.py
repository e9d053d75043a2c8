"""Run the reward probe (``semi-probe``) over the suite's environments and tabulate the results.

Each (env, setting) runs as its own ``semi-probe`` process, two at a time on a 2-core machine (one
torch thread each), writing ``benchmarks/results/probe/<name>/``; a rerun skips the (seed, reward)
results already there, so an interrupted campaign resumes. Then every folder found is summarised
into ``benchmarks/results/probe/summary.md`` (and ``summary.json``): per env and reward, the
held-out alignment accuracy against its chance level, gradient steps, training time, and the AUC of
each component for the key comparisons (mean +- std over seeds).

Usage::

    python benchmarks/probe_rewards.py                        # the default campaign (see CAMPAIGN)
    python benchmarks/probe_rewards.py --only MazeChase Fetch  # names containing these strings
    python benchmarks/probe_rewards.py --summary-only          # re-tabulate what is there
    python benchmarks/probe_rewards.py --skip FetchPush --suffix=-temperature0.05 \
        --reward-kwargs '{"temperature": 0.05}' --jobs 1       # a setting of SEMI rerun beside ...
    python benchmarks/probe_rewards.py --compare=-temperature0.05  # ... and its figures against the committed
    python benchmarks/probe_rewards.py --rewards icm,disagreement,rnd --suffix -baselines \
        --reward-kwargs '{"gradient_steps": 4}'                # the baselines on SEMI's schedule
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _report import RESULTS  # benchmarks/_report.py: run as scripts

from semi_gym.probe import plot_probe

OUT = RESULTS / "probe"
GAMES = ("MazeChase", "FormationShooter", "WaveShooter", "Paddle", "LaneShooter", "Rooms")
SEEDS = ("0", "1", "2")

#: name -> semi-probe arguments
CAMPAIGN: dict[str, list[str]] = {
    "FetchPush-RGBD": ["--env", "SEMI/FetchPush-RGBD-v0", "--scripted", "0.5"],
    # with and without the contact sound, on the same episodes (the sound draws from its own generator)
    "FetchPush-RGBDA": ["--env", "SEMI/FetchPush-RGBDA-v0", "--scripted", "0.3"],
    "FetchPush-RGBD-scripted0.3": ["--env", "SEMI/FetchPush-RGBD-v0", "--scripted", "0.3"],
    **{g: ["--env", f"SEMI/{g}-AV-v0"] for g in GAMES},
    # the Atari campaign's games, ALE frames with the console's sound
    **{f"{g}-ALE": ["--env", f"SEMI/{g}-ALE-AV-v0"] for g in ("MsPacman", "Alien")},
    **{f"{g}-incongruity0.2": ["--env", f"SEMI/{g}-AV-v0", "--env-kwargs", '{"incongruity": 0.2}']
       for g in GAMES if g != "Paddle"},
    "Paddle-dropout0.2": ["--env", "SEMI/Paddle-AV-v0", "--env-kwargs", '{"sound_dropout": 0.2}'],
    **{f"{g}-incongruity0.2-stack2": ["--env", f"SEMI/{g}-AV-v0", "--env-kwargs", '{"incongruity": 0.2}',
                                      "--frame-stack", "2"] for g in GAMES if g != "Paddle"},
}
KEY_COMPARISONS = ("interaction", "object moved", "after touch", "touching vs sounded", "audible vs silent",
                   "incongruent vs congruent", "incongruent vs congruent, same sound")


def run_campaign(names: list[str], rewards: str, seeds: list[str], jobs: int, suffix: str = "",
                 extra: list[str] | None = None) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    queue = list(names)
    running: list[tuple[str, subprocess.Popen]] = []
    while queue or running:
        while queue and len(running) < jobs:
            name = queue.pop(0)
            out = OUT / f"{name}{suffix}"
            out.mkdir(parents=True, exist_ok=True)
            cmd = [sys.executable, "-m", "semi_gym.probe", *CAMPAIGN[name], "--rewards", rewards,
                   "--seeds", *seeds, "--out", str(out), *(extra or [])]
            (out / "command.txt").write_text(" ".join(cmd[1:]) + "\n")
            log = (out / "log.txt").open("a")
            print(f"[campaign] start {name}", flush=True)
            running.append((name, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)))
        time.sleep(2)
        for item in list(running):
            if item[1].poll() is not None:
                running.remove(item)
                print(f"[campaign] {item[0]} finished (exit {item[1].returncode})", flush=True)


def _fmt(values: list[float], digits: int = 2) -> str:
    v = [x for x in values if x == x]
    if not v:
        return ""
    return f"{np.mean(v):.{digits}f}" + (f" ± {np.std(v):.{digits}f}" if len(v) > 1 else "")


def summarise() -> str:
    table = ["| setting | reward | seeds | gradient steps | train s | alignment (x chance) | "
             + " | ".join(f"AUC {c}: perceptual / total" for c in KEY_COMPARISONS) + " |",
             "|---" * (6 + len(KEY_COMPARISONS)) + "|"]
    summary = []
    for folder in sorted(p for p in OUT.iterdir() if (p / "probe.json").exists()):
        data = json.loads((folder / "probe.json").read_text())
        plot_probe(data["rows"], data["runs"], folder / "probe.png", title=f"{data['config']['env']} ({folder.name})")
        rewards = list(dict.fromkeys(r["reward"] for r in data["runs"]))
        for spec in rewards:
            runs = [r for r in data["runs"] if r["reward"] == spec]
            rows = [r for r in data["rows"] if r["reward"] == spec]
            entry = {"setting": folder.name, "reward": spec, "seeds": len(runs),
                     "gradient_steps": float(np.mean([r["gradient_steps"] for r in runs])),
                     "train_seconds": float(np.mean([r["train_seconds"] for r in runs]))}
            align = ""
            if "alignment_accuracy" in runs[0]:
                acc = [r["alignment_accuracy"] for r in runs]
                chance = [r["alignment_chance"] for r in runs]
                ratio = [a / c for a, c in zip(acc, chance, strict=True)]
                entry.update(alignment=acc, chance=chance)
                align = f"{_fmt(acc, 3)} ({np.mean(ratio):.0f}x, chance {np.mean(chance):.4f})"
            cells = []
            for comp in KEY_COMPARISONS:
                parts = []
                for component in ("perceptual", "total"):
                    vals = [r["auc"] for r in rows if r["comparison"] == comp and r["component"] == component]
                    entry[f"auc/{comp}/{component}"] = vals
                    parts.append(_fmt(vals))
                cells.append(" / ".join(parts) if any(parts) else "")
            table.append(f"| {folder.name} | {spec} | {len(runs)} | {entry['gradient_steps']:.0f} | "
                         f"{entry['train_seconds']:.0f} | {align} | " + " | ".join(cells) + " |")
            summary.append(entry)
    text = "\n".join(table) + "\n"
    (OUT / "summary.md").write_text(text)
    (OUT / "summary.json").write_text(json.dumps(summary, indent=1))
    return text


def _figures(folder: Path, reward: str) -> dict[str, list[float]]:
    """Per-seed figures of one reward in one probe folder: alignment / chance and the key AUCs (total)."""
    data = json.loads((folder / "probe.json").read_text())
    runs = [r for r in data["runs"] if r["reward"] == reward]
    out = {"alignment x chance": [r["alignment_accuracy"] / r["alignment_chance"] for r in runs if "alignment_accuracy" in r]}
    for comp in KEY_COMPARISONS:
        out[comp] = [r["auc"] for r in data["rows"] if r["reward"] == reward and r["comparison"] == comp
                     and r["component"] == "total" and r["auc"] == r["auc"]]
    return out


def compare(suffix: str, reward: str = "semi-pa") -> str:
    """Each setting's figures against its ``<setting><suffix>`` rerun: mean (std) of both, the
    difference, and whether it is within one seed std of the committed figure."""
    lines = [f"| setting | figure | committed | {suffix} | difference | within one seed std |", "|---|---|---|---|---:|---|"]
    held = total = 0
    for folder in sorted(p for p in OUT.iterdir() if (p / "probe.json").exists() and not p.name.endswith(suffix)):
        other = OUT / f"{folder.name}{suffix}"
        if not (other / "probe.json").exists():
            continue
        base, new = _figures(folder, reward), _figures(other, reward)
        for key, values in base.items():
            if not values or not new.get(key):
                continue
            diff = float(np.mean(new[key]) - np.mean(values))
            ok = abs(diff) <= float(np.std(values)) + 1e-12
            held, total = held + ok, total + 1
            lines.append(f"| {folder.name} | {key} | {_fmt(values)} | {_fmt(new[key])} | {diff:+.2f} | {'yes' if ok else 'no'} |")
    lines.append(f"\n{held} of {total} figures within one seed std.")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", nargs="*", default=None, help="run the settings whose names contain these strings")
    p.add_argument("--skip", nargs="*", default=(), help="leave out the settings whose names contain these strings")
    p.add_argument("--rewards", default="semi-pa", help="semi-probe --rewards")
    p.add_argument("--seeds", nargs="+", default=list(SEEDS))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--suffix", default="", help="appended to every output folder name (e.g. -baselines)")
    p.add_argument("--reward-kwargs", default=None, help="semi-probe --reward-kwargs (JSON)")
    p.add_argument("--summary-only", action="store_true")
    p.add_argument("--compare", default=None, metavar="SUFFIX",
                   help="print each setting's figures against its <setting><SUFFIX> rerun (e.g. -temperature0.05)")
    args = p.parse_args()
    if args.compare:
        print(compare(args.compare))
        return
    if not args.summary_only:
        names = [n for n in CAMPAIGN if (args.only is None or any(s in n for s in args.only))
                 and not any(s in n for s in args.skip)]
        extra = ["--reward-kwargs", args.reward_kwargs] if args.reward_kwargs else []
        run_campaign(names, args.rewards, args.seeds, args.jobs, args.suffix, extra)
    print(summarise())


if __name__ == "__main__":
    main()
