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
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    printed = capsys.readouterr().out.split("\n")
    # the reward has trained (one round of 4 minibatches): its alignment beats chance (0.55 vs 0.12)
    accuracy, chance = float(printed[1]), scope["envs"].metrics["semi/alignment_chance"]
    assert accuracy == scope["envs"].metrics["semi/alignment_accuracy"] and accuracy > 2.5 * chance
    assert len(printed[0].strip("[]").split()) == 4  # one raw perceptual component per env
    trained = scope["reward"].num_observed
    scope["envs"].load(tmp_path / "reward.pt")  # the file holds the trained reward
    assert scope["reward"].num_observed == trained == 400  # 100 steps of 4 envs


def test_the_front_page_is_short_and_its_links_resolve():
    assert len(README.splitlines()) <= 250
    assert "\n## Results\n" in README
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target
