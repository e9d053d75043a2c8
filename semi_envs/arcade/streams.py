"""The per-env counter-based random streams of the arcade engine (SplitMix64).

Each env's stream is SplitMix64 (Steele, Lea and Flood 2014) over a 64-bit key drawn from its
``np_random`` at reset: the ``n``-th number is ``mix(key + n * GAMMA)``. The state ``key + n *
GAMMA`` is one uint64 per env, so a draw costs a few integer operations in compiled code
(:func:`semi_envs.arcade.kernels.rand`) or a dozen numpy calls for all envs (:func:`units`); no env's
stream depends on the others. The incongruity knob reads numbers at fixed counters of a second key
(:func:`unit_int`), so it advances no stream.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["GAMMA", "MIX1", "MIX2", "TO_UNIT", "mix64", "mix64_int", "unit", "unit_int", "units"]

GAMMA = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
S30, S27, S31, S11 = (np.uint64(v) for v in (30, 27, 31, 11))
TO_UNIT = 2.0**-53
_M64 = (1 << 64) - 1


def mix64_int(z: int) -> int:
    """The SplitMix64 finalizer on a Python int."""
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return z ^ (z >> 31)


def unit_int(key: int, ctr: int) -> float:
    """The uniform in [0, 1) at counter ``ctr`` of the stream keyed ``key`` (Python ints)."""
    return (mix64_int((key + ctr * 0x9E3779B97F4A7C15) & _M64) >> 11) * TO_UNIT


def units(key: np.ndarray, ctr: np.ndarray) -> np.ndarray:
    """:func:`unit_int` on uint64 arrays (bit-identical)."""
    z = key + ctr * GAMMA
    z ^= z >> S30
    z *= MIX1
    z ^= z >> S27
    z *= MIX2
    z ^= z >> S31
    return (z >> S11) * TO_UNIT


@njit(cache=True)
def mix64(z):  # noqa: ANN001, ANN201  (compiled: z is a uint64)
    """The SplitMix64 finalizer on a uint64 (compiled; :func:`mix64_int`'s numbers)."""
    z = (z ^ (z >> S30)) * MIX1
    z = (z ^ (z >> S27)) * MIX2
    return z ^ (z >> S31)


@njit(cache=True)
def unit(key, ctr):  # noqa: ANN001, ANN201
    """:func:`unit_int` on uint64s (compiled, bit-identical)."""
    return (mix64(key + ctr * GAMMA) >> S11) * TO_UNIT
