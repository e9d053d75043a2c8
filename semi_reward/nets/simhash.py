"""Counting in a continuous space: SimHash codes (Tang et al. 2017) of observations or features.

* :class:`ObservationVector`: a ``Dict`` observation as one small, centred vector: every key
  whitened by its space's bounds (:class:`semi_reward.nets.running_stats.ModalityNormalizer`
  before any update: ``uint8`` pixels map to about [-1.7, 1.7]), images average-pooled to at most
  ``max_dims`` values per key (Tang et al. downsample Atari frames to 52x52 before hashing),
  other keys pooled along their last axis; all keys concatenated.
* :class:`SimHash`: ``sgn(A g)`` with a fixed Gaussian ``A`` of ``bits`` rows, packed into one
  ``int64`` code per row. Nearby ``g`` share a code; ``bits`` sets how near ("granularity").
* :func:`count_visit`: one more visit of a code in a table of counts.

Example:
    >>> import numpy as np, torch
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8)})
    >>> vec = ObservationVector(space, {"image": "image"}, max_dims=48)
    >>> g = vec({"image": torch.zeros(2, 16, 16, 3, dtype=torch.uint8)})
    >>> tuple(g.shape)
    (2, 48)
    >>> h = SimHash(48, bits=16, generator=torch.Generator().manual_seed(0))
    >>> codes = h(g)
    >>> codes.dtype, bool(codes[0] == codes[1])
    (torch.int64, True)
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from semi_reward.modalities import image_layout
from semi_reward.nets.running_stats import ModalityNormalizer

__all__ = ["ObservationVector", "SimHash", "count_visit"]


class ObservationVector(nn.Module):
    """A ``Dict`` observation as a fixed, centred vector of at most ``max_dims`` values per key.

    Args:
        observation_space: the ``Dict`` space.
        modalities: ``{key: kind}`` of the keys to use.
        max_dims: values kept per key (images: ``C * s * s`` with the largest side ``s`` that fits).
    """

    def __init__(self, observation_space: spaces.Dict, modalities: Mapping[str, str], max_dims: int = 512):
        super().__init__()
        self.keys = list(modalities)
        self.whiten = ModalityNormalizer(observation_space, self.keys)
        self.layouts: dict[str, str] = {}
        self.sizes: dict[str, int] = {}
        dims = 0
        for k in self.keys:
            shape = tuple(observation_space.spaces[k].shape)
            if modalities[k] in ("image", "depth") and len(shape) in (2, 3, 4):
                layout = image_layout(shape)
                channels = 1 if len(shape) == 2 else (shape[0] * shape[-1] if layout == "KHWC"
                                                      else shape[-1] if layout == "HWC" else shape[0])
                side = max(1, int(math.isqrt(max(1, max_dims // channels))))
                self.layouts[k], self.sizes[k] = layout, side
                dims += channels * side * side
            else:
                self.layouts[k], self.sizes[k] = "flat", min(int(max_dims), int(math.prod(shape)) or 1)
                dims += self.sizes[k]
        self.dim = dims

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """``(B, dim)`` float32 vectors of a batch of observations."""
        white = self.whiten.normalize({k: obs[k] for k in self.keys})
        parts = []
        for k in self.keys:
            x = white[k].float()
            b, layout, size = x.shape[0], self.layouts[k], self.sizes[k]
            if layout == "flat":
                x = F.adaptive_avg_pool1d(x.reshape(b, 1, -1), size).reshape(b, -1)
            else:
                if x.dim() == 3:  # (B, H, W)
                    x = x.unsqueeze(-1)
                if layout == "KHWC":  # (B, K, H, W, C) -> (B, H, W, K*C)
                    x = x.permute(0, 2, 3, 1, 4).reshape(b, x.shape[2], x.shape[3], -1)
                if layout != "CHW":
                    x = x.permute(0, 3, 1, 2)
                x = F.adaptive_avg_pool2d(x, size).reshape(b, -1)
            parts.append(x)
        return torch.cat(parts, dim=1)


class SimHash(nn.Module):
    """``sgn(A x)`` packed into ``int64`` codes, with a fixed Gaussian ``A`` (``bits x in_dim``).

    Args:
        in_dim: size of the vectors hashed.
        bits: code length k, at most 63.
        generator: draws ``A`` (the reward's seeded generator).
    """

    def __init__(self, in_dim: int, bits: int, generator: torch.Generator):
        super().__init__()
        if not 1 <= int(bits) <= 63:
            raise ValueError(f"bits must lie in [1, 63] (one int64 code per state), got {bits!r}")
        self.register_buffer("projection", torch.randn(int(bits), int(in_dim), generator=generator))
        self.register_buffer("weights", 2 ** torch.arange(int(bits), dtype=torch.int64))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B,)`` int64 codes of ``(B, in_dim)`` vectors."""
        signs = (x.float() @ self.projection.T) > 0
        return (signs.long() * self.weights).sum(dim=1)


def count_visit(counts: dict[int, int], code: int) -> int:
    """Add one visit of ``code`` to ``counts``; return its count with this visit.

    Example:
        >>> table = {}
        >>> [count_visit(table, c) for c in (7, 7, 3)]
        [1, 2, 1]
    """
    counts[code] = counts.get(code, 0) + 1
    return counts[code]
