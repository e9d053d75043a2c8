"""Paddle: its only sound is one identical click on any contact (the trivial-association case)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401

ENV_ID = "SEMI/Paddle-AV-v0"
CONTACTS = {"wall", "brick", "paddle"}


@settings(max_examples=6)
@given(seed=st.integers(0, 10_000))
def test_one_identical_click_on_any_contact_and_silence_otherwise(seed):
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    obs, _ = env.reset(seed=seed)
    click = game.bank[0, game.event_index["wall"]].copy()
    assert np.abs(click).max() > 0.1 and np.count_nonzero(click) < 0.25 * click.size, "a short click"
    rng = np.random.default_rng(seed)
    contacts = 0
    for _ in range(400):
        obs, reward, term, trunc, info = env.step(int(rng.integers(4)))
        touched = CONTACTS & set(info["events"])
        if touched:
            contacts += 1
            # One click, the same waveform whatever was touched and however many contacts.
            np.testing.assert_array_equal(obs["audio"], click)
        else:
            assert not np.any(obs["audio"]), info["events"]  # misses and cleared walls are silent
        if "brick" in info["events"]:
            assert reward > 0
        else:
            assert reward == 0
        if term or trunc:
            obs, _ = env.reset()
            click = game.bank[0, game.event_index["wall"]].copy()
    assert contacts > 5


def test_brick_hit_removes_the_brick_from_the_screen_in_that_step():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    bricks_seen = 0
    for _ in range(1500):
        before = obs["image"][8:32].copy()
        obs, reward, term, trunc, info = env.step(int(rng.integers(4)))
        if term or trunc:
            obs, _ = env.reset()
            continue
        if "brick" in info["events"] and "clear" not in info["events"]:
            changed = np.any(before != obs["image"][8:32], -1)
            assert changed.sum() >= 6, "a 3 x 2 brick disappears"
            bricks_seen += 1
    assert bricks_seen >= 3


def test_miss_costs_a_life_silently_and_three_misses_end_the_episode():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=5)
    misses = 0
    for _ in range(3000):
        obs, reward, term, trunc, info = env.step(1)  # FIRE and never move: the ball is soon lost
        if "miss" in info["events"]:
            misses += 1
            assert info["lives"] == 3 - misses
        if term:
            break
    assert term and misses == 3 and info["lives"] == 0


def test_clicks_differ_between_resets_but_not_with_fixed_level():
    env = gym.make(ENV_ID, sound_design="per_seed")  # the default shares one design across seeds
    clicks = []
    for seed in range(3):
        env.reset(seed=seed)
        clicks.append(env.unwrapped.game.bank[0, 0].copy())
    assert not np.array_equal(clicks[0], clicks[1])
    fixed = gym.make(ENV_ID, fixed_level=True)
    fixed.reset(seed=0)
    a = fixed.unwrapped.game.bank.copy()
    fixed.reset(seed=9)
    np.testing.assert_array_equal(a, fixed.unwrapped.game.bank)


@pytest.mark.parametrize("rows", [2, 9, "6"])
def test_bad_max_rows(rows):
    with pytest.raises(ValueError, match="max_rows"):
        gym.make(ENV_ID, max_rows=rows)
