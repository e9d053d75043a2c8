"""What every benchmark writes with its figures: the command, the machine, and one JSON file."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

#: ``benchmarks/results``, relative to the current folder (the repository when run as documented),
#: so that what the scripts record points into the repository, not at one machine's disk
RESULTS = Path(os.path.relpath(Path(__file__).resolve().parent / "results"))


def machine() -> dict[str, Any]:
    """The machine and the moment: CPUs, platform, Python, load average, UTC time."""
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "load_average": os.getloadavg(), "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def command(script: str, argv: list[str] | None) -> str:
    """``python benchmarks/<script> <args>``: the command that reproduces the run."""
    return " ".join(["python", f"benchmarks/{script}", *(sys.argv[1:] if argv is None else argv)])


def write_result(path: str | os.PathLike, result: dict[str, Any]) -> Path:
    """Write ``result`` as indented JSON to ``path`` (folders made) and say so."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return out
