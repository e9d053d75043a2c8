"""Numpy raster helpers of the arcade engine: palettes, resizing, and batched drawing of sprites and spans.

The games draw in compiled code (:mod:`semi_envs.arcade.kernels`); these numpy helpers draw into a
``(B, h, w, 3)`` uint8 RGB *canvas* from Python (the engine resizes the canvas to the requested
image size with :func:`nearest_index`, and draws palettes with :func:`random_palette`). Colours are looked up in each env's
palette: ``game.rgb(role)`` is the ``(B, 3)`` colour of a palette role in every env. The cheap way
to draw is to keep a static background canvas per env (walls, bricks, pellets), change it only
where the level changes, copy it each step and put the moving sprites on top. Every helper works
on all ``B`` envs at once with numpy indexing (no Python loop over pixels or envs), so drawing
costs the same few calls for 1 or 64 envs.

Example:
    >>> import numpy as np
    >>> canvas = np.zeros((2, 8, 8, 3), np.uint8)
    >>> red = np.array([[255, 0, 0], [255, 0, 0]], np.uint8)
    >>> blit(canvas, sprite("##", "##"), np.array([[1], [7]]), np.array([[1], [6]]), red)
    >>> int(canvas[0, ..., 0].sum()) // 255, int(canvas[1, 6:8, 6:8, 0].sum()) // 255  # row 7 clamped to 6
    (4, 4)
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Sprite", "blit", "blit_at", "pack_rgb", "put_pixels", "sprite_pixels", "fill_rect", "hspan", "nearest_index", "plot", "random_palette", "sprite"]


class Sprite:
    """A boolean sprite mask with its pixel offsets precomputed (what :func:`blit` draws).

    Attributes:
        mask: ``(sh, sw)`` boolean array.
        shape: ``(sh, sw)``.
    """

    def __init__(self, mask: np.ndarray) -> None:
        self.mask = np.asarray(mask, dtype=bool)
        if self.mask.ndim != 2 or not self.mask.any():
            raise ValueError("a sprite mask must be a 2-D boolean array with at least one pixel on")
        self.shape = self.mask.shape
        self._dy, self._dx = np.nonzero(self.mask)
        self._offsets: dict[int, np.ndarray] = {}

    def offsets(self, width: int) -> np.ndarray:
        """Flat pixel offsets ``dy * width + dx`` of the sprite's pixels on a canvas ``width`` wide."""
        off = self._offsets.get(width)
        if off is None:
            off = self._offsets[width] = (self._dy * width + self._dx).astype(np.intp)
        return off


def sprite(*rows: str) -> Sprite:
    """Build a :class:`Sprite` from ASCII art rows (``#`` or ``X`` on, anything else off).

    Example:
        >>> sprite(".#.", "###").mask.astype(int).tolist()
        [[0, 1, 0], [1, 1, 1]]
    """
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError("sprite() needs one or more rows of equal length")
    return Sprite(np.array([[c in "#X" for c in r] for r in rows], dtype=bool))


def blit(
    canvas: np.ndarray,
    spr: Sprite | np.ndarray,
    y: np.ndarray,
    x: np.ndarray,
    rgb: np.ndarray,
    alive: np.ndarray | None = None,
) -> None:
    """Draw ``N`` copies of a sprite into every env of ``canvas`` at once.

    Positions are clamped so that every sprite lies fully inside the canvas (a sprite at the edge
    is pushed in, never cut or wrapped); hide sprites that are off-screen with ``alive``.

    Args:
        canvas: ``(B, h, w, 3)`` uint8 RGB canvas, modified in place.
        spr: a :class:`Sprite` (or a boolean mask, slower); its top-left corner goes to ``(y, x)``.
        y: ``(B, N)`` integer rows of the sprites' top-left corners.
        x: ``(B, N)`` integer columns.
        rgb: ``(B, 3)`` colour per env (e.g. ``game.rgb(role)``) or ``(B, N, 3)`` per sprite.
        alive: optional ``(B, N)`` boolean mask; sprites where it is False are not drawn.
    """
    if not isinstance(spr, Sprite):
        spr = Sprite(spr)
    b, h, w, _ = canvas.shape
    sh, sw = spr.shape
    yy = np.minimum(np.maximum(y, 0), h - sh).astype(np.intp, copy=False)
    xx = np.minimum(np.maximum(x, 0), w - sw).astype(np.intp, copy=False)
    blit_at(canvas, spr, yy * w + xx, rgb, alive)


