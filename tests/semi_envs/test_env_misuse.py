"""semi_envs driven from outside: option names, checkers, wrapper-visible memory, validation."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import semi_envs  # noqa: F401


# ----------------------------------------------------------------------------- arcade: image_size
@pytest.mark.parametrize("make", [
    lambda **kw: gym.make("SEMI/Paddle-AV-v0", **kw),
    lambda **kw: gym.make_vec("SEMI/Paddle-AV-v0", num_envs=2, **kw),
])
def test_arcade_image_size(make):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make(image_size=80)
    assert env.observation_space["image"].shape[-3:] == (80, 80, 3)
    with pytest.raises(TypeError, match="size"):  # the old alias is gone: an unknown option
        make(size=72)


def test_one_image_size_option_across_env_families():
    import inspect

    from semi_envs.ale.atari_av import AtariAVEnv
    from semi_envs.arcade.games.paddle import PaddleEnv
    from semi_envs.fetch.rgbd import FetchRGBDEnv

    for cls in (PaddleEnv, AtariAVEnv, FetchRGBDEnv):
        assert "image_size" in inspect.signature(cls.__init__).parameters, cls


@pytest.mark.parametrize("env_id", ["SEMI/Paddle-AV-v0", "SEMI/FetchPush-RGBD-v0", "SEMI/MsPacman-ALE-AV-v0"])
@pytest.mark.parametrize("bad", [0, 64.0, (64,), (64, "a"), True, 5000])
def test_a_bad_image_size_gets_one_error_in_every_family(env_id, bad):
    if "ALE" in env_id:
        pytest.importorskip("ale_py")
    with pytest.raises(ValueError, match=r"image_size=.* must be an int or a \(height, width\) pair of ints, "
                                         r"each side in \[\d+, \d+\].* pixels\. Fix: e.g\. image_size="):
        gym.make(env_id, image_size=bad)


# ----------------------------------------------------------------------------- Fetch
FETCH = "SEMI/FetchPush-RGBD-v0"


def _fetch_ids():
    from semi_envs.fetch import FETCH_IDS

    return list(FETCH_IDS)


@pytest.mark.parametrize("include_state", [False, True])
@pytest.mark.parametrize("env_id", _fetch_ids())
def test_sb3_check_env_on_every_fetch_id(env_id, include_state):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id, image_size=32, include_state=include_state)
    sb3_checker.check_env(env, warn=False)  # warn=False: its advice that depth should be uint8
    env.close()


@pytest.mark.parametrize("include_state", [False, True])
def test_sb3_and_gymnasium_check_env_on_the_made_fetch_env(include_state):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    from gymnasium.utils.env_checker import check_env as gym_check_env

    env = gym.make(FETCH, image_size=32, include_state=include_state)
    for e in (env, env.unwrapped):
        sb3_checker.check_env(e, warn=False)
    assert hasattr(env, "compute_reward") == include_state
    assert hasattr(env.unwrapped, "compute_reward") == include_state
    env.close()
    env = gym.make(FETCH, image_size=32, include_state=include_state, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice to pass env.unwrapped; infinite state bounds
        gym_check_env(env)
    env.close()


def test_fetch_goal_methods_without_state_name_the_fix():
    env = gym.make(FETCH, image_size=32)
    with pytest.raises(AttributeError, match="include_state=True"):
        env.unwrapped.compute_reward(np.zeros(3), np.zeros(3), {})
    env.close()


@pytest.mark.parametrize("kwargs, match", [
    ({"camera": 3}, "camera must be a camera name"),
    ({"render_camera": 0}, "render_camera must be a camera name"),
    ({"include_state": "yes"}, "include_state must be True or False"),
    ({"gripper_rotation": 1}, "gripper_rotation must be True or False"),
])
def test_fetch_option_types(kwargs, match):
    with pytest.raises(TypeError, match=match + ".*Fix:"):
        gym.make(FETCH, **kwargs)


def test_mujoco_imported_first_without_mujoco_gl():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    code = ("import mujoco, gymnasium_robotics, gymnasium as gym, semi_envs\n"
            "env = gym.make('SEMI/FetchPush-RGBD-v0', image_size=32)\n"
            "obs, _ = env.reset(seed=0)\n"
            "assert obs['rgb'].std() > 0, 'blank image'\n"
            "print('rendered')\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "rendered" in out.stdout


# ----------------------------------------------------------------------------- ALE
@pytest.mark.parametrize("kwargs", [
    {"image_size": None, "max_pool": False},
    {"image_size": None, "max_pool": False, "grayscale": True},
    {"image_size": None},
    {},
])
def test_ale_observations_do_not_share_memory_across_steps(kwargs):
    pytest.importorskip("ale_py")
    env = gym.make("SEMI/Breakout-ALE-AV-v0", **kwargs)
    obs, _ = env.reset(seed=0)
    history = [obs]
    for _ in range(6):
        obs, *_ = env.step(env.action_space.sample())
        history.append(obs)
    for a, b in zip(history[:-1], history[1:], strict=True):
        for k in a:
            assert not np.shares_memory(a[k], b[k]), k
    env.close()
