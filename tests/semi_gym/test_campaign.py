"""``semi-explore campaign``: parsing, the quick campaign end to end, kill-and-resume equality, the report's figures."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from _run_files import run_policy, run_rows
from hypothesis import given, settings
from hypothesis import strategies as st

from semi_gym.campaign import QUICK, load_campaign, main, smoothed, smoothing_window, summarize_run
from semi_gym.explore import ExploreConfig, run_explore

REPO = Path(__file__).resolve().parents[2]
SMALL_REWARD = {"batch_size": 32, "buffer_size": 256, "learning_starts": 32, "train_freq": 32}


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


CAMPAIGN = """
name = "tiny"
seeds = [0, 1]
[defaults]
steps = 4096
[[group]]
name = "intrinsic"
envs = ["SEMI/Paddle-AV-v0"]
rewards = ["random", "semi-pa"]
[[group]]
name = "extrinsic"
envs = ["SEMI/Paddle-AV-v0"]
rewards = ["none"]
extrinsic_coef = 1.0
metric = "extrinsic_return"
"""


def test_load_campaign_expands_the_grid_seed_major_with_group_options(tmp_path: Path) -> None:
    campaign = load_campaign(_write(tmp_path, CAMPAIGN), tmp_path / "out")
    assert [r.run_id for r in campaign.runs] == [
        "intrinsic/SEMI-Paddle-AV-v0/random/s0", "intrinsic/SEMI-Paddle-AV-v0/semi-pa/s0",
        "extrinsic/SEMI-Paddle-AV-v0/none/s0", "intrinsic/SEMI-Paddle-AV-v0/random/s1",
        "intrinsic/SEMI-Paddle-AV-v0/semi-pa/s1", "extrinsic/SEMI-Paddle-AV-v0/none/s1"]
    by_id = {r.run_id: r.config for r in campaign.runs}
    assert by_id["extrinsic/SEMI-Paddle-AV-v0/none/s1"].extrinsic_coef == 1.0
    assert {r.metric for r in campaign.runs} == {None, "extrinsic_return"}
    assert by_id["intrinsic/SEMI-Paddle-AV-v0/semi-pa/s1"].extrinsic_coef == 0.0
    assert by_id["intrinsic/SEMI-Paddle-AV-v0/semi-pa/s1"].steps == 4096
    assert Path(by_id["intrinsic/SEMI-Paddle-AV-v0/semi-pa/s1"].out) == tmp_path / "out/intrinsic/SEMI-Paddle-AV-v0/semi-pa/s1"
    quick = load_campaign(_write(tmp_path, CAMPAIGN), tmp_path / "q", quick=True)
    assert len(quick.runs) == 3 and all(r.seed == 0 and r.config.steps == QUICK["steps"] for r in quick.runs)


@pytest.mark.parametrize(("text", "match"), [
    ("name = 'x'\n[defaults]\nstepz = 3\n[[group]]\nname='g'\nenvs=['a']\nrewards=['b']", "stepz.*did you mean 'steps'"),
    ("name = 'x'\n", "no \\[\\[group\\]\\]"),
    ("name = 'x'\n[[group]]\nname = 'g'\nenvs = ['SEMI/Paddle-AV-v0']", "needs a name, envs and rewards"),
    ("name = [", "not valid TOML"),
    ("[[group]]\nname='g'\nenvs=['SEMI/Paddle-AV-v0']\nrewards=['icm']\nsteps=0", "--steps must be a positive"),
])
def test_load_campaign_refuses_bad_files_naming_the_problem(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_campaign(_write(tmp_path, text), tmp_path / "out")


def test_a_missing_campaign_file_names_the_shipped_ones(tmp_path: Path, capsys) -> None:
    assert main([str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert "no campaign file" in err and "table1-fetchpush.toml" in err
    with pytest.raises(ValueError, match="no campaign file .*Fix: pass a TOML file, e.g. benchmarks/campaigns/"):
        load_campaign(tmp_path / "nope.toml")


def test_summarize_run_final_and_convergence_iteration() -> None:
    ramp = [{"timesteps": float(i), "m": float(min(i, 10)) / 10} for i in range(20)]
    s = summarize_run(ramp, "m")
    assert s["final"] == pytest.approx(1.0)
    # smoothed (trailing 3) first reaches 0.9 at iteration 10: (0.9 + 1.0 + 0.8) / 3 = 0.9
    assert s["convergence_iteration"] == 10
    flat = [{"m": 0.2} for _ in range(8)]
    assert summarize_run(flat, "m")["convergence_iteration"] == 0
    falling = [{"m": 1.0 - i / 10} for i in range(8)]
    assert summarize_run(falling, "m")["convergence_iteration"] == 0
    gaps = [{"m": math.nan}, {"m": 0.0}, {"m": math.nan}, {"m": 1.0}]
    assert summarize_run(gaps, "m")["final"] == 1.0
    assert summarize_run(gaps, "m")["convergence_iteration"] == 3  # smoothed 0.5 < 0.9: never, so the last
    assert math.isnan(summarize_run([{"m": math.nan}], "m")["final"])


def test_quick_campaign_writes_the_tables_and_a_rerun_skips_finished_runs(tmp_path: Path, capsys) -> None:
    path = _write(tmp_path, CAMPAIGN)
    out = tmp_path / "out"
    assert main([str(path), "--quick", "--out", str(out), "--jobs", "2"]) == 0
    for name in ("report.md", "summary.csv", "runs.csv", "curves_intrinsic_SEMI-Paddle-AV-v0.png",
                 "curves_extrinsic_SEMI-Paddle-AV-v0.png", "profile_intrinsic_SEMI-Paddle-AV-v0.png"):
        assert (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    assert "| semi-pa | 1 |" in report and "| random | 1 |" in report and "| none | 1 |" in report
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 4  # header + 3 (group, env, reward)
    runs = (out / "runs.csv").read_text().splitlines()
    assert len(runs) == 1 + 3 * 2  # every run's 2 iterations
    result = json.loads((out / "intrinsic/SEMI-Paddle-AV-v0/semi-pa/s0/result.json").read_text())
    assert result["metric"] == "extrinsic_return" and "torch" in result["versions"]
    assert not (out / "intrinsic/SEMI-Paddle-AV-v0/semi-pa/s0/checkpoint").exists()
    capsys.readouterr()
    assert main([str(path), "--quick", "--out", str(out)]) == 0
    assert "3 finished, 0 to run" in capsys.readouterr().out


def _config(out: Path, reward: str = "semi-pa", env: str = "SEMI/Paddle-AV-v0", **kw) -> ExploreConfig:
    return ExploreConfig(env=env, reward=reward, steps=6 * 2 * 32, n_envs=2, n_steps=32,
                         batch_size=32, n_epochs=2, progress=False, verbose=0, checkpoint_every=1, resume=True,
                         reward_kwargs=SMALL_REWARD, out=str(out), **kw)


def test_a_killed_run_resumes_to_the_same_result_as_an_uninterrupted_one(tmp_path: Path) -> None:
    whole = run_explore(_config(tmp_path / "whole"))
    killed = tmp_path / "killed"
    spec = tmp_path / "run.json"
    spec.write_text(json.dumps(dataclasses.asdict(_config(killed))))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "semi_gym.campaign", "--run", str(spec)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        progress = killed / "progress.csv"
        if (killed / "checkpoint" / "state.pt").exists() and progress.exists() and len(progress.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read().decode()[-2000:]}"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    interrupted_rows = len(run_rows(killed))
    assert 2 <= interrupted_rows < 6 and not (killed / "result.json").exists()

    rerun = subprocess.run([sys.executable, "-m", "semi_gym.campaign", "--run", str(spec)], env=env,
                           capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert run_rows(killed) == run_rows(tmp_path / "whole")
    assert len(whole.rows) == 6
    a, b = run_policy(tmp_path / "whole"), run_policy(killed)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    from semi_reward.persistence import read_file

    na = read_file(tmp_path / "whole" / "reward.pt", "wrapper", "test")["reward"]["nets"]
    nb = read_file(killed / "reward.pt", "wrapper", "test")["reward"]["nets"]
    assert na.keys() == nb.keys() and all(torch.equal(na[k], nb[k]) for k in na)


def _interrupt_after(iterations: int, config: ExploreConfig, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run ``config`` and stop it (KeyboardInterrupt, like Ctrl-C) after ``iterations`` iterations."""
    import semi_gym.callbacks as callbacks

    original = callbacks.ExplorationCallback._on_rollout_end

    def stop(self: callbacks.ExplorationCallback) -> None:
        original(self)
        if len(self.rows) == iterations:
            raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(callbacks.ExplorationCallback, "_on_rollout_end", stop)
        with pytest.raises(KeyboardInterrupt):
            run_explore(config)


