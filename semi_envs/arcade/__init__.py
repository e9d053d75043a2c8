"""Procedurally generated audio-visual arcade games (numpy and numba), registered as ``SEMI/<Name>-AV-v0``.

Each game is one small module in :mod:`semi_envs.arcade.games` on the engine of
:mod:`semi_envs.arcade.engine` (read its docstring, and ``docs/writing-a-game.md``): its rules are
compiled once and serve both the single-env entry point and the ``vector_entry_point`` (all envs
in one compiled call), so ``gymnasium.make_vec(id, num_envs=64)`` gives the fast batched version.

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> "SEMI/Paddle-AV-v0" in gym.registry
    True
"""

# A game is one line of GAMES: ("<Name>", "<module under semi_envs.arcade.games>", "<EnvClass>",
# "<VectorEnvClass>"). Nothing is imported at package import time (string entry points only).

from __future__ import annotations

__all__ = ["GAMES", "MAX_EPISODE_STEPS", "register_envs"]

MAX_EPISODE_STEPS = 4000  # about 4.3 minutes of game time at 64 ms a step

GAMES: list[tuple[str, str, str, str]] = [
    ("Paddle", "paddle", "PaddleEnv", "PaddleVectorEnv"),
    ("MazeChase", "maze_chase", "MazeChaseEnv", "MazeChaseVectorEnv"),
    ("FormationShooter", "formation_shooter", "FormationShooterEnv", "FormationShooterVectorEnv"),
    ("WaveShooter", "wave_shooter", "WaveShooterEnv", "WaveShooterVectorEnv"),
    ("LaneShooter", "lane_shooter", "LaneShooterEnv", "LaneShooterVectorEnv"),
    ("Rooms", "rooms", "RoomsEnv", "RoomsVectorEnv"),
]


def register_envs() -> None:
    """Register every arcade game as ``SEMI/<Name>-AV-v0`` (idempotent)."""
    from importlib.util import find_spec

    import gymnasium as gym

    for name, module, env_cls, vec_cls in GAMES:
        env_id = f"SEMI/{name}-AV-v0"
        if env_id in gym.registry:
            continue
        if find_spec(f"semi_envs.arcade.games.{module}") is None:
            raise ImportError(f"semi_envs.arcade.GAMES lists {name!r}, but semi_envs/arcade/games/{module}.py "
                              "does not exist. Fix: add the module, or remove the line from GAMES.")
        gym.register(
            id=env_id,
            entry_point=f"semi_envs.arcade.games.{module}:{env_cls}",
            vector_entry_point=f"semi_envs.arcade.games.{module}:{vec_cls}",
            max_episode_steps=MAX_EPISODE_STEPS,
        )
