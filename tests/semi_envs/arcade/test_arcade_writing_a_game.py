"""The example game of docs/writing-a-game.md runs as written and plays like a shipped game."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

DOC = next(p for p in Path(__file__).resolve().parents if (p / "docs").is_dir()) / "docs" / "writing-a-game.md"


@pytest.fixture(scope="module")
def catch(tmp_path_factory):
    """The page's game module, imported from a file (numba caches compiled code next to it)."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 2, "the page has the game and a usage example"
    path = tmp_path_factory.mktemp("doc_game") / "catch_game.py"
    path.write_text(blocks[0])
    spec = importlib.util.spec_from_file_location("catch_game", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["catch_game"] = module  # pickling finds the classes by module name
    spec.loader.exec_module(module)
    exec(blocks[1], vars(module).copy())  # the usage example runs as written
    yield module
    del sys.modules["catch_game"]


def test_the_example_game_catches_scores_and_misses_cost_lives(catch):
    env = catch.CatchEnv()
    obs, info = env.reset(seed=3)
    assert obs["image"].shape == (64, 64, 3) and obs["audio"].shape == (1024,) and info["lives"] == 3
    game = env.game
    seen = set()
    for _ in range(400):  # follow the ball: it is caught
        a = 2 if game.ball_x[0] > game.basket_x[0] + 4 else 1 if game.ball_x[0] < game.basket_x[0] + 4 else 0
        obs, reward, term, trunc, info = env.step(a)
        seen.update(info["events"])
        if "catch" in info["events"]:
            assert reward == 1 and np.abs(obs["audio"]).max() > 0  # a caught ball sounds
    assert "catch" in seen and info["score"] > 0
    lives = info["lives"]
    for _ in range(400):  # stand still at the left: balls elsewhere are missed, silently
        obs, reward, term, trunc, info = env.step(1)
        if "miss" in info["events"]:
            assert reward == 0 and not np.any(obs["audio"]) and info["lives"] < lives
            lives = info["lives"]
        if term:
            break
    assert term and info["lives"] == 0


def test_the_example_game_vector_env_matches_single_envs(catch):
    vec = catch.CatchVectorEnv(num_envs=3)
    singles = [catch.CatchEnv() for _ in range(3)]
    obs, _ = vec.reset(seed=5)
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(obs["image"][i], s.reset(seed=5 + i)[0]["image"])
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.integers(3, size=3)
        obs, rew, term, trunc, _ = vec.step(a)
        for i, s in enumerate(singles):
            so, sr, st, *_ = s.step(int(a[i]))
            np.testing.assert_array_equal(obs["image"][i], so["image"])
            np.testing.assert_array_equal(obs["audio"][i], so["audio"])
            assert rew[i] == sr and term[i] == st
        if term.any():
            break
