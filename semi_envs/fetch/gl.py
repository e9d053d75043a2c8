"""Choose a headless OpenGL backend for MuJoCo before :mod:`mujoco` is imported.

MuJoCo's Python bindings read ``MUJOCO_GL`` once, when :mod:`mujoco` is first imported, and pick
their ``GLContext`` class from it. With ``MUJOCO_GL`` unset on a machine without a display, every
render fails with ``an OpenGL platform library has not been loaded``. So every module of this
package that imports :mod:`mujoco` calls :func:`select_gl_backend` *before* that import:

* if the user set ``MUJOCO_GL``, it is respected (and only validated);
* otherwise EGL is tried, then OSMesa; each candidate is probed in a short-lived subprocess that
  really creates a context and draws with it (about half a second, once per process tree: the
  choice is written back to ``os.environ`` so vector-env workers inherit it without probing);
* if neither works, :class:`GLBackendError` says which Debian packages to install.

When :mod:`mujoco` (or ``gymnasium_robotics``) was imported first with ``MUJOCO_GL`` unset, its
``mujoco.GLContext`` is GLFW's, which needs a display. As long as no OpenGL library has been
loaded yet (PyOpenGL not imported), a headless backend is still chosen and the renderer creates
its context with that backend's own class (:func:`gl_context_class`), so the import order does
not matter.

Example:
    >>> from semi_envs.fetch.gl import select_gl_backend
    >>> select_gl_backend() in ("egl", "osmesa", "glfw", "glx")
    True
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable

__all__ = [
    "GL_BACKENDS",
    "GL_PACKAGES",
    "GLBackendError",
    "context_error_hint",
    "gl_context_class",
    "import_robotics_quietly",
    "probe_gl_backend",
    "select_gl_backend",
]

#: Headless backends tried in this order when ``MUJOCO_GL`` is unset.
GL_BACKENDS: tuple[str, ...] = ("egl", "osmesa")

#: Debian packages that provide each backend through Mesa (software rendering on CPU).
GL_PACKAGES: dict[str, str] = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}

_VALID = ("egl", "osmesa", "glfw", "glx")

_PROBE = (
    "import mujoco\n"
    "ctx = mujoco.GLContext(8, 8)\n"
    "ctx.make_current()\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
    "con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_50)\n"
    "ctx.free()\n"
)


class GLBackendError(RuntimeError):
    """No OpenGL backend can render headless; the message names the packages to install."""


def _install_hint() -> str:
    return (
        "Install Mesa's headless GL libraries (Debian/Ubuntu, as root): "
        f"`apt-get install {GL_PACKAGES['egl']}` for EGL, or `apt-get install {GL_PACKAGES['osmesa']}` "
        "for OSMesa; then retry, or set MUJOCO_GL to a backend that works on this machine "
        "(e.g. MUJOCO_GL=glfw with a display)."
    )


def probe_gl_backend(name: str, timeout: float = 60.0) -> str | None:
    """Try to create a MuJoCo GL context with backend ``name`` in a fresh subprocess.

    Args:
        name: ``"egl"`` or ``"osmesa"``.
        timeout: seconds before the probe counts as failed.

    Returns:
        ``None`` if a context was created and a MuJoCo render context made in it, else the
        last lines of the probe's error output.
    """
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if proc.returncode == 0:
        return None
    lines = (proc.stderr or proc.stdout).strip().splitlines()
    return "\n".join(lines[-3:]) or f"exit code {proc.returncode}"


def select_gl_backend(probe: Callable[[str], str | None] = probe_gl_backend) -> str:
    """Make sure ``MUJOCO_GL`` names a working backend, and return it.

    Call this before importing :mod:`mujoco` (it is a no-op after the first successful call in
    a process, because the choice is stored in ``os.environ``).

    Args:
        probe: function that returns ``None`` when a backend works, else an error text
            (injectable for tests).

    Returns:
        The backend name now in ``os.environ["MUJOCO_GL"]``.

    Raises:
        GLBackendError: if ``MUJOCO_GL`` holds an unknown value, or no headless backend works.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        if requested not in _VALID:
            raise GLBackendError(
                f"MUJOCO_GL={requested!r} is not a MuJoCo GL backend; use one of {_VALID} "
                "(egl or osmesa for headless machines), or unset it to let semi_envs choose."
            )
        return requested
    if "mujoco" in sys.modules and "OpenGL" in sys.modules:
        # Too late to choose: an OpenGL platform is bound already. Rendering may still work with
        # a display (glfw); the renderer reports a clear error if it does not.
        return "glfw"
    # mujoco may be imported already (its GLContext is then GLFW's): the chosen backend's own
    # context class still works, see gl_context_class()
    errors: dict[str, str] = {}
    for name in GL_BACKENDS:
        err = probe(name)
        if err is None:
            os.environ["MUJOCO_GL"] = name
            os.environ.setdefault("PYOPENGL_PLATFORM", name)
            return name
        errors[name] = err
    detail = "; ".join(f"{k}: {v.splitlines()[-1] if v else '?'}" for k, v in errors.items())
    raise GLBackendError(f"No headless OpenGL backend works ({detail}). {_install_hint()}")


def gl_context_class() -> type:
    """The ``GLContext`` class of the backend in ``MUJOCO_GL`` (``mujoco.GLContext`` for others).

    Unlike ``mujoco.GLContext``, which :mod:`mujoco` fixed when it was imported, this follows
    ``MUJOCO_GL`` as :func:`select_gl_backend` set it.
    """
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco import GLContext
    return GLContext


def context_error_hint() -> str:
    """Advice appended to errors raised when creating a GL context fails."""
    backend = os.environ.get("MUJOCO_GL", "")
    if not backend:
        return (
            "MUJOCO_GL was unset when mujoco was imported, so no headless backend was loaded: set "
            "MUJOCO_GL=egl (or osmesa) before importing mujoco/gymnasium_robotics, or import "
            "semi_envs first. " + _install_hint()
        )
    return f"MUJOCO_GL={backend!r} could not create a context. " + _install_hint()


def import_robotics_quietly() -> None:
    """Import ``gymnasium_robotics`` without its notice about the Adroit hand envs.

    On import, gymnasium-robotics 1.2.1-1.4.2 prints a notice to stderr that the rewards of its
    Adroit hand envs changed; this package uses none of them, and the notice would open every
    Fetch command's output. Anything else printed during the import still reaches stderr.
    """
    if "gymnasium_robotics" in sys.modules:
        return
    import contextlib
    import io

    captured = io.StringIO()
    with contextlib.redirect_stderr(captured):
        import gymnasium_robotics  # noqa: F401
    rest = [line for line in captured.getvalue().splitlines() if "AdroitHand" not in line]
    if rest:
        print("\n".join(rest), file=sys.stderr)
