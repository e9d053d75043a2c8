"""Exact area-average resize of ViZDoom's RGB screen to the observation size.

ViZDoom renders at fixed resolutions (the smallest is 160 x 120), so a 64 x 64 observation is a
downscale. :class:`AreaResize` averages every output pixel over the input area it covers, each
input pixel weighted by its overlap (the box filter of ``cv2.INTER_AREA`` / PIL ``BOX``), as two
separable passes of a few precomputed taps: rows first (contiguous row gathers), then columns.

Example:
    >>> import numpy as np
    >>> resize = AreaResize((120, 160), (64, 64))
    >>> out = resize(np.full((120, 160, 3), 200, np.uint8))
    >>> out.shape, out.dtype, int(out.min()), int(out.max())
    ((64, 64, 3), dtype('uint8'), 200, 200)
"""

from __future__ import annotations

import math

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

    Along an axis resized from ``src`` to ``dst`` pixels every weight is a multiple of ``1 / p``,
    ``p = src / gcd(src, dst)`` (15 for 120 -> 64 rows, 5 for 160 -> 64 columns). Where
    ``255 * p_rows * p_cols`` fits 16 bits the passes run on uint16 with integer weights and the
    sums are divided once at the end (the same result, 15 to 40% faster); otherwise on float32.

    Args:
        src_hw: input ``(height, width)``.
        dst_hw: output ``(height, width)``; equal to ``src_hw`` for a plain copy.
        channels: image channels ``C``.
    """

    def __init__(self, src_hw: tuple[int, int], dst_hw: tuple[int, int], channels: int = 3) -> None:
        self.src_hw = (int(src_hw[0]), int(src_hw[1]))
        self.dst_hw = (int(dst_hw[0]), int(dst_hw[1]))
        self.channels = int(channels)
        (sh, sw), (dh, dw), c = self.src_hw, self.dst_hw, self.channels
        p_rows = sh // math.gcd(sh, dh) if sh != dh else 1
        p_cols = sw // math.gcd(sw, dw) if sw != dw else 1
        self.integer = 255 * p_rows * p_cols <= np.iinfo(np.uint16).max
        dtype = np.uint16 if self.integer else np.float32
        self._scale = np.float32(1.0 / (p_rows * p_cols)) if self.integer else None
        self._rows: list[tuple[np.ndarray, np.ndarray]] = []
        self._cols: list[tuple[np.ndarray, np.ndarray]] = []
        if sh != dh:
            idx, weight = area_taps(sh, dh)
            weight = self._weights(weight, p_rows)
            # Weights pre-broadcast to the full operand shape: same-shape products are several
            # times cheaper than broadcast ones at these sizes.
            self._rows = [
                (
                    np.ascontiguousarray(idx[k]),
                    np.ascontiguousarray(
                        np.broadcast_to(weight[k][:, None], (dh, sw * c)), dtype=dtype
                    ),
                )
                for k in range(idx.shape[0])
            ]
        if sw != dw:
            idx, weight = area_taps(sw, dw)
            weight = self._weights(weight, p_cols)
            # Columns are gathered as flat (column, channel) indices of (h, W * C) rows, which
            # is cheaper than gathering (C,)-sized chunks along the middle axis.
            self._cols = [
                (
                    np.ascontiguousarray((idx[k][:, None] * c + np.arange(c)).reshape(-1)),
                    np.ascontiguousarray(
                        np.broadcast_to(weight[k][None, :, None], (dh, dw, c)).reshape(dh, dw * c),
                        dtype=dtype,
                    ),
                )
                for k in range(idx.shape[0])
            ]

        # Work buffers, reused by every call: fresh temporaries of this size (over glibc's
        # 128 kB mmap threshold for a float input) would be page-faulted in on every call.
        self._x = np.empty((sh, sw * c), dtype)
        self._rows_acc = np.empty((dh, sw * c), dtype)
        self._rows_tmp = np.empty((dh, sw * c), dtype)
        self._cols_acc = np.empty((dh, dw * c), dtype)
        self._cols_tmp = np.empty((dh, dw * c), dtype)
        self._out = np.empty((dh, dw * c), np.float32)

    def _weights(self, weight: np.ndarray, p: int) -> np.ndarray:
        if not self.integer:
            return weight
        scaled = np.rint(weight * p)
        if not np.allclose(scaled, weight * p, atol=1e-6):  # pragma: no cover - by construction
            raise AssertionError("area weights are not multiples of 1 / p")
        return scaled

    @staticmethod
    def _pass(
        x: np.ndarray,
        taps: list[tuple[np.ndarray, np.ndarray]],
        axis: int,
        acc: np.ndarray,
        tmp: np.ndarray,
    ) -> np.ndarray:
        idx, weight = taps[0]
        np.take(x, idx, axis=axis, out=acc)
        acc *= weight
        for idx, weight in taps[1:]:
            np.take(x, idx, axis=axis, out=tmp)
            tmp *= weight
            acc += tmp
        return acc

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Return the resized copy of ``image`` (``(H, W, C)`` uint8)."""
        (sh, sw), (dh, dw), c = self.src_hw, self.dst_hw, self.channels
        if image.shape != (sh, sw, c):
            raise ValueError(f"expected an image of shape {(sh, sw, c)}, got {image.shape}")
        if not self._rows and not self._cols:
            return np.array(image, dtype=np.uint8, copy=True)
        x = self._x
        np.copyto(x, image.reshape(sh, sw * c))
        rows = self._pass(x, self._rows, 0, self._rows_acc, self._rows_tmp) if self._rows else x
        if self._cols:
            out = self._pass(rows, self._cols, 1, self._cols_acc, self._cols_tmp)
        else:
            out = rows
        if self._scale is not None:
            out = np.multiply(out, self._scale, out=self._out)
        np.rint(out, out=out)
        return out.astype(np.uint8).reshape(dh, dw, c)
