"""What the tests read back from a run's folder: its progress rows (without the wall time) and its policy."""

from __future__ import annotations

import csv
import io
import zipfile
from pathlib import Path

import torch


def run_rows(run: Path) -> list[dict[str, str]]:
    """``progress.csv``'s rows without ``time_s``, the one column two equal runs may differ in."""
    with (run / "progress.csv").open() as fh:
        return [{k: v for k, v in row.items() if k != "time_s"} for row in csv.DictReader(fh)]


def run_policy(run: Path) -> dict[str, torch.Tensor]:
    """The agent's policy tensors from ``agent.zip``."""
    with zipfile.ZipFile(run / "agent.zip") as zf:
        return torch.load(io.BytesIO(zf.read("policy.pth")), weights_only=True)
