"""Scalar twins (``update_one`` / ``draw_one``) change the game exactly as the batched hooks do.

Two single games are reset alike; one is stepped through the twins (the single env's path), the
other through ``step``/``draw`` on 1-element arrays (the vector env's path). After every step all
state arrays (values and dtypes), event counts, random streams, audio and frames must be equal.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.arcade.engine import ArcadeGame

ARCADE_IDS = sorted(
    i for i, spec in gym.registry.items()
    if i.startswith("SEMI/") and str(spec.entry_point).startswith("semi_envs.arcade.")
)


def _has_twin(game: ArcadeGame) -> bool:
    cls = type(game)
    return cls.update_one is not ArcadeGame.update_one or cls.draw_one is not ArcadeGame.draw_one


def _assert_same_state(a: ArcadeGame, b: ArcadeGame, where: str) -> None:
    va, vb = vars(a), vars(b)
    assert va.keys() == vb.keys(), where
    for key, x in va.items():
        y = vb[key]
        if isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray) and x.dtype == y.dtype, f"{where}: {key} dtype {x.dtype} vs {getattr(y, 'dtype', type(y))}"
            np.testing.assert_array_equal(x, y, err_msg=f"{where}: {key}")
        elif key == "rngs":
            assert [r.bit_generator.state for r in x] == [r.bit_generator.state for r in y], where
        elif isinstance(x, (int, float, bool, str, type(None))):
            assert x == y, f"{where}: {key} {x!r} vs {y!r}"


def _frame_batched(game: ArcadeGame) -> np.ndarray:
    canvas = np.empty((1, *game.canvas_shape, 3), np.uint8)
    game.draw(canvas)
    return canvas


@pytest.mark.parametrize("env_id", ARCADE_IDS)
@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), action_seed=st.integers(0, 2**31 - 1))
def test_scalar_twins_match_the_batched_update_and_draw(env_id: str, seed: int, action_seed: int) -> None:
    twin_env = gym.make(env_id).unwrapped
    if not _has_twin(twin_env.game):
        pytest.skip(f"{env_id} has no scalar twin: its single env runs the batched hooks")
    ref_env = gym.make(env_id).unwrapped
    twin_env.reset(seed=seed)
    ref_env.reset(seed=seed)
    tw, ref = twin_env.game, ref_env.game
    n = twin_env.action_space.n
    # Uniform random play (drawn from a seed, so a failure shrinks fast to a small pair of seeds).
    actions = np.random.default_rng(action_seed).integers(n, size=400).tolist()
    frames_seen: set[bytes] = set()
    for t, a in enumerate(actions):
        r1, te1, tr1 = tw.step_one(a)
        r2, te2, tr2 = ref.step(np.array([a]))
        where = f"{env_id} seed={seed} step {t} action {a}"
        assert (r1, te1, tr1) == (float(r2[0]), bool(te2[0]), bool(tr2[0])), where
        np.testing.assert_array_equal(tw.audio, ref.audio, err_msg=where)
        frame = tw.frame()
        np.testing.assert_array_equal(frame, _frame_batched(ref), err_msg=where)
        frames_seen.add(frame.tobytes())
        _assert_same_state(tw, ref, where)
        if te1 or tr1:
            twin_env.reset()
            ref_env.reset()
    # Not vacuous: the play must move things on screen. (Which events random play reaches depends
    # on the game; each game's own tests drive its twin through every event on purpose.)
    assert len(frames_seen) >= 20, f"{env_id}: random play showed only {len(frames_seen)} distinct frames"
