"""The example reward of docs/rewards.md ("Adding a reward") runs as written, learns and saves."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "rewards.md"


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The page's reward as a module of its own (a saved reward is rebuilt from its module path)."""
    section = DOC.read_text().split("\n## Adding a reward\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 2, "the page has the reward and a usage example"
    path = tmp_path_factory.mktemp("doc_reward") / "doc_reward.py"
    path.write_text(blocks[0])
    spec = importlib.util.spec_from_file_location("doc_reward", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["doc_reward"] = module
    spec.loader.exec_module(module)
    yield vars(module), blocks[1]
    from semi_reward.registry import unregister_reward

    unregister_reward("cross-prediction")
    del sys.modules["doc_reward"]


def test_the_usage_block_runs_with_the_wrappers_and_in_a_sum(page, capsys):
    _, usage = page
    exec(compile(usage, "docs/rewards.md", "exec"), {})
    printed = capsys.readouterr().out
    assert "prediction_error" in printed and "perceptual" in printed


def test_the_example_reward_learns_and_saves(page, tmp_path):
    from gymnasium import spaces

    from semi_reward import IntrinsicReward

    cls = page[0]["CrossPrediction"]
    space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8), "audio": spaces.Box(-1, 1, (256,), np.float32)})
    r = cls(space, spaces.Discrete(3), metadata={"modalities": {"image": "image", "audio": "audio"}},
            feature_dim=16, batch_size=32, learning_starts=32, train_freq=32, gradient_steps=8, seed=0)
    rng = np.random.default_rng(0)
    seen = {"image": rng.integers(0, 256, (32, 16, 16, 3), dtype=np.uint8),
            "audio": rng.uniform(-1, 1, (32, 256)).astype(np.float32)}
    before = r.score(None, None, seen)["total"].mean()
    for _ in range(6):
        r.observe(None, None, seen)
    after = r.score(None, None, seen)["total"].mean()
    new = {"image": rng.integers(0, 256, (32, 16, 16, 3), dtype=np.uint8),
           "audio": rng.uniform(-1, 1, (32, 256)).astype(np.float32)}
    assert after < 0.5 * before  # it learns what it has seen...
    assert r.score(None, None, new)["total"].mean() > after  # ...and what it has not seen stays higher
    r.save(tmp_path / "r.pt")
    back = IntrinsicReward.load(tmp_path / "r.pt")
    assert back.hidden == 256 and type(back).__name__ == "CrossPrediction"
    np.testing.assert_allclose(back.score(None, None, new)["total"], r.score(None, None, new)["total"], rtol=1e-6)
