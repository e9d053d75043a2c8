"""Ray nodes that a test starts itself, on loopback addresses, and stops by their own process group.

Never ``ray stop``: that would end every Ray process on the machine, other tests' and users' too.
Every process of a test cluster (nodes and drivers) gets :func:`cluster_env`: Ray 2.60 wants token
authentication for a driver that joins a cluster it did not start, and a token of the test's own
keeps the test from depending on ``~/.ray/auth_token``.
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from semi_gym.ray_cluster import LOOPBACK_ADDRESS

RAY = str(Path(sys.executable).parent / "ray")


def free_port(host: str = LOOPBACK_ADDRESS) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def cluster_env() -> dict[str, str]:
    return {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(16),
            "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "RAY_worker_niceness": "0"}


class Node:
    """One ``ray start --block`` process (and everything it starts, in its session)."""

    def __init__(self, env: dict[str, str], log: Path, ip: str, cpus: int, head_port: int | None = None,
                 address: str | None = None) -> None:
        args = [RAY, "start", "--node-ip-address", ip, "--num-cpus", str(cpus), "--num-gpus", "0",
                "--disable-usage-stats", "--block",
                # Ray's servers listen on every interface: nodes on one machine need ports of their own
                *(arg for flag in ("--node-manager-port", "--object-manager-port", "--runtime-env-agent-port",
                                   "--dashboard-agent-grpc-port", "--dashboard-agent-listen-port",
                                   "--metrics-export-port") for arg in (flag, str(free_port())))]
        args += ["--head", "--port", str(head_port), "--include-dashboard=false"] if address is None else ["--address", address]
        self.ip, self.log = ip, log
        self._log = log.open("w")
        self.proc = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    def stop(self, sig: int = signal.SIGTERM) -> None:
        """End the node: SIGTERM lets Ray shut down, SIGKILL is a node that dies."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        try:  # the session's other processes (raylet, workers) die with it, or are sent off here
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._log.close()


def alive_nodes(address: str, env: dict[str, str]) -> int:
    """How many nodes ``ray status`` lists as active (0 while the head does not answer)."""
    done = subprocess.run([RAY, "status", "--address", address], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        return 0
    active = done.stdout.split("Active:", 1)[-1].split("Pending:", 1)[0]
    return sum(1 for line in active.splitlines() if "node_" in line)


def wait_for_nodes(address: str, env: dict[str, str], count: int, nodes: list[Node], timeout_s: float = 180) -> None:
    deadline = time.monotonic() + timeout_s
    while alive_nodes(address, env) < count:
        for node in nodes:
            assert node.proc.poll() is None, node.log.read_text()[-3000:]
        assert time.monotonic() < deadline, f"{count} node(s) did not come up in {timeout_s:.0f} s"
        time.sleep(2)


def forget_cluster(address: str) -> None:
    """``ray start`` leaves its address for later ``ray.init()`` calls to find; it names a dead cluster now."""
    current = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
    if current.exists() and current.read_text().strip() == address:
        current.unlink()
