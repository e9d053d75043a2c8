"""Saving an env's state and continuing from it: the small protocol that makes a resume O(1).

An env whose ``unwrapped`` has

* ``get_state() -> state``: everything its next steps depend on (physics or game state, the
  episode's counters, every random generator's state), picklable, and
* ``set_state(state) -> observation``: continue from ``state`` exactly as the env that wrote it
  would, returning the observation of that state,

can be checkpointed by its state instead of the actions that led there. Its Gymnasium wrappers
keep their counters in plain attributes (``TimeLimit``'s elapsed steps, ``OrderEnforcing``'s
reset flag), which :func:`get_wrapped_state` saves beside the env's own. Here: the Fetch ids
(MuJoCo's integration state, :meth:`semi_envs.fetch.rgbd.FetchRGBDEnv.get_state`) and the arcade
games (the pickled game, :meth:`semi_envs.arcade.envs.ArcadeEnv.get_state`); the ALE and ViZDoom
ids do not (their emulators' sound state is not saved by ``cloneState``), so a checkpoint replays
their actions instead.

Example:
    >>> import gymnasium as gym, numpy as np
    >>> import semi_envs
    >>> a, b = gym.make("SEMI/Paddle-AV-v0"), gym.make("SEMI/Paddle-AV-v0")
    >>> _ = a.reset(seed=1), b.reset(seed=2)
    >>> for _ in range(30):
    ...     _ = a.step(2)
    >>> obs = set_wrapped_state(b, get_wrapped_state(a))
    >>> all(np.array_equal(a.step(1)[0][k], b.step(1)[0][k]) for k in obs)
    True
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["get_wrapped_state", "has_state", "set_wrapped_state"]


def has_state(env: gym.Env) -> bool:
    """Whether ``env`` (a wrapped env) speaks the protocol."""
    base = env.unwrapped
    return callable(getattr(base, "get_state", None)) and callable(getattr(base, "set_state", None))


def _plain(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float, str, np.integer, np.floating))


def _wrappers(env: gym.Env) -> list[gym.Wrapper]:
    out = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out


def get_wrapped_state(env: gym.Env) -> dict[str, Any]:
    """The state of ``env.unwrapped`` and the plain counters of every wrapper around it."""
    if not has_state(env):
        raise TypeError(f"{env.unwrapped} has no get_state/set_state (semi_envs.env_state); replay its actions instead.")
    return {"env": env.unwrapped.get_state(),
            "wrappers": [{k: v for k, v in vars(w).items() if _plain(v)} for w in _wrappers(env)]}


def set_wrapped_state(env: gym.Env, state: dict[str, Any]) -> Any:
    """Restore :func:`get_wrapped_state`'s state into ``env`` (built the same way); the observation."""
    wrappers = _wrappers(env)
    if len(wrappers) != len(state["wrappers"]):
        raise ValueError(f"the state was saved through {len(state['wrappers'])} wrappers, this env has "
                         f"{len(wrappers)}. Fix: build the env as the one that saved it.")
    for w, saved in zip(wrappers, state["wrappers"], strict=True):
        for k, v in saved.items():
            setattr(w, k, v)
    return env.unwrapped.set_state(state["env"])
