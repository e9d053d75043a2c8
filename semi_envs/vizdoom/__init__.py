"""ViZDoom's 3D scenarios with their stereo sound (optional extra ``semi-gym[vizdoom]``).

Registers ``SEMI/<Name>-VizDoom-AV-v0`` for the scenarios of :data:`SCENARIOS` (BasicAudio,
MyWayHome, HealthGathering, DefendTheCenter, DeadlyCorridor), each a
:class:`semi_envs.vizdoom.doom_av.DoomAVEnv` returning ``Dict(image=..., audio=...)`` where the
audio is every tic's stereo sound of the step. ``semi_envs`` registers them only where vizdoom is
importable (:func:`available`); this package does not import vizdoom itself.

Modules, one responsibility each:

* :mod:`~semi_envs.vizdoom.scenarios`: the scenarios, their rewards, MyWayHome's start variants;
* :mod:`~semi_envs.vizdoom.game`: building, starting and closing the engine (the OpenAL
  workaround, music off, a private engine folder, the dependency errors);
* :mod:`~semi_envs.vizdoom.image` / :mod:`~semi_envs.vizdoom.audio`: screen and sound to
  observations (area-average resize; int16 stereo to float32, resampled);
* :mod:`~semi_envs.vizdoom.doom_av`: the Gymnasium env.

Example:
    >>> from semi_envs.vizdoom import SCENARIOS, env_id
    >>> [env_id(name) for name in SCENARIOS][:2]
    ['SEMI/BasicAudio-VizDoom-AV-v0', 'SEMI/MyWayHome-VizDoom-AV-v0']
"""

from __future__ import annotations

import importlib.util

from semi_envs.vizdoom.scenarios import SCENARIOS

__all__ = ["SCENARIOS", "available", "env_id", "register_envs"]


def env_id(name: str) -> str:
    """The registered id of scenario ``name``: ``SEMI/<name>-VizDoom-AV-v0``."""
    return f"SEMI/{name}-VizDoom-AV-v0"


def available() -> bool:
    """Whether vizdoom can be imported (checked without importing it)."""
    return importlib.util.find_spec("vizdoom") is not None


def register_envs() -> None:
    """Register ``SEMI/<Name>-VizDoom-AV-v0`` for every scenario of :data:`SCENARIOS` (idempotent)."""
    import gymnasium as gym

    for name in SCENARIOS:
        if env_id(name) in gym.registry:
            continue
        gym.register(
            id=env_id(name),
            entry_point="semi_envs.vizdoom.doom_av:DoomAVEnv",
            kwargs={"scenario": name},
        )
