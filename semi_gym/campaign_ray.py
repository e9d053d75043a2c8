"""``semi-explore campaign FILE --ray-address ADDRESS``: a campaign's runs as tasks on a Ray cluster.

Each unfinished run is one Ray task, placed by Ray on any node with a free CPU (an RLlib run asks for
one more CPU per env runner, a ``--device cuda`` run for a GPU). No shared file system is assumed:
the task runs the run in a temporary folder of its node, as the local campaign's child process
(``python -m semi_gym.campaign --run``), and streams back its printed lines and its files as they
change: the progress rows every iteration, a checkpoint whole and only once it is complete, and at
the end the agent, the reward model and ``result.json``. This process, on the head (or any
machine that joined the cluster), writes them into the campaign folder as a local campaign would.

A task whose node dies, or whose worker process is lost, is submitted again with the folder's last
checkpoint, and its run resumes from there on another node: an SB3 run ends with the same rows,
agent and reward model, bit for bit, as one that never stopped. Ctrl-C (or SIGTERM) cancels the
tasks; every run keeps its last checkpoint, and a rerun, on the cluster or on this machine,
resumes them. The campaign's line every minute says which runs are done, which are running on
which node, and how many wait.

An RLlib run inside a task starts a Ray instance of its own on its node (on loopback), so that its
env runners stay with it, and its node's loss is one run's loss, resumed like any other.
"""

from __future__ import annotations

import dataclasses
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from semi_gym.campaign_runs import Campaign, CampaignInterrupted, Run, child_env, claim, finished
from semi_gym.checkpoint import swap_in
from semi_gym.outputs import write_bytes, write_text

__all__ = ["SUBMIT_ATTEMPTS", "execute_on_ray", "run_task"]

#: how often a run is submitted before a lost node or worker counts as its failure
SUBMIT_ATTEMPTS = 4
#: folders a run rewrites whole (a checkpoint): shipped as one unit once complete
_WHOLE = ("checkpoint",)
#: what a run folder holds that never leaves the node: its lock, the child's own spec, a checkpoint being written
_LOCAL = ("run.lock", "run.json", "checkpoint.tmp", "checkpoint.old")


def _signature(root: Path) -> dict[str, tuple[int, int]]:
    """``{relative path: (size, mtime_ns)}`` of every file below ``root``."""
    out = {}
    for path in root.rglob("*"):
        if path.is_file():
            st = path.stat()
            out[path.relative_to(root).as_posix()] = (st.st_size, st.st_mtime_ns)
    return out


def _read_whole(folder: Path) -> dict[str, bytes] | None:
    """Every file of ``folder``, or ``None`` if the folder changed while it was read (read it next time)."""
    try:
        before = _signature(folder)
        data = {rel: (folder / rel).read_bytes() for rel in before}
        if not before or _signature(folder) != before:
            return None
    except FileNotFoundError:  # swapped out between the listing and the reads
        return None
    return data


class _Changes:
    """What changed in a run folder since the last call: files (written whole by their writers,
    through a rename) and the whole-folder units, with the node's folder name rewritten in JSON."""

    def __init__(self, work: Path, target: str) -> None:
        self.work = work
        self._seen: dict[str, Any] = {}
        # JSON files name the run's folder: the head's, not this node's temporary one
        self._rename = (json.dumps(str(work))[1:-1].encode(), json.dumps(target)[1:-1].encode())

    def _bytes(self, rel: str, data: bytes) -> bytes:
        return data.replace(*self._rename) if rel.endswith(".json") else data

    def __call__(self) -> tuple[dict[str, bytes], dict[str, dict[str, bytes]], list[str]]:
        files: dict[str, bytes] = {}
        whole: dict[str, dict[str, bytes]] = {}
        present = set()
        for entry in sorted(self.work.iterdir()):
            name = entry.name
            if name in _LOCAL or name.startswith("."):  # dot files: replaced()'s temporaries
                continue
            if entry.is_dir():
                if name not in _WHOLE:
                    continue
                sig = _signature(entry)
                present.add(name)
                if sig and self._seen.get(name) != sig:
                    data = _read_whole(entry)
                    if data is not None:
                        whole[name] = {rel: self._bytes(rel, b) for rel, b in data.items()}
                        self._seen[name] = sig
                continue
            try:
                st = entry.stat()
                sig = (st.st_size, st.st_mtime_ns)
                present.add(name)
                if self._seen.get(name) != sig:
                    files[name] = self._bytes(name, entry.read_bytes())
                    self._seen[name] = sig
            except FileNotFoundError:
                continue
        removed = sorted(set(self._seen) - present)
        for name in removed:
            del self._seen[name]
        return files, whole, removed


