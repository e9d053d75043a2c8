"""Exact area-average resize of ViZDoom's RGB screen to the observation size.

ViZDoom renders at fixed resolutions (the smallest is 160 x 120), so a 64 x 64 observation is a
downscale. :class:`AreaResize` averages every output pixel over the input area it covers, each
input pixel weighted by its overlap (the box filter of ``cv2.INTER_AREA`` / PIL ``BOX``), in two
separable passes, rows first: a matrix product per axis where the sizes share a large common
divisor (160x120 to 64x64: about 50 microseconds), precomputed gathered taps otherwise.

Example:
    >>> import numpy as np
    >>> resize = AreaResize((120, 160), (64, 64))
    >>> out = resize(np.full((120, 160, 3), 200, np.uint8))
    >>> out.shape, out.dtype, int(out.min()), int(out.max())
    ((64, 64, 3), dtype('uint8'), 200, 200)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["AreaResize", "area_taps"]


def area_taps(src: int, dst: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights ``(T, dst)`` of an area-average resize of ``src`` pixels to ``dst``.

    Output pixel ``i`` covers the input interval ``[i, i + 1) * src / dst``; tap ``t`` names one
    input pixel it overlaps and the overlap's share. Weights sum to 1 for every output pixel.

    Example:
        >>> idx, w = area_taps(5, 2)
        >>> idx.T.tolist(), w.T.round(2).tolist()
        ([[0, 1, 2], [2, 3, 4]], [[0.4, 0.4, 0.2], [0.2, 0.4, 0.4]])
    """
    scale = src / dst
    lo = np.arange(dst) * scale
    hi = lo + scale
    first = np.floor(lo).astype(np.intp)
    span = int(np.ceil(scale)) + 1
    idx = first[None, :] + np.arange(span)[:, None]
    overlap = np.minimum(hi[None, :], idx + 1) - np.maximum(lo[None, :], idx)
    weight = np.clip(overlap, 0.0, None) / scale
    keep = weight.max(axis=1) > 1e-12
    return np.minimum(idx[keep], src - 1), weight[keep]


class AreaResize:
    """Resizes ``(H, W, C)`` uint8 images to ``(h, w, C)`` by exact area averaging.

    An axis resized from ``src`` to ``dst`` pixels splits into ``g = gcd(src, dst)`` identical
    groups of ``p = src / g`` input and ``q = dst / g`` output pixels (15 -> 8 for 120 -> 64
    rows, 5 -> 2 for 160 -> 64 columns). Where ``q`` is small (at most
    :attr:`GROUPED_MAX_OUT`) the axis is one matrix product with the ``(q, p)`` weights of a
    group (a batched product for rows, a block-diagonal one over the channels for columns);
    otherwise a few gathered taps per output pixel (:func:`area_taps`). Both compute the exact
    area average in float32 and round to nearest.

    Args:
        src_hw: input ``(height, width)``.
        dst_hw: output ``(height, width)``; equal to ``src_hw`` for a plain copy.
        channels: image channels ``C``.
    """

    #: Largest ``q`` (output pixels per group) resized by a matrix product.
    GROUPED_MAX_OUT = 32

    def __init__(self, src_hw: tuple[int, int], dst_hw: tuple[int, int], channels: int = 3) -> None:
        self.src_hw = (int(src_hw[0]), int(src_hw[1]))
        self.dst_hw = (int(dst_hw[0]), int(dst_hw[1]))
        self.channels = int(channels)
        (sh, sw), (dh, dw), c = self.src_hw, self.dst_hw, self.channels
        self._rows = self._plan(sh, dh, rows=True)
        self._cols = self._plan(sw, dw, rows=False)
        # A reused float input: a fresh one (over glibc's 128 kB mmap threshold at 160x120)
        # would be page-faulted in on every call.
        self._x = np.empty((sh, sw * c), np.float32)

    def _plan(self, src: int, dst: int, rows: bool) -> tuple[str, Any] | None:
        """How to resize one axis: None, ``("grouped", weights)`` or ``("taps", taps)``."""
        if src == dst:
            return None
        (_, sw), (dh, _), c = self.src_hw, self.dst_hw, self.channels
        g = math.gcd(src, dst)
        p, q = src // g, dst // g
        idx, weight = area_taps(src, dst)
        if q <= self.GROUPED_MAX_OUT:
            local = np.zeros((q, p))  # the first group's weights; every group has the same
            for k in range(idx.shape[0]):
                for j in range(q):
                    if weight[k, j] > 0:
                        local[j, idx[k, j]] += weight[k, j]
            if rows:
                return ("grouped", (g, p, local.astype(np.float32)))
            block = np.zeros((p * c, q * c), np.float32)  # (column, channel) -> same channel
            for ch in range(c):
                block[ch::c, ch::c] = local.T
            return ("grouped", (g, p, block))
        # Weights pre-broadcast to the operand shape: same-shape products are several times
        # cheaper than broadcast ones at these sizes. Columns are gathered as flat
        # (column, channel) indices of (h, W * C) rows.
        if rows:
            taps = [
                (
                    np.ascontiguousarray(idx[k]),
                    np.ascontiguousarray(
                        np.broadcast_to(weight[k][:, None], (dh, sw * c)), dtype=np.float32
                    ),
                )
                for k in range(idx.shape[0])
            ]
        else:
            taps = [
                (
                    np.ascontiguousarray((idx[k][:, None] * c + np.arange(c)).reshape(-1)),
                    np.ascontiguousarray(
                        np.broadcast_to(weight[k][None, :, None], (dh, dst, c)).reshape(
                            dh, dst * c
                        ),
                        dtype=np.float32,
                    ),
                )
                for k in range(idx.shape[0])
            ]
        return ("taps", taps)

    @staticmethod
    def _taps(x: np.ndarray, taps: list[tuple[np.ndarray, np.ndarray]], axis: int) -> np.ndarray:
        idx, weight = taps[0]
        acc = np.take(x, idx, axis=axis)
        acc *= weight
        for idx, weight in taps[1:]:
            tmp = np.take(x, idx, axis=axis)
            tmp *= weight
            acc += tmp
        return acc

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Return the resized copy of ``image`` (``(H, W, C)`` uint8)."""
        (sh, sw), (dh, dw), c = self.src_hw, self.dst_hw, self.channels
        if image.shape != (sh, sw, c):
            raise ValueError(f"expected an image of shape {(sh, sw, c)}, got {image.shape}")
        if self._rows is None and self._cols is None:
            return np.array(image, dtype=np.uint8, copy=True)
        x = self._x
        np.copyto(x, image.reshape(sh, sw * c))
        if self._rows is None:
            out = x
        elif self._rows[0] == "grouped":
            g, p, local = self._rows[1]
            out = np.matmul(local, x.reshape(g, p, sw * c)).reshape(dh, sw * c)
        else:
            out = self._taps(x, self._rows[1], axis=0)
        if self._cols is not None:
            if self._cols[0] == "grouped":
                g, p, block = self._cols[1]
                out = (out.reshape(dh * g, p * c) @ block).reshape(dh, dw * c)
            else:
                out = self._taps(out, self._cols[1], axis=1)
        out = np.rint(out, out=out) if out is not x else np.rint(out)
        return out.astype(np.uint8).reshape(dh, dw, c)
