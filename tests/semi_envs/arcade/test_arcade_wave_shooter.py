"""SEMI/WaveShooter-AV-v0: events match what happens on screen, and each sounds in its own step."""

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
from semi_envs.arcade.games import wave_shooter as ws

ENV_ID = "SEMI/WaveShooter-AV-v0"


def test_registered_with_vector_entry_point():
    spec = gym.spec(ENV_ID)
    assert spec.vector_entry_point.endswith("wave_shooter:WaveShooterVectorEnv")
    env = gym.make(ENV_ID)
    assert env.action_space.n == 6 and env.unwrapped.game.actions[1] == "FIRE"


def test_events_are_what_happened_and_sound_in_that_step():
    env = gym.make(ENV_ID)
    game = env.unwrapped.game
    rng = np.random.default_rng(0)
    seen: set[str] = set()
    env.reset(seed=0)
    for t in range(2500):
        before = {
            "alive": int(game.alive.sum()),
            "lives": int(game.lives[0]),
            "hp": int(game.hp.sum()),
            "shot": bool(game.shot[0]),
            "wave": int(game.wave[0]),
            "bombs": int(game.bomb.sum()),
        }
        action = int(rng.choice([1, 4, 5, 2, 3], p=[0.4, 0.2, 0.2, 0.1, 0.1]))
        obs, reward, term, trunc, info = env.step(action)
        ev = info["events"]
        seen.update(ev)
        # each event is a change of state in this very step
        assert ("hit" in ev) == (reward > 0)
        assert ("death" in ev) == (game.lives[0] < before["lives"])
        assert ("damage" in ev) == (game.hp.sum() < before["hp"])
        assert ("wave" in ev) == (game.wave[0] > before["wave"])
        assert ("shot" in ev) == (not before["shot"] and action in (1, 4, 5))
        if "destroyed" in ev:
            assert "damage" in ev
        if "bomb" in ev and "death" not in ev:  # a lost cannon clears the sky of bombs
            assert game.bomb.sum() >= 1
        # ... and its sound is in this step's audio; silence means no event
        loud = bool(np.abs(obs["audio"]).max() > 0)
        assert loud == bool(sounding(game, ev)), (t, ev)
        if term or trunc:
            env.reset()
    assert seen == set(game.events), f"the rollout never produced {set(game.events) - seen}"


def test_last_building_falling_ends_the_game_with_its_sounds():
    env = gym.make(ENV_ID)
    env.reset(seed=3)
    g = env.unwrapped.game
    g.alive[:] = False
    g.alive[0, 0] = True
    g.ey[0, 0] = 10.0  # one raider far from the shot line keeps the wave going
    g.hp[0] = 0
    g.hp[0, 0] = 1
    g.bomb[0] = False
    g.bomb[0, 1] = True
    g.bx[0, 1] = g.bld_x0[0, 0]
    g.by[0, 1] = ws.GROUND_Y - 1.5
    obs, reward, term, trunc, info = env.step(0)
    assert term and {"damage", "destroyed"} <= set(info["events"])
    assert np.abs(obs["audio"]).max() > 0


def test_levels_and_sounds_are_drawn_per_reset_unless_fixed():
    env = gym.make(ENV_ID, sound_design="per_seed")  # the default shares one design across seeds
    layouts, banks = set(), []
    for seed in range(6):
        env.reset(seed=seed)
        g = env.unwrapped.game
        layouts.add((tuple(g.bld_x0[0]), tuple(g.hp[0])))
        banks.append(g.bank[0, g.event_index["hit"]].copy())
    assert len(layouts) > 3
    assert not np.array_equal(banks[0], banks[1])
    fixed = gym.make(ENV_ID, fixed_level=True, level_seed=4)
    fixed.reset(seed=0)
    first = fixed.unwrapped.game.bld_x0.copy()
    fixed.reset(seed=1)
    np.testing.assert_array_equal(first, fixed.unwrapped.game.bld_x0)


def test_vector_env_matches_single_envs_through_autoresets():
    assert_vector_matches_singles(ENV_ID, n_envs=3, steps=250)


def test_bad_options_raise():
    with pytest.raises(ValueError, match="max_buildings"):
        gym.make(ENV_ID, max_buildings=7)
    with pytest.raises(TypeError, match="unknown option"):
        gym.make(ENV_ID, n_raiders=3)


# ---------------------------------------------------------------- single and batched games alike
# tests/semi_envs/arcade/test_arcade_single_vs_batched.py checks random play; these set up the rare branches (wave
# cleared, last building down, cannon hit, bounce, due clock with nobody to drop) on purpose.


def _pair(seed: int = 5):
    """A single game and a two-env batched game whose env 0 was reset like it (see the helpers)."""
    single, vec = single_and_batched(ENV_ID, seed)
    return single.game, vec.game


def _assert_step(tw, ref, action: int, where: str) -> list[str]:
    step_pair(tw, ref, action, where)
    return tw.event_names(0)


def _quiet(g) -> None:
    """No bombs for a long while, none in the air, no shot: a scenario sets what it needs."""
    g.bomb_clock[0] = 1000.0
    g.bomb[0] = False
    g.shot[0] = False


def _one_raider(g, x: float = 20.0, y: float = 30.0, vx: float = 0.5) -> None:
    g.alive[0] = False
    g.alive[0, 0] = True
    g.ex[0, 0], g.ey[0, 0], g.vx[0] = x, y, vx


def _last_raider_shot(g) -> None:
    _quiet(g)
    # The shot moves from row 34 to 30: it ends above the raider (rows 35-37) but swept through it.
    _one_raider(g, y=35.0)
    g.shot[0], g.sx[0], g.sy[0] = True, 22.0, 34.0