def run_task(spec: Mapping[str, Any], files: Mapping[str, bytes], poll_s: float = 1.0) -> Iterator[dict[str, Any]]:
    """The body of one run's Ray task (a generator: Ray streams what it yields to the head).

    ``spec`` is the run's configuration (``ExploreConfig`` fields; ``out`` the head's folder) and
    ``files`` the head folder's files to start from (its last checkpoint and progress rows: a
    resume). Yields ``{"node": ip}`` first, then ``{"lines", "files", "whole", "removed"}`` as the
    run prints and writes, and ``{"exit": code}`` last. A cancelled task kills its run.
    """
    import ray

    work = Path(tempfile.mkdtemp(prefix="semi-campaign-"))
    proc: subprocess.Popen | None = None
    try:
        for rel, data in files.items():
            (work / rel).parent.mkdir(parents=True, exist_ok=True)
            (work / rel).write_bytes(data)
        (work / "run.json").write_text(json.dumps({**spec, "out": str(work)}, indent=2) + "\n")
        env = child_env()
        env.pop("RAY_ADDRESS", None)  # an RLlib run starts its own instance here, not another driver of the cluster
        yield {"node": ray.util.get_node_ip_address()}
        with (work / "error.log").open("w") as err:
            proc = subprocess.Popen([sys.executable, "-m", "semi_gym.campaign", "--run", str(work / "run.json")],
                                    env=env, stdout=subprocess.PIPE, stderr=err, text=True, bufsize=1,
                                    start_new_session=True)
            lines: queue.Queue[str] = queue.Queue()
            assert proc.stdout is not None
            reader = threading.Thread(target=lambda: [lines.put(line.rstrip()) for line in proc.stdout], daemon=True)
            reader.start()
            changes = _Changes(work, str(spec["out"]))
            while True:
                done = proc.poll() is not None
                if done:
                    reader.join(timeout=10)
                out = []
                while not lines.empty():  # the lines name the head's folder, as the files do
                    out.append(lines.get().replace(str(work), str(spec["out"])))
                new_files, whole, removed = changes()
                if out or new_files or whole or removed:
                    yield {"lines": out, "files": new_files, "whole": whole, "removed": removed}
                if done:
                    break
                time.sleep(poll_s)
        yield {"exit": proc.returncode}
    finally:
        if proc is not None and proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        shutil.rmtree(work, ignore_errors=True)


def _seed_files(out: Path) -> dict[str, bytes]:
    """What a (re)submitted task starts from: the folder's progress rows and last complete checkpoint."""
    files = {}
    for name in ("progress.csv", "config.json"):
        if (out / name).is_file():
            files[name] = (out / name).read_bytes()
    ckpt = out / "checkpoint"
    if ckpt.is_dir():
        for path in ckpt.rglob("*"):
            if path.is_file():
                files[path.relative_to(out).as_posix()] = path.read_bytes()
    return files


def _apply(out: Path, item: Mapping[str, Any]) -> None:
    """Write one streamed item into the run's folder (each file atomically, a checkpoint as one swap)."""
    for rel, data in item.get("files", {}).items():
        write_bytes(out / rel, data)
    for name, contents in item.get("whole", {}).items():
        tmp = out / f"{name}.incoming"
        shutil.rmtree(tmp, ignore_errors=True)
        for rel, data in contents.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_bytes(data)
        swap_in(tmp, out / name)
    for name in item.get("removed", ()):
        path = out / name
        shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)


@dataclasses.dataclass
class _Task:
    run: Run
    gen: Any
    attempt: int
    node: str | None = None
    exit: int | None = None


def _resources(run: Run) -> dict[str, float]:
    cpus = 1 + (int(run.config.num_env_runners) if run.config.backend == "rllib" else 0)
    return {"num_cpus": cpus, "num_gpus": 1 if str(run.config.device).startswith("cuda") else 0}


