"""Fetch robotics tasks with RGB + depth observations, rendered headless on CPU.

Registered ids (``import semi_envs`` first, or ``gym.make("semi_envs:SEMI/...")``):

* ``SEMI/FetchReach-RGBD-v0``, ``SEMI/FetchPush-RGBD-v0``, ``SEMI/FetchPickAndPlace-RGBD-v0``,
  ``SEMI/FetchSlide-RGBD-v0``: gymnasium-robotics ``Fetch*-v4`` physics seen in RGB-D;
* ``SEMI/FetchPush3-RGBD-v0``: three blocks on the table, the goal concerns ``object0``;
* ``SEMI/Fetch*-RGBDA-v0`` (:data:`FETCH_AUDIO_IDS`): the same five with a third modality,
  ``audio``, the contact sound synthesized from MuJoCo's contacts (:mod:`semi_envs.fetch.sound`);
  ``sound=True`` of the RGB-D ids, same task, view and info.

All are :class:`semi_envs.fetch.rgbd.FetchRGBDEnv` with a 50-step time limit; keyword arguments
of ``gym.make`` are its options (image size, camera, depth units, ``include_state``,
``gripper_rotation``, ``reward_type="dense"``...). Importing this package imports neither mujoco
nor gymnasium-robotics: the entry points are strings.

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> sorted(i for i in gym.registry if i.startswith("SEMI/Fetch"))  # doctest: +NORMALIZE_WHITESPACE
    ['SEMI/FetchPickAndPlace-RGBD-v0', 'SEMI/FetchPickAndPlace-RGBDA-v0', 'SEMI/FetchPush-RGBD-v0',
     'SEMI/FetchPush-RGBDA-v0', 'SEMI/FetchPush3-RGBD-v0', 'SEMI/FetchPush3-RGBDA-v0',
     'SEMI/FetchReach-RGBD-v0', 'SEMI/FetchReach-RGBDA-v0', 'SEMI/FetchSlide-RGBD-v0',
     'SEMI/FetchSlide-RGBDA-v0']
"""

from __future__ import annotations

__all__ = ["FETCH_AUDIO_IDS", "FETCH_IDS", "register_envs"]

#: Registered id -> task name of :class:`semi_envs.fetch.rgbd.FetchRGBDEnv`.
FETCH_IDS: dict[str, str] = {
    "SEMI/FetchReach-RGBD-v0": "reach",
    "SEMI/FetchPush-RGBD-v0": "push",
    "SEMI/FetchPickAndPlace-RGBD-v0": "pick_and_place",
    "SEMI/FetchSlide-RGBD-v0": "slide",
    "SEMI/FetchPush3-RGBD-v0": "push3",
}

#: Registered id with contact sound -> task name (``sound=True``).
FETCH_AUDIO_IDS: dict[str, str] = {i.replace("-RGBD-", "-RGBDA-"): task for i, task in FETCH_IDS.items()}


def register_envs() -> None:
    """Register the Fetch RGB-D and RGB-D + audio ids with Gymnasium (idempotent)."""
    import gymnasium as gym
    from gymnasium.envs.registration import WrapperSpec

    ids = [(i, {"task": t}) for i, t in FETCH_IDS.items()]
    ids += [(i, {"task": t, "sound": True}) for i, t in FETCH_AUDIO_IDS.items()]
    for env_id, kwargs in ids:
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="semi_envs.fetch.rgbd:FetchRGBDEnv",
            kwargs=kwargs,
            max_episode_steps=50,
            # compute_reward & co. on the made env itself (include_state=True), for HER and checkers
            additional_wrappers=(
                WrapperSpec("GoalMethods", "semi_envs.fetch.rgbd:GoalMethods", {}),
            ),
        )
