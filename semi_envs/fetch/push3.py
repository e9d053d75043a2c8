"""FetchPush with three objects on the table; the goal concerns ``object0`` only.

This is the paper's "1 of 3 objects" setting (Table 1): two distractor blocks share the table with
the goal block, so an explorer that only learns to touch *something* gets no credit on
``info["interaction_per_object"][0]``. The scene is ``push.xml`` of gymnasium-robotics with two
more free blocks added through :class:`mujoco.MjSpec` (same size, mass and friction as
``object0``; distinct colours: the goal block keeps the textured dark material, ``object1`` is
blue, ``object2`` is yellow). At reset the three blocks are placed uniformly in the Push object
range (±0.15 m around the gripper), each at least 0.1 m from the gripper (as in Push) and at least
0.08 m from each other (no initial overlap), all from ``np_random``.

The state vector (``include_state=True``) is Push's 25 numbers for ``object0`` followed by, for
``object1`` and ``object2`` each, position (3), position relative to the gripper (3), Euler
rotation (3), linear velocity relative to the gripper (3) and angular velocity (3): 55 in all.

Example:
    >>> from semi_envs.fetch.push3 import FetchPush3Sim
    >>> sim = FetchPush3Sim()
    >>> obs, _ = sim.reset(seed=0)
    >>> obs["observation"].shape, obs["achieved_goal"].shape
    ((55,), (3,))
"""

from __future__ import annotations

from semi_envs.fetch.gl import import_robotics_quietly, select_gl_backend

select_gl_backend()  # before mujoco / gymnasium_robotics import mujoco
import_robotics_quietly()

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium_robotics.envs.fetch.push import MujocoFetchPushEnv  # noqa: E402
from gymnasium_robotics.utils import rotations  # noqa: E402

from semi_envs.fetch.tasks import ContactSensingMixin  # noqa: E402

__all__ = ["DISTRACTOR_COLORS", "FetchPush3Sim"]

#: RGBA of the two distractor blocks.
DISTRACTOR_COLORS: tuple[tuple[float, float, float, float], ...] = (
    (0.15, 0.35, 0.85, 1.0),
    (0.9, 0.75, 0.1, 1.0),
)

_MIN_GRIPPER_DIST = 0.1
_MIN_OBJECT_DIST = 0.08


class FetchPush3Sim(ContactSensingMixin, MujocoFetchPushEnv):
    """``FetchPush-v4`` physics with two extra blocks (``object1``, ``object2``)."""

    task = "push3"
    object_names = ("object0", "object1", "object2")

    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        template = spec.body("object0")
        geom0 = template.geoms[0]
        for i, rgba in enumerate(DISTRACTOR_COLORS, start=1):
            body = spec.worldbody.add_body(name=f"object{i}", pos=[0.025 + 0.1 * i, 0.025, 0.025])
            body.add_freejoint(name=f"object{i}:joint")
            body.joints[0].damping = template.joints[0].damping
            body.add_geom(
                name=f"object{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=list(geom0.size),
                condim=geom0.condim,
                mass=geom0.mass,
                rgba=list(rgba),
            )
            body.add_site(
                name=f"object{i}",
                size=[0.02, 0.02, 0.02],
                rgba=[1, 0, 0, 1],
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
            )

    def _env_setup(self, initial_qpos: dict) -> None:
        # Push's initial_qpos lists object0 only: park the distractors beside it before setup.
        qpos = dict(initial_qpos)
        x, y, z = initial_qpos["object0:joint"][:3]
        for i in (1, 2):
            qpos[f"object{i}:joint"] = [x, y + 0.1 * i, z, 1.0, 0.0, 0.0, 0.0]
        super()._env_setup(qpos)

    def _reset_sim(self) -> bool:
        self._mujoco.mj_resetData(self.model, self.data)
        self.data.time = self.initial_time
        self.data.qpos[:] = np.copy(self.initial_qpos)
        self.data.qvel[:] = np.copy(self.initial_qvel)
        grip = self.initial_gripper_xpos[:2]
        placed: list[np.ndarray] = []
        for name in self.object_names:
            while True:
                xy = grip + self.np_random.uniform(-self.obj_range, self.obj_range, size=2)
                if np.linalg.norm(xy - grip) < _MIN_GRIPPER_DIST:
                    continue
                if any(np.linalg.norm(xy - p) < _MIN_OBJECT_DIST for p in placed):
                    continue
                break
            placed.append(xy)
            joint = f"{name}:joint"
            qpos = self._utils.get_joint_qpos(self.model, self.data, joint)
            qpos[:2] = xy
            self._utils.set_joint_qpos(self.model, self.data, joint, qpos)
        self._mujoco.mj_forward(self.model, self.data)
        return True

    def _get_obs(self) -> dict[str, np.ndarray]:
        obs = super()._get_obs()
        d = self.data
        dt = self.n_substeps * self.model.opt.timestep
        grip_pos = d.site_xpos[self._grip_site]
        grip_velp = self._site_vel(self._grip_site) * dt
        extra = []
        for name in self.object_names[1:]:
            sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
            pos = d.site_xpos[sid].copy()
            rot = rotations.mat2euler(d.site_xmat[sid].reshape(3, 3))
            velp = self._site_vel(sid) * dt - grip_velp
            velr = self._site_vel(sid, rotational=True) * dt
            extra.extend([pos, pos - grip_pos, rot, velp, velr])
        obs["observation"] = np.concatenate([obs["observation"], *extra])
        return obs
