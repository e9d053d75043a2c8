"""Ray for the project's commands: a local instance on loopback, or a running cluster joined.

Every Ray instance the project starts (:func:`init_local_ray`: the RLlib backend, its tests and
benchmarks, an RLlib run inside a campaign's task) binds its advertised addresses to
:data:`LOOPBACK_ADDRESS`, so Ray's own traffic never leaves the machine; ``--ray-address`` (or
``$RAY_ADDRESS``) joins a cluster instead (:func:`join_ray`), whose nodes, CPUs and GPUs
:func:`cluster_resources` reports.
"""

from __future__ import annotations

import os
from typing import Any

__all__ = ["LOOPBACK_ADDRESS", "cluster_resources", "init_local_ray", "join_ray", "ray_address"]


#: The address every local Ray instance of the project advertises. Ray rewrites ``127.0.0.1`` and
#: ``localhost`` to the machine's interface address, so its own traffic would leave loopback; other
#: loopback addresses it keeps (checked with Ray 2.60: node and GCS at 127.0.0.2).
LOOPBACK_ADDRESS = "127.0.0.2"


def init_local_ray(num_env_runners: int, num_cpus: int | None = None) -> None:
    """Start a local Ray instance for a run: one logical CPU per env runner plus the driver (at least
    the machine's cores), one thread per worker, headless MuJoCo, workers at the driver's priority,
    and every address on loopback (:data:`LOOPBACK_ADDRESS`).

    Ray starts its workers at niceness 15; the env runners step the envs, and on a machine shared
    with other jobs a niced runner gets little CPU (measured on Fetch at a load of 12 on 2 cores: one
    niced runner sampled 10.6 steps/s while the same run's whole training loop averaged 22), so
    ``RAY_worker_niceness`` is set to 0 unless already set.

    Ray 2.60's GCS, raylet and worker servers listen on every interface whatever the node's address
    (``ss -ltnp``); what a local start controls is the address they advertise, and with it every
    connection Ray makes.
    """
    import ray

    os.environ.setdefault("RAY_worker_niceness", "0")
    # address="local": a new instance of this run's own, never a cluster that $RAY_ADDRESS or
    # /tmp/ray/ray_current_cluster (left by any `ray start` on the machine) points to
    ray.init(address="local", num_cpus=num_cpus or max(os.cpu_count() or 1, num_env_runners + 1),
             include_dashboard=False, log_to_driver=False, configure_logging=False, _node_ip_address=LOOPBACK_ADDRESS,
             runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})


def join_ray(address: str) -> dict[str, Any]:
    """Connect this driver to a running Ray cluster (``"auto"`` or ``HOST:PORT``, as ``ray.init``
    takes it) with the run's worker settings, and return what the cluster holds: its alive nodes
    (address, CPUs, GPUs) and totals."""
    import socket

    import ray

    host, _, port = address.rpartition(":")
    if address != "auto" and "://" not in address and port.isdigit():
        try:  # Ray retries an address where nothing listens for minutes: say so at once
            socket.create_connection((host, int(port)), timeout=5).close()
        except OSError as err:
            raise ValueError(
                f"--ray-address {address}: nothing answers there ({err}). Fix: start a cluster with `ray start "
                "--head` and pass the address it prints, or drop --ray-address to run on a local instance."
            ) from err
    os.environ.setdefault("RAY_worker_niceness", "0")
    try:
        ray.init(address=address, log_to_driver=False, configure_logging=False,
                 runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise ValueError(
            f"--ray-address {address}: no Ray cluster could be joined there ({err}). Fix: start one with "
            "`ray start --head` (the address it prints), or drop --ray-address to run on a local instance."
        ) from err
    return cluster_resources()


def cluster_resources() -> dict[str, Any]:
    """The connected Ray cluster's alive nodes (address, CPUs, GPUs) and its totals."""
    import ray

    nodes = [{"address": n["NodeManagerAddress"], "cpus": float(n["Resources"].get("CPU", 0)),
              "gpus": float(n["Resources"].get("GPU", 0))} for n in ray.nodes() if n.get("Alive")]
    return {"nodes": nodes, "cpus": sum(n["cpus"] for n in nodes), "gpus": sum(n["gpus"] for n in nodes)}


def ray_address(option: str | None) -> str | None:
    """The cluster a command joins: its ``--ray-address``, else ``$RAY_ADDRESS``, else ``None`` (a local instance)."""
    return option or os.environ.get("RAY_ADDRESS") or None
