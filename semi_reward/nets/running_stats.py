"""Running statistics kept as torch buffers (saved and loaded with a reward's networks).

* :class:`RunningWhitening`: element-wise whitening of one input by its running mean and
  variance (SEMI's ``whiten_inputs``);
* :class:`RunningScale`: exponential moving standard deviations of reward terms (SEMI's
  ``balance_terms``);
* :class:`ModalityNormalizer`: per-modality observation whitening (RND's observation
  normalization), with the space of the normalized observations.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from semi_reward.validation import usable_bounds

__all__ = ["RunningWhitening", "RunningScale", "ModalityNormalizer"]


class RunningWhitening(nn.Module):
    """Element-wise ``clip((x - mean) / std, -clip, clip)`` with running statistics.

    The statistics are merged from every batch seen in training mode (the first batch replaces
    the prior mean 0, variance 1); evaluation mode only applies them.

    Example:
        >>> w = RunningWhitening((2,)).train()
        >>> _ = w(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))
        >>> [round(v, 6) for v in w.eval()(torch.tensor([[1.0, 20.0]]))[0].tolist()]
        [0.0, 0.0]
    """

    def __init__(self, shape: tuple[int, ...], clip: float = 5.0, eps: float = 1e-8):
        super().__init__()
        self.clip, self.eps = float(clip), float(eps)
        self.register_buffer("mean", torch.zeros(shape))
        self.register_buffer("var", torch.ones(shape))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def _merge(self, x: torch.Tensor) -> None:
        n = x.shape[0]
        rows, order = _in_memory_order(x)
        flat = rows.reshape(n, -1)  # a view: reductions over the batch run along contiguous rows
        bm = flat.mean(0)
        bv = (flat - bm).square().mean(0)
        bm, bv = (_to_layout(v.reshape(rows.shape[1:]), order) for v in (bm, bv))
        total = self.count + n
        if self.count.item() == 0:
            self.mean.copy_(bm)
            self.var.copy_(bv)
        else:
            delta = bm - self.mean
            self.mean.add_(delta * (n / total))
            self.var.copy_((self.var * self.count + bv * n + delta.square() * self.count * n / total) / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and x.shape[0] > 0:
            self._merge(x.detach())
        # x * scale + shift, one pass over the batch in its memory order (a channels-last image
        # batch stays channels-last); scale and shift are one sample's size
        rows, order = _in_memory_order(x)
        scale = torch.rsqrt(self.var + self.eps)
        shift, scale = (_from_layout(v, order) for v in (-self.mean * scale, scale))
        out = torch.addcmul(shift, rows, scale)
        out = out.clamp(-self.clip, self.clip) if out.requires_grad else out.clamp_(-self.clip, self.clip)
        return out if order is None else out.permute(0, *[1 + order.index(d) for d in range(len(order))])


def _in_memory_order(x: torch.Tensor) -> tuple[torch.Tensor, list[int] | None]:
    """``x`` as a contiguous view and the order of its sample dimensions in memory (``None``:
    as they are); a channels-last ``(B, C, H, W)`` batch is ``(B, H, W, C)``, order ``[1, 2, 0]``."""
    if x.dim() == 4 and not x.is_contiguous() and x.is_contiguous(memory_format=torch.channels_last):
        return x.permute(0, 2, 3, 1), [1, 2, 0]
    return x.contiguous(), None


def _from_layout(stat: torch.Tensor, order: list[int] | None) -> torch.Tensor:
    """A statistic of one sample's shape, in the memory order of :func:`_in_memory_order`."""
    return stat if order is None else stat.permute(*order).contiguous()


def _to_layout(stat: torch.Tensor, order: list[int] | None) -> torch.Tensor:
    """Back from :func:`_from_layout`'s order to the sample's own dimensions."""
    return stat if order is None else stat.permute(*[order.index(d) for d in range(len(order))])


class RunningScale(nn.Module):
    """Exponential moving standard deviations of ``K`` reward terms (``scale``: ``(K,)``, 1 until fed).

    ``update(values)`` takes a minibatch ``(B, K)``; each call moves the moving mean and variance
    by ``1 - decay`` toward the minibatch's (the first call sets them), so the scale follows a
    reward whose spread changes while its model trains.

    Example:
        >>> rs = RunningScale(2)
        >>> rs.update(torch.tensor([[1.0, 0.0], [3.0, 0.02]]))
        >>> [round(v, 4) for v in rs.scale.tolist()]
        [1.0, 0.01]
    """

    def __init__(self, k: int, decay: float = 0.9, eps: float = 1e-8):
        super().__init__()
        self.decay, self.eps = float(decay), float(eps)
        self.register_buffer("mean", torch.zeros(k))
        self.register_buffer("var", torch.ones(k))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def update(self, values: torch.Tensor) -> None:
        bm, bv = values.mean(0), values.var(0, unbiased=False)
        if self.count.item() == 0:
            self.mean.copy_(bm)
            self.var.copy_(bv)
        else:
            w = 1.0 - self.decay
            delta = bm - self.mean
            self.mean.add_(w * delta)
            self.var.copy_((1 - w) * (self.var + w * delta.square()) + w * bv)
        self.count.add_(1)

    @property
    def scale(self) -> torch.Tensor:
        return self.var.clamp_min(self.eps).sqrt()


