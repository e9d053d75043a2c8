"""Exact reuse of the features of frames already encoded with unchanged weights.

A frame ``O_{t+1}`` scored at step ``t`` is ``O_t`` at step ``t+1``: :class:`FeatureCache` keys
features by the frames' bytes, so a frozen encoder (ICM with random features, Disagreement) or one
that has not trained since (ICM between rounds) encodes each distinct frame once.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import torch

__all__ = ["FeatureCache"]


class FeatureCache:
    """Features of frames already encoded with the current weights, keyed by the frames' bytes.

    Exact: a row is served from the cache only when every modality's bytes match a stored frame
    (SHA-256 digest of the bytes, truncated to 128 bits); :meth:`clear` whenever the encoder's weights change.
    Least-recently-used entries are dropped beyond ``capacity``.

    Args:
        keys: the modality keys making up one frame.
        capacity: most frames kept.

    Example:
        >>> cache = FeatureCache(["a"], capacity=10)
        >>> calls = []
        >>> def encode(o):
        ...     calls.append(len(o["a"]))
        ...     return o["a"].float() * 2
        >>> x = {"a": torch.tensor([[1.0], [2.0]])}
        >>> cache.features(x, encode).tolist(), cache.features(x, encode).tolist(), calls
        ([[2.0], [4.0]], [[2.0], [4.0]], [2])
    """

    def __init__(self, keys: Sequence[str], capacity: int):
        self.keys = list(keys)
        self.capacity = int(capacity)
        self._store: OrderedDict[bytes, torch.Tensor] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._store)

    def clear(self) -> None:
        """Forget every stored feature (call when the encoder's weights change)."""
        self._store.clear()

    def state_dict(self) -> dict:
        """The stored features, least recently used first (saved with the replay buffer, so that a
        restored reward serves the same rows from the cache and its numbers match bit for bit)."""
        return {"digests": list(self._store), "features": torch.stack(list(self._store.values())) if self._store else None}

    def load_state_dict(self, state: Mapping) -> None:
        """Restore :meth:`state_dict` (replacing what is stored)."""
        features = state.get("features")
        rows = () if features is None else zip(state["digests"], torch.as_tensor(features).unbind(0), strict=True)
        self._store = OrderedDict(rows)

    def digests(self, obs: Mapping[str, torch.Tensor]) -> list[bytes]:
        """One digest per row of the batch ``obs``."""
        arrays = []
        for k in self.keys:
            a = obs[k].detach()
            if a.device.type != "cpu":
                a = a.cpu()
            a = np.ascontiguousarray(a.numpy())
            arrays.append(a.reshape(a.shape[0], -1).view(np.uint8))
        out = []
        for i in range(arrays[0].shape[0]):
            h = hashlib.sha256()  # SHA-NI on current x86 CPUs: about 2x blake2b's speed here
            for a in arrays:
                h.update(a[i].data)
            out.append(h.digest()[:16])
        return out

    def features(
        self, obs: Mapping[str, torch.Tensor], encode: Callable[[Mapping[str, torch.Tensor]], torch.Tensor]
    ) -> torch.Tensor:
        """``(B, F)`` features of ``obs``: cached rows reused, the others encoded in one call."""
        digests = self.digests(obs)
        rows: list[torch.Tensor | None] = [None] * len(digests)
        missing: list[int] = []
        first_of: dict[bytes, int] = {}
        for i, d in enumerate(digests):
            hit = self._store.get(d)
            if hit is not None:
                self._store.move_to_end(d)
                rows[i] = hit
            elif d in first_of:  # duplicate frame inside this batch
                pass
            else:
                first_of[d] = i
                missing.append(i)
        self.hits += len(digests) - len(missing)
        self.misses += len(missing)
        if missing:
            idx = torch.as_tensor(missing, device=next(iter(obs.values())).device)
            new = encode({k: obs[k].index_select(0, idx) for k in self.keys}).detach()
            for j, i in enumerate(missing):
                row = new[j].clone()
                self._store[digests[i]] = row
                rows[i] = row
            while len(self._store) > self.capacity:
                self._store.popitem(last=False)
        for i, d in enumerate(digests):
            if rows[i] is None:
                rows[i] = rows[first_of[d]]
        return torch.stack(rows)  # type: ignore[arg-type]
