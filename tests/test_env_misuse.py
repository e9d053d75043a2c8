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
def test_arcade_image_size_and_its_deprecated_alias(make):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make(image_size=80)
    assert env.observation_space["image"].shape[-3:] == (80, 80, 3)
    with pytest.warns(FutureWarning, match="'size' is deprecated.*Fix: pass image_size=72"):
        old = make(size=72)
    assert old.observation_space["image"].shape[-3:] == (72, 72, 3)
    with pytest.raises(TypeError, match="both image_size=80 and its deprecated alias size=72"):
        make(image_size=80, size=72)


def test_one_image_size_option_across_env_families():
    import inspect

    from semi_envs.ale.atari_av import AtariAVEnv
    from semi_envs.arcade.games.paddle import PaddleEnv
    from semi_envs.fetch.rgbd import FetchRGBDEnv

    for cls in (PaddleEnv, AtariAVEnv, FetchRGBDEnv):
        assert "image_size" in inspect.signature(cls.__init__).parameters, cls
