"""Shared checks for the wave shooter, lane shooter and rooms tests."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def sounding(game, events: list[str]) -> list[str]:
    """The events among ``events`` that have a sound in ``game``."""
    return [
        e for e in events if game.event_sounds.get(e, e if e in game.sounds else None) is not None
    ]


def assert_vector_matches_singles(
    env_id: str, n_envs: int = 3, steps: int = 250, seed: int = 10
) -> int:
    """Batched env i == single env seeded seed + i, through autoresets; returns episodes seen."""
    vec = gym.make_vec(env_id, num_envs=n_envs)
    singles = [gym.make(env_id) for _ in range(n_envs)]
    obs, _ = vec.reset(seed=seed)
    for i, s in enumerate(singles):
        so, _ = s.reset(seed=seed + i)
        np.testing.assert_array_equal(obs["image"][i], so["image"])
    rng = np.random.default_rng(0)
    pending = np.zeros(n_envs, bool)
    episodes = 0
    for _ in range(steps):
        a = rng.integers(vec.single_action_space.n, size=n_envs)
        obs, rew, term, trunc, info = vec.step(a)
        for i, s in enumerate(singles):
            if pending[i]:  # NEXT_STEP autoreset: this step was env i's reset
                so, si = s.reset()
                sr = 0.0
            else:
                so, sr, st, sx, si = s.step(int(a[i]))
                assert bool(term[i]) == st and bool(trunc[i]) == sx
            np.testing.assert_array_equal(obs["image"][i], so["image"])
            np.testing.assert_array_equal(obs["audio"][i], so["audio"])
            assert (
                rew[i] == sr
                and info["score"][i] == si["score"]
                and info["events"][i] == si["events"]
            )
        pending = term | trunc
        episodes += int(pending.sum())
    return episodes


# Per-env arrays of the engine that a single game and a batched game's env 0 must share.
_ENGINE_ARRAYS = ("score", "lives", "steps", "counts", "terminated", "palettes", "incongruent", "_rstate", "audio", "bank")


def single_and_batched(env_id: str, seed: int, **options):
    """A single game (``B = 1``) and a batched game (``B = 2``) whose env 0 was reset like it.

    Both run the game's one compiled definition of the rules, at two batch sizes; env 1 of the
    batch (seeded ``seed + 1``) plays along with other actions. Returns ``(single_env, vec_env)``
    (unwrapped); their games are ``.game``.
    """
    single = gym.make(env_id, **options).unwrapped
    single.reset(seed=seed)
    vec = gym.make_vec(env_id, num_envs=2, **options)
    vec.reset(seed=seed)
    return single, vec


def step_pair(single, batched, action: int, where: str) -> tuple[float, bool, bool]:
    """Step both games (env 1 of the batch with another action); env 0 must equal the single game.

    Compares rewards, flags, frames, audio and every state array after the step; returns the
    single game's ``(reward, terminated, truncated)``.
    """
    out = single.step_one(action)
    n = len(single.actions)
    reward, term, trunc = batched.step(np.array([action, (action + 1) % n]))
    assert out == (float(reward[0]), bool(term[0]), bool(trunc[0])), where
    np.testing.assert_array_equal(single.frame()[0], batched.frame()[0], err_msg=f"{where}: frame")
    for key in (*type(single).state, *_ENGINE_ARRAYS):
        x, y = getattr(single, key), getattr(batched, key)
        assert x.dtype == y.dtype, f"{where}: {key} dtype"
        np.testing.assert_array_equal(x[0], y[0], err_msg=f"{where}: {key}")
    assert single.rngs[0].bit_generator.state == batched.rngs[0].bit_generator.state, where
    return out
