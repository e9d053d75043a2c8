"""SEMI/LaneShooter-AV-v0: the engine hum whenever the ship moves (the constant-sound failure mode)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _arcade_games_helpers import (
    assert_vector_matches_singles,
    single_and_batched,
    sounding,
    step_pair,
)

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.arcade.games.lane_shooter import BOTTOM_Y

ENV_ID = "SEMI/LaneShooter-AV-v0"


def test_hum_exactly_when_moving_and_events_sound_in_their_step():
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    rng = np.random.default_rng(1)
    env.reset(seed=0)
    seen: set[str] = set()
    hum_only: list[np.ndarray] = []
    for t in range(2500):
        pos, lives, shot, sector = (
            float(game.pos[0]),
            int(game.lives[0]),
            bool(game.shot[0]),
            int(game.sector[0]),
        )
        action = int(rng.choice(4, p=[0.2, 0.4, 0.2, 0.2]))
        obs, reward, term, trunc, info = env.step(action)
        ev = info["events"]
        seen.update(ev)
        assert ("engine" in ev) == (float(game.pos[0]) != pos), t  # the hum: the ship moved
        assert ("hit" in ev) == (reward > 0)
        assert ("death" in ev) == (game.lives[0] < lives)
        assert ("sector" in ev) == (game.sector[0] > sector)
        assert ("shot" in ev) == (not shot and action == 1)
        if "block" in ev:
            assert reward == 0 and not game.shot[0]
        audio = obs["audio"]
        assert bool(np.abs(audio).max() > 0) == bool(sounding(game, ev)), (t, ev)
        if ev == {"engine"}:
            hum_only.append(audio)
        if term or trunc:
            env.reset()
            hum_only = []  # a new reset draws a new hum
    assert seen == set(game.events), f"never saw {set(game.events) - seen}"
    # The hum is sustained (fills the whole window) and identical in every step it plays alone:
    # a constant sound pattern that tells nothing but "the agent moved".
    assert len(hum_only) > 10
    for h in hum_only:
        np.testing.assert_array_equal(h, hum_only[0])
    assert np.abs(hum_only[0][-100:]).max() > 0.05


def test_standing_still_is_silent_moving_hums():
    env = gym.make(ENV_ID)
    env.reset(seed=5)
    game = env.unwrapped.game
    game.spawn_clock[:] = np.inf  # an empty sky: nothing but the ship
    game.alive[:] = False
    game.pos[:] = game.target[:] = 2.0
    obs, *_, info = env.step(0)
    assert info["events"] == set() and not np.abs(obs["audio"]).any()
    obs, *_, info = env.step(2)
    assert info["events"] == {"engine"} and np.abs(obs["audio"]).max() > 0
    steps = 1
    while game.pos[0] != game.target[0]:
        obs, *_, info = env.step(0)  # the hop goes on by itself, and so does the hum
        assert info["events"] == {"engine"}
        steps += 1
    assert game.pos[0] == 3.0 and steps >= 3
    obs, *_, info = env.step(0)
    assert info["events"] == set() and not np.abs(obs["audio"]).any()


def test_hum_is_redrawn_per_reset_and_frozen_by_fixed_level():
    env = gym.make(ENV_ID, sound_design="per_seed")  # the default shares one design across seeds
    hums = []
    for seed in (0, 1):
        env.reset(seed=seed)
        g = env.unwrapped.game
        hums.append(g.bank[0, g.event_index["engine"]].copy())
    assert not np.array_equal(*hums)
    fixed = gym.make(ENV_ID, fixed_level=True, level_seed=2)
    fixed.reset(seed=0)
    g = fixed.unwrapped.game
    first = g.bank[0, g.event_index["engine"]].copy()
    fixed.reset(seed=9)
    np.testing.assert_array_equal(first, g.bank[0, g.event_index["engine"]])


def test_options_render_and_audio_history():
    env = gym.make(ENV_ID, render_mode="rgb_array", image_size=96, audio_history=5)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (96, 96, 3) and obs["audio"].shape == (5, 1024)
    obs, *_ = env.step(2)
    assert np.abs(obs["audio"][-1]).max() > 0 and not obs["audio"][:-1].any()
    assert env.render().shape == (256, 256, 3)
    with pytest.raises(ValueError, match="max_quota"):
        gym.make(ENV_ID, max_quota=2)


def test_vector_env_matches_single_envs_through_autoresets():
    assert_vector_matches_singles(ENV_ID, n_envs=3, steps=250)


def _pair(seed: int, **options):
    """A single game and a two-env batched game whose env 0 was reset like it (see the helpers)."""
    single, vec = single_and_batched(ENV_ID, seed, **options)
    return (single, vec), single.game, vec.game


def _step_both_and_compare(tw, ref, action: int, seen: set[str], where: str) -> None:
    """One step of both games; then env 0's rewards, frames, audio and state arrays must be equal."""
    step_pair(tw, ref, action, where)
    seen.update(tw.event_names(0))


