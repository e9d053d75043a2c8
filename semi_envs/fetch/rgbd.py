"""Fetch robotics tasks observed through RGB and depth images (``SEMI/Fetch*-RGBD-v0``).

The physics are gymnasium-robotics' Fetch ``-v4`` environments (MuJoCo bindings) unchanged; this
module adds what a multisensory explorer needs: a fast headless RGB-D camera, an exact contact
signal (``info["interaction"]``, the paper's interaction-rate metric), and an optional gripper
rotation action (the paper's robot "controls the gripper Cartesian movement, gripper rotation as
well as gripper open or close").


Why it is long: the env is one class whose docstring holds the reference tables a user reads
(spaces, actions, rewards, info, options), and whose step reads the touch sensors and the sound
after every substep; the camera, the renderer, the tasks and the sound are modules of their own
(:mod:`semi_envs.fetch.view`, :mod:`~semi_envs.fetch.renderer`, :mod:`~semi_envs.fetch.tasks`,
:mod:`~semi_envs.fetch.sound`).

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> env = gym.make("SEMI/FetchPush-RGBD-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs["rgb"].shape, obs["rgb"].dtype, obs["depth"].shape, obs["depth"].dtype
    ((64, 64, 3), dtype('uint8'), (64, 64, 1), dtype('float32'))
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> sorted(info)  # doctest: +NORMALIZE_WHITESPACE
    ['episode_interaction', 'episode_interaction_per_object', 'gripper_in_view', 'gripper_travel',
     'interaction', 'interaction_per_object', 'is_success', 'object_moved']
    >>> env.unwrapped.metadata["modalities"]
    {'rgb': 'image', 'depth': 'depth'}
    >>> env.close()
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import Any

from semi_envs.fetch.gl import select_gl_backend

select_gl_backend()  # before mujoco is imported (mujoco binds its GL backend on import)

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium.utils import EzPickle  # noqa: E402

from semi_envs.fetch.push3 import FetchPush3Sim  # noqa: E402
from semi_envs.fetch.renderer import RGBDRenderer  # noqa: E402
from semi_envs.fetch.tasks import (  # noqa: E402
    FINGER_BODIES,
    GRIPPER_BODIES,
    FetchPickAndPlaceSim,
    FetchPushSim,
    FetchReachSim,
    FetchSlideSim,
)
from semi_envs.fetch.view import (  # noqa: E402
    GRIPPER_BOXES,
    TABLE_CAMERAS,
    box_corners,
    camera_pose,
    hull_pixels,
    project,
)
from semi_envs.options import image_size as parse_image_size  # noqa: E402
from semi_envs.options import sample_rate as parse_sample_rate  # noqa: E402

__all__ = ["DEFAULT_CAMERAS", "DEPTH_UNITS", "MOVED_DISTANCE", "TASKS", "FetchRGBDEnv", "GoalMethods", "InteractionRate"]

#: Task name -> gymnasium-robotics simulation (with contact sensors).
TASKS: dict[str, type] = {
    "reach": FetchReachSim,
    "push": FetchPushSim,
    "pick_and_place": FetchPickAndPlaceSim,
    "slide": FetchSlideSim,
    "push3": FetchPush3Sim,
}

#: Task -> its default observation camera (see ``camera`` in :class:`FetchRGBDEnv`).
DEFAULT_CAMERAS: dict[str, str] = {
    "reach": "semi_table_camera",
    "push": "semi_table_camera",
    "pick_and_place": "semi_table_camera",
    "push3": "semi_table_camera",
    "slide": "semi_slide_camera",
}

#: ``info["object_moved"]``: an object this far (metres, in the table plane) from its spawn.
MOVED_DISTANCE = 0.02

#: Accepted ``depth_units``: metres, millimetres, or the working range mapped to [0, 1].
DEPTH_UNITS: tuple[str, ...] = ("m", "mm", "normalized")

_INTERACTION_WITH = {"fingers": FINGER_BODIES, "gripper": GRIPPER_BODIES}
_GRIPPER_QUAT = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(
    2.0
)  # gripper pointing down (Fetch default)


def _child_generator(rng: np.random.Generator) -> np.random.Generator:
    """A generator of its own from ``rng``'s seed (its seed sequence's next child), leaving ``rng``'s
    stream untouched; a generator without a seed sequence gives one draw instead."""
    seq = getattr(rng.bit_generator, "seed_seq", None)
    if isinstance(seq, np.random.SeedSequence):
        return np.random.default_rng(np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, 0x50D)))
    return np.random.default_rng(rng.integers(2**63))


class FetchRGBDEnv(gym.Env[dict, np.ndarray], EzPickle):
    """A Fetch task (reach, push, pick-and-place, slide, push with 3 objects) seen in RGB-D.

    The robot arm moves its gripper in Cartesian space (a mocap weld, as in gymnasium-robotics);
    the episode lasts 50 steps of 0.04 s (20 physics substeps each) and never terminates early.
    All randomness (object and goal placement) comes from ``self.np_random``.

    ## Observation Space

    A ``Dict``; image keys always, state keys only with ``include_state=True``.

    | Key | Space | Meaning |
    |-----|-------|---------|
    | `rgb` | `Box(0, 255, (H, W, 3), uint8)` | colour image from `camera` |
    | `depth` | `Box(lo, hi, (H, W, 1), float32)` | distance along the optical axis, clipped to `depth_range` (background and sky read `hi`); metres by default, see `depth_units` |
    | `audio` | `Box(-1, 1, (L,), float32)` | only with `sound=True` (the `-RGBDA` ids): the contact sound of the step's 20 substeps, L = 640 at the default 16 kHz (:mod:`semi_envs.fetch.sound`); silent when nothing touches or slides, and at reset |
    | `observation` | `Box(-inf, inf, (n,), float64)` | gymnasium-robotics state vector (n = 10 Reach, 25 Push/PickAndPlace/Slide, 55 Push3) |
    | `achieved_goal` | `Box(-inf, inf, (3,), float64)` | gripper (Reach) or goal-object position |
    | `desired_goal` | `Box(-inf, inf, (3,), float64)` | goal position (the red sphere in the images) |

    ``metadata["modalities"]`` is ``{"rgb": "image", "depth": "depth"}``, plus ``"audio": "audio"``
    with ``sound=True`` and ``"observation": "vector"`` with ``include_state=True``. The goals are not modalities (they are
    what HER relabels, not a sense), so a reward wrapper that reads ``metadata["modalities"]``
    ignores them.

    ## Action Space

    ``Box(-1, 1, (4,), float32)``, or ``(5,)`` with ``gripper_rotation=True``.

    | Index | Meaning | Scale |
    |-------|---------|-------|
    | 0-2 | gripper displacement dx, dy, dz (world frame) | 5 cm per step at ±1 |
    | 3 | finger opening (ignored in Reach, Push, Push3 and Slide, whose gripper is blocked) | position control |
    | 4 | gripper rotation about the vertical axis (only with `gripper_rotation=True`) | `max_rotation` rad per step at ±1, total yaw clipped to ±`rotation_limit` |

    ## Rewards

    | `reward_type` | Reward per step |
    |---------------|-----------------|
    | `"sparse"` (default) | 0 if the achieved goal is within the task tolerance (5 cm) of the goal, else -1 |
    | `"dense"` | minus the distance between achieved and desired goal, in metres |

    ``compute_reward(achieved_goal, desired_goal, info)`` is vectorised as in gymnasium-robotics, so
    HER relabelling works with ``include_state=True``; without the state keys the env has no
    ``compute_reward`` (nor ``compute_terminated`` / ``compute_truncated``), so that checkers such as
    SB3's ``check_env`` do not take it for a goal env.

    ## Info

    | Key | Meaning |
    |-----|---------|
    | `is_success` | `1.0` if the goal is achieved, else `0.0` (float32, as gymnasium-robotics) |
    | `interaction` | `True` if a gripper part (`interaction_with`) touched any object during this step |
    | `interaction_per_object` | bool array, one entry per object (`object0` first: the goal object) |
    | `episode_interaction` | `True` once any touch happened since the last reset (read it at episode end) |
    | `episode_interaction_per_object` | the same per object |
    | `object_moved` | `True` if an object lies at least 2 cm (:data:`MOVED_DISTANCE`, in the table plane) from where the episode placed it (Reach: always False) |
    | `gripper_in_view` | `True` if the gripper's grip site projects inside the observation image |
    | `gripper_travel` | distance in metres of the grip site from where the episode started it (every episode starts it at the same place) |

    Touches are read from MuJoCo contact sensors after every one of the 20 physics substeps of a
    step (states 1..20 of the step; state 0 is the previous step's last), so a touch shorter than a
    step is never missed. Reach has no object: its interaction flags are always False.

    Args:
        task: one of ``"reach"``, ``"push"``, ``"pick_and_place"``, ``"slide"``, ``"push3"``.
        reward_type: ``"sparse"`` or ``"dense"``.
        image_size: ``int`` or ``(height, width)`` of the observation images. Default 64 (the
            scene is geometry-bound, so 84 costs little more; see benchmarks/RESULTS.md).
        camera: a camera of the scene. The default (``None``, :data:`DEFAULT_CAMERAS`) is
            ``"semi_table_camera"``, added by this package: it looks down at 60 degrees from the
            far side of the table and frames the task's gripper box
            (:mod:`semi_envs.fetch.view`), so that the block covers about 7 x 7 pixels at 64 x 64
            and the gripper, held inside the box, never leaves the picture. Slide keeps
            ``"semi_slide_camera"``, which sees its whole long table (see
            :data:`semi_envs.fetch.tasks.SLIDE_CAMERA`). ``"semi_top_camera"`` frames the same box
            from straight above. ``"external_camera_0"`` is gymnasium-robotics' view of the
            table (the default before 0.2: the block is about 3 x 3 pixels there, and the arm can
            leave the frame). ``head_camera_rgb``, ``gripper_camera_rgb`` and ``lidar`` exist but
            do not see the object. The fast renderer hides background robot parts only for the
            cameras of :data:`semi_envs.fetch.renderer.OUT_OF_VIEW_BODIES`; others draw the whole
            robot.
        gripper_box: clip the gripper's target to the task's box (:data:`semi_envs.fetch.view.GRIPPER_BOXES`),
            as Meta-World clips its mocap to ``mocap_low`` / ``mocap_high``. The default
            (``None``) clips with the cameras that frame the box (``semi_table_camera``,
            ``semi_top_camera``) and not with the others. Slide has no box.
        depth_range: ``(near, far)`` working range in metres that depth is clipped to. The default
            ``(0.3, 3.0)`` covers table, robot and floor in view of ``external_camera_0`` (0.7 to
            1.9 m); background/sky pixels read ``far``.
        depth_units: ``"m"`` (default), ``"mm"``, or ``"normalized"`` ((d - near) / (far - near)).
        include_state: add ``observation``, ``achieved_goal`` and ``desired_goal``.
        gripper_rotation: add action index 4, a yaw-rate command for the gripper.
        max_rotation: yaw change in radians per step at action ±1 (default 0.2).
        rotation_limit: bound on the total yaw in radians (default pi/2).
        interaction_with: ``"fingers"`` (default: the two finger pads) or ``"gripper"`` (fingers
            and the gripper link they hang from).
        render_mode: ``None`` or ``"rgb_array"``.
        render_size: ``int`` or ``(height, width)`` of ``render()`` frames (default 480).
        render_camera: camera of ``render()``: ``"free"`` (default, the gymnasium-robotics
            view of the whole robot and table) or any camera name. Drawn from the full scene with
            multisampling, for videos.
        fast_render: use the simplified render copy for observations (default). ``False`` draws
            the full scene with one pass (slower, for checking fidelity).
        sound: add the ``audio`` observation, the contact sound (:mod:`semi_envs.fetch.sound`:
            impacts ring each body's modes, sliding contacts scrape). Its noise has a generator
            of its own, drawn from the reset's seed, so the task's episodes are those of the
            silent env with the same seed.
        sample_rate: audio samples per second (4,000-48,000; default 16,000, as the arcade games).
        motor_hum: add the arm's motor hum to the sound (needs ``sound=True``): a buzz that grows
            with the joints' speed, the constant background sound of a real robot.

    Raises:
        ValueError: unknown option value, image size < 1, unknown camera, bad depth range.
        TypeError: an unknown option name (the message suggests the closest valid one).
        semi_envs.fetch.gl.GLBackendError: no headless OpenGL backend (names the packages).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 - gymnasium convention
        "render_modes": ["rgb_array"],
        "render_fps": 25,
        "modalities": {"rgb": "image", "depth": "depth"},
    }

    def __init__(
        self,
        task: str = "push",
        reward_type: str = "sparse",
        image_size: int | Sequence[int] = 64,
        camera: str | None = None,
        depth_range: Sequence[float] = (0.3, 3.0),
        depth_units: str = "m",
        include_state: bool = False,
        gripper_rotation: bool = False,
        max_rotation: float = 0.2,
        rotation_limit: float = float(np.pi / 2),
        interaction_with: str = "fingers",
        render_mode: str | None = None,
        render_size: int | Sequence[int] = 480,
        render_camera: str = "free",
        fast_render: bool = True,
        gripper_box: bool | None = None,
        sound: bool = False,
        sample_rate: int = 16_000,
        motor_hum: bool = False,
        **unknown: Any,
    ) -> None:
        if unknown:
            valid = [
                "task", "reward_type", "image_size", "camera", "depth_range", "depth_units",
                "include_state", "gripper_rotation", "max_rotation", "rotation_limit",
                "interaction_with", "render_mode", "render_size", "render_camera", "fast_render",
                "gripper_box", "sound", "sample_rate", "motor_hum",
            ]  # fmt: skip
            msgs = []
            for key in unknown:
                close = difflib.get_close_matches(key, valid, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                msgs.append(f"{key!r}{hint}")
            raise TypeError(
                f"unknown option(s) {', '.join(msgs)} for FetchRGBDEnv; valid options: {valid}."
            )
        EzPickle.__init__(
            self,
            task=task,
            reward_type=reward_type,
            image_size=image_size,
            camera=camera,
            depth_range=depth_range,
            depth_units=depth_units,
            include_state=include_state,
            gripper_rotation=gripper_rotation,
            max_rotation=max_rotation,
            rotation_limit=rotation_limit,
            interaction_with=interaction_with,
            render_mode=render_mode,
            render_size=render_size,
            render_camera=render_camera,
            fast_render=fast_render,
            gripper_box=gripper_box,
            sound=sound,
            sample_rate=sample_rate,
            motor_hum=motor_hum,
        )
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}: use one of {list(TASKS)}.")
        for name, value in (("include_state", include_state), ("gripper_rotation", gripper_rotation),
                            ("fast_render", fast_render), ("sound", sound), ("motor_hum", motor_hum)):
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {value!r}. Fix: pass {name}=True or {name}=False.")
        for name, value in (("camera", camera), ("render_camera", render_camera)):
            if value is not None and not isinstance(value, str):
                raise TypeError(
                    f"{name} must be a camera name (str), got {value!r}. Fix: e.g. {name}='external_camera_0' "
                    "(cameras of the scene: external_camera_0, head_camera_rgb, gripper_camera_rgb, lidar)."
                )
        sample_rate = parse_sample_rate(sample_rate)
        if motor_hum and not sound:
            raise ValueError("motor_hum=True needs sound=True (the hum is part of the audio observation).")
        if reward_type not in ("sparse", "dense"):
            raise ValueError(
                f"unknown reward_type {reward_type!r}: use 'sparse' (default) or 'dense'."
            )
        if depth_units not in DEPTH_UNITS:
            raise ValueError(f"unknown depth_units {depth_units!r}: use one of {DEPTH_UNITS}.")
        if interaction_with not in _INTERACTION_WITH:
            raise ValueError(
                f"unknown interaction_with {interaction_with!r}: use one of {list(_INTERACTION_WITH)}."
            )
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"unknown render_mode {render_mode!r}: use None or 'rgb_array'.")
        try:
            near, far = (float(v) for v in depth_range)
        except (TypeError, ValueError):
            raise ValueError(
                f"depth_range must be a (near, far) pair in metres, got {depth_range!r}: e.g. (0.3, 3.0)."
            ) from None
        if not (np.isfinite(near) and np.isfinite(far) and 0.0 <= near < far):
            raise ValueError(
                f"depth_range must satisfy 0 <= near < far (finite metres), got {depth_range!r}: e.g. (0.3, 3.0)."
            )
        if not (
            np.isfinite(max_rotation)
            and max_rotation > 0
            and np.isfinite(rotation_limit)
            and rotation_limit > 0
        ):
            raise ValueError(
                "max_rotation and rotation_limit must be positive finite radians, e.g. 0.2 and 1.57."
            )
        self.task = task
        self.image_size = parse_image_size(image_size)
        self.render_size = parse_image_size(render_size, name="render_size")
        self.depth_range = (near, far)
        self.depth_units = depth_units
        self.include_state = bool(include_state)
        self.gripper_rotation = bool(gripper_rotation)
        self.max_rotation = float(max_rotation)
        self.rotation_limit = float(rotation_limit)
        self.interaction_with = interaction_with
        self.render_mode = render_mode
        if camera is None:
            camera = DEFAULT_CAMERAS[task]
        self.camera = camera
        if gripper_box is None:
            gripper_box = camera in TABLE_CAMERAS and task in GRIPPER_BOXES
        elif not isinstance(gripper_box, (bool, np.bool_)):
            raise TypeError(f"gripper_box must be True, False or None, got {gripper_box!r}.")
        if gripper_box and task not in GRIPPER_BOXES:
            raise ValueError(f"task {task!r} has no gripper box (tasks with one: {list(GRIPPER_BOXES)}); "
                             "pass gripper_box=False.")
        self.gripper_box = bool(gripper_box)
        self._box = np.array(GRIPPER_BOXES[task]) if self.gripper_box else None
        self.render_camera = render_camera

        self.sim = TASKS[task](reward_type=reward_type)
        self.reward_type = reward_type
        model = self.sim.model
        h, w = self.image_size
        self._obs_renderer = RGBDRenderer(model, w, h, camera=camera, fast=fast_render)
        self._video_renderer: RGBDRenderer | None = None
        if render_mode == "rgb_array":
            rh, rw = self.render_size
            self._video_renderer = RGBDRenderer(model, rw, rh, camera=render_camera, fast=False)

        # Touch sensors: (objects, parts) counts; keep only the requested parts.
        parts = self.sim.touch_parts
        self._part_cols = [parts.index(p) for p in _INTERACTION_WITH[interaction_with]]
        self._n_objects = len(self.sim.object_names)
        self._touch_view = self.sim.data.sensordata[self.sim.touch_sensor_slice()]
        self._touch_acc = np.zeros_like(self._touch_view)
        self._episode_touch = False
        self._episode_touch_obj = np.zeros(self._n_objects, dtype=bool)
        self._yaw = 0.0
        site = "object0" if self.sim.has_object else "robot0:grip"
        self._achieved_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self._grip_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "robot0:grip")
        self._camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self._object_bodies = np.array(
            [model.geom_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)] for n in self.sim.object_names],
            dtype=np.int64)
        self._spawn_xy = np.zeros((self._n_objects, 2))
        self._grip_start = np.zeros(3)

        lo, hi = self._depth_bounds()
        obs_spaces: dict[str, spaces.Space] = {
            "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
            "depth": spaces.Box(lo, hi, (h, w, 1), np.float32),
        }
        modalities = {"rgb": "image", "depth": "depth"}
        self._sound: Any = None  # semi_envs.fetch.sound.ContactSound with sound=True
        self._sound_rng: np.random.Generator | None = None
        if sound:
            # numba comes with the sound: only the ids with sound import it
            from semi_envs.fetch.sound import ContactSound

            self._sound = ContactSound(model, sample_rate, self.sim.n_substeps, motor_hum=bool(motor_hum))
            obs_spaces["audio"] = spaces.Box(-1.0, 1.0, (self._sound.window,), np.float32)
            modalities["audio"] = "audio"
        self.sound, self.motor_hum = bool(sound), bool(motor_hum)
        self.sample_rate = sample_rate if sound else None
        self._audio = np.zeros(self._sound.window if sound else 0, np.float32)
        if self.include_state:
            for key, space in self.sim.observation_space.spaces.items():
                obs_spaces[key] = space
            modalities["observation"] = "vector"
        self.observation_space = spaces.Dict(obs_spaces)
        self._obs_keys = list(self.observation_space.spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (5 if self.gripper_rotation else 4,), np.float32)
        self.metadata = {**type(self).metadata, "modalities": modalities}

    # ------------------------------------------------------------------ helpers
    def _depth_bounds(self) -> tuple[float, float]:
        near, far = self.depth_range
        if self.depth_units == "mm":
            return near * 1000.0, far * 1000.0
        if self.depth_units == "normalized":
            return 0.0, 1.0
        return near, far

    def _convert_depth(self, depth_m: np.ndarray) -> np.ndarray:
        near, far = self.depth_range
        d = np.clip(depth_m, near, far)
        if self.depth_units == "mm":
            d = d * 1000.0
        elif self.depth_units == "normalized":
            d = (d - near) / (far - near)
        return d.astype(np.float32, copy=False)[..., None]

    def _apply_action(self, action: np.ndarray) -> None:
        sim = self.sim
        if not self.gripper_rotation:
            sim._set_action(action.astype(np.float64))
            self._clip_to_box()
            return
        self._yaw = float(
            np.clip(
                self._yaw + action[4] * self.max_rotation, -self.rotation_limit, self.rotation_limit
            )
        )
        half = 0.5 * self._yaw
        qz = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, qz, _GRIPPER_QUAT)
        pos = action[:3].astype(np.float64) * 0.05
        grip = 0.0 if sim.block_gripper else float(action[3])
        full = np.concatenate([pos, np.zeros(4), [grip, grip]])
        sim._utils.ctrl_set_action(sim.model, sim.data, full)
        sim._utils.reset_mocap2body_xpos(sim.model, sim.data)
        sim.data.mocap_pos[0] += pos
        sim.data.mocap_quat[0] = quat
        self._clip_to_box()

    def _clip_to_box(self) -> None:
        if self._box is not None:
            np.clip(self.sim.data.mocap_pos[0], self._box[0], self._box[1], out=self.sim.data.mocap_pos[0])

    def _view_flags(self) -> dict[str, bool]:
        """``object_moved``, ``gripper_in_view`` and ``gripper_travel`` of the current state."""
        d = self.sim.data
        moved = bool(self._n_objects) and bool(
            np.any(np.linalg.norm(d.xpos[self._object_bodies, :2] - self._spawn_xy, axis=1) >= MOVED_DISTANCE))
        h, w = self.image_size
        _, inside = project(d.site_xpos[self._grip_site][None], *camera_pose(self.sim.model, d, self._camera_id), w, h)
        travel = float(np.linalg.norm(d.site_xpos[self._grip_site] - self._grip_start))
        return {"object_moved": moved, "gripper_in_view": bool(inside[0]), "gripper_travel": travel}

    def view_report(self) -> dict[str, float]:
        """What the observation camera shows of the goal object and the goal in the current state.

        Returns ``object_pixels`` (pixels of the observation image where ``object0`` is the front
        surface), ``object_projected_pixels`` (pixels inside the projected silhouette of its box,
        in front or not), ``object_occluded`` (visible on less than half of its silhouette),
        ``goal_pixels`` and ``goal_occluded`` the same for the goal marker (a sphere), and
        ``gripper_in_view``. Reach has no object: its object entries are 0.
        """
        m, d = self.sim.model, self.sim.data
        h, w = self.image_size
        pose = camera_pose(m, d, self._camera_id)
        seg = self._obs_renderer.segmentation(d, sites=True)
        out: dict[str, float] = {"gripper_in_view": float(self._view_flags()["gripper_in_view"])}
        if self._n_objects:
            geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, self.sim.object_names[0])
            corners = box_corners((-m.geom_size[geom], m.geom_size[geom]))
            world = d.geom_xpos[geom] + corners @ d.geom_xmat[geom].reshape(3, 3).T
            uv, _ = project(world, *pose, w, h)
            visible, silhouette = int((seg == geom).sum()), hull_pixels(uv, w, h)
        else:
            visible = silhouette = 0
        out.update(object_pixels=float(visible), object_projected_pixels=float(silhouette),
                   object_occluded=float(silhouette > 0 and visible < 0.5 * silhouette))
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "target0")
        centre, radius = d.site_xpos[site], float(m.site_size[site][0])
        uv, _ = project(np.stack([centre, centre + radius * pose[1][:3]]), *pose, w, h)
        disc = float(np.pi * np.sum((uv[1] - uv[0]) ** 2))
        goal = int((seg == m.ngeom + site).sum())
        out.update(goal_pixels=float(goal), goal_occluded=float(goal < 0.5 * min(disc, w * h)))
        return out

    def _simulate(self) -> np.ndarray:
        """Run the substeps, reading the touch sensors after each; return per-object touches."""
        sim, m, d = self.sim, self.sim.model, self.sim.data
        acc, view = self._touch_acc, self._touch_view
        acc[:] = 0.0
        step = mujoco.mj_step
        sound = self._sound
        for k in range(sim.n_substeps):
            step(m, d)
            if k:  # sensors of mj_step k describe state k (state 0 was counted by the last step)
                np.add(acc, view, out=acc)
                if sound is not None:
                    sound.read(d, k - 1)
        sim._step_callback()
        if not sim.block_gripper:
            mujoco.mj_forward(m, d)  # positions of the final state, for the image and its contacts
        np.add(acc, view, out=acc)
        if sound is not None:
            sound.read(d, sim.n_substeps - 1)
            self._audio = sound.render()
        if self._n_objects == 0:
            return np.zeros(0, dtype=bool)
        counts = acc.reshape(self._n_objects, -1)[:, self._part_cols]
        return counts.sum(axis=1) > 0

    def _observe(self, state: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        rgb, depth = self._obs_renderer.render(self.sim.data)
        full = {"rgb": rgb, "depth": self._convert_depth(depth)}
        if self._sound is not None:
            full["audio"] = self._audio
        if self.include_state:
            full.update(state)
        return {k: full[k] for k in self._obs_keys}

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset objects and goal (from ``np_random``); ``options`` is unused."""
        super().reset(seed=seed)
        self.sim._np_random = self.np_random  # one generator for everything
        state, _ = self.sim.reset()
        self.sim._render_callback()  # moves the goal marker into place (and runs mj_forward)
        self._yaw = 0.0
        self._episode_touch = False
        self._episode_touch_obj = np.zeros(self._n_objects, dtype=bool)
        self._spawn_xy = self.sim.data.xpos[self._object_bodies, :2].copy()
        self._grip_start = self.sim.data.site_xpos[self._grip_site].copy()
        if self._sound is not None:
            if seed is not None or self._sound_rng is None:
                self._sound_rng = _child_generator(self.np_random)
            self._sound.reset(self.sim.data, self._sound_rng)
            self._audio = np.zeros(self._sound.window, np.float32)
        info = {
            "is_success": self.sim._is_success(state["achieved_goal"], self.sim.goal),
            "interaction": False,
            "interaction_per_object": np.zeros(self._n_objects, dtype=bool),
            "episode_interaction": False,
            "episode_interaction_per_object": self._episode_touch_obj.copy(),
            **self._view_flags(),
        }
        return self._observe(state), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for 20 substeps; see the class docstring for the info keys."""
        a = np.asarray(action, dtype=np.float32)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action has shape {a.shape}, expected {self.action_space.shape}"
                + (" (pass gripper_rotation=True for a 5-D action)" if a.shape == (5,) else "")
                + "."
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a}; pass finite values in [-1, 1].")
        a = np.clip(a, -1.0, 1.0)
        self._apply_action(a)
        touched = self._simulate()
        if self.include_state:
            state = self.sim._get_obs()
            achieved = state["achieved_goal"]
        else:
            # The state vector is not observed: read only the achieved goal (the same site
            # position gymnasium-robotics' _get_obs returns), skipping ~0.5 ms of Python.
            state = {}
            achieved = self.sim.data.site_xpos[self._achieved_site].copy()
        goal = self.sim.goal
        touch = bool(touched.any())
        self._episode_touch = self._episode_touch or touch
        self._episode_touch_obj |= touched
        info = {
            "is_success": self.sim._is_success(achieved, goal),
            "interaction": touch,
            "interaction_per_object": touched,
            "episode_interaction": self._episode_touch,
            "episode_interaction_per_object": self._episode_touch_obj.copy(),
            **self._view_flags(),
        }
        reward = float(self.sim.compute_reward(achieved, goal, info))
        return self._observe(state), reward, False, False, info

    def get_state(self) -> dict[str, Any]:
        """Everything the next steps depend on, for :meth:`set_state` (:mod:`semi_envs.env_state`):
        MuJoCo's integration state (positions, velocities, controls, mocap, time, the solver's warm
        start), the goal, the episode's flags, and the generators' states."""
        m, d = self.sim.model, self.sim.data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, physics, spec)
        sound = self._sound
        return {
            "physics": physics, "goal": np.array(self.sim.goal, copy=True),
            "np_random": self.np_random.bit_generator.state,
            "episode": (self._yaw, self._episode_touch, self._episode_touch_obj.copy(), self._spawn_xy.copy(),
                        self._grip_start.copy(), self._audio.copy()),
            "sound": None if sound is None else sound.get_state(),
        }

    def set_state(self, state: dict[str, Any]) -> dict[str, np.ndarray]:
        """Continue from :meth:`get_state`'s state exactly as the env that wrote it would; the
        observation of that state (rendered again)."""
        m, d = self.sim.model, self.sim.data
        mujoco.mj_setState(m, d, np.asarray(state["physics"]), mujoco.mjtState.mjSTATE_INTEGRATION)
        self.sim.goal = np.array(state["goal"], copy=True)
        self.sim._render_callback()  # the goal marker where the goal is, then mj_forward
        self.np_random.bit_generator.state = state["np_random"]
        self.sim._np_random = self.np_random
        (self._yaw, self._episode_touch, touch_obj, spawn, grip, audio) = state["episode"]
        self._episode_touch_obj, self._spawn_xy, self._grip_start = touch_obj.copy(), spawn.copy(), grip.copy()
        self._audio = audio.copy()
        if self._sound is not None:
            self._sound.set_state(state["sound"])
            self._sound_rng = self._sound.rng
        return self._observe(self.sim._get_obs() if self.include_state else {})

    # The goal-env methods exist only with include_state=True, the observations with the goal
    # keys: checkers (SB3's check_env) and HER take an env with compute_reward for a goal env.
    def _goal_method(self, name: str) -> Any:
        if not self.__dict__.get("include_state", False):
            raise AttributeError(
                f"FetchRGBDEnv.{name} exists only with include_state=True (the observations then hold "
                "achieved_goal and desired_goal). Fix: gym.make(id, include_state=True) for HER."
            )
        return getattr(self, f"_{name}")

    compute_reward = property(lambda self: self._goal_method("compute_reward"),
                              doc="Vectorised task reward (for HER), with ``include_state=True`` only.")
    compute_terminated = property(lambda self: self._goal_method("compute_terminated"),
                                  doc="Always False (no early termination), with ``include_state=True`` only.")
    compute_truncated = property(lambda self: self._goal_method("compute_truncated"),
                                 doc="Always False (the ``TimeLimit`` truncates), with ``include_state=True`` only.")

    def _compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """Vectorised task reward (for HER): see ``## Rewards``."""
        return self.sim.compute_reward(achieved_goal, desired_goal, info)

    def _compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> bool:
        """Fetch tasks never terminate early."""
        return False

    def _compute_truncated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> bool:
        """Truncation comes from the 50-step ``TimeLimit`` of the registered ids."""
        return False

    def render(self) -> np.ndarray | None:
        """Return a ``render_size`` RGB frame from ``render_camera`` (``render_mode="rgb_array"``)."""
        if self._video_renderer is None:
            gym.logger.warn(
                "render() called with render_mode=None: pass render_mode='rgb_array' to gym.make to get frames."
            )
            return None
        rgb, _ = self._video_renderer.render(self.sim.data, depth=False)
        return rgb

    def close(self) -> None:
        """Free the GL contexts."""
        self._obs_renderer.close()
        if self._video_renderer is not None:
            self._video_renderer.close()

    @property
    def goal(self) -> np.ndarray:
        """Current goal position (the red sphere)."""
        return self.sim.goal

    @property
    def gripper_yaw(self) -> float:
        """Commanded gripper yaw in radians (0 without ``gripper_rotation``)."""
        return self._yaw


