"""FormationShooter: hits, march beat, bonus ship and deaths line up with screen and audio."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _arcade_games_helpers import single_and_batched, step_pair
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401
from semi_envs.arcade.games.formation_shooter import extents

ENV_ID = "SEMI/FormationShooter-AV-v0"


def _expected_audio(game, counts):
    w = np.minimum(counts, game.sound_cap).astype(np.float32)
    return np.clip((w[:, None] * game.bank[0]).sum(0), -1, 1)


@settings(max_examples=5)
@given(seed=st.integers(0, 10_000))
def test_audio_is_exactly_this_steps_events_and_silence_means_none(seed):
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(300):
        obs, reward, term, trunc, info = env.step(int(rng.integers(6)))
        np.testing.assert_allclose(obs["audio"], _expected_audio(game, game.counts[0]), atol=1e-6)
        assert bool(info["events"]) == bool(np.any(obs["audio"]))
        if term or trunc:
            env.reset()


def test_hit_removes_an_invader_scores_and_sounds_in_that_step():
    env = gym.make(ENV_ID, bombs=False)
    game = env.unwrapped.game
    obs, _ = env.reset(seed=2)
    hit = game.bank[0, game.event_index["hit"]]
    hits = 0
    for t in range(600):
        alive_before = int(game.alive[0].sum())
        obs, reward, term, trunc, info = env.step([1, 4, 5][t % 3])
        if "hit" in info["events"]:
            hits += 1
            assert int(game.alive[0].sum()) == alive_before - 1 or "wave" in info["events"]
            assert reward in (10, 20, 30) or "ufo_hit" in info["events"]
            assert float(obs["audio"] @ hit) / float(hit @ hit) > 0.5
        if term or trunc:
            break
    assert hits >= 5


def _beat_gaps(env, steps):
    beats = []
    for t in range(steps):
        obs, *_, info = env.step(0)
        if "march" in info["events"]:
            assert np.any(obs["audio"])
            beats.append(t)
    return np.diff(beats)


def test_march_beat_quickens_as_invaders_fall():
    env = gym.make(ENV_ID, bombs=False)
    game = env.unwrapped.game
    env.reset(seed=4)
    full = _beat_gaps(env, 80)
    # Shoot down three quarters of the formation (through the state, to keep the test short).
    alive = np.flatnonzero(game.alive[0])
    keep = alive[: max(1, len(alive) // 4)]
    game.alive[0] = False
    game.alive[0].reshape(-1)[keep] = True
    game.n_alive[0] = len(keep)
    thin = _beat_gaps(env, 80)
    assert len(full) >= 5 and len(thin) > len(full)
    assert thin[1:].mean() < full.mean()


def test_bonus_ship_sounds_every_step_it_is_on_screen():
    env = gym.make(ENV_ID, bombs=False)
    game = env.unwrapped.game
    from semi_envs.arcade.games.formation_shooter import UFO_C, UFO_Y

    flying = 0
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        for _ in range(800):
            obs, reward, term, trunc, info = env.step(0)
            visible = bool((obs["image"][UFO_Y : UFO_Y + 2] == game.palettes[0, UFO_C]).all(-1).any())
            assert visible == ("ufo" in info["events"])
            flying += visible
            if term or trunc:
                break
        if flying > 20:
            break
    assert flying > 20


def test_bomb_death_loses_a_life_with_its_sound():
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    env.reset(seed=1)
    death = game.bank[0, game.event_index["death"]]
    deaths = 0
    for _ in range(3000):
        lives = game.lives[0]
        obs, reward, term, trunc, info = env.step(0)
        if "death" in info["events"]:
            deaths += 1
            assert info["lives"] < lives
            assert float(obs["audio"] @ death) / float(death @ death) > 0.5
        if term or trunc:
            break
    assert deaths >= 1


def test_bad_bombs_option():
    with pytest.raises(TypeError, match="bombs"):
        gym.make(ENV_ID, bombs="no")


# ---------------------------------------------------------------- single and batched games alike
# tests/semi_envs/arcade/test_arcade_single_vs_batched.py checks random play with the default options; these tests
# drive the branches random play seldom reaches (no bombs, a cleared wave, an invasion) and compare
# the single game with env 0 of a two-env batched game after every step.


def _pair(seed, **kwargs):
    """A single game and a two-env batched game whose env 0 was reset like it (see the helpers)."""
    single, vec = single_and_batched(ENV_ID, seed, **kwargs)
    return single.game, vec.game


def _thin(game, keep):
    """Leave only the living invaders at flat indices ``keep`` (the same edit on either path)."""
    alive = np.flatnonzero(game.alive[0])[keep]
    game.alive[0] = False
    game.alive[0].reshape(-1)[alive] = True
    game.n_alive[0] = len(alive)
    extents(0, game.s)


def _step_both(single, ref, action, where):
    out = step_pair(single, ref, action, where)
    return single.event_names(0), out[1]


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**31 - 2), bombs=st.booleans(), data=st.data())
def test_single_matches_batched_with_and_without_bombs(seed, bombs, data):
    single, ref = _pair(seed, bombs=bombs)
    actions = data.draw(st.lists(st.sampled_from([0, 1, 2, 3, 4, 4, 5, 5]), min_size=300, max_size=300))
    seen, dropped = set(), False
    for t, a in enumerate(actions):
        events, done = _step_both(single, ref, a, f"seed={seed} bombs={bombs} step {t}")
        seen.update(events)
        dropped = dropped or bool(single.bomb_on.any())
        if done:
            break
    assert "march" in seen
    assert bombs or not dropped  # bombs=False: the invaders never shoot back


def test_single_matches_batched_through_a_cleared_wave():
    single, ref = _pair(5, bombs=False)
    for game in (single, ref):
        _thin(game, [0, -1])  # two invaders, the corners of the formation
    wave_at = None
    for t in range(400):
        target = int(ref.fx[0] + ref.left_off[0]) + 2  # aim at the leftmost living column
        cannon = int(ref.px[0]) + 2
        a = 1 if abs(cannon - target) <= 1 else (4 if cannon < target else 5)
        events, _ = _step_both(single, ref, a, f"step {t}")
        if "wave" in events:
            wave_at = t
            break
    assert wave_at is not None, "aimed fire should clear a two-invader formation"
    assert single.n_alive[0] == single.n_total[0] >= 15  # a new full formation
    for t in range(30):  # and the new wave plays alike
        _step_both(single, ref, [0, 1, 2, 3, 4, 5][t % 6], f"after the wave, step {t}")


def test_single_matches_batched_through_an_invasion():
    single, ref = _pair(3, bombs=False)
    for game in (single, ref):
        _thin(game, [-1])  # one invader left: the formation marches at full speed
    for t in range(2000):
        events, done = _step_both(single, ref, 0, f"step {t}")
        if done:
            break
    assert done and "death" in events and single.lives[0] == 0
    assert single.fy[0] + single.bottom_off[0] >= 47  # the formation reached the shields
