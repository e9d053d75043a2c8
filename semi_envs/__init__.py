"""Multisensory Gymnasium environments, registered under the ``SEMI/`` namespace on import.

Every environment returns a ``Dict`` observation and declares its modalities in
``metadata["modalities"]``: a mapping from observation key to one of ``"image"``, ``"depth"``,
``"audio"`` or ``"vector"``, so a reward wrapper can choose encoders without guessing.

Families:

* ``semi_envs.fetch``: gymnasium-robotics Fetch tasks with RGB + depth, rendered headless on CPU.
* ``semi_envs.arcade``: procedurally generated 2D arcade games with synthesized audio (numpy).
* ``semi_envs.ale``: audio-visual variants of Atari games through ale-py (optional extra).
* ``semi_envs.vizdoom``: ViZDoom's 3D scenarios with stereo sound (optional extra; registered only
  where vizdoom is importable).

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> any(env_id.startswith("SEMI/") for env_id in gym.registry)
    True
"""

from __future__ import annotations

from semi_envs import ale, arcade, fetch, vizdoom

MODALITY_KINDS = ("image", "depth", "audio", "vector")

__all__ = ["MODALITY_KINDS", "registered_ids"]
__version__ = "0.1.0"

for _family in (fetch, arcade, ale):
    _family.register_envs()
if vizdoom.available():
    vizdoom.register_envs()


def registered_ids() -> list[str]:
    """Return every environment id this package registered, sorted."""
    import gymnasium as gym

    return sorted(env_id for env_id in gym.registry if env_id.startswith("SEMI/"))
