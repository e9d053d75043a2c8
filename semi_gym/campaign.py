"""``semi-explore campaign FILE``: run a grid of ``semi-explore`` runs, resumably, and tabulate it.

A campaign file (TOML) lists groups of runs, each a grid of env ids x rewards x seeds with the
``semi-explore`` options (:class:`~semi_gym.run_config.ExploreConfig` fields) they share::

    name = "table1-fetchpush"
    seeds = [0, 1, 2]

    [defaults]                     # every run
    steps = 16384
    checkpoint_every = 4

    [[group]]
    name = "intrinsic"
    envs = ["SEMI/FetchPush-RGBD-v0"]
    rewards = ["random", "none", "icm", "disagreement", "rnd", "semi-p", "semi-pa"]

    [[group]]
    name = "extrinsic"
    envs = ["SEMI/FetchPush-RGBD-v0"]
    rewards = ["none", "semi-pa"]
    extrinsic_coef = 1.0           # a group's own options override the defaults
    metric = "extrinsic_return"    # the report's column (default: interaction rate on Fetch)

Every run writes its own folder ``<out>/<group>/<env>/<reward>/s<seed>/`` (``progress.csv``,
``curve.png``, ``config.json``, ``result.json`` once finished, ``checkpoint/`` while running). A
rerun skips finished runs and resumes an interrupted one from its last checkpoint, exactly
(:mod:`semi_gym.checkpoint`). Runs go in seed-major order (every method's seed 0 first), so a
campaign stopped early still compares all methods. ``--jobs N`` runs N at once, each in its own
process with one torch/BLAS thread, and prints one line per run per iteration, prefixed by the run.

The report (``report.md``, ``summary.csv``, ``runs.csv`` with every run's progress rows, and a PNG
per group and env with the mean over seeds and a +-1 std band; runs of 32 iterations or more as a trailing
mean over 8 iterations, weighted by episodes) is written after the runs, or alone
with ``--report-only``. Its figures, per group, env and reward, over the finished seeds:

* **final**: the exploration metric (interaction rate for Fetch, extrinsic return for games)
  averaged over the last quarter of the iterations;
* **convergence iteration**: the number of PPO updates before the metric, smoothed over 3
  iterations, first covers 90 % of the way from its first value to its final value (0 when the
  final value is not above the first, e.g. a random policy; the last iteration when the smoothed
  metric never gets there);
* the SEMI alignment accuracy of the last iteration, and SEMI's raw perceptual reward r^p per step
  averaged over training, where the reward has them; with the games' incongruity knob on, also the
  mean r^p on the steps whose sound was swapped against the other steps with a sound event.


Why it is long: a campaign is one command with one state on disk (the grid, the runs' folders,
their locks and results, the report), read and written by the same few functions; the runs
themselves are :func:`semi_gym.explore.run_explore`'s."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
import tomllib
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semi_gym.campaign_runs import (
    Campaign,
    CampaignInterrupted,
    Run,
    child_env,
    claim,
    finished,
    run_status,
    slug,
)
from semi_gym.explore import run_explore
from semi_gym.outputs import replaced, write_csv, write_text
from semi_gym.ray_cluster import ray_address
from semi_gym.run_config import ExploreConfig, Interrupted

__all__ = ["execute", "load_campaign", "main", "report", "summarize_run"]

#: ``--quick``: one seed, two short iterations on two envs and a reward that trains at once.
QUICK = {"steps": 128, "n_envs": 2, "n_steps": 32, "batch_size": 64, "n_epochs": 2, "checkpoint_every": 1}
QUICK_REWARD_KWARGS = {"batch_size": 32, "buffer_size": 256, "learning_starts": 32, "train_freq": 32}
_GROUP_KEYS = {"name", "envs", "rewards", "seeds", "metric"}
_CONFIG_FIELDS = {f.name for f in dataclasses.fields(ExploreConfig)} - {"env", "reward", "seed", "out", "resume"}


def _check_options(options: Mapping[str, Any], where: str) -> None:
    import difflib

    unknown = [k for k in options if k not in _CONFIG_FIELDS]
    if unknown:
        hints = [f"{k!r}" + (f" (did you mean {c[0]!r}?)" if (c := difflib.get_close_matches(k, _CONFIG_FIELDS, 1)) else "")
                 for k in unknown]
        raise ValueError(f"{where}: unknown option {', '.join(hints)}. Fix: use semi-explore's options "
                         f"(ExploreConfig fields): {sorted(_CONFIG_FIELDS)}.")


def load_campaign(path: str | os.PathLike, out: str | os.PathLike | None = None, quick: bool = False) -> Campaign:
    """Parse a campaign file into its runs (folders under ``out``, default ``runs/campaigns/<name>``).

    Raises:
        ValueError: for a file that is not valid TOML, a group without envs or rewards, an option
            ``semi-explore`` does not have, or a run configuration ``semi-explore`` would refuse.
    """
    path = Path(path)
    if not path.is_file():
        shipped = sorted(p.name for p in (Path(__file__).resolve().parents[1] / "benchmarks" / "campaigns").glob("*.toml"))
        raise ValueError(f"no campaign file {str(path)!r}. Fix: pass a TOML file"
                         + (f", e.g. benchmarks/campaigns/{shipped[0]} (shipped: {shipped})" if shipped else "") + ".")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path} is not valid TOML: {exc}") from exc
    name = str(data.get("name") or path.stem)
    root = Path(out) if out is not None else Path("runs") / "campaigns" / (name + ("-quick" if quick else ""))
    defaults = dict(data.get("defaults", {}))
    _check_options(defaults, f"{path} [defaults]")
    seeds = list(data.get("seeds", [0]))
    groups = data.get("group", [])
    if not groups:
        raise ValueError(f"{path} has no [[group]] table. Fix: add one with name, envs and rewards.")
    runs: list[Run] = []
    for g in groups:
        gname = str(g.get("name", ""))
        if not gname or not g.get("envs") or not g.get("rewards"):
            raise ValueError(f"{path}: every [[group]] needs a name, envs and rewards; got {sorted(g)}.")
        options = {k: v for k, v in g.items() if k not in _GROUP_KEYS}
        _check_options(options, f"{path} group {gname!r}")
        group_seeds = list(g.get("seeds", seeds))
        for seed in group_seeds[:1] if quick else group_seeds:
            for env in g["envs"]:
                for reward in g["rewards"]:
                    settings = {**defaults, **options}
                    if quick:
                        settings.update(QUICK)
                        settings["reward_kwargs"] = {**settings.get("reward_kwargs", {}), **QUICK_REWARD_KWARGS}
                    config = ExploreConfig(env=env, reward=reward, seed=int(seed), progress=False, resume=True,
                                           **settings)
                    run = Run(gname, env, reward, int(seed), config, g.get("metric"))
                    config.out = str(root / run.run_id)
                    config.validate()
                    runs.append(run)
    runs.sort(key=lambda r: r.seed)  # seed-major: every method's first seed first (stable within a seed)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{path} lists the same run twice: {sorted({i for i in ids if ids.count(i) > 1})}.")
    return Campaign(name=name, path=path, root=root, runs=runs, description=str(data.get("description", "")))


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": platform.python_version(), "platform": platform.platform(), "cpus": str(os.cpu_count())}
    for pkg in ("torch", "gymnasium", "stable_baselines3", "mujoco", "gymnasium_robotics", "numpy", "semi-gym"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    try:
        out["git"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                    check=False, cwd=Path(__file__).parent).stdout.strip()
    except OSError:
        pass
    return out


def run_one(config: ExploreConfig) -> dict[str, Any]:
    """Run (or resume) one configuration and write its ``result.json``; returns the result."""
    t0 = time.perf_counter()
    result = run_explore(config)
    out = Path(config.out or "")
    summary = summarize_run(result.rows, result.metric)
    payload = {"config": dataclasses.asdict(config), "metric": result.metric, "summary": summary,
               "wall_s_this_process": round(time.perf_counter() - t0, 1),
               "time_s": result.rows[-1]["time_s"] if result.rows else 0.0, "versions": _versions()}
    write_text(out / "result.json", json.dumps(payload, indent=2, default=float) + "\n")
    shutil.rmtree(out / "checkpoint", ignore_errors=True)  # finished: the checkpoint has done its job
    return payload


def execute(campaign: Campaign, jobs: int = 1, echo: Any = print) -> list[str]:
    """Run every unfinished run of ``campaign``, ``jobs`` at a time; returns the ids of failed runs.

    Each run is a child process (``python -m semi_gym.campaign --run CONFIG``) with one thread, in
    a session of its own; its lines are echoed with the run id in front, its errors go to
    ``<run>/error.log``. On SIGINT or SIGTERM no new run starts, each running child is sent SIGINT
    (it finishes its iteration and writes a checkpoint), the locks are released, and
    :class:`CampaignInterrupted` is raised.
    """
    todo = [r for r in campaign.runs if not finished(r)]
    echo(f"campaign {campaign.name}: {len(campaign.runs)} runs, {len(campaign.runs) - len(todo)} finished, "
         f"{len(todo)} to run, {jobs} at a time")
    failed: list[str] = []
    lock = threading.Lock()
    pending = list(todo)
    live: dict[str, subprocess.Popen] = {}
    stopping = threading.Event()

    workers = max(1, jobs)
    remaining = [workers]
    all_done = threading.Event()

    def worker() -> None:
        try:
            while True:
                with lock:
                    if not pending or stopping.is_set():
                        return
                    run = pending.pop(0)
                if not _run_child(run, echo, lock, live, stopping):
                    with lock:
                        failed.append(run.run_id)
        finally:
            with lock:
                remaining[0] -= 1
                if remaining[0] == 0:
                    all_done.set()

    def wait() -> None:  # not Thread.join: a KeyboardInterrupt inside join can mark a live thread finished
        while not all_done.wait(0.5):
            pass

    received = [signal.SIGINT]  # which signal stopped the campaign (SIGTERM arrives as KeyboardInterrupt too)

    def on_term(signum: int, frame: Any) -> None:
        received[0] = signal.SIGTERM
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term) if threading.current_thread() is threading.main_thread() else None
    threads = [threading.Thread(target=worker, daemon=True) for _ in range(workers)]
    signum = 0
    try:
        for t in threads:
            t.start()
        wait()
    except KeyboardInterrupt:
        signum = received[0]
        stopping.set()
        with lock:
            running = dict(live)
        echo(f"campaign {campaign.name}: stopping: {len(running)} running run(s) write a checkpoint at the end of "
             "their iteration")
        for proc in running.values():
            proc.send_signal(signal.SIGINT)
        try:
            wait()
        except KeyboardInterrupt:  # a second signal: the runs stop at once, keeping their last checkpoint
            for proc in running.values():
                proc.send_signal(signal.SIGINT)
            wait()
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if signum:
        raise CampaignInterrupted(int(signum), sorted(running))
    return failed


def _run_child(run: Run, echo: Any, lock: threading.Lock, live: dict[str, subprocess.Popen],
               stopping: threading.Event) -> bool:
    out = Path(run.config.out or "")
    out.mkdir(parents=True, exist_ok=True)
    if not claim(out):
        with lock:
            echo(f"[{run.run_id}] skipped: another campaign process is running it ({out / 'run.lock'})")
        return True
    try:
        return _run_claimed(run, out, echo, lock, live, stopping)
    finally:
        (out / "run.lock").unlink(missing_ok=True)


def _run_claimed(run: Run, out: Path, echo: Any, lock: threading.Lock, live: dict[str, subprocess.Popen],
                 stopping: threading.Event) -> bool:
    spec = out / "run.json"
    write_text(spec, json.dumps(dataclasses.asdict(run.config), indent=2) + "\n")
    env = child_env()
    t0 = time.perf_counter()
    with (out / "error.log").open("w") as err:
        # a session of its own: a Ctrl-C reaches the campaign, which asks each run to checkpoint once
        proc = subprocess.Popen([sys.executable, "-m", "semi_gym.campaign", "--run", str(spec)], env=env,
                                stdout=subprocess.PIPE, stderr=err, text=True, bufsize=1, start_new_session=True)
        with lock:
            live[run.run_id] = proc
        if stopping.is_set():  # the stop came while this child started
            proc.send_signal(signal.SIGINT)
        assert proc.stdout is not None
        for line in proc.stdout:
            with lock:
                echo(f"[{run.run_id}] {line.rstrip()}")
        code = proc.wait()
    with lock:
        live.pop(run.run_id, None)
        if code in (130, 143):
            echo(f"[{run.run_id}] interrupted: checkpoint written; rerun resumes it")
            (out / "error.log").unlink(missing_ok=True)
            return True
        if code == 0:
            echo(f"[{run.run_id}] finished in {time.perf_counter() - t0:.0f} s")
            (out / "error.log").unlink(missing_ok=True)
        else:
            tail = (out / "error.log").read_text().strip().splitlines()[-3:]
            echo(f"[{run.run_id}] FAILED (exit {code}); rerun resumes it. {' | '.join(tail)} (see {out / 'error.log'})")
    return code == 0


# -- the report ------------------------------------------------------------------------------


def _finite(values: Iterable[float]) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def summarize_run(rows: Sequence[Mapping[str, float]], metric: str) -> dict[str, float]:
    """``final`` (mean of the last quarter), ``convergence_iteration`` and the last alignment accuracy.

    The metric's entries are ``nan`` when no episode ended in the run (the metric is then
    undefined); the reward's entries (alignment, r^p) are reported all the same.
    """
    series = [float(r.get(metric, math.nan)) for r in rows]
    finite = _finite(series)
    n = len(series)
    out = {"final": math.nan, "convergence_iteration": math.nan, "iterations": float(n), "mean": math.nan}
    if finite:
        tail = _finite(series[n - max(1, n // 4):]) or finite[-1:]
        final = float(np.mean(tail))
        # trailing 3-iteration mean of the finite values, aligned to the iteration index
        smoothed = [float(np.mean(w)) if (w := _finite(series[max(0, i - 2): i + 1])) else math.nan for i in range(n)]
        start = next(v for v in smoothed if math.isfinite(v))
        conv = 0
        if final > start:
            target = start + 0.9 * (final - start)
            conv = next((i for i, v in enumerate(smoothed) if math.isfinite(v) and v >= target), n - 1)
        out.update(final=final, convergence_iteration=float(conv), mean=float(np.mean(finite)))
    perceptual = [k for k in rows[-1] if k.startswith("reward/") and k.endswith("perceptual")] if rows else []
    if perceptual:  # SEMI's raw r^p per step, before normalisation: where the incongruity knob shows
        out["perceptual"] = float(np.mean(_finite(r.get(perceptual[0], math.nan) for r in rows) or [math.nan]))
    for key in ("perceptual_incongruent", "perceptual_congruent_event"):
        values = _finite(r.get(key, math.nan) for r in rows)
        if values:
            out[key] = float(np.mean(values))
    acc = [k for k in rows[-1] if k.endswith("alignment_accuracy")] if rows else []
    if acc:
        out["alignment_accuracy"] = float(rows[-1][acc[0]])
        chance = [k for k in rows[-1] if k.endswith("alignment_chance")]
        if chance:
            out["alignment_chance"] = float(rows[-1][chance[0]])
    return out


def _duration(seconds: float) -> str:
    """``"42 s"`` under a minute, else ``"3.5 min"``."""
    return f"{seconds:.0f} s" if seconds < 60 else f"{seconds / 60:.1f} min"


def _read_rows(path: Path) -> list[dict[str, float]]:
    with path.open() as fh:
        return [{k: (float(v) if v not in ("", None) else math.nan) for k, v in row.items()} for row in csv.DictReader(fh)]


def _mean_std(values: Sequence[float]) -> str:
    values = _finite(values)
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.3g}"
    return f"{np.mean(values):.3g} ± {np.std(values, ddof=1):.2g}"


def report(campaign: Campaign, echo: Any = print) -> dict[str, Path]:
    """Write ``report.md``, ``summary.csv``, ``runs.csv`` and one PNG per group and env; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = campaign.root
    root.mkdir(parents=True, exist_ok=True)
    done: dict[tuple[str, str, str], list[tuple[int, list[dict[str, float]], dict[str, Any]]]] = {}
    all_rows: list[dict[str, Any]] = []
    for run in campaign.runs:
        out = Path(run.config.out or "")
        if not finished(run):
            continue
        result = json.loads((out / "result.json").read_text())
        rows = _read_rows(out / "progress.csv")
        done.setdefault((run.group, run.env, run.reward), []).append((run.seed, rows, result))
        all_rows += [{"group": run.group, "env": run.env, "reward": run.reward, "seed": run.seed, **r} for r in rows]
    files = {"report": root / "report.md", "summary": root / "summary.csv", "runs": root / "runs.csv"}
    write_csv(files["runs"], all_rows)

    summary_rows: list[dict[str, Any]] = []
    all_stats: dict[str, Any] = {}
    lines = [f"# Campaign `{campaign.name}`", "", campaign.description, "",
             f"Command: `semi-explore campaign {campaign.path}`; {sum(len(v) for v in done.values())} of "
             f"{len(campaign.runs)} runs finished. `-`: undefined (no episode ended, or the reward has no such "
             "part).", ""]
    groups: dict[tuple[str, str], list[str]] = {}
    metrics = {(run.group, run.env): run.metric for run in campaign.runs}
    for run in campaign.runs:
        rewards = groups.setdefault((run.group, run.env), [])
        if run.reward not in rewards:
            rewards.append(run.reward)
    for (group, env), rewards in groups.items():
        metric = metrics[(group, env)] or next(
            (res["metric"] for rw in rewards for _, _, res in done.get((group, env, rw), [])), "metric")
        lines += [f"## {group}: `{env}`", "",
                  f"| reward | seeds | {metric} (final) | convergence iteration | mean over training | alignment accuracy | SEMI r^p (raw, mean) | wall time per run |",
                  "|---|---|---|---|---|---|---|---|"]
        fig, ax = plt.subplots(figsize=(9, 4.5))
        window = smoothing_window([rows for rw in rewards for _, rows, _ in done.get((group, env, rw), [])])
        for index, reward in enumerate(rewards):
            runs = done.get((group, env, reward), [])
            sums = [summarize_run(rows, metric) for _, rows, _ in runs]  # from the rows: today's definitions
            acc = [s.get("alignment_accuracy", math.nan) for s in sums]
            chance = _finite(s.get("alignment_chance", math.nan) for s in sums)
            acc_text = _mean_std(acc) + (f" (chance {np.mean(chance):.2g})" if chance else "")
            swapped = [s.get("perceptual_incongruent", math.nan) for s in sums]
            if _finite(swapped):  # the incongruity knob: r^p on swapped-sound steps vs other sound events
                acc_text += (f"; r^p swapped {_mean_std(swapped)} vs matched "
                             f"{_mean_std([s.get('perceptual_congruent_event', math.nan) for s in sums])}")
            wall = _finite(res.get("time_s", math.nan) for _, _, res in runs)
            lines.append(f"| {reward} | {len(runs)} | {_mean_std([s['final'] for s in sums])} | "
                         f"{_mean_std([s['convergence_iteration'] for s in sums])} | "
                         f"{_mean_std([s.get('mean', math.nan) for s in sums])} | {acc_text if _finite(acc) else '-'} | "
                         f"{_mean_std([s.get('perceptual', math.nan) for s in sums])} | "
                         f"{_duration(float(np.mean(wall))) if wall else '-'} |")
            summary_rows.append({"group": group, "env": env, "reward": reward, "metric": metric, "seeds": len(runs),
                                 **{f"{k}_mean": float(np.mean(_finite(s.get(k, math.nan) for s in sums)))
                                    if _finite(s.get(k, math.nan) for s in sums) else math.nan
                                    for k in ("final", "convergence_iteration", "mean", "alignment_accuracy", "perceptual")},
                                 "final_std": float(np.std(_finite(s["final"] for s in sums), ddof=1))
                                 if len(_finite(s["final"] for s in sums)) > 1 else math.nan})
            if runs:
                _plot_band(ax, runs, metric, reward, index, window)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(metric.replace("_", " "))
        smoothing = f", trailing mean over {window} iterations" if window > 1 else ""
        ax.set_title(f"{env} ({group}): mean over seeds{smoothing}, band ±1 std", fontsize="medium")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
        if not any(np.isfinite(line.get_ydata()).any() for line in ax.lines):
            # no episode ended in any run (a short one): say so instead of an empty frame around 0
            ax.set_ylim(0, 1)
            steps = [x for line in ax.lines for x in line.get_xdata()]
            ax.set_xlim(0, max(steps, default=1))
            ax.text(0.5, 0.5, f"no {metric.replace('_', ' ')}: no episode ended in these runs",
                    transform=ax.transAxes, ha="center", va="center")
        png = root / f"curves_{slug(group)}_{slug(env)}.png"
        fig.tight_layout()
        with replaced(png) as tmp:
            fig.savefig(tmp, dpi=100)
        plt.close(fig)
        files[f"png:{group}:{env}"] = png
        lines += ["", f"![{group} {env}]({png.name})", ""]
        profile = root / f"profile_{slug(group)}_{slug(env)}.png"
        lines += _stats_section(group, env, {rw: done.get((group, env, rw), []) for rw in rewards}, metric, all_stats,
                                profile)
        if profile.exists():
            files[f"profile:{group}:{env}"] = profile
    if all_stats:
        files["stats"] = root / "stats.json"
        write_text(files["stats"], json.dumps(all_stats, indent=2, default=float) + "\n")
    versions = next((res["versions"] for v in done.values() for _, _, res in v), _versions())
    lines += ["Versions and machine: " + ", ".join(f"{k} {v}" for k, v in versions.items()), ""]
    write_text(files["report"], "\n".join(lines))
    write_csv(files["summary"], summary_rows)
    echo(f"campaign {campaign.name}: wrote {', '.join(str(p) for p in files.values())}")
    return files


