"""Fast one-pass RGB-D rendering of MuJoCo scenes on CPU (Mesa llvmpipe).

MuJoCo does no view-frustum culling: every triangle of every visible geom costs the same whether
it lands in the frame or not, and the Fetch scene has about 34k mesh faces, most of them on robot
parts that a table-facing camera never sees. :class:`RGBDRenderer` therefore draws from a
*render-only copy* of the physics model (physics is never touched) in which

* geoms of bodies outside the camera's view are moved to a geom group that the scene option
  leaves off (a per-camera list, :data:`OUT_OF_VIEW_BODIES`; verified against a full render of the
  workspace extremes in the tests), and helper sites (the invisible grip site, the object's centre
  marker) are hidden the same way, while the goal site stays visible;
* the remaining meshes are simplified by vertex clustering on a grid (``mesh_cell`` metres; the
  cluster's vertices move to their mean, degenerate faces are dropped);
* sphere/cylinder tessellation is coarse (``vis.quality``), multisampling is off
  (``offsamples = 0``), the offscreen buffer has exactly the image size, and skybox, shadows,
  reflections and haze are off;

and colour and depth are read back from ONE ``mjr_render`` with ONE ``mjr_readPixels``. Depth is
converted from the reversed-Z buffer of MuJoCo's GL context to metres along the optical axis.

Example:
    >>> import mujoco
    >>> xml = '<mujoco><worldbody><camera name="c" pos="0 0 2"/><geom size=".5 .5 .05" type="box"/></worldbody></mujoco>'
    >>> model = mujoco.MjModel.from_xml_string(xml)
    >>> data = mujoco.MjData(model)
    >>> mujoco.mj_forward(model, data)
    >>> r = RGBDRenderer(model, 16, 16, camera="c")
    >>> rgb, depth = r.render(data)
    >>> rgb.shape, depth.shape, round(float(depth[8, 8]), 3)
    ((16, 16, 3), (16, 16), 1.95)
    >>> r.close()
"""

from __future__ import annotations

from collections.abc import Iterable

from semi_envs.fetch.gl import context_error_hint, gl_context_class, select_gl_backend

select_gl_backend()  # must run before mujoco is imported: mujoco binds its GL backend on import

import atexit  # noqa: E402
import copy  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import weakref  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

__all__ = [
    "FREE_CAMERA",
    "HIDDEN_GROUP",
    "OUT_OF_VIEW_BODIES",
    "RGBDRenderer",
    "build_render_model",
]

#: Geom/site group used for hidden elements; the scene option turns this group off.
HIDDEN_GROUP = 5

#: The gymnasium-robotics free camera used for ``render()`` videos (``camera="free"``).
FREE_CAMERA: dict[str, object] = {
    "distance": 2.5,
    "azimuth": 132.0,
    "elevation": -14.0,
    "lookat": (1.3, 0.75, 0.55),
}

#: Bodies whose geoms are not drawn for a fixed camera of the Fetch scenes. For
#: ``external_camera_0`` these are the parts it never sees (head, shoulder, laser, e-stop) plus
#: the robot's base and torso, which it sees only in the background at the top of the frame
#: (drawing them would cost about a third of the render time). Cameras not listed keep every body.
OUT_OF_VIEW_BODIES: dict[str, tuple[str, ...]] = {
    "external_camera_0": (
        "robot0:mocap",
        "robot0:base_link",
        "robot0:torso_lift_link",
        "robot0:torso_fixed_link",
        "robot0:head_pan_link",
        "robot0:head_tilt_link",
        "robot0:shoulder_pan_link",
        "robot0:estop_link",
        "robot0:laser_link",
    ),
}
OUT_OF_VIEW_BODIES["semi_slide_camera"] = OUT_OF_VIEW_BODIES["external_camera_0"]
# The cameras framing the gripper box: the same parts, and for semi_table_camera the shoulder's
# lift link too, which it never sees (the base it sees only at the frame's top edge, as above).
OUT_OF_VIEW_BODIES["semi_top_camera"] = OUT_OF_VIEW_BODIES["external_camera_0"]
OUT_OF_VIEW_BODIES["semi_table_camera"] = (*OUT_OF_VIEW_BODIES["external_camera_0"], "robot0:shoulder_lift_link")

#: Sites hidden in the render copy (never meant to be seen; the goal site ``target0`` stays).
_HIDDEN_SITE_PREFIXES = ("robot0:grip", "object")


