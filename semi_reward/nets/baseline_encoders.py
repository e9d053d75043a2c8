"""The encoders of the baseline rewards (ICM, Disagreement, RND).

* :class:`NatureConvEncoder`: the image trunk of the baselines' own papers (Mnih et al. 2015's
  "nature" CNN: conv 8x8/4-32, 4x4/2-64, 3x3/1-64, then Linear), which RND (Burda et al. 2018),
  large-scale curiosity (Burda et al. 2018) and Disagreement (Pathak et al. 2019) use. It keeps the
  preprocessing of :class:`semi_reward.nets.encoders.ConvEncoder` (dtype scaling, HWC/CHW, shrinking of
  large renders); about 3.3 M multiply-adds for a 64x64 RGB image. For ``uint8`` images the
  ``1/255`` scaling is folded into the first convolution's weights (one pass less over the pixels).
* :class:`LogMelAudioEncoder`: the baselines' audio front end, a 40-band log-mel spectrogram (one
  FFT per window, one matrix product for the filterbank) into a small 1D ConvNet (32 channels).
* :func:`build_baseline_encoder`: a :class:`semi_reward.nets.encoders.MultiModalEncoder` (one encoder
  per modality: audio through :class:`LogMelAudioEncoder` -- or SEMI's STFT + 1D ConvNet with
  ``audio_encoder="stft"`` --, vectors through an MLP) whose image/depth encoders are the nature
  trunk (``image_encoder="nature"``, the default) or the shared 5-layer ConvNet that SEMI uses
  (``image_encoder="semi"``, for a comparison with identical encoders).
* :func:`fused_features`: features of all modalities fused by their mean (the SEMI paper's Eq. 3
  with every modality present), so a baseline sees every sense at once.

Their other parts: :class:`semi_reward.nets.layers.EnsembleMLP` (Disagreement),
:class:`semi_reward.feature_cache.FeatureCache` (ICM, Disagreement) and
:class:`semi_reward.nets.running_stats.ModalityNormalizer` (RND).

Example:
    >>> import numpy as np, torch
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (64, 64, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (512,), np.float32)})
    >>> enc = build_baseline_encoder(space, {"image": "image", "audio": "audio"}, 32)
    >>> type(enc.encoders["image"]).__name__
    'NatureConvEncoder'
    >>> obs = {"image": torch.zeros(2, 64, 64, 3, dtype=torch.uint8), "audio": torch.zeros(2, 512)}
    >>> tuple(fused_features(enc, obs).shape)
    (2, 32)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from semi_reward.nets.encoders import AudioEncoder, ConvEncoder, MultiModalEncoder

__all__ = [
    "IMAGE_ENCODERS",
    "AUDIO_ENCODERS",
    "NatureConvEncoder",
    "LogMelAudioEncoder",
    "mel_filterbank",
    "build_baseline_encoder",
    "fused_features",
]

IMAGE_ENCODERS: tuple[str, ...] = ("nature", "semi")
AUDIO_ENCODERS: tuple[str, ...] = ("logmel", "stft")

#: the nature trunk needs at least this many pixels per side (8/4 -> 4/2 -> 3/1 leaves 1 pixel).
NATURE_MIN_SIDE = 36


class NatureConvEncoder(ConvEncoder):
    """Mnih et al. (2015) CNN (8x8/4-32, 4x4/2-64, 3x3/1-64, ReLU) then ``Linear -> feature_dim``.

    Preprocessing is :meth:`semi_reward.nets.encoders.ConvEncoder.preprocess` (uint8 to [0, 1], floats
    scaled by finite bounds, channels-first, sides above 96 shrunk by area averaging).

    Args:
        space: the key's ``Box`` space (HWC, CHW or HW); both sides at least 36 after shrinking.
        feature_dim: output size.
        kind: ``"image"`` or ``"depth"``.

    Example:
        >>> enc = NatureConvEncoder(spaces.Box(0, 255, (84, 84, 3), np.uint8), 16)
        >>> tuple(enc(torch.zeros(4, 84, 84, 3, dtype=torch.uint8)).shape)
        (4, 16)
    """

    def __init__(self, space: spaces.Box, feature_dim: int = 128, kind: str = "image"):
        super().__init__(space, feature_dim, kind=kind)
        c, (h, w) = self.in_channels, self.conv_input_hw
        if min(h, w) < NATURE_MIN_SIDE:
            raise ValueError(
                f"the nature CNN needs images of at least {NATURE_MIN_SIDE}x{NATURE_MIN_SIDE} pixels, "
                f"got {h}x{w}. Fix: pass image_encoder='semi' (the 5-layer ConvNet handles any size)."
            )
        self.convs = nn.Sequential(
            nn.Conv2d(c, 32, 8, stride=4), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(),
        )
        self.pool = nn.Identity()
        with torch.no_grad():
            n_flat = self.convs(torch.zeros(1, c, h, w)).numel()
        self.head = nn.Linear(n_flat, feature_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Features ``(B, feature_dim)`` of a raw batch.

        For ``uint8`` images the ``1/255`` scaling is folded into the first convolution's weights
        (``conv(x / 255, W) == conv(x, W / 255)``; equal up to float rounding, about 1e-7 relative),
        which saves a full pass over the pixels: about 10% of the trunk's forward time.
        """
        if not self.is_uint8:
            return super().forward(x)
        x = self.channels_first(x).float()
        if self.resize is not None:  # area averaging is linear: it commutes with the scaling
            x = F.interpolate(x, size=self.resize, mode="area")
        first = self.convs[0]
        h = F.conv2d(x, first.weight * (1.0 / 255.0), first.bias, first.stride)
        h = self.convs[1:](h)
        return self.head(h.flatten(1))


