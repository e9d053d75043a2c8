"""A campaign's runs and their folders: what a run is, whether it is done, who holds it.

Shared by the two ways a campaign executes its runs, as local child processes
(:func:`semi_gym.campaign.execute`) and as tasks on a Ray cluster
(:func:`semi_gym.campaign_ray.execute_on_ray`).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from semi_gym.run_config import ExploreConfig

__all__ = ["Campaign", "CampaignInterrupted", "Run", "child_env", "claim", "finished", "run_status", "slug"]


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of a campaign: its group, env, reward, seed and full configuration."""

    group: str
    env: str
    reward: str
    seed: int
    config: ExploreConfig
    metric: str | None = None  # the report's column for the group (default: the run's own metric)

    @property
    def run_id(self) -> str:
        """``<group>/<env>/<reward>/s<seed>``: the run's folder below the campaign's."""
        return f"{self.group}/{slug(self.env)}/{slug(self.reward)}/s{self.seed}"


@dataclasses.dataclass
class Campaign:
    """A parsed campaign file."""

    name: str
    path: Path
    root: Path
    runs: list[Run]
    description: str = ""


def slug(text: str) -> str:
    """``text`` (an env id, a reward spec) as one folder name."""
    text = text.split(":")[-1].replace("/", "-")
    return "".join(c if c.isalnum() or c in "-_.+" else "_" for c in text)


def finished(run: Run) -> bool:
    """Whether the run's folder holds its ``result.json``."""
    return (Path(run.config.out or "") / "result.json").exists()


class CampaignInterrupted(Exception):
    """SIGINT or SIGTERM stopped a campaign after its running runs wrote their checkpoints."""

    def __init__(self, signum: int, runs: list[str]) -> None:
        super().__init__(f"{len(runs)} running run(s) checkpointed ({', '.join(runs) or 'none'}); "
                         "rerun the same command to resume them.")
        self.signum = signum


def run_status(run: Run) -> str:
    """``done``, ``interrupted at iteration N`` (a checkpoint to resume from), ``started`` or ``todo``."""
    out = Path(run.config.out or "")
    if finished(run):
        return "done"
    if (out / "checkpoint" / "state.pt").exists():
        with (out / "progress.csv").open() as f:
            return f"interrupted at iteration {sum(1 for _ in f) - 1}"
    return "started" if (out / "run.json").exists() else "todo"


def claim(out: Path) -> bool:
    """Take ``<run>/run.lock`` for this process; ``False`` while another live process holds it."""
    path = out / "run.lock"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                holder = int(path.read_text().strip() or 0)
                os.kill(holder, 0)  # raises when that process is gone
                return False
            except (ValueError, ProcessLookupError, FileNotFoundError):
                path.unlink(missing_ok=True)  # a stale lock of a killed campaign
                continue
            except PermissionError:
                return False
        with os.fdopen(fd, "w") as fh:
            fh.write(str(os.getpid()))
        return True
    return False


def child_env() -> dict[str, str]:
    """The environment of a run's child process: one thread for every numeric library, unbuffered
    lines, headless MuJoCo unless the caller chose a GL backend."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "NUMBA_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    env.setdefault("MUJOCO_GL", "egl")
    return env