_LIVE: weakref.WeakSet[RGBDRenderer] = weakref.WeakSet()


_ATEXIT = []


def _close_all() -> None:
    # Registered after the first GLContext exists, hence after mujoco.egl registers
    # eglTerminate, so it runs first: contexts are freed while the EGL display still exists,
    # not in __del__ during interpreter teardown (which prints EGL_NOT_INITIALIZED errors).
    for renderer in list(_LIVE):
        renderer.close()


_FORKED_AFTER_EGL: list[bool] = []


def _mark_fork_after_egl() -> None:
    # A child forked (AsyncVectorEnv's default on Linux) after its parent opened an EGL display
    # inherits Mesa's state but not its worker threads: any EGL call in the child deadlocks.
    # Remember it, so the child raises a clear error instead of hanging.
    egl = sys.modules.get("mujoco.egl")
    if egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None:
        _FORKED_AFTER_EGL.append(True)
        for renderer in list(_LIVE):  # never touch the inherited contexts
            renderer._gl = None
            renderer._con = None
        _LIVE.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_mark_fork_after_egl)


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, idx: int) -> str:
    return mujoco.mj_id2name(model, obj, idx) or ""


def _simplify_mesh(model: mujoco.MjModel, mesh_id: int, cell: float) -> None:
    """Vertex-cluster one mesh of ``model`` in place (render copy only)."""
    vadr, vnum = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    fadr, fnum = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    verts = model.mesh_vert[vadr : vadr + vnum]
    keys = np.floor(verts / cell).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    rep = first[inverse]  # representative (existing) vertex of each vertex's cell
    # Move each representative to its cluster's mean, so the coarse mesh stays centred.
    sums = np.zeros((len(first), 3))
    np.add.at(sums, inverse, verts)
    counts = np.bincount(inverse, minlength=len(first))[:, None]
    verts[first] = (sums / counts).astype(verts.dtype)
    faces = model.mesh_face[fadr : fadr + fnum]
    new = rep[faces]
    keep = (new[:, 0] != new[:, 1]) & (new[:, 1] != new[:, 2]) & (new[:, 0] != new[:, 2])
    # Drop duplicate triangles (same vertex set), keeping the first occurrence.
    idx = np.flatnonzero(keep)
    _, uniq = np.unique(np.sort(new[idx], axis=1), axis=0, return_index=True)
    idx = idx[np.sort(uniq)]
    k = len(idx)
    model.mesh_face[fadr : fadr + k] = new[idx]
    model.mesh_facenormal[fadr : fadr + k] = model.mesh_facenormal[fadr : fadr + fnum][idx]
    if model.mesh_texcoordnum[mesh_id] > 0:
        model.mesh_facetexcoord[fadr : fadr + k] = model.mesh_facetexcoord[fadr : fadr + fnum][idx]
    model.mesh_facenum[mesh_id] = k


def build_render_model(
    model: mujoco.MjModel,
    width: int,
    height: int,
    *,
    hide_bodies: Iterable[str] = (),
    mesh_cell: float | None = 0.01,
    low_quality: bool = True,
) -> mujoco.MjModel:
    """Return a render-only copy of ``model`` tuned for speed (see the module docstring).

    Args:
        model: the physics model (left untouched).
        width: image width; the offscreen buffer gets exactly this size.
        height: image height.
        hide_bodies: names of bodies whose geoms are moved to :data:`HIDDEN_GROUP`.
        mesh_cell: vertex-clustering grid in metres for the kept meshes; ``None`` keeps them.
        low_quality: coarse tessellation and no multisampling.

    Returns:
        A new ``MjModel`` with the same sizes as ``model`` (so ``model``'s ``MjData`` renders it).

    Raises:
        ValueError: if a name in ``hide_bodies`` is not a body of ``model``.
    """
    rm = copy.deepcopy(model)
    rm.vis.global_.offwidth = int(width)
    rm.vis.global_.offheight = int(height)

    def body_ids(names: Iterable[str], what: str) -> set[int]:
        ids = set()
        for name in names:
            bid = mujoco.mj_name2id(rm, mujoco.mjtObj.mjOBJ_BODY, name)
            if bid < 0:
                raise ValueError(
                    f"{what}: {name!r} is not a body of this model; drop it from the list."
                )
            ids.add(bid)
        return ids

    hidden_bodies = body_ids(hide_bodies, "hide_bodies")

    for g in range(rm.ngeom):
        if int(rm.geom_bodyid[g]) in hidden_bodies:
            rm.geom_group[g] = HIDDEN_GROUP
    for s in range(rm.nsite):
        if _name(rm, mujoco.mjtObj.mjOBJ_SITE, s).startswith(_HIDDEN_SITE_PREFIXES):
            rm.site_group[s] = HIDDEN_GROUP
    if mesh_cell is not None:
        cells: dict[int, float] = {}
        for g in range(rm.ngeom):
            if rm.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and rm.geom_group[g] != HIDDEN_GROUP:
                cells[int(rm.geom_dataid[g])] = mesh_cell
        for mid, cell in sorted(cells.items()):
            _simplify_mesh(rm, mid, float(cell))
    if low_quality:
        rm.vis.quality.offsamples = 0
        rm.vis.quality.numslices = 8
        rm.vis.quality.numstacks = 4
        rm.vis.quality.numquads = 1
    return rm