class ModalityNormalizer(nn.Module):
    """Per-modality observation whitening with running statistics, clipped (Burda et al. 2018).

    Each modality key has its own element-wise running mean and variance (per pixel and channel
    for images, per sample for audio, per dimension for vectors), merged batch by batch with the
    parallel-variance formula. ``normalize`` returns ``clip((x - mean) / std, -clip, clip)`` as
    ``float32``. Before any update the statistics are those of a uniform distribution over each
    element's finite bounds (``uint8`` pixels: mean 127.5, std 73.6), else mean 0 and std 1.

    Example:
        >>> space = spaces.Dict({"v": spaces.Box(-np.inf, np.inf, (2,), np.float32)})
        >>> norm = ModalityNormalizer(space, ["v"])
        >>> norm.update({"v": torch.tensor([[1.0, 10.0], [3.0, 30.0]])})
        >>> norm.normalize({"v": torch.tensor([[2.0, 20.0]])})["v"].tolist()
        [[0.0, 0.0]]
    """

    def __init__(self, observation_space: spaces.Dict, keys: Sequence[str], clip: float = 5.0, eps: float = 1e-8):
        super().__init__()
        self.keys = list(keys)
        self.clip = float(clip)
        self.eps = float(eps)
        for k in self.keys:
            space = observation_space.spaces[k]
            low = np.broadcast_to(np.asarray(space.low, np.float64), space.shape)
            high = np.broadcast_to(np.asarray(space.high, np.float64), space.shape)
            ok = usable_bounds(low, high)
            lo, hi = np.where(ok, low, 0.0), np.where(ok, high, 0.0)
            mean = np.where(ok, (lo + hi) / 2, 0.0)
            var = np.where(ok, (hi - lo) ** 2 / 12.0, 1.0)
            self.register_buffer(f"mean_{k}", torch.as_tensor(mean, dtype=torch.float64))
            self.register_buffer(f"var_{k}", torch.as_tensor(var, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self._scale: dict[str, tuple[torch.Tensor, torch.Tensor]] | None = None

    def update(self, obs: Mapping[str, torch.Tensor]) -> None:
        """Merge the batch ``obs`` (``{key: (B, ...)}``, ``B >= 1``) into the running statistics."""
        n = int(next(iter(obs.values())).shape[0])
        if n == 0:
            return
        total = self.count + n
        for k in self.keys:
            # batch moments in float32 (two-pass; Tensor.var(0) is slow on CPU), merged in float64
            x = obs[k].detach().float()
            bm32 = x.mean(0)
            bv = (x - bm32).square_().mean(0).double()
            bm = bm32.double()
            mean, var = getattr(self, f"mean_{k}"), getattr(self, f"var_{k}")
            if float(self.count) == 0.0:  # the first batch replaces the prior
                new_mean, new_var = bm, bv
            else:
                delta = bm - mean
                new_mean = mean + delta * n / total
                new_var = (var * self.count + bv * n + delta.pow(2) * self.count * n / total) / total
            mean.copy_(new_mean)
            var.copy_(new_var)
        self.count.fill_(float(total))
        self._scale = None

    def normalize(self, obs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Whitened, clipped ``float32`` copies of ``obs``."""
        if getattr(self, "_scale", None) is None:
            self._scale = {k: (getattr(self, f"mean_{k}").float(),
                               getattr(self, f"var_{k}").add(self.eps).rsqrt().float()) for k in self.keys}
        out = {}
        for k in self.keys:
            mean, inv_std = self._scale[k]
            out[k] = (obs[k].float() - mean).mul_(inv_std).clamp_(-self.clip, self.clip)
        return out

    def _load_from_state_dict(self, *args, **kwargs):  # noqa: D401 - torch hook
        self._scale = None
        super()._load_from_state_dict(*args, **kwargs)

    def normalized_space(self, observation_space: spaces.Dict, modalities: Mapping[str, str] | None = None
                         ) -> spaces.Dict:
        """The ``Dict`` space of normalized observations (float32, one Box per key).

        Unbounded, so that the encoders feed the whitened values to their networks unchanged
        (image, audio, vector); ``depth`` keys get ``[-clip, clip]`` bounds, which the depth
        encoder maps linearly to [0, 1] (unbounded depth would be log-compressed instead).
        """
        kinds = dict(modalities or {})
        out = {}
        for k in self.keys:
            bound = self.clip if kinds.get(k) == "depth" else np.inf
            out[k] = spaces.Box(-bound, bound, observation_space.spaces[k].shape, np.float32)
        return spaces.Dict(out)
