"""An env's saved state continues exactly as the env that saved it (:mod:`semi_envs.env_state`)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import semi_envs
from semi_envs.env_state import get_wrapped_state, has_state, set_wrapped_state

WITH_STATE = ["SEMI/FetchPush-RGBD-v0", "SEMI/FetchPush-RGBDA-v0", "SEMI/FetchPush3-RGBD-v0",
              "SEMI/FetchPickAndPlace-RGBD-v0", "SEMI/Paddle-AV-v0", "SEMI/MazeChase-AV-v0", "SEMI/Rooms-AV-v0"]


def _same(a, b) -> None:
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("env_id", WITH_STATE)
def test_a_restored_env_continues_as_the_original(env_id):
    kwargs = {"image_size": 32} if "Fetch" in env_id else {}
    a, b = gym.make(env_id, **kwargs), gym.make(env_id, **kwargs)
    assert has_state(a)
    a.action_space.seed(0)
    a.reset(seed=3)
    b.reset(seed=99)  # another episode entirely
    for _ in range(37):  # mid-episode (Fetch: 50 steps)
        obs, *_ = a.step(a.action_space.sample())
    state = pickle.loads(pickle.dumps(get_wrapped_state(a)))  # what a checkpoint writes
    _same(obs, set_wrapped_state(b, state))
    actions = [a.action_space.sample() for _ in range(40)]  # across the episode's end
    for act in actions:
        out_a, out_b = a.step(act), b.step(act)
        _same(out_a[0], out_b[0])
        assert out_a[1:4] == out_b[1:4]
        assert set(out_a[4]) == set(out_b[4])
        if out_a[2] or out_a[3]:
            _same(a.reset()[0], b.reset()[0])  # the next episode too: the generators were restored
    a.close(), b.close()


def test_a_state_into_an_env_built_otherwise_is_refused():
    a = gym.make("SEMI/Paddle-AV-v0")
    b = gym.make("SEMI/Paddle-AV-v0", max_episode_steps=None, disable_env_checker=True)
    a.reset(seed=0)
    b.reset(seed=0)
    with pytest.raises(ValueError, match="wrappers.*Fix: build the env as the one that saved it"):
        set_wrapped_state(b, get_wrapped_state(a))


def test_envs_without_the_protocol_say_so():
    env = gym.make("CartPole-v1")
    assert not has_state(env)
    with pytest.raises(TypeError, match="replay its actions"):
        get_wrapped_state(env)
    assert semi_envs.registered_ids()
