"""Plain torch layers shared by the rewards: :func:`mlp` and :class:`EnsembleMLP`."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import nn

__all__ = ["mlp", "EnsembleMLP"]


def mlp(sizes: Sequence[int], activation: Callable[[], nn.Module] = nn.ReLU) -> nn.Sequential:
    """``Linear`` layers of the given sizes with ``activation`` between them (none after the last).

    Example:
        >>> mlp([4, 8, 2])
        Sequential(
          (0): Linear(in_features=4, out_features=8, bias=True)
          (1): ReLU()
          (2): Linear(in_features=8, out_features=2, bias=True)
        )
    """
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class EnsembleMLP(nn.Module):
    """``K`` independent MLPs with identical shapes, evaluated together by batched matmuls.

    Each member is initialised like ``nn.Linear`` (independently), so the ensemble's members differ
    only by their initialisation and the data they are trained on.

    Args:
        k: number of members.
        sizes: layer sizes, e.g. ``[in, 256, 256, out]``.
        negative_slope: LeakyReLU slope between layers (Pathak et al. 2019 use leaky ReLUs).

    ``forward(x)`` takes ``(B, in)`` (the same input to every member) or ``(K, B, in)`` and returns
    ``(K, B, out)``.

    Example:
        >>> ens = EnsembleMLP(5, [3, 8, 2])
        >>> tuple(ens(torch.zeros(4, 3)).shape)
        (5, 4, 2)
    """

    def __init__(self, k: int, sizes: Sequence[int], negative_slope: float = 0.01):
        super().__init__()
        if k < 2:
            raise ValueError(f"an ensemble needs at least 2 members, got {k}")
        self.k = int(k)
        self.negative_slope = float(negative_slope)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for i in range(len(sizes) - 1):
            w = torch.empty(k, sizes[i], sizes[i + 1])
            b = torch.empty(k, 1, sizes[i + 1])
            for j in range(k):  # nn.Linear's default init, member by member
                lin = nn.Linear(sizes[i], sizes[i + 1])
                w[j] = lin.weight.detach().t()
                b[j, 0] = lin.bias.detach()
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.k, -1, -1)
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < n - 1:
                x = nn.functional.leaky_relu(x, self.negative_slope)
        return x