def _stats_section(group: str, env: str, runs: Mapping[str, list[tuple[int, list[dict[str, float]], Any]]], metric: str,
                   all_stats: dict[str, Any], profile_png: Path) -> list[str]:
    """The group's statistics (:mod:`semi_gym.campaign_stats`) as report lines, kept in ``all_stats``, and
    its rows' performance profiles plotted to ``profile_png``."""
    def series(rows: list[dict[str, float]]) -> dict[str, np.ndarray | None]:
        # a score is weighted by its episodes, with its interval over them, where the rows give each
        # iteration's spread (``<metric>_sd``); older rows without it keep their iterations' plain mean
        spread = metric != "interaction_rate" and all(f"{metric}_sd" in r for r in rows)
        weighted = metric == "interaction_rate" or spread
        return {"rate": np.array([r.get(metric, math.nan) for r in rows], float),
                "episodes": np.array([r.get("episodes", math.nan) for r in rows], float) if weighted else None,
                "sd": np.array([r.get(f"{metric}_sd", math.nan) for r in rows], float) if spread else None}

    finished_runs = {rw: [series(rows) for _, rows, _ in seeds] for rw, seeds in runs.items() if seeds}
    if len(finished_runs) < 2:
        return []
    reference = "semi-pa" if "semi-pa" in finished_runs else next(iter(finished_runs))
    try:
        import rliable.library  # noqa: F401
    except Exception as exc:  # not installed, or its arch dependency broken by another pandas
        return [f"The statistics (IQM, CIs, tests) need rliable, which could not be imported ({type(exc).__name__}: "
                f"{exc}). Fix: pip install 'semi-gym[stats]'.", ""]
    from semi_gym.campaign_stats import campaign_stats, stats_lines

    stats = campaign_stats(finished_runs, reference=reference)
    all_stats[f"{group}/{env}"] = stats
    _plot_profiles(stats["profiles"], list(runs), metric, f"{env} ({group})", profile_png)
    return [f"### Statistics: {group}, `{env}`", "", *stats_lines(stats, metric),
            f"Performance profiles (rliable): the share of a row's seeds whose {metric} is above tau, with its 95 % "
            "bootstrap CI.", "", f"![{group} {env}: performance profiles]({profile_png.name})", ""]


