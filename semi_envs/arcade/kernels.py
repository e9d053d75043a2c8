"""What a game's compiled rules may call: random numbers, events and drawing, for one env at a time.

A game's rules are two numba ``@njit(cache=True)`` functions over all envs, which loop over the envs
and apply the rules to env ``i`` (see ``docs/writing-a-game.md``)::

    @njit(cache=True)
    def update(actions, e, s):          # e: the engine's arrays (Engine), s: the game's (its State)
        for i in range(actions.shape[0]):
            if e.active[i]:             # envs about to be reset are skipped
                ...                     # the rules for env i: s.x[i] += ...; emit(e, i, HIT)

    @njit(cache=True)
    def draw(canvas, e, s):             # canvas: (B, h, w, 3) uint8, every pixel to be written
        for i in range(canvas.shape[0]):
            copy(canvas[i], s.background[i])
            blit(canvas[i], BALL, y, x, e.palettes[i, BALL_C])

The single env runs them on arrays of one env, the vector env on all ``num_envs``: one definition of
the rules serves both. Everything here is compiled too, for the kernels to call (from Python the
functions work, at a dispatch cost per call), except :func:`sprite_offsets`, which builds the pixel
table a sprite is drawn with.

``e`` is an :data:`Engine` namedtuple: ``rstate`` (uint64 stream state per env, read with
:func:`rand`), ``counts`` ``(B, n_events)`` (written with :func:`emit`), ``score``, ``lives``,
``steps`` (int64), ``terminated`` (bool: set it to end the episode; ``lives <= 0`` ends it too),
``request`` (int64: a non-zero value asks the game's Python hook ``on_request`` to run for that env
after the step, e.g. to generate a new level from ``np_random``), ``palettes`` ``(B, n_colors, 3)``
uint8 and ``active`` (bool).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from semi_envs.arcade.streams import GAMMA, S11, TO_UNIT, mix64

__all__ = ["Engine", "blit", "copy", "emit", "fill", "rand", "sprite_offsets"]

Engine = namedtuple("Engine", "rstate counts score lives steps terminated request palettes active")


@njit(cache=True)
def rand(e, i):  # noqa: ANN001, ANN201  (numba-typed)
    """The next uniform in [0, 1) of env ``i``'s stream (SplitMix64; the same numbers as ``ArcadeGame.rand``)."""
    z = e.rstate[i] + GAMMA
    e.rstate[i] = z
    return (mix64(z) >> S11) * TO_UNIT


@njit(cache=True)
def emit(e, i, event, n=1):  # noqa: ANN001, ANN201
    """Post ``event`` (its index in the game's ``events``) ``n`` times for env ``i``."""
    e.counts[i, event] += n


@njit(cache=True)
def blit(canvas, offsets, y, x, color):  # noqa: ANN001, ANN201
    """Draw a sprite (its ``(n, 2)`` pixel offsets, see :func:`sprite_offsets`) with its top-left at ``(y, x)``.

    ``canvas`` is one env's ``(h, w, 3)`` canvas and ``color`` a ``(3,)`` uint8 colour (a palette
    row, ``e.palettes[i, role]``). Pixels off the canvas are skipped (sprites are cut at the edges).
    """
    h, w = canvas.shape[0], canvas.shape[1]
    for k in range(offsets.shape[0]):
        yy, xx = y + offsets[k, 0], x + offsets[k, 1]
        if 0 <= yy < h and 0 <= xx < w:
            canvas[yy, xx, 0] = color[0]
            canvas[yy, xx, 1] = color[1]
            canvas[yy, xx, 2] = color[2]


@njit(cache=True)
def copy(dst, src):  # noqa: ANN001, ANN201
    """``dst[...] = src`` for two C-contiguous arrays of one size (a flat loop: numba's slice
    assignment of 3-D uint8 arrays is about 40 times slower)."""
    d, s = dst.reshape(-1), src.reshape(-1)
    for k in range(d.size):
        d[k] = s[k]


@njit(cache=True)
def fill(canvas, y0, y1, x0, x1, color):  # noqa: ANN001, ANN201
    """Fill rows ``y0 <= y < y1`` and columns ``x0 <= x < x1`` of one env's canvas (clipped to it)."""
    h, w = canvas.shape[0], canvas.shape[1]
    for y in range(max(y0, 0), min(y1, h)):
        for x in range(max(x0, 0), min(x1, w)):
            canvas[y, x, 0] = color[0]
            canvas[y, x, 1] = color[1]
            canvas[y, x, 2] = color[2]


def sprite_offsets(*rows: str) -> np.ndarray:
    """The ``(n, 2)`` int64 ``(dy, dx)`` of a sprite's pixels, from ASCII rows (``#`` or ``X`` on).

    Example:
        >>> sprite_offsets(".#", "##").tolist()
        [[0, 1], [1, 0], [1, 1]]
    """
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError("sprite_offsets() needs one or more rows of equal length")
    off = np.array([(y, x) for y, r in enumerate(rows) for x, c in enumerate(r) if c in "#X"], np.int64)
    if off.size == 0:
        raise ValueError("a sprite needs at least one pixel on ('#' or 'X')")
    return off
