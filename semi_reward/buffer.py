"""A bounded replay buffer of transitions for online reward learning.

Stores, per transition, the observations of the modality keys (in their native dtype: ``uint8``
images stay ``uint8``), the action, and the next observation, in preallocated numpy ring arrays.
A reward declares which fields it needs (``"obs"``, ``"actions"``, ``"next_obs"``) so that, e.g.,
a reward that only looks at ``next_obs`` does not pay the memory for ``obs``.

Memory: ``capacity x (bytes of one observation) x (1 or 2 observation fields)``; for 64x64 RGB +
512 audio samples as ``uint8`` and both fields, 10,000 transitions take about 256 MB.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> obs_space = spaces.Dict({"a": spaces.Box(0, 1, (2,)), "b": spaces.Box(0, 1, (3,))})
    >>> buf = ReplayBuffer(obs_space, ["a", "b"], spaces.Discrete(4), capacity=3, seed=0)
    >>> o = {"a": np.zeros((2, 2), np.float32), "b": np.ones((2, 3), np.float32)}
    >>> buf.add(o, np.array([1, 2]), o); buf.add(o, np.array([3, 0]), o); len(buf)
    3
    >>> sorted(buf.sample(2)["next_obs"])
    ['a', 'b']
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from gymnasium import spaces

__all__ = ["ReplayBuffer"]

FIELDS = ("obs", "actions", "next_obs")


def action_storage(action_space: spaces.Space) -> tuple[tuple[int, ...], np.dtype]:
    """Per-transition shape and dtype that actions are stored with."""
    if isinstance(action_space, spaces.Discrete):
        return (), np.dtype(np.int64)
    if isinstance(action_space, spaces.MultiDiscrete):
        return tuple(action_space.shape), np.dtype(np.int64)
    if isinstance(action_space, spaces.MultiBinary):
        return tuple(action_space.shape), np.dtype(np.int8)
    if isinstance(action_space, spaces.Box):
        return tuple(action_space.shape), np.dtype(np.float32)
    raise TypeError(
        f"unsupported action space {action_space}: use Box, Discrete, MultiDiscrete or MultiBinary"
    )


class ReplayBuffer:
    """Ring buffer of ``(obs, actions, next_obs)`` rows for the given observation keys.

    Args:
        observation_space: the ``Dict`` observation space.
        keys: the observation keys to store (the reward's modality keys).
        action_space: the action space.
        capacity: maximum number of transitions; the oldest are overwritten.
        fields: which of ``("obs", "actions", "next_obs")`` to store.
        seed: seed of the sampling generator.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        keys: Sequence[str],
        action_space: spaces.Space,
        capacity: int,
        fields: Iterable[str] = FIELDS,
        seed: int | None = None,
    ):
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.keys = list(keys)
        self.fields = tuple(f for f in FIELDS if f in set(fields))
        self.rng = np.random.default_rng(seed)
        self._data: dict[str, dict[str, np.ndarray] | np.ndarray] = {}
        for field in ("obs", "next_obs"):
            if field in self.fields:
                self._data[field] = {
                    k: np.zeros((self.capacity, *observation_space.spaces[k].shape), observation_space.spaces[k].dtype)
                    for k in self.keys
                }
        if "actions" in self.fields:
            shape, dtype = action_storage(action_space)
            self._data["actions"] = np.zeros((self.capacity, *shape), dtype)
        self.pos = 0
        self.full = False

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    @property
    def nbytes(self) -> int:
        """Bytes held by the preallocated arrays."""
        total = 0
        for v in self._data.values():
            total += sum(a.nbytes for a in v.values()) if isinstance(v, dict) else v.nbytes
        return total

    def add(
        self,
        obs: Mapping[str, np.ndarray] | None,
        actions: np.ndarray | None,
        next_obs: Mapping[str, np.ndarray] | None,
    ) -> None:
        """Append a batch of ``B`` (already validated) transitions; fields not stored may be None."""
        values = {"obs": obs, "actions": actions, "next_obs": next_obs}
        n = None
        for field in self.fields:
            v = values[field]
            if v is None:
                raise ValueError(f"this buffer stores {field!r}; pass it")
            b = len(v) if not isinstance(v, Mapping) else len(next(iter(v.values())))
            n = b if n is None else n
        if not n:
            return
        if n > self.capacity:  # keep only the newest rows
            sl = slice(n - self.capacity, n)
            values = {f: (None if values[f] is None else
                          ({k: a[sl] for k, a in values[f].items()} if isinstance(values[f], Mapping) else values[f][sl]))
                      for f in values}
            n = self.capacity
        idx = (self.pos + np.arange(n)) % self.capacity
        for field in self.fields:
            src = values[field]
            dst = self._data[field]
            if isinstance(dst, dict):
                for k in self.keys:
                    dst[k][idx] = src[k]
            else:
                dst[idx] = np.asarray(src).reshape(dst[idx].shape)
        if self.pos + n >= self.capacity:
            self.full = True
        self.pos = int((self.pos + n) % self.capacity)

    def get(self, indices: np.ndarray) -> dict:
        """Rows at ``indices`` as ``{"obs": {key: array}, "actions": array, "next_obs": {...}}``."""
        out: dict = {}
        for field in self.fields:
            d = self._data[field]
            out[field] = {k: d[k][indices] for k in self.keys} if isinstance(d, dict) else d[indices]
        return out

    def sample_indices(self, batch_size: int, replace: bool = False) -> np.ndarray:
        """Indices of ``min(batch_size, len(self))`` distinct rows (or ``batch_size`` with replacement)."""
        size = len(self)
        if size == 0:
            raise ValueError("the replay buffer is empty: observe() some transitions first")
        if replace:
            return self.rng.integers(0, size, batch_size)
        n = min(batch_size, size)
        return self.rng.choice(size, n, replace=False)

    def epoch_indices(self, rows: np.ndarray, steps: int, batch_size: int) -> list[np.ndarray]:
        """``steps`` minibatches of ``min(batch_size, len(rows))`` indices: shuffled epochs over ``rows``.

        Each row appears once per epoch; a new shuffle starts when an epoch runs out (so more
        steps than one epoch's worth revisit every row before any row is seen a third time).
        """
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0:
            raise ValueError("no rows to train on: observe() some transitions first")
        size = min(batch_size, len(rows))
        order = self._epoch_order(rows)
        out, start = [], 0
        for _ in range(steps):
            if start + size > len(order):
                rest = order[start:]
                order = np.concatenate([rest, self._epoch_order(rows)])
                start = 0
            out.append(order[start:start + size])
            start += size
        return out

    def _epoch_order(self, rows: np.ndarray) -> np.ndarray:
        return self.rng.permutation(rows)

    def sample(self, batch_size: int, replace: bool = False) -> dict:
        """A random minibatch (distinct rows unless ``replace``); see :meth:`get`."""
        return self.get(self.sample_indices(batch_size, replace))

    def state_dict(self, include_data: bool = False) -> dict:
        """Counters and RNG state; the stored rows too when ``include_data``."""
        state = {"capacity": self.capacity, "pos": self.pos, "full": self.full,
                 "rng": self.rng.bit_generator.state, "has_data": include_data}
        if include_data:
            size = len(self)
            state["data"] = {f: ({k: a[:size].copy() for k, a in d.items()} if isinstance(d, dict) else d[:size].copy())
                             for f, d in self._data.items()}
        return state

    def load_state_dict(self, state: Mapping) -> None:
        """Restore :meth:`state_dict`; without stored rows the buffer restarts empty."""
        if int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"buffer capacity mismatch: saved {state['capacity']}, this buffer {self.capacity}. Fix: "
                f"build the reward with buffer_size={state['capacity']} (or load with IntrinsicReward.load)."
            )
        self.rng.bit_generator.state = state["rng"]
        if state.get("has_data"):
            for f, d in state["data"].items():
                if f not in self._data:
                    continue
                if isinstance(d, Mapping):
                    for k, a in d.items():
                        self._data[f][k][: len(a)] = a
                else:
                    self._data[f][: len(d)] = d
            self.pos, self.full = int(state["pos"]), bool(state["full"])
        else:
            self.pos, self.full = 0, False
