"""Checks every registered ``SEMI/`` environment must pass (gymnasium-robotics style)."""

from __future__ import annotations

import importlib.util
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import semi_envs

MODALITY_KINDS = set(semi_envs.MODALITY_KINDS)
ENV_IDS = semi_envs.registered_ids()
HAS_ALE = importlib.util.find_spec("ale_py") is not None


def _params():
    for env_id in ENV_IDS:
        marks = []
        if "-ALE-" in env_id and not HAS_ALE:
            marks.append(pytest.mark.skip(reason="ale-py not installed (pip install 'semi-gym[ale]')"))
        yield pytest.param(env_id, id=env_id, marks=marks)


def _assert_obs_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=f"observation key {key!r} differs")


def _rollout(env: gym.Env, seed: int, steps: int) -> list:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    trace = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        trace.append((obs, float(reward), terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
            trace.append(obs)
    return trace


def _assert_traces_equal(t1: list, t2: list) -> None:
    assert len(t1) == len(t2)
    for x, y in zip(t1, t2, strict=True):
        if isinstance(x, dict):
            _assert_obs_equal(x, y)
        else:
            _assert_obs_equal(x[0], y[0])
            assert x[1:] == y[1:]


@pytest.fixture(scope="module", params=list(_params()))
def env_id(request):
    return request.param


def test_check_env(env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_modalities_declared(env_id):
    env = gym.make(env_id)
    try:
        modalities = env.unwrapped.metadata.get("modalities")
        assert isinstance(env.observation_space, gym.spaces.Dict)
        assert isinstance(modalities, dict) and len(modalities) >= 2
        assert set(modalities.values()) <= MODALITY_KINDS
        assert set(modalities) <= set(env.observation_space.spaces)
    finally:
        env.close()


def test_seeded_reset_is_deterministic(env_id):
    env1, env2 = gym.make(env_id), gym.make(env_id)
    try:
        _assert_traces_equal(_rollout(env1, 123, 12), _rollout(env2, 123, 12))
    finally:
        env1.close()
        env2.close()


def test_pickles_and_resumes(env_id):
    env = gym.make(env_id)
    try:
        env.reset(seed=7)
        clone = pickle.loads(pickle.dumps(env))
        try:
            _assert_traces_equal(_rollout(env, 99, 5), _rollout(clone, 99, 5))
        finally:
            clone.close()
    finally:
        env.close()


def test_docstring_documents_spaces(env_id):
    doc = type(gym.make(env_id).unwrapped).__doc__ or ""
    for heading in ("## Observation Space", "## Action Space", "## Rewards"):
        assert heading in doc, f"{env_id}: class docstring lacks {heading!r}"
        section = doc.split(heading, 1)[1]
        assert "|" in section.split("##", 1)[0], f"{env_id}: {heading} has no table"