def _plot_profiles(profiles: Mapping[str, Any], order: Sequence[str], metric: str, title: str, png: Path) -> None:
    """Each row's performance profile, over all iterations and over the last quarter, coloured as in the curves."""
    import matplotlib.pyplot as plt  # the report set the Agg backend

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, (part, label) in zip(axes, (("all", "over all iterations"), ("last_quarter", "over the last quarter")), strict=True):
        prof = profiles[part]
        for name, row in prof["rows"].items():
            index = order.index(name)
            style = {"color": f"C{index % 10}", "linestyle": "-" if index < 10 else "--"}
            ax.step(prof["tau"], row["fraction"], where="post", label=name, linewidth=1.2, **style)
            ax.fill_between(prof["tau"], row["ci"][0], row["ci"][1], step="post", color=style["color"], alpha=0.1,
                            linewidth=0)
        ax.set_xlabel(f"{metric.replace('_', ' ')} {label} (tau)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("share of seeds above tau")
    axes[0].set_ylim(-0.02, 1.02)
    if axes[1].lines:
        axes[1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.suptitle(f"{title}: performance profiles, band 95 % bootstrap CI", fontsize="medium")
    fig.tight_layout()
    with replaced(png) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


#: runs of at least ``_SMOOTH_FROM`` iterations are plotted as a trailing mean over at least ``_SMOOTH``
#: iterations, and over enough of them to hold ``_SMOOTH_EPISODES`` episodes on average: one iteration's
#: value rests on its few finished episodes (12 a Fetch iteration, about 1 an Atari one), too noisy to read
_SMOOTH, _SMOOTH_FROM, _SMOOTH_EPISODES = 8, 32, 24


def smoothing_window(runs: Sequence[Sequence[Mapping[str, float]]]) -> int:
    """Iterations in the curves' trailing mean for these runs' progress rows (1: no smoothing).

    At least 8 for runs of 32 iterations or more, and enough to hold 24 finished episodes at the
    runs' mean episodes per iteration, but never more than a quarter of the shortest run.

    Example:
        >>> smoothing_window([[{"episodes": 12.0}] * 128]), smoothing_window([[{"episodes": 0.9}] * 196])
        (8, 27)
        >>> smoothing_window([[{"episodes": 12.0}] * 16])
        1
    """
    n = min((len(rows) for rows in runs), default=0)
    if n < _SMOOTH_FROM:
        return 1
    counts = [r.get("episodes", math.nan) for rows in runs for r in rows]
    per_iteration = float(np.nanmean(counts)) if _finite(counts) else math.nan
    wanted = math.ceil(_SMOOTH_EPISODES / per_iteration) if per_iteration > 0 else _SMOOTH
    return int(min(max(_SMOOTH, wanted), n // 4))


def smoothed(values: np.ndarray, weights: np.ndarray, window: int) -> np.ndarray:
    """Trailing weighted mean of ``values`` over ``window`` entries (weights: episodes per iteration).

    An entry with no weight (no episode ended) counts for nothing; a window with none at all is nan.

    Example:
        >>> smoothed(np.array([1.0, np.nan, 3.0, 5.0]), np.array([1.0, 0.0, 1.0, 2.0]), 2)
        array([1.        , 1.        , 3.        , 4.33333333])
    """
    w = np.where(np.isfinite(values), np.nan_to_num(weights, nan=0.0), 0.0)
    sums = np.cumsum(np.concatenate([[0.0], np.where(w > 0, values, 0.0) * w]))
    counts = np.cumsum(np.concatenate([[0.0], w]))
    lo = np.maximum(np.arange(len(values)) + 1 - window, 0)
    hi = np.arange(len(values)) + 1
    total = counts[hi] - counts[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (sums[hi] - sums[lo]) / total, np.nan)


def _plot_band(ax: Any, runs: Sequence[tuple[int, list[dict[str, float]], Any]], metric: str, label: str,
               index: int, window: int) -> None:
    """Plot the mean over seeds of a trailing mean over ``window`` iterations, with a +-1 std band."""
    n = min(len(rows) for _, rows, _ in runs)
    steps = np.array([runs[0][1][i]["timesteps"] for i in range(n)])
    values = np.array([smoothed(np.array([rows[i].get(metric, math.nan) for i in range(n)], float),
                                np.array([rows[i].get("episodes", 1.0) for i in range(n)], float), window)
                       for _, rows, _ in runs])
    with warnings.catch_warnings():  # an iteration in which no episode ended in any seed is nan
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(values, axis=0)
        std = np.nanstd(values, axis=0)
    marker = {"marker": "o", "markersize": 2} if window == 1 else {"linewidth": 1.2}
    # ten colours, then the same ten dashed: a row past the tenth keeps a look of its own
    (line,) = ax.plot(steps, mean, label=f"{label} ({len(runs)})", color=f"C{index % 10}",
                      linestyle="-" if index < 10 else "--", **marker)
    if len(runs) > 1:
        ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.15, linewidth=0)


# -- CLI -------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The ``semi-explore campaign`` argument parser."""
    p = argparse.ArgumentParser(prog="semi-explore campaign",
                                description="Run a campaign file's grid of semi-explore runs (resumably) and "
                                "write its tables and curves.")
    p.add_argument("file", help="campaign file (TOML), e.g. benchmarks/campaigns/table1-fetchpush.toml")
    p.add_argument("--out", default=None, help="campaign folder (default runs/campaigns/<name>[-quick])")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="runs at once, one process and one thread each")
    p.add_argument("--ray-address", default=None,
                   help="run each run as a task on this Ray cluster ('auto' or HOST:PORT, as `ray start --head` "
                   "prints; default: $RAY_ADDRESS, else local processes); the cluster's free CPUs replace --jobs")
    p.add_argument("--quick", action="store_true", help="one seed, two short iterations per run (for tests)")
    p.add_argument("--only", action="append", default=[],
                   help="run only runs whose id contains this text (repeatable; all must match)")
    p.add_argument("--report-only", action="store_true", help="only write the report from the finished runs")
    p.add_argument("--list", action="store_true", help="list the runs and whether they are finished, then exit")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``semi-explore campaign``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--run"]:  # a child process: one run
        config = ExploreConfig(**json.loads(Path(argv[1]).read_text()))
        try:
            run_one(config)
        except Interrupted as stop:
            print(f"semi-explore: {stop}", file=sys.stderr)
            return 128 + stop.signum
        except KeyboardInterrupt:  # a run without checkpoints (the random policy): a rerun starts it afresh
            print("semi-explore: interrupted before a checkpoint; a rerun starts this run afresh", file=sys.stderr)
            return 130
        return 0
    args = build_parser().parse_args(argv)
    try:
        campaign = load_campaign(args.file, args.out, quick=args.quick)
    except (ValueError, OSError) as exc:
        print(f"semi-explore campaign: error: {exc}", file=sys.stderr)
        return 2
    if args.only:
        campaign.runs = [r for r in campaign.runs if all(o in r.run_id for o in args.only)]
        if not campaign.runs:
            print(f"semi-explore campaign: error: no run id contains {args.only}", file=sys.stderr)
            return 2
    if args.list:
        for run in campaign.runs:
            print(f"{run_status(run)}  {run.run_id}")
        return 0
    try:
        address = ray_address(args.ray_address)
        if args.report_only:
            failed = []
        elif address:
            from semi_gym.campaign_ray import execute_on_ray

            failed = execute_on_ray(campaign, address)
        else:
            failed = execute(campaign, jobs=args.jobs)
    except (ValueError, ImportError) as exc:
        print(f"semi-explore campaign: error: {exc}", file=sys.stderr)
        return 2
    except CampaignInterrupted as stop:
        print(f"semi-explore campaign: interrupted: {stop}", file=sys.stderr)
        return 128 + stop.signum
    report(campaign)
    if failed:
        print(f"semi-explore campaign: {len(failed)} run(s) failed: {failed}; rerun to resume them.", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