@pytest.mark.parametrize("reward", ["icm", "disagreement", "rnd", "none", "e3b", "ngu", "pseudo-counts"])
def test_resume_is_exact_for_every_reward_kind(tmp_path: Path, reward: str, monkeypatch) -> None:
    whole = run_explore(_config(tmp_path / "whole", reward))
    _interrupt_after(4, _config(tmp_path / "cut", reward), monkeypatch)
    resumed = run_explore(_config(tmp_path / "cut", reward))
    strip = [{k: v for k, v in r.items() if k != "time_s"} for r in whole.rows]
    again = [{k: v for k, v in r.items() if k != "time_s"} for r in resumed.rows]
    assert len(strip) == len(again) == 6
    for x, y in zip(strip, again, strict=True):
        assert x.keys() == y.keys()
        assert all(x[k] == y[k] or (math.isnan(x[k]) and math.isnan(y[k])) for k in x), (x, y)
    pa, pb = whole.model.policy.state_dict(), resumed.model.policy.state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


@pytest.mark.parametrize("restore", ["states", "replay"])
def test_resume_is_exact_from_the_envs_states_and_by_replay(tmp_path: Path, restore: str, monkeypatch) -> None:
    """The envs come back from their saved states (O(1), no actions in the checkpoint) or, for envs
    without the protocol, by replaying the recorded actions; both finish as the uninterrupted run."""
    from semi_gym import checkpoint

    if restore == "replay":  # as for an env without get_state / set_state
        monkeypatch.setattr(checkpoint, "has_state", lambda env: False)
    whole = run_explore(_config(tmp_path / "whole", "rnd"))
    _interrupt_after(4, _config(tmp_path / "cut", "rnd"), monkeypatch)
    saved = torch.load(tmp_path / "cut" / "checkpoint" / "state.pt", weights_only=False)
    assert (saved["env_state"] is not None, saved["actions"] is None) == (restore == "states",) * 2
    used = []
    real = checkpoint.restore_envs
    monkeypatch.setattr(checkpoint, "restore_envs", lambda *a: used.append(real(*a)) or used[-1])
    resumed = run_explore(_config(tmp_path / "cut", "rnd"))
    assert used == [restore]
    assert len(whole.rows) == len(resumed.rows) == 6
    for x, y in zip(whole.rows, resumed.rows, strict=True):
        assert all(x[k] == y[k] or (math.isnan(x[k]) and math.isnan(y[k])) for k in x if k != "time_s"), (x, y)
    pa, pb = whole.model.policy.state_dict(), resumed.model.policy.state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_checkpoint_pins_the_sb3_version_whose_privates_it_touches() -> None:
    import stable_baselines3

    from semi_gym.checkpoint import SB3_VERSIONS

    assert stable_baselines3.__version__ in SB3_VERSIONS, (
        f"semi_gym.checkpoint reads and writes SB3 {SB3_VERSIONS}'s private attributes; check them against "
        f"{stable_baselines3.__version__} (the resume tests), then add it to SB3_VERSIONS.")