def test_single_matches_batched_through_every_event_and_sector_ends():
    # Fire-heavy play with small sector quotas reaches every event, sector ends and speed-ups.
    envs, tw, ref = _pair(3, max_quota=8)
    rng = np.random.default_rng(3)
    seen: set[str] = set()
    for t in range(750):
        action = int(rng.choice(4, p=[0.1, 0.5, 0.2, 0.2]))
        _step_both_and_compare(tw, ref, action, seen, f"step {t} action {action}")
        if tw.lives[0] <= 0:
            for e in envs:
                e.reset()
    assert seen == set(tw.events) and tw.sector[0] >= 2 and tw.speed[0] > 0.35 * 1.1**2


def test_single_matches_batched_in_crowded_skies():
    # Rare states set up by hand: every slot taken when the spawn clock is due (no draw, the clock
    # stays due), two enemies in the shot's beam (the lower one is hit), rocks drawn over saucers.
    envs, tw, ref = _pair(11)
    for g in (tw, ref):
        g.pos[:] = g.target[:] = 2.0
        g.alive[:] = True
        g.lane[0] = [2, 2, 1, 1, 3, 0]
        g.kind[0] = [0, 1, 0, 1, 0, 1]
        g.ey[0] = [30.0, 38.0, 20.0, 20.5, 45.0, 12.0]
        g.spawn_clock[:] = 0.0
    seen: set[str] = set()
    full_and_due = overlapping = 0
    for t, action in enumerate([1, 0, 0, 0, 2, 0, 0, 1, 0, 0, 0, 3, 1] + [0, 1] * 30):
        full_and_due += bool(tw.alive.all() and tw.spawn_clock[0] <= 1.0)
        _step_both_and_compare(tw, ref, action, seen, f"step {t} action {action}")
        overlapping += bool(tw.alive[0, 2] and tw.alive[0, 3])
    assert {"shot", "hit", "block"} <= seen and full_and_due >= 3 and overlapping >= 10


def test_draws_after_many_sectors_when_enemies_fall_far_past_the_bottom():
    # After many sectors' speed-ups an enemy leaves the screen many rows past the bottom in one
    # step; both draws must still work (they used to index a row table out of bounds) and agree.
    envs, tw, ref = _pair(2)
    for g in (tw, ref):
        g.speed[:] = 0.6 * 1.1**30
        g.alive[0] = [True, False, True, False, False, False]
        g.lane[0] = [0, 1, 4, 2, 3, 0]
        g.ey[0] = [58.0, 0.0, 40.0, 0.0, 0.0, 0.0]
        g.pos[:] = g.target[:] = 2.0
    seen: set[str] = set()
    for t in range(3):
        _step_both_and_compare(tw, ref, 0, seen, f"step {t}")
    assert tw.ey[0, 0] > BOTTOM_Y + 8 and not tw.alive[0, 0]
    vec = gym.make_vec(ENV_ID, num_envs=2)
    vec.reset(seed=0)
    vec.unwrapped.game.ey[:] = 500.0  # dead enemies far down
    obs, *_ = vec.step(np.zeros(2, np.int64))
    assert obs["image"].shape == (2, 64, 64, 3)
