"""A Ray cluster of several nodes on this machine's loopback addresses: ``--ray-address`` without a
second machine, for trying it, for the tests and for the campaign benchmark.

Each node is a ``ray start --block`` process in a session of its own, with ports of its own (Ray's
servers listen on every interface, so nodes on one machine must not share them), and is stopped by
its process group; never ``ray stop``, which ends every Ray process on the machine. Every process
of the cluster, nodes and drivers, runs with :func:`cluster_env`: Ray 2.60 wants token
authentication for a driver that joins a cluster it did not start, and a token of the cluster's own
keeps it from depending on ``~/.ray/auth_token``.

Example (needs Ray; not run as a doctest, it starts processes):

    with LoopbackCluster(Path("/tmp/c"), head_cpus=0, workers=("127.0.0.3", "127.0.0.4")) as cluster:
        subprocess.run(["semi-explore", "campaign", "FILE.toml", "--ray-address", cluster.address],
                       env=cluster.env)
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

__all__ = ["LoopbackCluster", "Node", "alive_nodes", "cluster_env", "free_port", "wait_for_nodes"]

RAY = str(Path(sys.executable).parent / "ray")


def free_port(host: str = LOOPBACK_ADDRESS) -> int:
    """A TCP port that nothing listens on now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def cluster_env() -> dict[str, str]:
    """This process's environment with a fresh auth token, headless MuJoCo and Ray's workers at normal priority."""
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
    """Wait until ``count`` nodes are active (``AssertionError`` with a node's log if one exits first)."""
    deadline = time.monotonic() + timeout_s
    while alive_nodes(address, env) < count:
        for node in nodes:
            assert node.proc.poll() is None, node.log.read_text()[-3000:]
        assert time.monotonic() < deadline, f"{count} node(s) did not come up in {timeout_s:.0f} s"
        time.sleep(2)


class LoopbackCluster:
    """A head at :data:`LOOPBACK_ADDRESS` with ``head_cpus`` CPUs and one worker node of one CPU at
    each address of ``workers`` (e.g. ``127.0.0.3``), started one at a time (nodes that start
    together can race for the same free port); a context manager that stops them all."""

    def __init__(self, logs: Path, head_cpus: int = 1, workers: tuple[str, ...] = ()) -> None:
        logs.mkdir(parents=True, exist_ok=True)
        self.env = cluster_env()
        port = free_port()
        self.address = f"{LOOPBACK_ADDRESS}:{port}"
        self.head = Node(self.env, logs / "head.log", LOOPBACK_ADDRESS, head_cpus, head_port=port)
        self.nodes = [self.head]
        self.workers: dict[str, Node] = {}
        try:
            wait_for_nodes(self.address, self.env, 1, self.nodes)
            for ip in workers:
                self.workers[ip] = Node(self.env, logs / f"node-{ip}.log", ip, 1, address=self.address)
                self.nodes.append(self.workers[ip])
                wait_for_nodes(self.address, self.env, len(self.nodes), self.nodes)
        except BaseException:
            self.stop()
            raise

    def stop(self) -> None:
        """Stop every node, then forget the address ``ray start`` left for later ``ray.init()`` calls."""
        for node in reversed(self.nodes):
            node.stop()
        current = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
        if current.exists() and current.read_text().strip() == self.address:
            current.unlink()

    def __enter__(self) -> LoopbackCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
