"""The Fetch view study: which camera and resolution let the rewards see the block being touched?

A campaign of reward probes (``semi-probe``) on ``SEMI/FetchPush-RGBD-v0``, 10,000 training +
2,000 held-out steps, 30 % of the episodes a scripted reach into the block (``--scripted 0.3``),
every reward of the paper beside SEMI, in stages that fit a 2-core machine:

1. every camera of the scene that sees the block, and the two of this package that frame the
   gripper box, at 64 px, seed 0 (``head_camera_rgb`` and ``gripper_camera_rgb`` never see the
   block: their footprint is reported, their probe would measure nothing);
2. seeds 1 and 2 for the two best views (the highest mean AUC of SEMI(P) r^p and SEMI(PA) total
   on ``object moved`` and ``after touch``);
3. 84 and 96 px for the best view;
4. SEMI's knobs at the best view, 64 px, seed 0, SEMI(P) and SEMI(PA) only (:data:`KNOBS`: the
   action term's weight, the contrastive temperature, the feature size, two stacked frames so
   that the block's motion is in one observation); ``--knob-seeds 0 1 2`` for the promising ones.

Each probe writes ``benchmarks/results/view_study/<camera>_<size>/`` and skips what it finished
before, so a rerun resumes. ``--summary-only`` re-tabulates into ``summary.md``: per view the
block's footprint and how often block and goal are occluded (100 resets), the gripper-box
option, each reward's AUC on the three object flags (mean and std over seeds), SEMI's held-out
alignment against chance, and the cost per step (env, and each reward's training).

    python benchmarks/view_study.py --stage 1      # then 2, 3, 4 (each uses the summary so far)
    python benchmarks/view_study.py --summary-only
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from _report import RESULTS  # benchmarks/_report.py: run as scripts

from semi_envs.fetch.view import TABLE_CAMERAS

OUT = RESULTS / "view_study"
ENV = "SEMI/FetchPush-RGBD-v0"
REWARDS = "semi-p,semi-pa,icm,disagreement,rnd"
SEEING = ("semi_table_camera", "semi_top_camera", "external_camera_0")
BLIND = ("head_camera_rgb", "gripper_camera_rgb")
FLAGS = ("object moved", "after touch", "interaction")
#: stage 4: name -> extra semi-probe arguments (defaults: action_weight 1, temperature 0.1, feature_dim 128)
KNOBS: dict[str, list[str]] = {
    "action_weight4": ["--reward-kwargs", '{"action_weight": 4.0}'],
    "temperature0.05": ["--reward-kwargs", '{"temperature": 0.05}'],
    "temperature0.02": ["--reward-kwargs", '{"temperature": 0.02}'],
    "temperature0.03": ["--reward-kwargs", '{"temperature": 0.03}'],
    "temperature0.3": ["--reward-kwargs", '{"temperature": 0.3}'],
    "temperature0.01": ["--reward-kwargs", '{"temperature": 0.01}'],
    "feature256": ["--reward-kwargs", '{"feature_dim": 256}'],
    "stack2": ["--frame-stack", "2"],
}


def folder(camera: str, size: int, knob: str = "") -> Path:
    return OUT / (f"{camera}_{size}" + (f"_{knob}" if knob else ""))


def probe(camera: str, size: int, seeds: list[int], steps: tuple[int, int] = (10_000, 2_000), knob: str = "",
          rewards: str = REWARDS) -> None:
    """One ``semi-probe`` process (one torch thread) for a view (and knob); it resumes its own parts."""
    cmd = [sys.executable, "-m", "semi_gym.probe", "--env", ENV, "--rewards", rewards, "--scripted", "0.3",
           "--train-steps", str(steps[0]), "--heldout-steps", str(steps[1]),
           "--seeds", *map(str, seeds), "--env-kwargs", json.dumps({"camera": camera, "image_size": size}),
           "--out", str(folder(camera, size, knob)), *KNOBS.get(knob, [])]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, env=env)


def footprint(camera: str, size: int) -> dict[str, float]:
    from semi_gym.probe import view_footprint

    return view_footprint(ENV, {"camera": camera, "image_size": size})


def load(path: Path) -> tuple[list[dict], list[dict]]:
    rows, runs = [], []
    for part in sorted((path / "parts").glob("*.json")):
        saved = json.loads(part.read_text())
        rows += saved["rows"]
        runs.append(saved["run"])
    return rows, runs


def score(path: Path) -> float:
    """The ranking score of a view: mean AUC of SEMI(P) r^p and SEMI(PA) total on object moved / after touch."""
    rows, _ = load(path)
    vals = [r["auc"] for r in rows if r["comparison"] in ("object moved", "after touch")
            and ((r["reward"] == "semi-p" and r["component"] == "perceptual")
                 or (r["reward"] == "semi-pa" and r["component"] == "total"))]
    return float(np.mean(vals)) if vals else float("nan")


def _fmt(values: list[float]) -> str:
    if not values:
        return "-"
    return f"{np.mean(values):.2f}" + (f" ± {np.std(values):.2f}" if len(values) > 1 else "")


def summarise() -> str:
    lines = ["# Fetch view study (`python benchmarks/view_study.py`)", "",
             f"`{ENV}`, `semi-probe --scripted 0.3 --train-steps 10000 --heldout-steps 2000`; AUC of each reward on the "
             "held-out steps (0.5: no signal), mean ± std over the seeds done.", "",
             "| view | px | block pixels | block occluded | goal occluded | gripper box | seeds |",
             "|---|---:|---:|---:|---:|---|---:|"]
    views = sorted(p for p in OUT.glob("*_*") if p.is_dir())
    feet = json.loads((OUT / "footprints.json").read_text()) if (OUT / "footprints.json").exists() else {}
    for name, f in sorted(feet.items()):
        cam, size = name.rsplit("_", 1)
        _, runs = load(OUT / name)
        seeds = sorted({r["seed"] for r in runs})
        box = "on" if cam in TABLE_CAMERAS else "off"
        lines.append(f"| `{cam}` | {size} | {f['object_pixels']:.1f} | {f['object_occluded']:.0%} | "
                     f"{f['goal_occluded']:.0%} | {box} | {len(seeds) if runs else 'not probed'} |")
    lines += ["", "| view | px | reward | component | " + " | ".join(FLAGS) + " | alignment (chance) | train ms/step | env ms/step |",
              "|---|---:|---|---|" + "---:|" * (len(FLAGS) + 3)]
    for path in views:
        rows, runs = load(path)
        if not rows:
            continue
        knob = next((k for k in KNOBS if path.name.endswith(f"_{k}")), "")
        cam, size = path.name.removesuffix(f"_{knob}" if knob else "").rsplit("_", 1)
        size = f"{size} {knob}" if knob else size
        for spec in dict.fromkeys(r["reward"] for r in rows):
            mine = [r for r in rows if r["reward"] == spec]
            mr = [r for r in runs if r["reward"] == spec]
            align = "-"
            if mr and "alignment_accuracy" in mr[0]:
                align = f"{_fmt([r['alignment_accuracy'] for r in mr])} ({mr[0]['alignment_chance']:.4f})"
            for comp in dict.fromkeys(r["component"] for r in mine):
                cells = [_fmt([r["auc"] for r in mine if r["component"] == comp and r["comparison"] == f]) for f in FLAGS]
                lines.append(f"| `{cam}` | {size} | {spec} | {comp} | " + " | ".join(cells)
                             + f" | {align} | {_fmt([r['train_ms_per_step'] for r in mr])} | {_fmt([r['env_ms_per_step'] for r in mr])} |")
    text = "\n".join(lines) + "\n"
    (OUT / "summary.md").write_text(text)
    return text


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stage", type=int, choices=(1, 2, 3, 4), default=None)
    p.add_argument("--knobs", nargs="*", default=list(KNOBS), help="stage 4: which of KNOBS")
    p.add_argument("--knob-seeds", nargs="*", type=int, default=[0], help="stage 4: the seeds of each knob")
    p.add_argument("--summary-only", action="store_true")
    args = p.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    feet_path = OUT / "footprints.json"
    feet = json.loads(feet_path.read_text()) if feet_path.exists() else {}
    if not args.summary_only:
        stages = [args.stage] if args.stage else [1, 2, 3, 4]
        for stage in stages:
            if stage == 1:
                for cam in SEEING + BLIND:
                    feet.setdefault(f"{cam}_64", footprint(cam, 64))
                    feet_path.write_text(json.dumps(feet, indent=1))
                for cam in SEEING:
                    probe(cam, 64, [0])
            ranked = sorted(SEEING, key=lambda c: -score(folder(c, 64)))
            if stage == 2:
                for cam in ranked[:2]:
                    probe(cam, 64, [0, 1, 2])
            if stage == 3:
                for size in (84, 96):
                    feet.setdefault(f"{ranked[0]}_{size}", footprint(ranked[0], size))
                    feet_path.write_text(json.dumps(feet, indent=1))
                    probe(ranked[0], size, [0])
            if stage == 4:
                for knob in args.knobs:
                    probe(ranked[0], 64, args.knob_seeds, knob=knob, rewards="semi-p,semi-pa")
    print(summarise())


if __name__ == "__main__":
    main()