def _nature_fits(space: spaces.Box) -> bool:
    try:
        NatureConvEncoder(space, 1)
    except ValueError:
        return False
    return True


def mel_filterbank(n_freq: int, n_mels: int, sample_rate: float = 16_000.0) -> torch.Tensor:
    """``(n_freq, n_mels)`` triangular filters equally spaced on the mel scale (HTK formula).

    The ``n_freq`` bins span 0 .. ``sample_rate / 2``; every filter keeps at least its nearest bin,
    so no band is constantly zero when the spectrum has few bins.

    Example:
        >>> fb = mel_filterbank(129, 40)
        >>> tuple(fb.shape), bool((fb.sum(0) > 0).all())
        ((129, 40), True)
    """
    hz = np.linspace(0.0, sample_rate / 2, n_freq)
    edges_mel = np.linspace(0.0, 2595.0 * np.log10(1.0 + sample_rate / 2 / 700.0), n_mels + 2)
    edges = 700.0 * (10.0 ** (edges_mel / 2595.0) - 1.0)
    fb = np.zeros((n_freq, n_mels), np.float32)
    for m in range(n_mels):
        lo, mid, hi = edges[m], edges[m + 1], edges[m + 2]
        fb[:, m] = np.maximum(0.0, np.minimum((hz - lo) / (mid - lo), (hi - hz) / (hi - mid)))
        if fb[:, m].max() <= 0.0:
            fb[int(np.argmin(np.abs(hz - mid))), m] = 1.0
    return torch.from_numpy(fb)


class LogMelAudioEncoder(nn.Module):
    """Log-mel spectrogram then a 1D ConvNet (32 channels): the baselines' audio encoder.

    Raw audio ``(L,)`` or ``(K, L)`` (``uint8`` / ``int16`` / float, scaled like
    :class:`semi_reward.nets.encoders.AudioEncoder`) is cut into Hann-windowed frames (``n_fft`` = the
    power of two nearest ``L / 4`` in [16, 512], hop ``n_fft / 2``, reflect-padded at both ends:
    ``torch.stft``'s ``center=True`` framing), ``torch.fft.rfft`` per frame, the power spectrum is
    pooled into ``min(40, n_fft / 2 + 1)`` mel bands by one matrix product (real and imaginary
    parts squared and summed inside it), then ``log1p``; the K spectrograms are stacked channel-wise
    into 3 conv layers (kernel 3, 32 channels, the last with stride 2), adaptive average pooling to
    4 time bins and ``Linear -> feature_dim``.

    Why not SEMI's encoder (129 STFT magnitudes into 64-channel convs): the log-mel front end is the
    usual compact audio representation (40 bands, as in speech and audio-event models), and with the
    narrower ConvNet it costs about half as much forward and a third as much to train, measured on
    1,024-sample windows; the baselines compare with peers that see only the image, so what audio
    costs them is overhead. The mel spacing is computed for a nominal 16 kHz sample rate (only the
    band spacing depends on it). Pass ``audio_encoder="stft"`` to the baselines for SEMI's encoder.

    Args:
        space: the key's ``Box`` space, ``(L,)`` or ``(K, L)`` samples (L >= 32).
        feature_dim: output size.
        n_mels: most mel bands.
        channels: width of the ConvNet.

    Example:
        >>> enc = LogMelAudioEncoder(spaces.Box(-1.0, 1.0, (1024,), np.float32), 16)
        >>> enc.n_fft, enc.n_mels, tuple(enc(torch.zeros(3, 1024)).shape)
        (256, 40, (3, 16))
    """

    def __init__(self, space: spaces.Box, feature_dim: int = 128, n_mels: int = 40, channels: int = 32):
        super().__init__()
        ref = AudioEncoder(space, 1)  # its shape checks, dtype scaling and n_fft rule (nets discarded)
        self.frames, self.length = ref.frames, ref.length
        self.offset, self.scale = ref.offset, ref.scale
        self.n_fft, self.hop = ref.n_fft, ref.hop
        freq = self.n_fft // 2 + 1
        self.n_mels = int(min(n_mels, freq))
        self.register_buffer("window", torch.hann_window(self.n_fft), persistent=False)
        # rows 2k and 2k+1 weigh the real and imaginary parts of bin k: (re^2 + im^2) @ fb in one matmul
        self.register_buffer("filters", mel_filterbank(freq, self.n_mels).repeat_interleave(2, dim=0),
                             persistent=False)
        c = int(channels)
        self.convs = nn.Sequential(
            nn.Conv1d(self.frames * self.n_mels, c, 3, padding=1), nn.ReLU(),
            nn.Conv1d(c, c, 3, padding=1), nn.ReLU(),
            nn.Conv1d(c, c, 3, stride=2, padding=1), nn.ReLU(),
        )
        self.pool = nn.AdaptiveAvgPool1d(4)
        self.head = nn.Linear(c * 4, feature_dim)

    def spectrogram(self, x: torch.Tensor) -> torch.Tensor:
        """Raw batch -> log-mel spectrograms stacked channel-wise, ``(B, K * n_mels, time)``."""
        b = x.shape[0]
        x = (x.float() - self.offset) * self.scale
        x = x.reshape(b * self.frames, 1, self.length)
        half = self.n_fft // 2
        x = F.pad(x, (half, half), mode="reflect").squeeze(1)
        frames = x.unfold(1, self.n_fft, self.hop) * self.window  # (B*K, T, n_fft)
        power = torch.view_as_real(torch.fft.rfft(frames)).flatten(2).square()  # (B*K, T, 2*freq)
        mel = torch.log1p(power @ self.filters)  # (B*K, T, n_mels)
        return mel.transpose(1, 2).reshape(b, self.frames * self.n_mels, mel.shape[1])

    #: batches up to this size run the convolutions as one matrix product each (see :meth:`forward`).
    small_batch: int = 64

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.spectrogram(x)
        if h.shape[0] <= self.small_batch:
            # a handful of short spectrograms (one env step): oneDNN's conv1d costs about 0.15 ms
            # a call whatever the size; unfold + one GEMM per layer makes the whole encoder about
            # 1.3x faster at 8 rows (0.72 vs 0.97 ms, one core) and about 10% slower on large
            # batches, which keep F.conv1d
            for layer in self.convs:
                h = _conv1d_as_matmul(h, layer) if isinstance(layer, nn.Conv1d) else layer(h)
        else:
            h = self.convs(h)
        return self.head(self.pool(h).flatten(1))