def execute_on_ray(campaign: Campaign, address: str, echo: Any = print, poll_s: float = 1.0,
                   status_every_s: float = 60.0) -> list[str]:
    """Run every unfinished run of ``campaign`` as a Ray task on the cluster at ``address``
    (``"auto"`` or ``HOST:PORT``); returns the ids of failed runs.

    Raises:
        ValueError: nothing answers at ``address`` (the message names the fix).
        CampaignInterrupted: SIGINT or SIGTERM cancelled the tasks (every run keeps its last checkpoint).
    """
    try:
        import ray
        from ray.exceptions import NodeDiedError, ObjectLostError, RayTaskError, WorkerCrashedError
    except ImportError as exc:
        raise ImportError("--ray-address needs Ray on this machine and on every node: pip install 'ray==2.60.0' "
                          "(or the RLlib environment: SEMI_RLLIB=1 bash scripts/install.sh).") from exc

    from semi_gym.ray_cluster import join_ray

    lost = (NodeDiedError, WorkerCrashedError, ObjectLostError)
    started_ray = not ray.is_initialized()
    cluster = join_ray(address) if started_ray else None
    if cluster is not None:
        echo(f"campaign {campaign.name}: on Ray at {address}: {len(cluster['nodes'])} node(s), "
             f"{cluster['cpus']:g} CPUs, {cluster['gpus']:g} GPUs")
    remote = ray.remote(run_task)
    todo = [r for r in campaign.runs if not finished(r)]
    echo(f"campaign {campaign.name}: {len(campaign.runs)} runs, {len(campaign.runs) - len(todo)} finished, "
         f"{len(todo)} to run as Ray tasks")
    failed: list[str] = []
    tasks: dict[Any, _Task] = {}
    claimed: list[Path] = []

    def submit(run: Run, attempt: int) -> None:
        out = Path(run.config.out or "")
        spec = dataclasses.asdict(run.config)
        gen = remote.options(max_retries=0, **_resources(run)).remote(spec, _seed_files(out), poll_s)
        tasks[gen] = _Task(run, gen, attempt)

    received = [signal.SIGINT]

    def on_term(signum: int, frame: Any) -> None:
        received[0] = signal.SIGTERM
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, on_term) if main_thread else None
    last_status = 0.0
    try:
        for run in todo:
            out = Path(run.config.out or "")
            out.mkdir(parents=True, exist_ok=True)
            if not claim(out):
                echo(f"[{run.run_id}] skipped: another campaign process is running it ({out / 'run.lock'})")
                continue
            claimed.append(out)
            write_text(out / "run.json", json.dumps(dataclasses.asdict(run.config), indent=2) + "\n")
            submit(run, 1)
        while tasks:
            ready, _ = ray.wait(list(tasks), num_returns=1, timeout=poll_s)
            for gen in ready:
                task = tasks[gen]
                out = Path(task.run.config.out or "")
                try:
                    item = ray.get(next(gen))
                except StopIteration:
                    del tasks[gen]
                    if task.exit == 0:
                        (out / "error.log").unlink(missing_ok=True)
                        result = json.loads((out / "result.json").read_text())
                        result["ray"] = {"address": address, "node": task.node, "attempts": task.attempt}
                        write_text(out / "result.json", json.dumps(result, indent=2) + "\n")
                        echo(f"[{task.run.run_id}] finished on {task.node}")
                    else:
                        tail = (out / "error.log").read_text().strip().splitlines()[-3:] if (out / "error.log").exists() else []
                        echo(f"[{task.run.run_id}] FAILED on {task.node} (exit {task.exit}); rerun resumes it. "
                             f"{' | '.join(tail)}")
                        failed.append(task.run.run_id)
                    continue
                except lost as err:
                    del tasks[gen]
                    if task.attempt >= SUBMIT_ATTEMPTS:
                        echo(f"[{task.run.run_id}] FAILED: lost {task.attempt} times ({type(err).__name__}); "
                             "rerun resumes it")
                        failed.append(task.run.run_id)
                    else:
                        echo(f"[{task.run.run_id}] lost on {task.node} ({type(err).__name__}): submitted again, "
                             "from its last checkpoint")
                        submit(task.run, task.attempt + 1)
                    continue
                except RayTaskError as err:
                    del tasks[gen]
                    echo(f"[{task.run.run_id}] FAILED on {task.node}: {err}")
                    failed.append(task.run.run_id)
                    continue
                if "node" in item:
                    task.node = item["node"]
                    echo(f"[{task.run.run_id}] started on {task.node}"
                         f"{f' (attempt {task.attempt})' if task.attempt > 1 else ''}")
                elif "exit" in item:
                    task.exit = int(item["exit"])
                else:
                    _apply(out, item)
                    for line in item["lines"]:
                        echo(f"[{task.run.run_id} @ {task.node}] {line}")
            if time.monotonic() - last_status >= status_every_s:
                last_status = time.monotonic()
                echo(_status(campaign, tasks.values()))
    except KeyboardInterrupt:
        signum = received[0]
        running = sorted(t.run.run_id for t in tasks.values())
        echo(f"campaign {campaign.name}: stopping: cancelling {len(running)} task(s); each run keeps its last "
             "checkpoint")
        for gen in list(tasks):
            ray.cancel(gen, force=True)
        raise CampaignInterrupted(int(signum), running) from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        for out in claimed:
            (out / "run.lock").unlink(missing_ok=True)
        if started_ray:
            ray.shutdown()
    return failed


def _status(campaign: Campaign, tasks: Any) -> str:
    running: dict[str, list[str]] = {}
    waiting = 0
    for t in tasks:
        if t.node is None:
            waiting += 1
        else:
            running.setdefault(t.node, []).append(t.run.run_id)
    done = sum(finished(r) for r in campaign.runs)
    where = "; ".join(f"{node}: {', '.join(ids)}" for node, ids in sorted(running.items())) or "none"
    return (f"campaign {campaign.name}: {done} done, {sum(map(len, running.values()))} running ({where}), "
            f"{waiting} waiting for a node")
