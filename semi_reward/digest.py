"""Which modality streams are copies of each other: the test behind SEMI's false-negative masking.

Two streams of one modality (two observations' images, or their audio windows) are
**duplicates** when they are equal after quantising to the modality's resolution:

* integer streams (``uint8`` pixels, ``int16`` samples) as they are;
* float streams in steps of ``1/4096`` of their range (the space's bounds where finite, else
  absolute steps of ``1/4096``): audio in ``[-1, 1]`` at 1/2048 (quieter than 11-bit noise counts
  as the same), depth in ``[0.3, 3.0]`` m at 0.66 mm.

So exact silence equals exact silence, one game sound equals itself wherever it plays, and a frame
equals the frame of an identical state. The test is an exact comparison of 64-bit digests: each
stream's quantised values ``q`` are hashed to ``sum_d q[d] * w[d] mod 2**64`` with fixed random
odd weights ``w`` (``uint64`` arithmetic wraps, so the digest is exact and the same on every
machine); two different streams share a digest with probability about ``2**-64``. One compiled pass
quantises, weighs and sums each row (numba: about 20x numpy's cast-multiply-sum on a 64x64 RGB
batch, which wrote two 8-byte temporaries per pixel), with numpy's results bit for bit.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"audio": spaces.Box(-1.0, 1.0, (4,), np.float32),
    ...                      "image": spaces.Box(0, 255, (2, 2, 3), np.uint8)})
    >>> digest = StreamDigest(space, ["audio", "image"])
    >>> obs = {"audio": np.array([[0, 0, 0, 0], [0, 0, 0, 1e-5], [0.5, 0, 0, 0]], np.float32),
    ...        "image": np.zeros((3, 2, 2, 3), np.uint8)}
    >>> d = digest(obs)
    >>> d.shape, bool(d[0, 0] == d[1, 0]), bool(d[0, 0] == d[2, 0]), bool((d[:, 1] == d[0, 1]).all())
    ((3, 2), True, False, True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from gymnasium import spaces
from numba import njit

from semi_reward.validation import usable_bounds

__all__ = ["StreamDigest", "QUANTUM"]

#: float streams are compared in steps of this share of their range
QUANTUM = 1.0 / 4096.0
_WEIGHT_SEED = 0x5E31  # fixed: digests must not depend on the reward's seed


class StreamDigest:
    """``(B, M)`` int64 digests of the M modality streams of a batch of observations.

    Args:
        observation_space: the ``Dict`` observation space.
        keys: the modality keys, in the order of the digest's columns.
    """

    def __init__(self, observation_space: spaces.Dict, keys: Sequence[str]):
        self.keys = list(keys)
        rng = np.random.default_rng(_WEIGHT_SEED)
        self._weights: dict[str, np.ndarray] = {}
        self._offset: dict[str, float] = {}
        self._step: dict[str, float | None] = {}
        for key in self.keys:
            space = observation_space.spaces[key]
            size = int(np.prod(space.shape))
            self._weights[key] = rng.integers(0, 2**63, size, dtype=np.uint64) * np.uint64(2) + np.uint64(1)
            if np.issubdtype(np.dtype(space.dtype), np.integer):
                self._step[key], self._offset[key] = None, 0.0
                continue
            low = np.asarray(space.low, np.float64).reshape(-1)
            high = np.asarray(space.high, np.float64).reshape(-1)
            if usable_bounds(low, high).all():
                self._offset[key] = float(low.min())
                self._step[key] = float(high.max() - low.min()) * QUANTUM
            else:
                self._offset[key], self._step[key] = 0.0, QUANTUM

    def stream(self, key: str, values: np.ndarray) -> np.ndarray:
        """``(B,)`` digests of one modality's batch ``values`` ``(B, ...)``."""
        x = np.asarray(values).reshape(len(values), -1)
        step = self._step[key]
        if step is None:
            return _integer_digests(x, self._weights[key]).view(np.int64)
        return _float_digests(x, self._weights[key], self._offset[key], step).view(np.int64)

    def __call__(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """``(B, M)`` digests of a batch ``{key: (B, ...)}`` (numpy arrays or CPU tensors)."""
        cols = [self.stream(k, np.asarray(obs[k])) for k in self.keys]
        return np.stack(cols, axis=1)


@njit(cache=True, nogil=True)
def _integer_digests(x: np.ndarray, weights: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    out = np.zeros(x.shape[0], np.uint64)
    for i in range(x.shape[0]):
        acc = np.uint64(0)
        for j in range(x.shape[1]):
            acc += np.uint64(np.int64(x[i, j])) * weights[j]
        out[i] = acc
    return out


@njit(cache=True, nogil=True)
def _float_digests(x: np.ndarray, weights: np.ndarray, offset: float, step: float) -> np.ndarray:  # pragma: no cover
    out = np.zeros(x.shape[0], np.uint64)
    for i in range(x.shape[0]):
        acc = np.uint64(0)
        for j in range(x.shape[1]):
            acc += np.uint64(np.int64(np.rint((np.float64(x[i, j]) - offset) / step))) * weights[j]
        out[i] = acc
    return out