class InteractionRate:
    """Episode interaction rate: episodes with at least one touch / finished episodes.

    This is the paper's Table 1 metric. Feed it every step's ``info`` (single env) or ``infos``
    (Gymnasium vector env, dict of arrays) with the done flags; it counts an episode when it ends,
    using ``info["episode_interaction"]`` of that final step, so it is exact, and it ignores the
    reset steps of a vector env's NEXT_STEP autoreset (they are never "done").

    Args:
        key: info key holding the per-episode flag: ``"episode_interaction"`` (default: any
            object) or ``"episode_interaction_per_object"`` with ``index``.
        index: object index for a per-object key (``0``: the goal object of Push3).

    Example:
        >>> rate = InteractionRate()
        >>> rate.update({"episode_interaction": True}, terminated=False, truncated=True)
        >>> rate.update({"episode_interaction": False}, terminated=False, truncated=True)
        >>> rate.episodes, rate.rate
        (2, 0.5)
    """

    def __init__(self, key: str = "episode_interaction", index: int | None = None) -> None:
        self.key = key
        self.index = index
        self.episodes = 0
        self.touched = 0

    def update(self, info: dict[str, Any], terminated: Any, truncated: Any) -> None:
        """Count the episodes that ended at this step."""
        done = np.logical_or(terminated, truncated)
        flags = np.asarray(info[self.key], dtype=bool)
        if self.index is not None:
            flags = flags[..., self.index]
        if done.ndim == 0:
            if done:
                self.add_episode(bool(flags))
            return
        for i in np.flatnonzero(done):
            self.add_episode(bool(flags[i]))

    def add_episode(self, touched: bool) -> None:
        """Record one finished episode."""
        self.episodes += 1
        self.touched += int(bool(touched))

    @property
    def rate(self) -> float:
        """Fraction of finished episodes with a touch (``nan`` before the first episode)."""
        return self.touched / self.episodes if self.episodes else float("nan")


class GoalMethods(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Exposes the goal-env methods of the Fetch env below on the wrapped env itself.

    ``gym.make`` puts ``TimeLimit`` and the other spec wrappers around the env, and Gymnasium 1.x
    wrappers do not forward attributes, so ``gym.make(id, include_state=True).compute_reward``
    would not exist; checkers (SB3's ``check_env``) call it on the env they are given. The
    registered Fetch ids add this wrapper last. Without ``include_state`` the methods are absent
    here too (reading them raises ``AttributeError`` naming the fix).
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    compute_reward = property(lambda self: self.env.unwrapped.compute_reward)
    compute_terminated = property(lambda self: self.env.unwrapped.compute_terminated)
    compute_truncated = property(lambda self: self.env.unwrapped.compute_truncated)
