"""Beyond one machine: ``semi-explore --backend rllib --ray-address`` and ``semi-explore campaign
--ray-address`` on Ray clusters that the tests start themselves on loopback (a head at 127.0.0.2,
worker nodes at 127.0.0.3 and 127.0.0.4, one CPU each) and tear down by their process groups
(:mod:`semi_gym.loopback_cluster`), never by ``ray stop``. A local instance started afterwards (``init_local_ray``)
is a new one, not the cluster: a test checks it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray.rllib")
pytestmark = pytest.mark.rllib

import torch  # noqa: E402
from _run_files import run_policy, run_rows  # noqa: E402

from semi_gym.loopback_cluster import LoopbackCluster, free_port  # noqa: E402
from semi_gym.ray_cluster import LOOPBACK_ADDRESS  # noqa: E402

WORKER_A, WORKER_B = "127.0.0.3", "127.0.0.4"
SMALL = ["--env", "SEMI/Paddle-AV-v0", "--reward", "semi-pa", "--steps", "256", "--n-envs", "2", "--n-steps", "64",
         "--batch-size", "64", "--n-epochs", "1", "--feature-dim", "16", "--no-progress",
         "--reward-kwargs", json.dumps({"batch_size": 32, "learning_starts": 32, "train_freq": 32})]
#: four SB3 runs of 10 iterations, a checkpoint after each
CAMPAIGN = """
name = "cluster"
seeds = [0, 1]
[defaults]
steps = 1280
n_envs = 2
n_steps = 64
checkpoint_every = 1
reward_kwargs = {batch_size = 32, buffer_size = 256, learning_starts = 32, train_freq = 32}
[[group]]
name = "g"
envs = ["SEMI/Paddle-AV-v0"]
rewards = ["icm", "rnd"]
"""


@pytest.fixture
def head(tmp_path):
    cluster = LoopbackCluster(tmp_path, head_cpus=2, workers=())
    yield cluster
    cluster.stop()


@pytest.fixture
def two_workers(tmp_path):
    """A head without CPUs and two worker nodes of one CPU: every task and env runner goes to a worker."""
    cluster = LoopbackCluster(tmp_path, head_cpus=0, workers=(WORKER_A, WORKER_B))
    yield cluster
    cluster.stop()


def _explore(cluster: LoopbackCluster, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "semi_gym.explore", "--backend", "rllib", "--ray-address",
                           cluster.address, *SMALL, *extra, "--out", str(out)], env=cluster.env, capture_output=True,
                          text=True, timeout=600)


def test_a_run_joins_the_cluster_and_reports_its_nodes(head, tmp_path):
    out = tmp_path / "run"
    done = _explore(head, out, "--num-env-runners", "1")
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"on Ray at {head.address}: 1 node(s), 2 CPUs, 0 GPUs" in done.stdout
    cluster = json.loads((out / "config.json").read_text())["ray_cluster"]
    assert cluster["nodes"] == [{"address": LOOPBACK_ADDRESS, "cpus": 2.0, "gpus": 0.0}]
    assert len((out / "progress.csv").read_text().splitlines()) == 1 + 2  # 2 iterations of 128


def test_a_wrong_address_is_a_clear_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "semi_gym.explore", "--backend", "rllib", "--ray-address",
                           f"{LOOPBACK_ADDRESS}:{free_port()}", *SMALL, "--out", str(tmp_path / "x")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "nothing answers there" in done.stderr and "ray start --head" in done.stderr


def test_a_local_start_after_a_cluster_is_its_own(head, tmp_path):
    """``/tmp/ray/ray_current_cluster`` names the head; init_local_ray still starts its own instance."""
    code = ("import ray; from semi_gym.ray_cluster import init_local_ray; init_local_ray(0, num_cpus=1); "
            "print(ray.get_runtime_context().gcs_address)")
    done = subprocess.run([sys.executable, "-c", code], env=head.env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    gcs = done.stdout.strip().splitlines()[-1]
    assert gcs.startswith(f"{LOOPBACK_ADDRESS}:") and gcs != head.address


def test_a_run_places_its_env_runners_on_both_nodes(two_workers, tmp_path):
    out = tmp_path / "run"
    done = _explore(two_workers, out, "--num-env-runners", "2", "--n-envs", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    saved = json.loads((out / "config.json").read_text())
    assert saved["env_runner_nodes"] == [WORKER_A, WORKER_B]
    assert f"env runners on {WORKER_A}, {WORKER_B}" in done.stdout
    assert sorted(n["address"] for n in saved["ray_cluster"]["nodes"]) == [LOOPBACK_ADDRESS, WORKER_A, WORKER_B]


def _start_campaign(cluster: LoopbackCluster, path: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "semi_gym", "campaign", str(path), "--out", str(out),
                             "--ray-address", cluster.address], env=cluster.env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)


def _read_until(proc: subprocess.Popen, seen: list[str], done, timeout_s: float = 300) -> None:
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while not done():
        line = proc.stdout.readline()
        assert line or proc.poll() is None, "the campaign ended first:\n" + "".join(seen[-40:])
        seen.append(line)
        assert time.monotonic() < deadline, "".join(seen[-40:])


def _run_dirs(out: Path) -> list[Path]:
    return sorted(p.parent for p in out.glob("g/*/*/s*/result.json"))


@pytest.mark.slow  # 2-3 min each: SEMI_RLLIB=1 bash scripts/test.sh -m slow tests/semi_gym/test_ray_cluster.py
def test_a_campaign_over_the_cluster_survives_a_lost_node_bit_for_bit(two_workers, tmp_path):
    path = tmp_path / "cluster.toml"
    path.write_text(CAMPAIGN)
    out = tmp_path / "cluster"
    proc = _start_campaign(two_workers, path, out)
    seen: list[str] = []
    try:
        # a run on worker A with two checkpoints back on the head: then worker A dies
        def a_run_is_under_way() -> bool:
            started = [line.split("]")[0][1:] for line in seen if line.rstrip().endswith(f"started on {WORKER_A}")]
            return any((out / run / "checkpoint" / "state.pt").exists()
                       and len((out / run / "progress.csv").read_text().splitlines()) >= 3 for run in started)

        _read_until(proc, seen, a_run_is_under_way)
        two_workers.workers[WORKER_A].stop(signal.SIGKILL)
        rest, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = "".join(seen) + rest
    assert proc.returncode == 0, log[-4000:]
    assert f"lost on {WORKER_A}" in log and "submitted again, from its last checkpoint" in log
    assert f"started on {WORKER_B} (attempt 2)" in log
    assert not list(out.rglob("run.lock")) and not list(out.rglob("checkpoint"))

    local = tmp_path / "local"
    done = subprocess.run([sys.executable, "-m", "semi_gym", "campaign", str(path), "--out", str(local), "--jobs", "2"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    runs = _run_dirs(out)
    assert [r.relative_to(out) for r in runs] == [r.relative_to(local) for r in _run_dirs(local)] and len(runs) == 4
    for run in runs:
        twin = local / run.relative_to(out)
        assert run_rows(run) == run_rows(twin) and len(run_rows(run)) == 10
        a, b = run_policy(run), run_policy(twin)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
        result = json.loads((run / "result.json").read_text())
        assert result["config"]["out"] == str(run) and result["ray"]["node"] in (WORKER_A, WORKER_B)
    assert sum(json.loads((r / "result.json").read_text())["ray"]["attempts"] == 2 for r in runs) >= 1


@pytest.mark.slow  # 2-3 min each: SEMI_RLLIB=1 bash scripts/test.sh -m slow tests/semi_gym/test_ray_cluster.py
def test_an_rllib_run_resumes_on_another_node_and_ctrl_c_leaves_the_campaign_resumable(two_workers, tmp_path):
    path = tmp_path / "rllib.toml"
    path.write_text(CAMPAIGN.replace("seeds = [0, 1]", "seeds = [0]").replace('rewards = ["icm", "rnd"]', 'rewards = ["semi-pa"]')
                    + 'backend = "rllib"\nnum_env_runners = 0\nfeature_dim = 16\nn_epochs = 1\n')
    out = tmp_path / "rllib"
    run = out / "g/SEMI-Paddle-AV-v0/semi-pa/s0"
    proc = _start_campaign(two_workers, path, out)
    seen: list[str] = []
    try:
        _read_until(proc, seen, lambda: any("started on" in line for line in seen))
        first = next(line for line in seen if "started on" in line).split("started on ")[1].strip()
        _read_until(proc, seen, lambda: (run / "checkpoint" / "state.pt").exists()
                    and len((run / "progress.csv").read_text().splitlines()) >= 3)
        two_workers.workers[first].stop(signal.SIGKILL)
        other = WORKER_B if first == WORKER_A else WORKER_A
        _read_until(proc, seen, lambda: f"started on {other} (attempt 2)" in "".join(seen))
        _read_until(proc, seen, lambda: "resumed" in "".join(seen))
        rows_at_stop = len(run_rows(run))
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = "".join(seen) + rest
    assert proc.returncode == 130, log[-4000:]
    assert "cancelling 1 task(s)" in log and not (run / "run.lock").exists()
    assert (run / "checkpoint" / "state.pt").exists() and not (run / "result.json").exists()
    assert rows_at_stop >= 2

    done = subprocess.run([sys.executable, "-m", "semi_gym", "campaign", str(path), "--out", str(out),
                           "--ray-address", two_workers.address], env=two_workers.env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "resumed" in done.stdout
    assert len(run_rows(run)) == 10 and (run / "result.json").exists() and (run / "reward.pt").exists()