def _conv1d_as_matmul(x: torch.Tensor, conv: nn.Conv1d) -> torch.Tensor:
    """``conv(x)`` for a ``Conv1d`` with symmetric zero padding, as unfold + one matrix product."""
    (k,), (stride,), (pad,) = conv.kernel_size, conv.stride, conv.padding
    cols = F.pad(x, (pad, pad)).unfold(2, k, stride)  # (B, C, T', k)
    b, c, t, _ = cols.shape
    out = torch.addmm(conv.bias, cols.permute(0, 2, 1, 3).reshape(b * t, c * k),
                      conv.weight.reshape(conv.out_channels, c * k).t())
    return out.reshape(b, t, conv.out_channels).transpose(1, 2)


def build_baseline_encoder(
    observation_space: spaces.Dict,
    modalities: Mapping[str, str],
    feature_dim: int = 128,
    image_encoder: str = "nature",
    audio_encoder: str = "logmel",
) -> MultiModalEncoder:
    """One encoder per modality, image/depth trunks chosen by ``image_encoder``, audio by ``audio_encoder``.

    Args:
        observation_space: the ``Dict`` observation space.
        modalities: ``{key: kind}`` in modality order.
        feature_dim: common feature size.
        image_encoder: ``"nature"`` (default; images smaller than 36 pixels a side fall back to the
            5-layer ConvNet, which handles any size) or ``"semi"`` (the shared 5-layer ConvNet).
        audio_encoder: ``"logmel"`` (default, :class:`LogMelAudioEncoder`) or ``"stft"``
            (:class:`semi_reward.nets.encoders.AudioEncoder`, SEMI's).

    Example:
        >>> space = spaces.Dict({"a": spaces.Box(0, 255, (16, 16, 3), np.uint8),
        ...                      "b": spaces.Box(-1, 1, (4,), np.float32)})
        >>> enc = build_baseline_encoder(space, {"a": "image", "b": "vector"}, 8)
        >>> [type(e).__name__ for e in enc.encoders.values()]
        ['ConvEncoder', 'VectorEncoder']
    """
    if image_encoder not in IMAGE_ENCODERS:
        raise ValueError(f"image_encoder must be one of {IMAGE_ENCODERS}, got {image_encoder!r}")
    if audio_encoder not in AUDIO_ENCODERS:
        raise ValueError(f"audio_encoder must be one of {AUDIO_ENCODERS}, got {audio_encoder!r}")
    enc = MultiModalEncoder(observation_space, modalities, feature_dim)
    if audio_encoder == "logmel":
        for key, kind in modalities.items():
            if kind == "audio":
                enc.encoders[key] = LogMelAudioEncoder(observation_space.spaces[key], feature_dim)
    if image_encoder == "nature":
        for key, kind in modalities.items():
            space = observation_space.spaces[key]
            if kind in ("image", "depth") and _nature_fits(space):
                enc.encoders[key] = NatureConvEncoder(space, feature_dim, kind=kind)
    return enc


def fused_features(encoder: MultiModalEncoder, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
    """``(B, feature_dim)``: mean of the per-modality features (Eq. 3, all modalities present)."""
    return encoder.stacked(obs).mean(dim=1)
