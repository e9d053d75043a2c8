"""The README's front page: its example runs, it stays short, and its links point at files that exist."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_example_runs(tmp_path, monkeypatch, capsys):
    section = README.split("\n## Example\n", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.splitlines()) <= 22
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.split("\n")
    assert 0.0 <= float(printed[1]) <= 1.0  # the alignment accuracy of a reward that has trained
    assert (tmp_path / "reward.pt").exists()


def test_the_front_page_is_short_and_its_links_resolve():
    assert len(README.splitlines()) <= 250
    assert "\n## Results\n" in README
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target
