"""gymnasium-robotics Fetch ``-v4`` simulations with exact gripper-object contact sensing.

The classes here are the stock gymnasium-robotics Fetch environments (MuJoCo bindings, physics
unchanged) whose model is compiled through :class:`mujoco.MjSpec` with one MuJoCo ``contact``
sensor per (gripper part, object) pair added. A contact sensor only reads the contact list, so the
dynamics are bit-for-bit those of ``FetchPush-v4`` & co. (a test checks this). Sensors are read
after every physics substep by :class:`semi_envs.fetch.rgbd.FetchRGBDEnv`, so a touch that lasts
less than one environment step (20 substeps) is never missed.

A "touch" is a contact in MuJoCo's contact list between a gripper geom and an object geom, i.e.
the two geoms are closer than their contact margin (1 mm for the Fetch robot geoms), which is
exactly when MuJoCo lets them exert force on each other.

Example:
    >>> from semi_envs.fetch.tasks import FetchPushSim
    >>> sim = FetchPushSim()
    >>> sim.object_names, sim.touch_parts
    (('object0',), ('robot0:l_gripper_finger_link', 'robot0:r_gripper_finger_link', 'robot0:gripper_link'))
"""

from __future__ import annotations

from semi_envs.fetch.gl import import_robotics_quietly, select_gl_backend

select_gl_backend()  # before mujoco / gymnasium_robotics import mujoco
import_robotics_quietly()

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium_robotics.envs.fetch.pick_and_place import MujocoFetchPickAndPlaceEnv  # noqa: E402
from gymnasium_robotics.envs.fetch.push import MujocoFetchPushEnv  # noqa: E402
from gymnasium_robotics.envs.fetch.reach import MujocoFetchReachEnv  # noqa: E402
from gymnasium_robotics.envs.fetch.slide import MujocoFetchSlideEnv  # noqa: E402
from gymnasium_robotics.utils import rotations  # noqa: E402

from semi_envs.fetch.view import GRIPPER_BOXES, add_table_cameras  # noqa: E402

__all__ = [
    "FINGER_BODIES",
    "GRIPPER_BODIES",
    "ContactSensingMixin",
    "FetchPickAndPlaceSim",
    "FetchPushSim",
    "FetchReachSim",
    "FetchSlideSim",
    "SLIDE_CAMERA",
]

#: The two finger bodies of the Fetch gripper.
FINGER_BODIES: tuple[str, ...] = ("robot0:l_gripper_finger_link", "robot0:r_gripper_finger_link")
#: Fingers plus the gripper link (palm) they hang from.
GRIPPER_BODIES: tuple[str, ...] = FINGER_BODIES + ("robot0:gripper_link",)


