"""Where the Fetch cameras look: cameras that frame the gripper's workspace, and image projection.

At 64 x 64 pixels a Fetch camera must choose between seeing the whole reachable workspace and
seeing the 5 cm block: ``external_camera_0`` (43.3 degrees) shows the block as about 3 x 3 pixels,
and a camera zoomed onto the table lets the arm leave the picture, which a trained policy finds.
This module gives both halves of the cure:

* :data:`GRIPPER_BOXES`: per task, a box that the gripper's mocap target is clipped to (as
  Meta-World's Sawyer envs clip theirs to ``mocap_low`` / ``mocap_high``). It holds every place
  where the task puts an object or a goal, plus a margin of one block, so no task becomes
  unsolvable; the gripper cannot wander where no camera of 64 pixels can follow it.
* :func:`framing_camera`: a camera looking at a box from a given direction, with the narrowest
  vertical field of view that keeps all eight corners of the box in the frame. The cameras of
  :data:`TABLE_CAMERAS` are built this way for each task's box and added to its scene.

and the geometry used to check what an image shows: :func:`project` (world points to pixels,
with the image's own convention: row 0 at the top).

Example:
    >>> import numpy as np
    >>> pos, xyaxes, fovy = framing_camera(GRIPPER_BOXES["push"], azimuth=0.0, elevation=90.0, distance=2.0)
    >>> [round(float(v), 3) for v in pos], round(fovy, 1)
    ([1.36, 0.75, 2.508], 12.3)
    >>> uv, inside = project(np.array([[1.36, 0.75, 0.45]]), pos, xyaxes, fovy, 64, 64)
    >>> uv.round(1).tolist(), inside.tolist()      # the box's centre lands in the middle
    ([[32.0, 32.0]], [True])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = [
    "GRIPPER_BOXES",
    "TABLE_CAMERAS",
    "add_table_cameras",
    "box_corners",
    "camera_axes",
    "camera_pose",
    "framing_camera",
    "hull_pixels",
    "project",
]

#: Task -> ``((x, y, z) low, (x, y, z) high)`` in metres, world frame, for the gripper's target.
#: x, y: the object and goal ranges of gymnasium-robotics' Fetch tasks (the initial gripper
#: position 1.34-1.36, 0.75 +- 0.15 m) widened by 5 cm; z: from the lowest point the fingers reach
#: (0.416 m, on the table) to 18 cm above it, or for pick-and-place to the highest goal in the air
#: (0.45 m above the table) plus 2 cm. Slide has none: its puck is meant to travel out of reach.
GRIPPER_BOXES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "reach": ((1.16, 0.55, 0.416), (1.56, 0.95, 0.60)),
    "push": ((1.16, 0.55, 0.416), (1.56, 0.95, 0.60)),
    "push3": ((1.16, 0.55, 0.416), (1.56, 0.95, 0.60)),
    "pick_and_place": ((1.16, 0.55, 0.416), (1.56, 0.95, 0.89)),
}

#: Cameras this package adds to the scenes with a gripper box, framing that box (see
#: :func:`framing_camera`): ``semi_table_camera`` looks down at 60 degrees from beyond the far
#: edge of the table, toward the robot; ``semi_top_camera`` looks straight down from 2 m.
TABLE_CAMERAS: dict[str, dict[str, float]] = {
    "semi_table_camera": {"azimuth": 180.0, "elevation": 60.0, "distance": 1.6},
    "semi_top_camera": {"azimuth": 180.0, "elevation": 90.0, "distance": 2.0},
}


def box_corners(box: Sequence[Sequence[float]]) -> np.ndarray:
    """The eight corners ``(8, 3)`` of an axis-aligned box ``(low, high)``."""
    low, high = np.asarray(box[0], np.float64), np.asarray(box[1], np.float64)
    return np.array([[(low, high)[i][0], (low, high)[j][1], (low, high)[k][2]]
                     for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def camera_axes(azimuth: float, elevation: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(forward, right, up)`` unit vectors of a camera looking along azimuth/elevation (degrees).

    ``azimuth`` is the horizontal direction the camera *looks* toward, from +x counter-clockwise
    (180: toward -x, i.e. from the far side of the Fetch table back at the robot); ``elevation``
    is how far it looks down (90: straight down, its image's "up" then pointing along azimuth).
    """
    a, e = np.radians(azimuth), np.radians(elevation)
    horizontal = np.array([np.cos(a), np.sin(a), 0.0])
    forward = np.cos(e) * horizontal + np.array([0.0, 0.0, -np.sin(e)])
    right = np.cross(horizontal, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return forward, right, up


def framing_camera(box: Sequence[Sequence[float]], azimuth: float, elevation: float, distance: float,
                   margin: float = 0.03) -> tuple[np.ndarray, np.ndarray, float]:
    """A square-image camera aimed at the centre of ``box`` from ``distance`` metres.

    Returns ``(pos, xyaxes, fovy)``: MuJoCo's camera position, its ``xyaxes`` (right, up) and the
    smallest vertical field of view in degrees that shows every corner of the box with ``margin``
    (a fraction of the half-frame) to spare.
    """
    forward, right, up = camera_axes(azimuth, elevation)
    centre = 0.5 * (np.asarray(box[0], np.float64) + np.asarray(box[1], np.float64))
    pos = centre - distance * forward
    rel = box_corners(box) - pos
    ahead = rel @ forward
    if np.any(ahead <= 0):
        raise ValueError(f"distance {distance} puts the camera inside the box; use a larger distance.")
    half = np.max(np.abs(np.stack([rel @ right, rel @ up], axis=1)) / ahead[:, None])
    fovy = float(np.degrees(2.0 * np.arctan(half / (1.0 - margin))))
    return pos, np.concatenate([right, up]), fovy


def project(points: np.ndarray, pos: Sequence[float], xyaxes: Sequence[float], fovy: float,
            width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """World points ``(N, 3)`` -> pixel coordinates ``(N, 2)`` as ``(column, row)`` and an in-frame mask.

    The pinhole model MuJoCo renders with: ``fovy`` is the vertical field of view in degrees and
    pixels are square. A point behind the camera is never in the frame.
    """
    axes = np.asarray(xyaxes, np.float64).reshape(2, 3)
    right, up = axes[0] / np.linalg.norm(axes[0]), axes[1] / np.linalg.norm(axes[1])
    forward = np.cross(up, right)
    rel = np.atleast_2d(np.asarray(points, np.float64)) - np.asarray(pos, np.float64)
    ahead = rel @ forward
    focal = 0.5 * height / np.tan(np.radians(fovy) / 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        col = 0.5 * width + focal * (rel @ right) / ahead
        row = 0.5 * height - focal * (rel @ up) / ahead
    uv = np.stack([col, row], axis=1)
    inside = (ahead > 0) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    return uv, inside


def hull_pixels(uv: np.ndarray, width: int, height: int) -> int:
    """Pixels of a ``width x height`` image whose centres lie inside the convex hull of points ``uv``."""
    pts = sorted(map(tuple, np.asarray(uv, np.float64)))
    if len(pts) < 3:
        return 0

    def chain(points: list) -> list:
        out: list = []
        for p in points:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    hull = np.array(chain(pts)[:-1] + chain(pts[::-1])[:-1])  # counter-clockwise in (col, row)
    cols, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    inside = np.ones((height, width), bool)
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        inside &= (b[0] - a[0]) * (rows - a[1]) - (b[1] - a[1]) * (cols - a[0]) >= 0
    return int(inside.sum())


def camera_pose(model: object, data: object, camera_id: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``(pos, xyaxes, fovy)`` of a camera of a MuJoCo model in its current pose (after ``mj_forward``)."""
    mat = np.asarray(data.cam_xmat[camera_id]).reshape(3, 3)  # type: ignore[attr-defined]
    return (np.asarray(data.cam_xpos[camera_id]).copy(), np.concatenate([mat[:, 0], mat[:, 1]]),  # type: ignore[attr-defined]
            float(model.cam_fovy[camera_id]))  # type: ignore[attr-defined]


def add_table_cameras(spec: object, box: Sequence[Sequence[float]],
                      cameras: Mapping[str, Mapping[str, float]] = TABLE_CAMERAS, pad: float = 0.03) -> None:
    """Add each camera of ``cameras`` to a ``mujoco.MjSpec``, framing ``box`` grown by ``pad`` metres.

    The pad is the grip site's lag behind its mocap target (about 2 cm at a saturated push, more
    where the fingers slide off the table's edge), so that the gripper stays in the frame.
    """
    low, high = np.asarray(box[0], np.float64) - pad, np.asarray(box[1], np.float64) + pad
    for name, where in cameras.items():
        pos, xyaxes, fovy = framing_camera((low, high), where["azimuth"], where["elevation"], where["distance"])
        spec.worldbody.add_camera(name=name, pos=list(pos), xyaxes=list(xyaxes), fovy=fovy)  # type: ignore[attr-defined]
