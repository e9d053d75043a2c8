"""How a reward's models see actions: stored actions as float vectors, and what a policy head outputs."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces

from semi_reward.validation import usable_bounds

__all__ = ["ActionCodec"]


class ActionCodec:
    """Encodes stored actions as float vectors and defines what a policy head outputs.

    ========================  =====================================  ===================================
    action space              ``encode`` (model input), ``dim``      policy output (``head_activation``)
    ========================  =====================================  ===================================
    ``Box``                   scaled to [-1, 1] by finite bounds,     ``tanh`` mean action in [-1, 1]
                              clipped (unbounded dims unscaled)
    ``Discrete(n)``           one-hot, ``n``                         softmax probabilities
    ``MultiDiscrete(nvec)``   concatenated one-hots, ``sum(nvec)``   per-component softmaxes, concatenated
    ``MultiBinary(n)``        0/1 floats, ``n``                      sigmoid probabilities
    ========================  =====================================  ===================================

    Example:
        >>> c = ActionCodec(spaces.Discrete(3))
        >>> c.dim, c.encode(torch.tensor([2, 0])).tolist()
        (3, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    """

    def __init__(self, action_space: spaces.Space):
        self.space = action_space
        if isinstance(action_space, spaces.Discrete):
            self.kind, self.dim = "discrete", int(action_space.n)
            self.start = int(action_space.start)
        elif isinstance(action_space, spaces.MultiDiscrete):
            self.kind = "multidiscrete"
            self.nvec = [int(n) for n in np.asarray(action_space.nvec).reshape(-1)]
            self.start_vec = torch.as_tensor(np.asarray(action_space.start).reshape(-1), dtype=torch.int64)
            self.dim = sum(self.nvec)
        elif isinstance(action_space, spaces.MultiBinary):
            self.kind, self.dim = "multibinary", int(np.prod(action_space.shape))
        elif isinstance(action_space, spaces.Box):
            self.kind, self.dim = "box", int(np.prod(action_space.shape))
            low = np.asarray(action_space.low, np.float64).reshape(-1)
            high = np.asarray(action_space.high, np.float64).reshape(-1)
            ok = usable_bounds(low, high)
            self.bounded = torch.as_tensor(ok)
            with np.errstate(invalid="ignore", over="ignore"):
                self.center = torch.as_tensor(np.where(ok, (high + low) / 2, 0.0), dtype=torch.float32)
                self.half = torch.as_tensor(np.where(ok, (high - low) / 2, 1.0), dtype=torch.float32)
        else:
            raise TypeError(
                f"unsupported action space {action_space}: use Box, Discrete, MultiDiscrete or MultiBinary"
            )

    def encode(self, actions: torch.Tensor) -> torch.Tensor:
        """Stored actions ``(B, ...)`` -> float ``(B, dim)``."""
        b = actions.shape[0]
        if self.kind == "discrete":
            return torch.nn.functional.one_hot(actions.long() - self.start, self.dim).float()
        if self.kind == "multidiscrete":
            a = actions.reshape(b, -1).long() - self.start_vec.to(actions.device)
            return torch.cat([torch.nn.functional.one_hot(a[:, i], n).float() for i, n in enumerate(self.nvec)], 1)
        if self.kind == "multibinary":
            return actions.reshape(b, -1).float()
        x = (actions.reshape(b, -1).float() - self.center.to(actions.device)) / self.half.to(actions.device)
        return torch.where(self.bounded.to(actions.device), x.clamp(-1.0, 1.0), x)

    def head_activation(self, logits: torch.Tensor) -> torch.Tensor:
        """Policy-head logits ``(B, dim)`` -> the action representation whose variance is r^a."""
        if self.kind == "discrete":
            return torch.softmax(logits, dim=-1)
        if self.kind == "multidiscrete":
            return torch.cat([torch.softmax(p, -1) for p in torch.split(logits, self.nvec, dim=-1)], -1)
        if self.kind == "multibinary":
            return torch.sigmoid(logits)
        return torch.where(self.bounded.to(logits.device), torch.tanh(logits), logits)

    def imitation_loss(self, logits: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Behaviour-cloning loss of head logits against the agent's stored actions (mean over batch)."""
        F = torch.nn.functional
        if self.kind == "discrete":
            return F.cross_entropy(logits, actions.long() - self.start)
        if self.kind == "multidiscrete":
            a = actions.reshape(actions.shape[0], -1).long() - self.start_vec.to(actions.device)
            return sum(F.cross_entropy(p, a[:, i]) for i, p in enumerate(torch.split(logits, self.nvec, dim=-1)))
        if self.kind == "multibinary":
            return F.binary_cross_entropy_with_logits(logits, actions.reshape(actions.shape[0], -1).float())
        return F.mse_loss(self.head_activation(logits), self.encode(actions))
