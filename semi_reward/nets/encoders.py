"""Per-modality encoders f_1..f_M that map raw observations to one feature size.

The paper (Sec. 3.1, 4.1.2) uses a 2D ConvNet for RGB, another for depth, and an STFT followed
by a 1D ConvNet for audio (consecutive frames stacked channel-wise); 5 conv layers for images.
Vectors (proprioception, RAM, positions) get an MLP. All encoders take the observation tensors
**as the environment emits them** and do their own preprocessing:

================  ====================================================================================
kind              preprocessing -> network
================  ====================================================================================
``image``         ``uint8`` HWC or CHW (C <= 12) -> float in [0, 1] (floats: scaled by finite bounds),
                  channels-first; images with a side above ``max_image_side`` (96) are shrunk by
                  area averaging (keeps 64x64 and 84x84 inputs untouched, turns a 400x600 render into
                  64x96); then 5 conv layers (5x5 stride 4 -- stride 2 for images under 32 pixels --,
                  then 3x3 with strides 2, 1, 2, 1; 16-32-32-64-64 channels, ReLU), adaptive average
                  pooling to 4x4, Linear -> ``feature_dim``.
``depth``         same network; floats scaled to [0, 1] by the space's bounds when those are finite
                  (``|bound| < 1e6``), else ``log1p(max(x, 0))``.
``audio``         shape ``(L,)`` or ``(K, L)`` (K consecutive frames of L samples); ``uint8`` centred
                  at 128 and ``int16`` scaled to [-1, 1]; ``torch.stft`` per frame (Hann window,
                  ``n_fft`` = the power of two nearest ``L/4`` clipped to [16, 512], hop ``n_fft/2``),
                  ``log1p`` magnitude; the K spectra are stacked channel-wise (K x freq channels over
                  time) into a 1D ConvNet (3 layers, 64 channels), adaptive pooling to 4 time bins,
                  Linear -> ``feature_dim``.
``vector``        flattened; dimensions with finite bounds scaled to [-1, 1]; MLP 256-256 (ReLU)
                  -> ``feature_dim``.
================  ====================================================================================

The encoders are deliberately small (about 2.2 M multiply-adds for a 64x64 RGB image) so that
scoring and training online stay a fraction of an RL agent's own cost.

Example:
    >>> import numpy as np, torch
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"pixels": spaces.Box(0, 255, (64, 64, 3), np.uint8),
    ...                      "sound": spaces.Box(-1.0, 1.0, (512,), np.float32)})
    >>> enc = MultiModalEncoder(space, {"pixels": "image", "sound": "audio"}, feature_dim=32)
    >>> out = enc({"pixels": torch.zeros(2, 64, 64, 3, dtype=torch.uint8),
    ...            "sound": torch.zeros(2, 512)})
    >>> {k: tuple(v.shape) for k, v in out.items()}
    {'pixels': (2, 32), 'sound': (2, 32)}
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from semi_reward.modalities import MODALITY_KINDS, image_layout
from semi_reward.nets.running_stats import RunningWhitening
from semi_reward.validation import usable_bounds

__all__ = [
    "ConvEncoder",
    "AudioEncoder",
    "VectorEncoder",
    "MultiModalEncoder",
    "build_encoder",
    "WhitenedEncoder",
]


def _finite_bounds(space: spaces.Box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat ``low``, ``high`` (float64) and their :func:`~semi_reward.validation.usable_bounds` mask."""
    low = np.asarray(space.low, dtype=np.float64).reshape(-1)
    high = np.asarray(space.high, dtype=np.float64).reshape(-1)
    return low, high, usable_bounds(low, high)


