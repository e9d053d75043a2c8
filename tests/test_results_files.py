"""The committed results point into the repository, never at the disk of the machine that wrote them."""

from __future__ import annotations

import re
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
ABSOLUTE = re.compile(r"""(?:^|[\s"'=(,])(/(?:tmp|work|root|home|mnt|var|srv|opt|Users)/[^\s"',)]*)""", re.M)


def test_no_results_file_holds_an_absolute_path():
    offenders = []
    for path in RESULTS.rglob("*"):
        if path.suffix in {".json", ".txt", ".csv", ".md", ".toml"} and path.is_file():
            found = ABSOLUTE.findall(path.read_text(errors="replace"))
            if found:
                offenders.append(f"{path.relative_to(RESULTS)}: {found[0]}")
    assert len(list(RESULTS.rglob("*.json"))) > 100  # the scan reads the committed results
    assert not offenders, f"{len(offenders)} files, e.g. {offenders[:3]}"
