"""``semi-explore --backend rllib --ray-address``: a run joins a Ray cluster that the test starts
itself on loopback (``ray start --head --block`` at 127.0.0.2, token auth as Ray 2.60 wants for a
separate driver) and tears down by that process group, never by ``ray stop``. A local instance
started afterwards (``init_local_ray``) is a new one, not this cluster: the last test checks it."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytest.importorskip("ray.rllib")
pytestmark = pytest.mark.rllib

from semi_gym.rllib_backend import LOOPBACK_ADDRESS  # noqa: E402

SMALL = ["--env", "SEMI/Paddle-AV-v0", "--reward", "semi-pa", "--steps", "256", "--n-envs", "2", "--n-steps", "64",
         "--batch-size", "64", "--n-epochs", "1", "--feature-dim", "16", "--num-env-runners", "1", "--no-progress",
         "--reward-kwargs", json.dumps({"batch_size": 32, "learning_starts": 32, "train_freq": 32})]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK_ADDRESS, 0))
        return int(s.getsockname()[1])


@pytest.fixture
def head(tmp_path):
    env = {**os.environ, "RAY_AUTH_MODE": "token", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    port = _free_port()
    ray = str(Path(sys.executable).parent / "ray")
    log = (tmp_path / "head.log").open("w")
    proc = subprocess.Popen([ray, "start", "--head", "--node-ip-address", LOOPBACK_ADDRESS, "--port", str(port),
                             "--num-cpus", "2", "--num-gpus", "0", "--include-dashboard=false", "--block"],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    address = f"{LOOPBACK_ADDRESS}:{port}"
    try:
        deadline = time.monotonic() + 180
        while subprocess.run([ray, "status", "--address", address], env=env, capture_output=True).returncode != 0:
            assert proc.poll() is None, (tmp_path / "head.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "the head node did not come up in 180 s"
            time.sleep(2)
        yield address, env
    finally:
        os.killpg(proc.pid, signal.SIGTERM)  # this cluster's processes only
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()
        # `ray start` left its address for later ray.init() calls to find; it names a dead cluster now
        current = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
        if current.exists() and current.read_text().strip() == address:
            current.unlink()


def test_a_run_joins_the_cluster_and_reports_its_nodes(head, tmp_path):
    address, env = head
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "semi_gym.explore", "--backend", "rllib", "--ray-address", address,
                           *SMALL, "--out", str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"on Ray at {address}: 1 node(s), 2 CPUs, 0 GPUs" in done.stdout
    cluster = json.loads((out / "config.json").read_text())["ray_cluster"]
    assert cluster["nodes"] == [{"address": LOOPBACK_ADDRESS, "cpus": 2.0, "gpus": 0.0}]
    assert len((out / "progress.csv").read_text().splitlines()) == 1 + 2  # 2 iterations of 128


def test_a_wrong_address_is_a_clear_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "semi_gym.explore", "--backend", "rllib", "--ray-address",
                           f"{LOOPBACK_ADDRESS}:{_free_port()}", *SMALL, "--out", str(tmp_path / "x")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "nothing answers there" in done.stderr and "ray start --head" in done.stderr


def test_a_local_start_after_a_cluster_is_its_own(head, tmp_path):
    """``/tmp/ray/ray_current_cluster`` names the head; init_local_ray still starts its own instance."""
    address, env = head
    code = ("import ray; from semi_gym.rllib_backend import init_local_ray; init_local_ray(0, num_cpus=1); "
            "print(ray.get_runtime_context().gcs_address)")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    gcs = done.stdout.strip().splitlines()[-1]
    assert gcs.startswith(f"{LOOPBACK_ADDRESS}:") and gcs != address