class ConvEncoder(nn.Module):
    """5-layer 2D ConvNet for ``image`` or ``depth`` observations (see the module table).

    Args:
        space: the key's ``Box`` space (HWC or CHW, or HW for one channel).
        feature_dim: output size.
        kind: ``"image"`` or ``"depth"`` (changes only the float scaling).
        max_image_side: images with a larger side are area-downsampled to fit.

    Example:
        >>> enc = ConvEncoder(spaces.Box(0, 255, (64, 64, 3), np.uint8), 16)
        >>> tuple(enc(torch.zeros(5, 64, 64, 3, dtype=torch.uint8)).shape)
        (5, 16)
    """

    def __init__(self, space: spaces.Box, feature_dim: int = 128, kind: str = "image", max_image_side: int = 96):
        super().__init__()
        shape = tuple(space.shape)
        self.layout = image_layout(shape)
        if len(shape) == 2:
            h, w, c = shape[0], shape[1], 1
        elif self.layout == "HWC":
            h, w, c = shape
        elif self.layout == "KHWC":  # stacked frames: channel-wise
            h, w, c = shape[1], shape[2], shape[0] * shape[3]
        else:
            c, h, w = shape
        self.two_d = len(shape) == 2
        self.is_uint8 = np.dtype(space.dtype) == np.uint8
        scale = min(1.0, max_image_side / max(h, w))
        self.resize = None if scale >= 1.0 else (max(1, round(h * scale)), max(1, round(w * scale)))
        #: channels and (height, width) of what :meth:`preprocess` hands the convolutions.
        self.in_channels = c
        self.conv_input_hw: tuple[int, int] = self.resize if self.resize is not None else (h, w)
        self.kind = kind
        low, high, ok = _finite_bounds(space)
        self.use_bounds = bool(ok.all()) and not self.is_uint8
        self.register_buffer("low", torch.tensor(float(low.min()) if self.use_bounds else 0.0), persistent=False)
        self.register_buffer("span", torch.tensor(float(high.max() - low.min()) if self.use_bounds else 1.0), persistent=False)
        side = min(self.conv_input_hw)
        first_stride = 4 if side >= 32 else 2
        spec = ((16, 5, first_stride), (32, 3, 2), (32, 3, 1), (64, 3, 2), (64, 3, 1))
        layers: list[nn.Module] = []
        prev = c
        for ch, k, st in spec:
            layers += [nn.Conv2d(prev, ch, k, stride=st, padding=k // 2), nn.ReLU()]
            prev = ch
        # channels-last weights: HWC observations permuted to NCHW already have that memory layout,
        # and oneDNN's CPU convolutions are about 1.3-2x faster with it.
        self.convs = nn.Sequential(*layers).to(memory_format=torch.channels_last)
        self.pool = nn.AdaptiveAvgPool2d((4, 4))
        self.head = nn.Linear(prev * 16, feature_dim)

    def channels_first(self, x: torch.Tensor) -> torch.Tensor:
        """Raw batch in the space's layout -> (B, C, H, W), stacked frames channel-wise (no scaling)."""
        if self.two_d:
            return x.unsqueeze(1)
        if self.layout == "HWC":
            return x.permute(0, 3, 1, 2)
        if self.layout == "KHWC":
            b, k, h, w, c = x.shape
            return x.permute(0, 1, 4, 2, 3).reshape(b, k * c, h, w)
        return x

    def preprocess(self, x: torch.Tensor) -> torch.Tensor:
        """Raw batch -> float (B, C, H, W) in about [0, 1]."""
        x = self.channels_first(x)
        if self.is_uint8:
            x = x.float() / 255.0
        elif self.use_bounds:
            x = (x.float() - self.low) / self.span
        elif self.kind == "depth":
            x = torch.log1p(x.float().clamp_min(0.0))
        else:
            x = x.float()
        if self.resize is not None:
            x = F.interpolate(x, size=self.resize, mode="area")
        return x

    def pooled(self, h: torch.Tensor) -> torch.Tensor:
        """The convolutions' output pooled to 4 x 4: as it is where it has that size already (64 px
        inputs), since a 1 x 1 average is the identity and its backward pass cost a few ms a batch."""
        return h if tuple(h.shape[-2:]) == (4, 4) else self.pool(h)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.pooled(self.convs(self.preprocess(x)))
        return self.head(h.flatten(1))


class AudioEncoder(nn.Module):
    """STFT (``torch.stft``) then a 1D ConvNet, for raw audio ``(L,)`` or ``(K, L)``.

    Args:
        space: the key's ``Box`` space, ``(L,)`` or ``(K, L)`` samples (L >= 32).
        feature_dim: output size.

    Example:
        >>> enc = AudioEncoder(spaces.Box(0, 255, (4, 512), np.uint8), 16)
        >>> enc.n_fft, tuple(enc(torch.full((3, 4, 512), 128, dtype=torch.uint8)).shape)
        (128, (3, 16))
    """

    def __init__(self, space: spaces.Box, feature_dim: int = 128):
        super().__init__()
        shape = tuple(space.shape)
        if len(shape) not in (1, 2) or shape[-1] < 32:
            raise ValueError(
                f"audio observations must be (samples,) or (frames, samples) with at least 32 samples, "
                f"got shape {shape}. Fix: declare the key as 'vector' in modalities=, or reshape it."
            )
        self.frames = 1 if len(shape) == 1 else shape[0]
        self.length = shape[-1]
        dtype = np.dtype(space.dtype)
        if dtype == np.uint8:
            self.offset, self.scale = 128.0, 1.0 / 128.0
        elif dtype == np.int16:
            self.offset, self.scale = 0.0, 1.0 / 32768.0
        else:
            self.offset, self.scale = 0.0, 1.0
        n_fft = 2 ** round(math.log2(max(1, self.length / 4)))
        self.n_fft = int(min(512, max(16, n_fft)))
        self.hop = self.n_fft // 2
        self.register_buffer("window", torch.hann_window(self.n_fft), persistent=False)
        freq = self.n_fft // 2 + 1
        chans = self.frames * freq
        self.convs = nn.Sequential(
            nn.Conv1d(chans, 64, 3, padding=1), nn.ReLU(),
            nn.Conv1d(64, 64, 3, padding=1), nn.ReLU(),
            nn.Conv1d(64, 64, 3, stride=2, padding=1), nn.ReLU(),
        )
        self.pool = nn.AdaptiveAvgPool1d(4)
        self.head = nn.Linear(64 * 4, feature_dim)

    def spectrogram(self, x: torch.Tensor) -> torch.Tensor:
        """Raw batch -> log-magnitude spectra stacked channel-wise, (B, K*freq, time)."""
        b = x.shape[0]
        x = (x.float() - self.offset) * self.scale
        x = x.reshape(b * self.frames, self.length)
        spec = torch.stft(x, n_fft=self.n_fft, hop_length=self.hop, window=self.window,
                          center=True, return_complex=True)
        mag = torch.log1p(spec.abs())
        return mag.reshape(b, self.frames * mag.shape[1], mag.shape[2])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.pool(self.convs(self.spectrogram(x)))
        return self.head(h.flatten(1))


class VectorEncoder(nn.Module):
    """MLP (256-256, ReLU) for flat vector observations, scaled to [-1, 1] where bounds are finite.

    Example:
        >>> enc = VectorEncoder(spaces.Box(-1, 1, (4,), np.float32), 8)
        >>> tuple(enc(torch.zeros(2, 4)).shape)
        (2, 8)
    """

    def __init__(self, space: spaces.Box, feature_dim: int = 128, hidden: int = 256):
        super().__init__()
        low, high, ok = _finite_bounds(space)
        dim = int(np.prod(space.shape))
        with np.errstate(invalid="ignore", over="ignore"):
            center = np.where(ok, (high + low) / 2, 0.0)
            half = np.where(ok, (high - low) / 2, 1.0)
        self.register_buffer("center", torch.tensor(center, dtype=torch.float32), persistent=False)
        self.register_buffer("halfspan", torch.tensor(half, dtype=torch.float32), persistent=False)
        self.net = nn.Sequential(
            nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, feature_dim)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x.reshape(x.shape[0], -1).float() - self.center) / self.halfspan
        return self.net(x)


def build_encoder(kind: str, space: spaces.Box, feature_dim: int = 128) -> nn.Module:
    """Return the default encoder for one modality ``kind`` (see the module table).

    Example:
        >>> type(build_encoder("depth", spaces.Box(0.0, 2.0, (32, 32, 1), np.float32), 8)).__name__
        'ConvEncoder'
    """
    if kind in ("image", "depth"):
        return ConvEncoder(space, feature_dim, kind=kind)
    if kind == "audio":
        return AudioEncoder(space, feature_dim)
    if kind == "vector":
        return VectorEncoder(space, feature_dim)
    raise ValueError(f"unknown modality kind {kind!r}; kinds are {MODALITY_KINDS}")


class MultiModalEncoder(nn.Module):
    """One encoder per modality, all projecting to ``feature_dim``.

    Args:
        observation_space: the ``Dict`` observation space.
        modalities: ``{key: kind}`` (see :func:`semi_reward.modalities.resolve_modalities`); its
            order is the modality order everywhere (masks, stacked features).
        feature_dim: common feature size.

    ``forward(obs)`` returns ``{key: (B, feature_dim)}``; :meth:`stacked` returns ``(B, M, F)``.
    With :attr:`autocast` set the encoders run under ``torch.autocast`` in bfloat16 and their
    features come back in fp32.
    """

    def __init__(self, observation_space: spaces.Dict, modalities: Mapping[str, str], feature_dim: int = 128):
        super().__init__()
        self.keys = list(modalities)
        self.kinds = dict(modalities)
        self.feature_dim = feature_dim
        self.encoders = nn.ModuleDict(
            {k: build_encoder(kind, observation_space.spaces[k], feature_dim) for k, kind in modalities.items()}
        )
        #: bfloat16 encoders (the owner sets it: ``IntrinsicReward(autocast=...)``, the SB3 extractor)
        self.autocast = False

    def forward(self, obs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        if not self.autocast:
            return {k: self.encoders[k](obs[k]) for k in self.keys}
        device = obs[self.keys[0]].device.type
        with torch.autocast(device, dtype=torch.bfloat16):
            feats = {k: self.encoders[k](obs[k]) for k in self.keys}
        return {k: v.float() for k, v in feats.items()}

    def stacked(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Features of all modalities stacked in modality order: ``(B, M, feature_dim)``."""
        feats = self.forward(obs)
        return torch.stack([feats[k] for k in self.keys], dim=1)


class WhitenedEncoder(nn.Module):
    """A :class:`~semi_reward.nets.encoders.ConvEncoder` or :class:`~semi_reward.nets.encoders.AudioEncoder`
    whose network sees its preprocessed input whitened by :class:`RunningWhitening`."""

    def __init__(self, encoder: nn.Module, space: spaces.Box):
        super().__init__()
        if isinstance(encoder, ConvEncoder):
            self._front = "preprocess"
        elif isinstance(encoder, AudioEncoder):
            self._front = "spectrogram"
        else:
            raise TypeError(f"cannot whiten the inputs of {type(encoder).__name__}")
        self.encoder = encoder
        with torch.no_grad():
            probe = getattr(encoder, self._front)(torch.zeros((1, *space.shape), dtype=torch.from_numpy(
                np.zeros(0, dtype=space.dtype)).dtype))
        self.whiten = RunningWhitening(tuple(probe.shape[1:]))
        self._channels_last = probe.dim() == 4

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.whiten(getattr(self.encoder, self._front)(x))
        if self._channels_last:  # keep the fast conv layout of ConvEncoder
            h = h.contiguous(memory_format=torch.channels_last)
        enc = self.encoder
        pooled = enc.pooled(enc.convs(h)) if isinstance(enc, ConvEncoder) else enc.pool(enc.convs(h))
        return enc.head(pooled.flatten(1))