def blit_at(
    canvas: np.ndarray, spr: Sprite, pix: np.ndarray, rgb: np.ndarray, alive: np.ndarray | None = None
) -> None:
    """:func:`blit` at precomputed flat pixel positions ``pix = y * w + x`` (``(B, N)``, unchecked).

    The fastest way to draw: games on a grid can keep a table from cell to ``pix``. The caller must
    make sure every sprite lies inside the canvas. ``rgb`` may also be given packed, as
    :func:`pack_rgb` makes it (``(B,)`` or ``(B, N)``), which saves a conversion per call. (Pixels
    are written with one ``ndarray.put`` on a 3-byte view of the canvas, several times faster than
    fancy assignment of RGB rows.)
    """
    if canvas.shape[0] == 1 and rgb.dtype == _RGB:  # one env, packed colours: fewest numpy calls
        if alive is not None:
            pix = pix[alive]
            if rgb.ndim == 2:
                rgb = rgb[alive]
        _pixels(canvas).put(spr.offsets(canvas.shape[2])[:, None] + pix.reshape(1, -1), rgb)
        return
    put_pixels(canvas, *sprite_pixels(canvas.shape, spr, pix, rgb, alive))


def sprite_pixels(
    shape: tuple[int, ...], spr: Sprite, pix: np.ndarray, rgb: np.ndarray, alive: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``(flat indices, packed colours)`` that :func:`blit_at` writes into a canvas of ``shape``.

    Keep them to redraw a layer that did not move with one :func:`put_pixels` call.
    """
    b, h, w, _ = shape
    if b > 1:
        pix = pix + _env_base(b, h * w)
    colors = rgb if rgb.dtype == _RGB else pack_rgb(rgb)
    if alive is not None:
        pix = pix[alive]
        colors = colors[alive] if colors.ndim == 2 else colors[np.nonzero(alive)[0]]
    elif colors.ndim == 1 and b > 1 and pix.shape[1] > 1:
        colors = np.repeat(colors, pix.shape[1])
    # (K, M) indices: put() repeats the M colours cyclically, one per sprite, for each of its K pixels.
    return spr.offsets(w)[:, None] + pix.reshape(1, -1), colors


def put_pixels(canvas: np.ndarray, flat: np.ndarray, colors: np.ndarray) -> None:
    """Write packed ``colors`` at ``flat`` pixel indices of a ``(B, h, w, 3)`` canvas (cyclic colours)."""
    _pixels(canvas).put(flat, colors)


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """Pack ``(..., 3)`` uint8 colours into ``(...)`` 3-byte elements, the form :func:`blit_at` writes."""
    return np.ascontiguousarray(rgb, dtype=np.uint8).view(_RGB)[..., 0]


_RGB = np.dtype((np.void, 3))  # one RGB pixel as a single 3-byte element
_LAST: list[Any] = [None, None]  # the last canvas drawn into and its 3-byte view (games draw several sprites)


def _pixels(canvas: np.ndarray) -> np.ndarray:
    """A C-contiguous ``(B, h, w, 3)`` uint8 ``canvas`` as a flat array of 3-byte pixels (a view)."""
    if _LAST[0] is not canvas:
        _LAST[1] = canvas.reshape(-1, 3).view(_RGB).reshape(-1)
        _LAST[0] = canvas
    return _LAST[1]
_ENV_BASE: dict[tuple[int, int], np.ndarray] = {}


def _env_base(b: int, pixels: int) -> np.ndarray:
    """``(b, 1)`` flat offset of each env's first pixel (cached)."""
    base = _ENV_BASE.get((b, pixels))
    if base is None:
        base = _ENV_BASE[(b, pixels)] = np.arange(0, b * pixels, pixels, dtype=np.intp)[:, None]
    return base


def plot(canvas: np.ndarray, y: np.ndarray, x: np.ndarray, rgb: np.ndarray) -> None:
    """Set one pixel ``(y[i], x[i])`` per env (``(B,)`` int arrays, assumed inside) to ``rgb`` ``(B, 3)``."""
    b, h, w, _ = canvas.shape
    canvas.reshape(-1, 3)[(np.arange(b) * h + y) * w + x] = rgb


def fill_rect(canvas: np.ndarray, y0: int, x0: int, height: int, width: int, rgb: np.ndarray) -> None:
    """Fill the same rectangle in every env with that env's colour ``rgb`` ``(B, 3)`` (or one ``(3,)``)."""
    rgb = np.asarray(rgb)
    canvas[:, y0 : y0 + height, x0 : x0 + width] = rgb[:, None, None, :] if rgb.ndim == 2 else rgb


def hspan(canvas: np.ndarray, y0: int, height: int, x0: np.ndarray, x1: np.ndarray, rgb: np.ndarray) -> None:
    """Fill rows ``y0:y0+height`` between per-env columns ``x0 <= x < x1`` (``(B,)`` arrays) with ``rgb`` ``(B, 3)``."""
    cols = np.arange(canvas.shape[2])
    where = (cols >= np.asarray(x0)[:, None]) & (cols < np.asarray(x1)[:, None])
    np.copyto(canvas[:, y0 : y0 + height], rgb[:, None, None, :], where=where[:, None, :, None])


def nearest_index(src: int, dst: int) -> np.ndarray:
    """Source index of each of ``dst`` output pixels for a nearest-neighbour resize of ``src`` pixels."""
    return np.minimum((np.arange(dst) * src) // dst, src - 1).astype(np.intp)


def random_palette(
    rng: np.random.Generator,
    n: int,
    background_value: tuple[float, float] = (0.0, 0.18),
) -> np.ndarray:
    """Draw a palette of ``n`` colours: index 0 a dark background, the others bright, distinct hues.

    Hues are spread evenly around the colour wheel from a random offset and shuffled, so colours stay
    distinguishable while every reset looks different.

    Returns:
        ``(n, 3)`` uint8 array.

    Example:
        >>> pal = random_palette(np.random.default_rng(0), 6)
        >>> pal.shape, bool(pal[0].max() <= 0.18 * 255 + 1), bool((pal[1:].max(1) >= 0.75 * 255 - 1).all())
        ((6, 3), True, True)
    """
    u = rng.random((4, n))
    hue = (u[0, 0] + np.arange(n) / max(1, n - 1)) % 1.0
    hue[1:] = hue[rng.permutation(n - 1)] if n > 1 else hue[1:]
    hue[0] = u[1, 0]
    sat = np.where(np.arange(n) == 0, 0.2 + 0.5 * u[2], 0.55 + 0.45 * u[2])
    lo, hi = background_value
    val = np.where(np.arange(n) == 0, lo + (hi - lo) * u[3], 0.75 + 0.25 * u[3])
    return (_hsv_to_rgb(hue, sat, val) * 255).round().astype(np.uint8)


def _hsv_to_rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectorised ``colorsys.hsv_to_rgb``: arrays of hue, saturation, value in [0, 1] to ``(n, 3)``."""
    k = (np.array([5.0, 3.0, 1.0]) + 6.0 * h[:, None]) % 6.0
    return v[:, None] - (v * s)[:, None] * np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)
