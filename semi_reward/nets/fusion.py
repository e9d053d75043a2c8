"""Fusion of modality features with modality dropout (paper Eq. 3).

``z = (sum_i 1^i f_i) / (sum_i 1^i)``: the mean of the features that are present. The action
incongruity (Eq. 4) evaluates the policy on all ``2^M - 1`` non-empty subsets.

Example:
    >>> import torch
    >>> subset_masks(2).int().tolist()
    [[1, 0], [0, 1], [1, 1]]
    >>> f = torch.tensor([[[1.0, 0.0], [3.0, 2.0]]])          # B=1, M=2, F=2
    >>> fuse(f, torch.tensor([True, True])).tolist()
    [[2.0, 1.0]]
"""

from __future__ import annotations

import torch

__all__ = ["subset_masks", "fuse", "random_masks"]


def _subset_bits(subsets: torch.Tensor, m: int) -> torch.Tensor:
    """Subset numbers ``(S,)`` in ``[1, 2**m)`` -> bool masks ``(S, m)`` (bit ``i`` = modality ``i``)."""
    bits = torch.arange(m, device=subsets.device)
    return ((subsets[:, None] >> bits[None, :]) & 1).bool()


def subset_masks(m: int, device: torch.device | str | None = None) -> torch.Tensor:
    """All non-empty subsets of ``m`` modalities as a bool tensor ``(2**m - 1, m)``.

    Row ``s - 1`` is the binary expansion of ``s`` (bit ``i`` = modality ``i``), so singletons come
    first for ``m = 2`` and the full set is always the last row.
    """
    if m < 1:
        raise ValueError(f"need at least one modality, got m={m}")
    return _subset_bits(torch.arange(1, 2**m, device=device), m)


def fuse(features: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of the present modality features (Eq. 3).

    Args:
        features: ``(B, M, F)``.
        mask: ``(M,)`` (same subset for the batch) or ``(B, M)`` bool/0-1; every row non-empty.

    Returns:
        ``(B, F)``.
    """
    if features.dim() != 3:
        raise ValueError(f"features must be (B, M, F), got {tuple(features.shape)}")
    w = mask.to(features.dtype)
    if w.dim() == 1:
        w = w.expand(features.shape[0], -1)
    count = w.sum(dim=1, keepdim=True)
    if bool((count == 0).any()):
        raise ValueError("fuse() needs at least one present modality in every mask row")
    return (features * w.unsqueeze(-1)).sum(dim=1) / count


def random_masks(batch: int, m: int, generator: torch.Generator | None = None,
                 device: torch.device | str | None = None) -> torch.Tensor:
    """``(batch, m)`` bool masks drawn uniformly from the ``2**m - 1`` non-empty subsets."""
    return _subset_bits(torch.randint(1, 2**m, (batch,), generator=generator, device="cpu").to(device), m)