class ContactSensingMixin:
    """Compile the task's XML through ``MjSpec``, add contact sensors, then set up as usual.

    Attributes:
        task: the task's name; a task with a gripper box (:data:`semi_envs.fetch.view.GRIPPER_BOXES`)
            gets the cameras of :data:`semi_envs.fetch.view.TABLE_CAMERAS` framing it.
        object_names: object geoms that count for interaction (``()`` for Reach).
        touch_parts: gripper bodies that can touch; sensor ``i * len(touch_parts) + j`` counts the
            contacts between ``touch_parts[j]`` and ``object_names[i]``.
    """

    task: str = ""
    object_names: tuple[str, ...] = ("object0",)
    touch_parts: tuple[str, ...] = GRIPPER_BODIES
    fullpath: str
    width: int
    height: int
    initial_qpos: object

    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Hook for subclasses that change the scene (e.g. add objects) before compiling."""

    def _initialize_simulation(self) -> None:
        spec = mujoco.MjSpec.from_file(self.fullpath)
        self._edit_spec(spec)
        if self.task in GRIPPER_BOXES:
            add_table_cameras(spec, GRIPPER_BOXES[self.task])
        for obj in self.object_names:
            for part in self.touch_parts:
                sensor = spec.add_sensor(
                    name=f"semi_touch:{part}:{obj}",
                    type=mujoco.mjtSensor.mjSENS_CONTACT,
                    objtype=mujoco.mjtObj.mjOBJ_BODY,
                    objname=part,
                    reftype=mujoco.mjtObj.mjOBJ_GEOM,
                    refname=obj,
                )
                # data="found" (bit 0), reduce="none", num=1: the value is the number of matches.
                sensor.intprm[:3] = [1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND), 0, 1]
        self.model = spec.compile()
        self.data = self._mujoco.MjData(self.model)
        self._model_names = self._utils.MujocoModelNames(self.model)
        self._cache_ids()
        self.model.vis.global_.offwidth = self.width
        self.model.vis.global_.offheight = self.height
        self._env_setup(initial_qpos=self.initial_qpos)
        self.initial_time = self.data.time
        self.initial_qpos = np.copy(self.data.qpos)
        self.initial_qvel = np.copy(self.data.qvel)

    def _cache_ids(self) -> None:
        m = self.model
        site = mujoco.mjtObj.mjOBJ_SITE
        self._grip_site = mujoco.mj_name2id(m, site, "robot0:grip")
        self._object_site = mujoco.mj_name2id(m, site, "object0") if self.has_object else -1
        robot = [n for n in self._model_names.joint_names if n.startswith("robot")]
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot[-2:]]
        self._finger_qpos = m.jnt_qposadr[joints].copy()
        self._finger_dof = m.jnt_dofadr[joints].copy()
        self._jac = np.zeros((3, m.nv))

    def _site_vel(self, site_id: int, rotational: bool = False) -> np.ndarray:
        jac = self._jac
        if rotational:
            mujoco.mj_jacSite(self.model, self.data, None, jac, site_id)
        else:
            mujoco.mj_jacSite(self.model, self.data, jac, None, site_id)
        return jac @ self.data.qvel

    def _get_obs(self) -> dict[str, np.ndarray]:
        """gymnasium-robotics' Fetch observation, computed from cached ids (same numbers, ~4x faster).

        The stock version looks every joint and site up by name on every step; this one reads
        the same quantities (site positions, Jacobian-based site velocities, the two finger joints)
        by index. A test checks equality with the stock ``Fetch*-v4`` observations.
        """
        m, d = self.model, self.data
        dt = self.n_substeps * m.opt.timestep
        grip_pos = d.site_xpos[self._grip_site].copy()
        grip_velp = self._site_vel(self._grip_site) * dt
        gripper_state = d.qpos[self._finger_qpos]
        gripper_vel = d.qvel[self._finger_dof] * dt
        if self.has_object:
            sid = self._object_site
            object_pos = d.site_xpos[sid].copy()
            object_rot = rotations.mat2euler(d.site_xmat[sid].reshape(3, 3))
            object_velp = self._site_vel(sid) * dt - grip_velp
            object_velr = self._site_vel(sid, rotational=True) * dt
            object_rel_pos = object_pos - grip_pos
            achieved_goal = object_pos.copy()
        else:
            object_pos = object_rot = object_velp = object_velr = object_rel_pos = np.zeros(0)
            achieved_goal = grip_pos.copy()
        obs = np.concatenate(
            [
                grip_pos,
                object_pos,
                object_rel_pos,
                gripper_state,
                object_rot,
                object_velp,
                object_velr,
                grip_velp,
                gripper_vel,
            ]
        )
        return {
            "observation": obs,
            "achieved_goal": achieved_goal,
            "desired_goal": self.goal.copy(),
        }

    def touch_sensor_slice(self) -> slice:
        """Where the touch sensors sit in ``data.sensordata`` (they are added last, contiguous)."""
        n = len(self.object_names) * len(self.touch_parts)
        if n == 0:
            return slice(0, 0)
        first = mujoco.mj_name2id(
            self.model,
            mujoco.mjtObj.mjOBJ_SENSOR,
            f"semi_touch:{self.touch_parts[0]}:{self.object_names[0]}",
        )
        adr = int(self.model.sensor_adr[first])
        return slice(adr, adr + n)


class FetchReachSim(ContactSensingMixin, MujocoFetchReachEnv):
    """``FetchReach-v4`` (no object: interaction is always False)."""

    task = "reach"

    object_names = ()


class FetchPushSim(ContactSensingMixin, MujocoFetchPushEnv):
    """``FetchPush-v4`` with contact sensors."""

    task = "push"


class FetchPickAndPlaceSim(ContactSensingMixin, MujocoFetchPickAndPlaceEnv):
    """``FetchPickAndPlace-v4`` with contact sensors."""

    task = "pick_and_place"


#: Camera added to the Slide scene: ``external_camera_0`` sits above the middle of Slide's long
#: table and misses most goals (they lie up to 48 degrees off its axis, some behind it).
SLIDE_CAMERA = {
    "name": "semi_slide_camera",
    "pos": (2.25, 0.75, 1.25),
    "target": (1.3, 0.75, 0.42),
    "fovy": 38.0,
}


class FetchSlideSim(ContactSensingMixin, MujocoFetchSlideEnv):
    """``FetchSlide-v4`` with contact sensors and a camera that sees the whole table.

    ``semi_slide_camera`` looks from beyond the far end of the table back at the robot, so the
    gripper, the puck and every goal the task can sample are in view (checked in the tests).
    """

    task = "slide"

    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        pos = np.array(SLIDE_CAMERA["pos"])
        forward = np.array(SLIDE_CAMERA["target"]) - pos
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        spec.worldbody.add_camera(
            name=SLIDE_CAMERA["name"],
            pos=list(pos),
            xyaxes=[*right, *up],
            fovy=SLIDE_CAMERA["fovy"],
        )
