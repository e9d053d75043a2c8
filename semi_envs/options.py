"""Options the env families share, parsed once: one error type (``ValueError``), one message style.

Example:
    >>> image_size(84), image_size((48, 64)), sample_rate(16000)
    ((84, 84), (48, 64), 16000)
    >>> image_size(4, low=8, high=1024)
    Traceback (most recent call last):
    ValueError: image_size=4 must be an int or a (height, width) pair of ints, each side in [8, 1024] pixels. Fix: e.g. image_size=84.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["image_size", "sample_rate"]


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def image_size(value: Any, *, name: str = "image_size", low: int | tuple[int, int] = 1, high: int = 2048,
               hint: str = "") -> tuple[int, int]:
    """``value`` as ``(height, width)``: an int (a square) or a pair of ints, each side in ``[low, high]``.

    Args:
        value: what the user passed.
        name: the option's name in the message (``image_size``, ``render_size``).
        low: the smallest side, or ``(height, width)`` minima (a game's sprite canvas).
        high: the largest side.
        hint: appended to the message (what to do instead, e.g. a resize wrapper).

    Raises:
        ValueError: not an int or a pair of ints, or a side out of range.
    """
    lo = (low, low) if _is_int(low) else (int(low[0]), int(low[1]))
    if _is_int(value):
        hw = (int(value), int(value))
    elif isinstance(value, (tuple, list)) and len(value) == 2 and all(_is_int(v) for v in value):
        hw = (int(value[0]), int(value[1]))
    else:
        hw = None
    if hw is None or not (lo[0] <= hw[0] <= high and lo[1] <= hw[1] <= high):
        sides = f"[{lo[0]}, {high}]" if lo[0] == lo[1] else f"[{lo[0]}, {high}] (height) and [{lo[1]}, {high}] (width)"
        example = max(84, lo[0], lo[1]) if max(84, lo[0], lo[1]) <= high else high
        raise ValueError(f"{name}={value!r} must be an int or a (height, width) pair of ints, each side in "
                         f"{sides} pixels. Fix: e.g. {name}={example}.{(' ' + hint) if hint else ''}")
    return hw


def sample_rate(value: Any) -> int:
    """``value`` as an audio sample rate: an int in [4000, 48000] Hz.

    Raises:
        ValueError: not an int (a bool is not one), or out of range.
    """
    if not _is_int(value) or not 4000 <= value <= 48000:
        raise ValueError(f"sample_rate={value!r} must be an int in [4000, 48000] Hz. Fix: e.g. sample_rate=16000.")
    return int(value)
