"""One definition of the rules: the single game and env 0 of a batched game change alike.

Every game's rules are compiled kernels that loop over the envs; the single env runs them on
arrays of one env, the vector env on ``num_envs``. Two games are reset alike, a single one and a
batched one of two envs; both take the same actions (the batch's other env plays along), and after
every step the rewards, flags, frames, audio and every state array of env 0 must be equal.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _arcade_games_helpers import single_and_batched, step_pair
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401  (registers the ids)

ARCADE_IDS = sorted(
    i for i, spec in gym.registry.items()
    if i.startswith("SEMI/") and str(spec.entry_point).startswith("semi_envs.arcade.")
)


@pytest.mark.parametrize("env_id", ARCADE_IDS)
@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**31 - 2), action_seed=st.integers(0, 2**31 - 1))
def test_single_game_matches_env_0_of_a_batched_game(env_id: str, seed: int, action_seed: int) -> None:
    single_env, vec = single_and_batched(env_id, seed)
    single, batched = single_env.game, vec.game
    n = single_env.action_space.n
    # Uniform random play (drawn from a seed, so a failure shrinks fast to a small pair of seeds).
    actions = np.random.default_rng(action_seed).integers(n, size=400).tolist()
    frames_seen: set[bytes] = set()
    for t, a in enumerate(actions):
        _, term, trunc = step_pair(single, batched, a, f"{env_id} seed={seed} step {t} action {a}")
        frames_seen.add(single.frame().tobytes())
        if term or trunc:
            single_env.reset()
            vec.reset()
    # Not vacuous: the play must move things on screen. (Which events random play reaches depends
    # on the game; each game's own tests drive the rare branches on purpose.)
    assert len(frames_seen) >= 20, f"{env_id}: random play showed only {len(frames_seen)} distinct frames"
