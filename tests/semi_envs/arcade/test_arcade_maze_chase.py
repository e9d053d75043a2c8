"""MazeChase: events line up with the screen and with that very step's audio."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _arcade_games_helpers import single_and_batched, step_pair
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401
from semi_envs.arcade.games.maze_chase import FLOOR, FRIGHT, MANHATTAN, PELLET, PELLET_PIX, PLAYER_C
from semi_envs.arcade.raster import put_pixels

ENV_ID = "SEMI/MazeChase-AV-v0"


def _expected_audio(game, counts: np.ndarray) -> np.ndarray:
    """What the step's audio must be: each event's own bank waveform, added, clipped."""
    w = np.minimum(counts, game.sound_cap).astype(np.float32)
    return np.clip((w[:, None] * game.bank[0]).sum(0), -1, 1)


def _count_color(image: np.ndarray, rgb: np.ndarray) -> int:
    return int((image == rgb).all(-1).sum())


@settings(max_examples=6)
@given(seed=st.integers(0, 10_000))
def test_every_step_sounds_exactly_its_events_and_silence_means_none(seed):
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    obs, info = env.reset(seed=seed)
    assert not np.any(obs["audio"])
    rng = np.random.default_rng(seed)
    heard = set()
    for _ in range(250):
        obs, reward, term, trunc, info = env.step(int(rng.integers(5)))
        counts = game.counts[0].copy()
        np.testing.assert_allclose(obs["audio"], _expected_audio(game, counts), atol=1e-6)
        if not info["events"]:
            assert not np.any(obs["audio"]), "no event, so the step must be silent"
        else:
            assert np.abs(obs["audio"]).max() > 0.05, info["events"]
            heard.update(info["events"])
        if term or trunc:
            obs, info = env.reset()
    assert "pellet" in heard


def test_pellet_eaten_scores_sounds_in_that_step_and_is_gone_from_the_screen():
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    eaten: list[int] = []  # cells whose pellet was eaten in this episode
    checked = 0
    for _ in range(400):
        obs, reward, term, trunc, info = env.step(int(rng.integers(1, 5)))
        if term or trunc or "clear" in info["events"] or "death" in info["events"]:
            obs, _ = env.reset()
            eaten = []
            continue
        if info["events"] == {"pellet"}:
            assert reward == 10
            np.testing.assert_array_equal(obs["audio"], game.bank[0, game.event_index["pellet"]])
            eaten.append(int(game.pos[0]))
            checked += 1
        # Every eaten cell that no actor covers shows the floor at its pellet spot.
        covered = {int(game.pos[0]), *game.cpos[0].tolist()}
        for cell in eaten:
            if cell not in covered:
                y, x = divmod(int(PELLET_PIX[cell]) + 65, 64)
                assert not np.array_equal(obs["image"][y, x], game.palettes[0, PELLET])
    assert checked >= 5


def test_death_loses_a_life_on_screen_and_plays_the_death_sound_that_step():
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    death = game.event_index["death"]
    deaths = 0
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(600):
            lives_px = _count_color(obs["image"][:2], game.palettes[0, PLAYER_C])
            obs, reward, term, trunc, info = env.step(int(rng.integers(5)))
            if "death" in info["events"]:
                deaths += 1
                assert _count_color(obs["image"][:2], game.palettes[0, PLAYER_C]) < lives_px
                bank = game.bank[0, death]
                # The death sound is in this window: it correlates with its bank waveform.
                corr = float(obs["audio"] @ bank) / float(bank @ bank)
                assert corr > 0.5
            if term or trunc:
                assert info["lives"] == 0 or trunc
                break
        if deaths >= 3:
            break
    assert deaths >= 3


def test_power_pellet_turns_chasers_blue_on_screen_and_edible_for_points():
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    ate = False
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(800):
            blue_before = _count_color(obs["image"], game.palettes[0, FRIGHT]) > 0
            obs, reward, term, trunc, info = env.step(int(rng.integers(5)))
            if "power" in info["events"]:
                assert _count_color(obs["image"], game.palettes[0, FRIGHT]) > 0
            if "eat_chaser" in info["events"]:
                assert reward >= 200 and blue_before
                ate = True
                break
            if term or trunc:
                break
        if ate:
            break
    assert ate


def test_sound_design_differs_between_events_and_resets():
    env = gym.make(ENV_ID, sound_design="per_seed")  # the default shares one design across seeds
    game = env.unwrapped.game
    env.reset(seed=0)
    bank = game.bank[0].copy()
    assert all(not np.array_equal(bank[a], bank[b]) for a in range(len(bank)) for b in range(a))
    assert np.all(np.abs(bank).max(-1) > 0.1), "every maze event has a sound"
    env.reset(seed=1)
    assert not np.array_equal(bank, game.bank[0])


@pytest.mark.parametrize("n", [0, 5, 2.0, True])
def test_bad_n_chasers(n):
    with pytest.raises(ValueError, match="n_chasers"):
        gym.make(ENV_ID, n_chasers=n)


def test_n_chasers_option_and_vector_equivalence_through_autoresets():
    env = gym.make(ENV_ID, n_chasers=1)
    env.reset(seed=0)
    assert env.unwrapped.game.cpos.shape == (1, 1)
    _assert_vector_matches_singles(ENV_ID, steps=250)


def _assert_vector_matches_singles(env_id: str, n: int = 3, steps: int = 200, seed: int = 4) -> None:
    vec = gym.make_vec(env_id, num_envs=n)
    singles = [gym.make(env_id) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(obs["image"][i], s.reset(seed=seed + i)[0]["image"])
    rng = np.random.default_rng(0)
    pending = np.zeros(n, bool)
    ends = 0
    for _ in range(steps):
        a = rng.integers(vec.single_action_space.n, size=n)
        obs, rew, term, trunc, info = vec.step(a)
        for i, s in enumerate(singles):
            if pending[i]:
                so, si = s.reset()
                sr = 0.0
            else:
                so, sr, st_, sx, si = s.step(int(a[i]))
                assert (bool(term[i]), bool(trunc[i])) == (st_, sx)
            np.testing.assert_array_equal(obs["image"][i], so["image"])
            np.testing.assert_array_equal(obs["audio"][i], so["audio"])
            assert rew[i] == sr and info["events"][i] == si["events"]
        pending = term | trunc
        ends += int(pending.sum())
    assert ends >= 1, "the comparison should cross at least one autoreset"


def _few_pellets_left(game) -> None:
    """Keep only the 3 pellets nearest the player (a power pellet among them): clears come quickly."""
    pellets = game.pellets[0]
    cells = np.flatnonzero(pellets)
    near = cells[np.argsort(MANHATTAN[game.pos[0], cells], kind="stable")[:2]]
    power = cells[pellets[cells] == 2][:1]
    keep = np.union1d(near, power)
    gone = np.setdiff1d(cells, keep)
    pellets[gone] = 0
    put_pixels(game.background, (PELLET_PIX[gone][:, None] + np.array([0, 1, 64, 65])).ravel(), game.packed[0, FLOOR])
    game.left[0] = len(keep)
    game.fruit_next[0] = len(keep) - 1  # the first pellet eaten brings the fruit


def _towards_pellets(game, rng: np.random.Generator) -> int:
    """Mostly the action that gets nearest to a pellet, sometimes a random one."""
    cells = np.flatnonzero(game.pellets[0])
    pos = int(game.pos[0])
    if rng.random() < 0.25 or not len(cells):
        return int(rng.integers(5))
    dist = [MANHATTAN[game.step_table[0, pos, d], cells].min() if game.step_table[0, pos, d] != pos else 999 for d in range(4)]
    return int(np.argmin(dist)) + 1


@pytest.mark.parametrize("n_chasers", [1, 4])
def test_single_game_matches_a_batched_game_through_clears_fruit_and_deaths(n_chasers):
    """The single game and env 0 of a batched game change every state array alike.

    tests/semi_envs/arcade/test_arcade_single_vs_batched.py checks random play; this drives both through the rare
    branches (maze cleared and regenerated, fruit spawned and eaten, chasers eaten, deaths) on purpose.
    """
    seen: set[str] = set()
    for seed in range(3):
        single_env, vec = single_and_batched(ENV_ID, seed, n_chasers=n_chasers)
        single, ref = single_env.game, vec.game
        _few_pellets_left(single)
        _few_pellets_left(ref)
        rng = np.random.default_rng(seed)
        for t in range(300):
            a = _towards_pellets(single, rng)
            r1 = step_pair(single, ref, a, f"seed {seed} step {t} action {a}")
            seen.update(single.event_names(0))
            if r1[1] or r1[2]:
                single_env.reset()
                vec.reset()
    rare = {"pellet", "power", "clear", "fruit_spawn", "death"} | ({"eat_chaser", "fruit"} if n_chasers == 4 else set())
    assert rare <= seen, f"the drive should reach every branch: {sorted(rare - seen)} missing"
