"""Fetch robotics tasks with RGB + depth observations, rendered headless on CPU.

Registered ids (``import semi_envs`` first, or ``gym.make("semi_envs:SEMI/...")``):

* ``SEMI/FetchReach-RGBD-v0``, ``SEMI/FetchPush-RGBD-v0``, ``SEMI/FetchPickAndPlace-RGBD-v0``,
  ``SEMI/FetchSlide-RGBD-v0``: gymnasium-robotics ``Fetch*-v4`` physics seen in RGB-D;
* ``SEMI/FetchPush3-RGBD-v0``: three blocks on the table, the goal concerns ``object0``.

All are :class:`semi_envs.fetch.rgbd.FetchRGBDEnv` with a 50-step time limit; keyword arguments
of ``gym.make`` are its options (image size, camera, depth units, ``include_state``,
``gripper_rotation``, ``reward_type="dense"``...). Importing this package imports neither mujoco
nor gymnasium-robotics: the entry points are strings.

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> sorted(i for i in gym.registry if i.startswith("SEMI/Fetch"))  # doctest: +NORMALIZE_WHITESPACE
    ['SEMI/FetchPickAndPlace-RGBD-v0', 'SEMI/FetchPush-RGBD-v0', 'SEMI/FetchPush3-RGBD-v0',
     'SEMI/FetchReach-RGBD-v0', 'SEMI/FetchSlide-RGBD-v0']
"""

from __future__ import annotations

__all__ = ["FETCH_IDS", "register_envs"]

#: Registered id -> task name of :class:`semi_envs.fetch.rgbd.FetchRGBDEnv`.
FETCH_IDS: dict[str, str] = {
    "SEMI/FetchReach-RGBD-v0": "reach",
    "SEMI/FetchPush-RGBD-v0": "push",
    "SEMI/FetchPickAndPlace-RGBD-v0": "pick_and_place",
    "SEMI/FetchSlide-RGBD-v0": "slide",
    "SEMI/FetchPush3-RGBD-v0": "push3",
}


def register_envs() -> None:
    """Register the Fetch RGB-D ids with Gymnasium (idempotent)."""
    import gymnasium as gym
    from gymnasium.envs.registration import WrapperSpec

    for env_id, task in FETCH_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="semi_envs.fetch.rgbd:FetchRGBDEnv",
            kwargs={"task": task},
            max_episode_steps=50,
            # compute_reward & co. on the made env itself (include_state=True), for HER and checkers
            additional_wrappers=(
                WrapperSpec("GoalMethods", "semi_envs.fetch.rgbd:GoalMethods", {}),
            ),
        )
