"""``semi-explore`` never loses a run: a signal checkpoints it, a folder holding a run is not overwritten."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from semi_gym.explore import main

TINY = ["--env", "SEMI/Paddle-AV-v0", "--reward", "icm", "--n-envs", "2", "--n-steps", "64", "--no-progress",
        "--reward-kwargs", '{"batch_size": 32, "buffer_size": 256, "learning_starts": 32, "train_freq": 32}']


def _iterations(out: Path) -> list[int]:
    with (out / "progress.csv").open() as f:
        return [int(float(r["iteration"])) for r in csv.DictReader(f)]


def test_a_new_run_into_a_folder_holding_one_is_refused_naming_what_differs(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*TINY, "--steps", "128", "--out", str(out)]) == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    capsys.readouterr()
    assert main([*TINY, "--steps", "128", "--seed", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a run already" in err[0] and "seed (0 there)" in err[0] and "--overwrite" in err[0]
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # nothing touched
    # --resume of the finished run does nothing
    assert main([*TINY, "--steps", "128", "--out", str(out), "--resume"]) == 0
    assert "finished run: nothing to resume" in capsys.readouterr().out
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    # --overwrite replaces it
    assert main([*TINY, "--steps", "128", "--seed", "3", "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "config.json").read_text())["seed"] == 3


def test_resume_without_a_checkpoint_is_an_error(tmp_path, capsys):
    out = tmp_path / "nothing"
    assert main([*TINY, "--steps", "128", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds no checkpoint" in err[0] and not out.exists()


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_checkpoints_the_run_and_resume_finishes_it(tmp_path, sig, code):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "semi_gym", *TINY, "--steps", "1280", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.monotonic() + 300
    while not ((out / "progress.csv").exists() and len(_iterations(out)) >= 2):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() is not None else "slow"
        time.sleep(0.2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == code, err
    last = err.strip().splitlines()[-1]
    assert "checkpoint written to" in last and "--resume" in last
    done = _iterations(out)
    assert 2 <= len(done) < 10 and (out / "checkpoint" / "state.pt").exists() and not (out / "agent.zip").exists()
    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert _iterations(out) == list(range(1, 11)) and (out / "agent.zip").exists()