def _last_raider_shot_as_last_building_falls(g) -> None:
    _last_raider_shot(g)
    g.hp[0] = 0
    g.hp[0, 0] = 1
    g.bomb[0, 1], g.bx[0, 1], g.by[0, 1] = True, float(g.bld_x0[0, 0]), ws.GROUND_Y - 1.5


def _cannon_hit_while_a_bomb_lands(g) -> None:
    _quiet(g)
    _one_raider(g, y=20.0)
    g.bomb[0, 0], g.bx[0, 0], g.by[0, 0] = True, float(int(g.px[0]) + 2), ws.PLAYER_Y - 1.0
    g.bomb[0, 1], g.bx[0, 1], g.by[0, 1] = True, float(g.bld_x0[0, 0]), ws.GROUND_Y - 1.5


def _two_bombs_on_one_building(g) -> None:
    _quiet(g)
    _one_raider(g, y=20.0)
    g.hp[0, 0] = 2
    for j in (1, 2):
        g.bomb[0, j], g.bx[0, j], g.by[0, j] = True, float(g.bld_x0[0, 0] + j), ws.GROUND_Y - 1.5


def _bomb_on_a_fallen_building(g) -> None:
    _quiet(g)
    _one_raider(g, y=20.0)
    g.hp[0, 0] = 0
    g.bomb[0, 1], g.bx[0, 1], g.by[0, 1] = True, float(g.bld_x0[0, 0]), ws.GROUND_Y - 1.5


def _bounce_with_one_raider_entering(g) -> None:
    _quiet(g)
    _one_raider(g, x=ws.X_MAX - 0.1, y=20.0, vx=0.5)
    g.alive[0, 1], g.ex[0, 1], g.ey[0, 1] = True, 30.0, 2.0  # still coming down: no drop


def _clock_due_but_all_entering(g) -> None:
    _quiet(g)
    _one_raider(g, y=-8.0)
    g.bomb_clock[0] = 0.5


SCENARIOS = {
    "last raider shot: bonus and a new wave": (_last_raider_shot, {"hit", "wave"}, set()),
    "last building falls: game over, no new wave": (
        _last_raider_shot_as_last_building_falls, {"hit", "damage", "destroyed"}, {"wave"}),
    "cannon hit clears the sky: no damage": (_cannon_hit_while_a_bomb_lands, {"death"}, {"damage"}),
    "two bombs fell one building": (_two_bombs_on_one_building, {"damage", "destroyed"}, {"death"}),
    "a fallen building takes no damage": (_bomb_on_a_fallen_building, set(), {"damage", "destroyed"}),
    "bounce drops only settled raiders": (_bounce_with_one_raider_entering, set(), {"bomb"}),
    "clock due, nobody can drop": (_clock_due_but_all_entering, set(), {"bomb"}),
}  # fmt: skip


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_single_matches_batched_in_rare_branches(name):
    setup, must, must_not = SCENARIOS[name]
    tw, ref = _pair()
    setup(tw)
    setup(ref)
    before = {"lives": int(tw.lives[0]), "hp": tw.hp[0].copy(), "ey": tw.ey[0].copy(), "stream": tw._rstate[0],
              "kind": int(tw.kind[0])}  # fmt: skip
    events = set(_assert_step(tw, ref, ws.NOOP, f"{name}, step 0"))
    assert must <= events and not must_not & events, (name, events)
    if setup is _last_raider_shot:
        assert tw.wave[0] == 1 and tw.alive[0].sum() >= 3
        assert tw.score[0] == 10 * (1 + before["kind"]) + 5 * before["hp"].sum()  # the hit, then the bonus
    elif setup is _last_raider_shot_as_last_building_falls:
        assert tw.terminated[0] and tw.wave[0] == 0 and not tw.alive[0].any()
    elif setup is _cannon_hit_while_a_bomb_lands:
        assert tw.lives[0] == before["lives"] - 1 and not tw.bomb[0].any()
        np.testing.assert_array_equal(tw.hp[0], before["hp"])
    elif setup is _two_bombs_on_one_building:
        assert tw.hp[0, 0] == 0 and tw.counts[0, tw.event_index["destroyed"]] == 1 and not tw.terminated[0]
    elif setup is _bomb_on_a_fallen_building:
        np.testing.assert_array_equal(tw.hp[0], before["hp"])
        assert not tw.bomb[0].any()  # the bomb hit the ground
    elif setup is _bounce_with_one_raider_entering:
        assert tw.vx[0] == -0.5
        assert tw.ey[0, 0] == min(before["ey"][0] + tw.drop[0], ws.BAND_BOTTOM) and tw.ey[0, 1] == 3.5
    else:
        assert tw.bomb_clock[0] == -0.5 and tw._rstate[0] == before["stream"]  # no number drawn
    for t in range(1, 40):  # ... and they stay in step afterwards
        _assert_step(tw, ref, (ws.FIRE, ws.RIGHT, ws.LEFTFIRE, ws.NOOP)[t % 4], f"{name}, step {t}")
        if tw.terminated[0] or tw.lives[0] <= 0:
            break


def test_single_matches_batched_over_long_fire_heavy_play():
    """Fire-heavy play clears waves and loses lives: the single and the batched game agree all the way."""
    tw, ref = _pair(seed=1)
    rng = np.random.default_rng(1)
    seen: set[str] = set()
    for t in range(360):
        action = int(rng.choice([1, 4, 5, 2, 3, 0], p=[0.4, 0.2, 0.2, 0.08, 0.08, 0.04]))
        seen.update(_assert_step(tw, ref, action, f"step {t}"))
        assert not (tw.terminated[0] or tw.lives[0] <= 0), "the play should last the whole test"
    assert {"shot", "hit", "bomb", "damage", "destroyed", "wave"} <= seen, seen
