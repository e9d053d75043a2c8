"""StreamDigest: the compiled digests equal the numpy formula they document, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from semi_reward.digest import QUANTUM, StreamDigest


def reference(x: np.ndarray, weights: np.ndarray, offset: float | None, step: float | None) -> np.ndarray:
    """The documented digest: ``sum_d q[d] * w[d] mod 2**64`` in numpy's wrapping uint64."""
    x = x.reshape(len(x), -1)
    if step is None:
        q = x.astype(np.int64).view(np.uint64)
    else:
        q = np.rint((x.astype(np.float64) - offset) / step).astype(np.int64).view(np.uint64)
    with np.errstate(over="ignore"):
        return (q * weights).sum(axis=1, dtype=np.uint64).view(np.int64)


SPACES = {
    "pixels": spaces.Box(0, 255, (3, 4, 3), np.uint8),
    "samples": spaces.Box(-32768, 32767, (7,), np.int16),
    "audio": spaces.Box(-1.0, 1.0, (9,), np.float32),
    "depth": spaces.Box(0.3, 3.0, (2, 5), np.float32),
    "vector": spaces.Box(-np.inf, np.inf, (4,), np.float64),
}


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(sorted(SPACES)), batch=st.integers(1, 6), data=st.data())
def test_digests_equal_the_numpy_formula(key: str, batch: int, data: st.DataObject) -> None:
    space = SPACES[key]
    if np.issubdtype(space.dtype, np.integer):
        info = np.iinfo(space.dtype)
        elements = st.integers(int(info.min), int(info.max))
    else:
        low = float(np.min(space.low)) if np.isfinite(space.low).all() else -1e6
        high = float(np.max(space.high)) if np.isfinite(space.high).all() else 1e6
        elements = st.floats(low, high, allow_nan=False, width=np.dtype(space.dtype).itemsize * 8)
    x = data.draw(hnp.arrays(space.dtype, (batch, *space.shape), elements=elements))
    digest = StreamDigest(spaces.Dict({key: space}), [key])
    expected = reference(x, digest._weights[key], digest._offset[key], digest._step[key])
    np.testing.assert_array_equal(digest.stream(key, x), expected)


def test_quantum_decides_what_is_a_copy() -> None:
    space = spaces.Dict({"audio": SPACES["audio"]})
    digest = StreamDigest(space, ["audio"])
    base = np.zeros((1, 9), np.float32)
    near = base + np.float32(0.4 * 2 * QUANTUM)   # less than half a step of 2/4096: the same stream
    far = base + np.float32(2 * QUANTUM)          # a whole step: another stream
    d = digest({"audio": np.concatenate([base, near, far])})[:, 0]
    assert d[0] == d[1] and d[0] != d[2]


def test_non_contiguous_batches_digest_like_their_copies() -> None:
    x = np.random.default_rng(0).integers(0, 256, (4, 4, 3, 3), dtype=np.uint8).transpose(0, 2, 1, 3)
    digest = StreamDigest(spaces.Dict({"pixels": SPACES["pixels"]}), ["pixels"])
    np.testing.assert_array_equal(digest.stream("pixels", x), digest.stream("pixels", np.ascontiguousarray(x)))


@pytest.mark.parametrize("key", ["pixels", "depth"])
def test_digests_are_64_bit_and_batch_independent(key: str) -> None:
    space = SPACES[key]
    x = space.sample()[None].repeat(3, axis=0)
    x[1] = space.sample()
    digest = StreamDigest(spaces.Dict({key: space}), [key])
    d = digest.stream(key, x)
    assert d.dtype == np.int64 and d[0] == d[2] and d[0] != d[1]
    np.testing.assert_array_equal(digest.stream(key, x[1:2]), d[1:2])