class RGBDRenderer:
    """Render RGB and metric depth of one camera in a single pass (lazy GL context).

    Args:
        model: physics model; a render-only copy is made (physics is never modified).
        width: image width in pixels.
        height: image height in pixels.
        camera: a camera name of ``model``, or ``"free"`` for the gymnasium-robotics video camera.
        fast: build the simplified render copy (:func:`build_render_model`); ``False`` renders the
            full scene at default quality (reference images, videos).
        hide_bodies: override the per-camera :data:`OUT_OF_VIEW_BODIES` list (fast mode only).
        mesh_cell: vertex-clustering grid in metres (fast mode only).

    Raises:
        ValueError: size < 1 or an unknown camera (the message lists the valid cameras).

    Example:
        >>> import mujoco
        >>> model = mujoco.MjModel.from_xml_string(
        ...     '<mujoco><worldbody><camera name="top" pos="0 0 1"/>'
        ...     '<geom type="box" size=".5 .5 .1"/></worldbody></mujoco>')
        >>> data = mujoco.MjData(model); mujoco.mj_forward(model, data)
        >>> rgb, depth = RGBDRenderer(model, 8, 8, camera="top").render(data)
        >>> round(float(depth[4, 4]), 2)
        0.9
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        camera: str = "external_camera_0",
        *,
        fast: bool = True,
        hide_bodies: Iterable[str] | None = None,
        mesh_cell: float | None = 0.01,
    ) -> None:
        if int(width) < 1 or int(height) < 1:
            raise ValueError(
                f"image size must be at least 1x1 pixels, got {width}x{height}: pass a positive size, e.g. 64."
            )
        self.width, self.height = int(width), int(height)
        self.camera = camera
        cam = mujoco.MjvCamera()
        if camera == "free":
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.distance = float(FREE_CAMERA["distance"])  # type: ignore[arg-type]
            cam.azimuth = float(FREE_CAMERA["azimuth"])  # type: ignore[arg-type]
            cam.elevation = float(FREE_CAMERA["elevation"])  # type: ignore[arg-type]
            cam.lookat[:] = FREE_CAMERA["lookat"]  # type: ignore[index]
        else:
            cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam_id < 0:
                names = [_name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
                raise ValueError(f"unknown camera {camera!r}: use one of {names + ['free']}.")
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = cam_id
        self._cam = cam
        if fast:
            hide = OUT_OF_VIEW_BODIES.get(camera, ()) if hide_bodies is None else tuple(hide_bodies)
            self.model = build_render_model(
                model,
                self.width,
                self.height,
                hide_bodies=hide,
                mesh_cell=mesh_cell,
            )
        else:
            self.model = copy.deepcopy(model)
            self.model.vis.global_.offwidth = max(self.width, model.vis.global_.offwidth)
            self.model.vis.global_.offheight = max(self.height, model.vis.global_.offheight)
        self.fast = fast
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[HIDDEN_GROUP] = 0
        self._opt.sitegroup[HIDDEN_GROUP] = 0
        self._scn = mujoco.MjvScene(self.model, maxgeom=max(1000, 2 * self.model.ngeom))
        if fast:
            for flag in ("mjRND_SKYBOX", "mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_HAZE"):
                self._scn.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._zbuf = np.empty((self.height, self.width), dtype=np.float32)
        extent = float(self.model.stat.extent)
        near = np.float32(self.model.vis.map.znear * extent)
        far = np.float32(self.model.vis.map.zfar * extent)
        c = -(far + near) / (far - near)
        d = -(np.float32(2) * far * near) / (far - near)
        # Reversed-Z projection of MuJoCo's context: z_window = -0.5 * ndc_z + 0.5.
        self._c, self._d = (
            float(np.float32(-0.5) * c - np.float32(0.5)),
            float(np.float32(-0.5) * d),
        )
        self.near, self.far = float(near), float(far)
        self._gl: object | None = None
        self._con: mujoco.MjrContext | None = None

    def _ensure_context(self) -> None:
        if self._con is not None:
            return
        if _FORKED_AFTER_EGL:
            raise RuntimeError(
                "this process was forked after its parent rendered with EGL, and EGL cannot be used "
                "after fork (it would deadlock). Create vector envs before rendering in the parent, or "
                "use a fresh interpreter per worker: gym.vector.AsyncVectorEnv(fns, context='spawn') "
                "(or 'forkserver'); SB3: SubprocVecEnv(fns, start_method='spawn')."
            )
        try:
            gl = gl_context_class()(self.width, self.height)
            gl.make_current()
        except Exception as exc:  # noqa: BLE001 - re-raised with the fix
            raise RuntimeError(
                f"could not create an OpenGL context ({exc}). {context_error_hint()}"
            ) from exc
        self._gl = gl
        _LIVE.add(self)
        if not _ATEXIT:
            _ATEXIT.append(atexit.register(_close_all))
        self._con = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_50)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        # Reversed Z (1 at the near plane, 0 at the far plane): full float precision far away.
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR

    def _draw(self, data: mujoco.MjData, catmask: int = mujoco.mjtCatBit.mjCAT_ALL) -> None:
        self._ensure_context()
        self._gl.make_current()  # type: ignore[union-attr]
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam, catmask, self._scn)
        mujoco.mjr_render(self._rect, self._scn, self._con)

    def render(
        self, data: mujoco.MjData, depth: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Render ``data`` (an ``MjData`` of the physics model) from the camera.

        Args:
            data: simulation state; positions must be current (``mj_forward`` or a step).
            depth: also read and convert the depth buffer.

        Returns:
            ``(rgb, depth)``: new arrays ``(H, W, 3)`` uint8 and ``(H, W)`` float32 metres along the
            optical axis (``None`` when ``depth=False``), top row first.
        """
        self._draw(data)
        mujoco.mjr_readPixels(self._rgb, self._zbuf if depth else None, self._rect, self._con)
        rgb = self._rgb[::-1].copy()
        if not depth:
            return rgb, None
        z = self._zbuf[::-1].astype(np.float64)
        return rgb, (self._d / (z + self._c)).astype(np.float32)

    def segmentation(self, data: mujoco.MjData, sites: bool = False) -> np.ndarray:
        """Return ``(H, W)`` int32 geom ids per pixel (-1 where no geom), for visibility checks.

        With ``sites=True`` a pixel where a site is drawn reads ``model.ngeom + site id``.
        """
        flags = self._scn.flags.copy()
        self._scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            self._draw(data, catmask=mujoco.mjtCatBit.mjCAT_ALL)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        finally:
            np.copyto(self._scn.flags, flags)
        img = self._rgb[::-1].astype(np.int64)
        seg = img[..., 0] + img[..., 1] * 256 + img[..., 2] * 65536
        ngeom = self._scn.ngeom
        table = np.full(ngeom + 1, -1, dtype=np.int32)
        for i in range(ngeom):
            g = self._scn.geoms[i]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                table[g.segid + 1] = g.objid
            elif sites and g.objtype == mujoco.mjtObj.mjOBJ_SITE:
                table[g.segid + 1] = self.model.ngeom + g.objid
        seg = np.where(seg <= ngeom, seg, 0)
        return table[seg]

    def close(self) -> None:
        """Free the GL resources (safe to call twice)."""
        if self._con is not None:
            self._con.free()
            self._con = None
        if self._gl is not None:
            try:
                self._gl.free()  # type: ignore[attr-defined]
            except Exception:  # noqa: BLE001 - context may already be gone at interpreter exit
                pass
            self._gl = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    @staticmethod
    def stats(model: mujoco.MjModel) -> dict[str, int]:
        """Count geoms and mesh faces drawn for ``model`` (hidden group excluded)."""
        drawn = [g for g in range(model.ngeom) if model.geom_group[g] != HIDDEN_GROUP]
        faces = sum(
            int(model.mesh_facenum[model.geom_dataid[g]])
            for g in drawn
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        )
        return {"geoms": len(drawn), "mesh_faces": faces}