def test_resume_refuses_a_checkpoint_of_other_options(tmp_path: Path, monkeypatch) -> None:
    _interrupt_after(2, _config(tmp_path / "r", "rnd"), monkeypatch)
    with pytest.raises(ValueError, match="other options.*learning_rate.*Fix: rerun with the same options"):
        run_explore(_config(tmp_path / "r", "rnd", learning_rate=1e-3))


def test_random_policy_rows_are_reproducible_and_need_no_reward(tmp_path: Path) -> None:
    a = run_explore(_config(tmp_path / "a", "random", env_kwargs={"max_episode_steps": 40}))
    b = run_explore(_config(tmp_path / "b", "random", env_kwargs={"max_episode_steps": 40}))
    assert len(a.rows) == 6 and a.model is None and a.reward is None
    assert [r["timesteps"] for r in a.rows] == [64.0 * i for i in range(1, 7)]
    np.testing.assert_array_equal([r["extrinsic_return"] for r in a.rows], [r["extrinsic_return"] for r in b.rows])
    np.testing.assert_array_equal([r["episodes"] for r in a.rows], [r["episodes"] for r in b.rows])
    assert sum(r["episodes"] for r in a.rows) == 2 * (6 * 32 // 40)  # each env ends an episode every 40 steps
    assert np.isfinite([r["extrinsic_return"] for r in a.rows if r["episodes"]]).all()


@pytest.mark.parametrize("path", sorted((REPO / "benchmarks" / "campaigns").glob("*.toml")), ids=lambda p: p.stem)
def test_the_committed_campaign_files_parse_into_valid_runs(path: Path, tmp_path: Path) -> None:
    import gymnasium as gym

    import semi_envs  # noqa: F401

    campaign = load_campaign(path, tmp_path)
    assert campaign.runs and campaign.description
    assert {r.seed for r in campaign.runs} == {0, 1, 2}
    assert all(r.env in gym.registry for r in campaign.runs)
    assert len(load_campaign(path, tmp_path, quick=True).runs) == len(campaign.runs) // 3


@pytest.mark.slow
def test_quick_table1_campaign_produces_its_table(tmp_path: Path) -> None:
    path = REPO / "benchmarks" / "campaigns" / "table1-fetchpush.toml"
    assert main([str(path), "--quick", "--out", str(tmp_path), "--jobs", "2"]) == 0
    report = (tmp_path / "report.md").read_text()
    for reward in ("random", "none", "icm", "disagreement", "rnd", "semi-p", "semi-pa", "icm+semi-pa", "disagreement+semi-pa"):
        assert f"| {reward} | 1 |" in report


def test_a_run_held_by_another_live_campaign_process_is_skipped_and_a_stale_lock_taken_over(tmp_path: Path, capsys) -> None:
    path = _write(tmp_path, CAMPAIGN)
    out = tmp_path / "out"
    campaign = load_campaign(path, out, quick=True)
    held = Path(campaign.runs[0].config.out)
    held.mkdir(parents=True)
    (held / "run.lock").write_text(str(os.getpid()))  # this test process is alive
    stale = Path(campaign.runs[1].config.out)
    stale.mkdir(parents=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (stale / "run.lock").write_text(str(dead.pid))
    assert main([str(path), "--quick", "--out", str(out), "--only", "intrinsic"]) == 0
    text = capsys.readouterr().out
    assert "skipped: another campaign process is running it" in text
    assert not (held / "result.json").exists() and (stale / "result.json").exists()
    assert not (stale / "run.lock").exists()


def test_rows_split_semi_perceptual_reward_by_the_incongruity_knob(tmp_path: Path) -> None:
    result = run_explore(_config(tmp_path / "k", env="SEMI/MazeChase-AV-v0", env_kwargs={"incongruity": 0.5}))
    swapped = [r["incongruent_steps"] for r in result.rows]
    assert sum(swapped) > 0  # half of MazeChase's event sounds are another event's
    assert all(np.isfinite(r["perceptual_congruent_event"]) for r in result.rows if r["incongruent_steps"] < 64)
    assert any(np.isfinite(r["perceptual_incongruent"]) and r["perceptual_incongruent"] > 0 for r in result.rows)
    assert "perceptual_incongruent" not in run_explore(_config(tmp_path / "plain", reward="icm")).rows[0]


def test_ctrl_c_checkpoints_the_running_runs_frees_their_locks_and_a_rerun_resumes(tmp_path: Path) -> None:
    path = _write(tmp_path, """
name = "stop"
seeds = [0]
[defaults]
steps = 3840
n_envs = 2
n_steps = 64
reward_kwargs = {batch_size = 32, buffer_size = 256, learning_starts = 32, train_freq = 32}
[[group]]
name = "g"
envs = ["SEMI/Paddle-AV-v0"]
rewards = ["icm"]
""")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "semi_gym", "campaign", str(path), "--out", str(out), "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = out / "g/SEMI-Paddle-AV-v0/icm/s0"
    deadline = time.monotonic() + 300
    # signal after the first iteration, far from the run's end (30 iterations) even on a loaded machine
    while not ((run / "progress.csv").exists() and len((run / "progress.csv").read_text().splitlines()) >= 2):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    assert "interrupted: 1 running run(s) checkpointed" in stderr and "checkpoint written; rerun resumes it" in stdout
    assert not (run / "run.lock").exists() and (run / "checkpoint" / "state.pt").exists()
    listed = subprocess.run([*cmd, "--list"], capture_output=True, text=True, timeout=120).stdout
    assert "interrupted at iteration" in listed and "todo" not in listed
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert (run / "result.json").exists()
    assert len((run / "progress.csv").read_text().splitlines()) == 1 + 30


def test_a_run_without_a_finished_episode_still_reports_its_reward():
    rows = [{"timesteps": 64.0, "extrinsic_return": math.nan, "semi/alignment_accuracy": 0.3,
             "semi/alignment_chance": 0.05, "reward/perceptual": 5.0}] * 2
    summary = summarize_run(rows, "extrinsic_return")
    assert math.isnan(summary["final"]) and summary["alignment_accuracy"] == 0.3 and summary["perceptual"] == 5.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.one_of(st.floats(0, 1), st.just(math.nan)), st.integers(0, 12)), min_size=1, max_size=40),
       st.integers(1, 10))
def test_smoothed_curve_is_the_episode_weighted_trailing_mean(points: list[tuple[float, int]], window: int) -> None:
    values = np.array([v for v, _ in points])
    episodes = np.array([float(e) for _, e in points])
    got = smoothed(values, episodes, window)
    for i in range(len(points)):
        part = [(v, e) for v, e in points[max(0, i + 1 - window):i + 1] if e > 0 and not math.isnan(v)]
        if not part:
            assert math.isnan(got[i])
        else:
            assert got[i] == pytest.approx(sum(v * e for v, e in part) / sum(e for _, e in part), abs=1e-9)


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 400), st.floats(0.05, 40.0))
def test_the_curves_window_holds_enough_episodes_within_a_quarter_of_the_run(n: int, per_iteration: float) -> None:
    window = smoothing_window([[{"episodes": per_iteration}] * n])
    if n < 32:
        assert window == 1
        return
    assert 8 <= window <= max(8, n // 4) and window <= n // 4
    assert window * per_iteration >= 24 - 1e-9 or window == n // 4  # enough episodes, unless the run is too short
    assert window == 8 or (window - 1) * per_iteration < 24 + 1e-9 or window == n // 4  # and no more than needed
