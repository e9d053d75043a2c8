"""Where a reward runs: the device a name means, and whether it computes bfloat16 natively."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["bf16_native", "resolve_device", "to_device"]


def resolve_device(device: str | torch.device) -> torch.device:
    """``"cpu"``, ``"cuda"``, ``"cuda:1"``, or ``"auto"`` (cuda when available) -> ``torch.device``."""
    if isinstance(device, str) and device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"device={device!r} was asked for but torch sees no CUDA device. Fix: use device='cpu' "
            "(or 'auto' to take a GPU only when there is one)."
        )
    return dev


def bf16_native(device: torch.device) -> bool:
    """Whether ``device`` computes in bfloat16 natively: a CPU with AVX512-BF16 or AMX, a CUDA GPU
    that reports bf16 support. Elsewhere torch emulates bf16, slower than fp32."""
    if device.type == "cuda":
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported())
    if device.type == "cpu":
        return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())
    return False


def to_device(x: np.ndarray | torch.Tensor, device: torch.device | str) -> torch.Tensor:
    """``x`` as a tensor on ``device``: on the CPU without a copy where possible; to a GPU through
    page-locked (pinned) host memory and an asynchronous copy, so the transfer overlaps the host's
    next work (torch's pinned-memory cache keeps the staging block until the copy is done).

    Example:
        >>> to_device(np.arange(3), "cpu").tolist()
        [0, 1, 2]
    """
    device = torch.device(device)
    if device.type != "cuda":
        return torch.as_tensor(x, device=device)
    host = torch.as_tensor(x)  # CUDA only from here (docs/integrations.md lists these lines)
    if not host.is_pinned():
        host = host.contiguous().pin_memory()
    return host.to(device, non_blocking=True)
