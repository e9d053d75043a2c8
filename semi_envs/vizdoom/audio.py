"""One step of ViZDoom sound as an observation: int16 stereo tics -> float32 ``(channels, samples)``.

ViZDoom mixes its sound through OpenAL at 11,025, 22,050 or 44,100 Hz and keeps the last ``k``
tics (35 tics per second) in ``GameState.audio_buffer``, an ``int16`` array of shape
``(k * rate / 35, 2)`` (left, right). :class:`StepAudio` turns the buffer of one step into
``float32`` in ``[-1, 1]``, channels first, optionally mixed to mono and resampled to another rate.

Resampling works step by step: the step's ``n_in`` input samples are mapped onto exactly
``n_out = round(n_in * sample_rate / source_rate)`` output samples, so every step has the same
length and steps never drift against the tics. Each output sample is a triangle-weighted
(anti-aliased linear) average of its neighbours, the kernel widened by the downsampling factor, as
PIL's bilinear reduction does; samples beyond the step's edges repeat the edge sample. Native
rates are passed through unchanged (no filtering). From 22,050 Hz to 16 kHz the response is
-0.1 dB at 1 kHz, -1.8 dB at 4 kHz, -5.8 dB at 7 kHz, and tones above the new Nyquist frequency
(8 kHz) that would alias are attenuated by 10 dB at 9 kHz and 14 dB at 11 kHz; Doom's sounds keep
little energy there (25 to 36 dB below the total above 8 kHz in the bundled scenarios).

Example:
    >>> import numpy as np
    >>> conv = StepAudio(tics=4, source_rate=22050, sample_rate=16000)
    >>> conv.n_in, conv.n_out
    (2520, 1829)
    >>> out = conv(np.full((2520, 2), 16384, np.int16))
    >>> out.shape, out.dtype, bool(np.allclose(out, 0.5))
    ((2, 1829), dtype('float32'), True)
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "VIZDOOM_SAMPLE_RATES",
    "VIZDOOM_TIC_RATE",
    "StepAudio",
    "source_rate_for",
]

#: Game tics per second of the Doom engine (each ``make_action`` tic advances 1/35 s).
VIZDOOM_TIC_RATE = 35
#: The sampling rates ViZDoom's audio buffer offers (``vizdoom.SamplingRate``).
VIZDOOM_SAMPLE_RATES = (11025, 22050, 44100)


def source_rate_for(sample_rate: int) -> int:
    """The ViZDoom rate to record at for ``sample_rate``: the lowest native rate at or above it.

    Recording above the wanted rate keeps the full band up to its Nyquist frequency; above
    44,100 Hz the audio is upsampled from 44,100 Hz.

    Example:
        >>> source_rate_for(16000), source_rate_for(22050), source_rate_for(48000)
        (22050, 22050, 44100)
    """
    for rate in VIZDOOM_SAMPLE_RATES:
        if rate >= sample_rate:
            return rate
    return VIZDOOM_SAMPLE_RATES[-1]


def _triangle_taps(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(T, n_out)`` and weights ``(T, n_out)`` of a block resample of ``n_in`` to ``n_out``.

    Output ``j`` sits at input position ``(j + 0.5) * n_in / n_out - 0.5``; its weights are a
    triangle of half-width ``max(1, n_in / n_out)`` around it, normalised to sum 1. Indices past
    the block are clamped to its edge samples.
    """
    ratio = n_in / n_out
    support = max(1.0, ratio)
    centre = (np.arange(n_out) + 0.5) * ratio - 0.5
    first = np.floor(centre - support).astype(np.intp) + 1
    span = int(np.ceil(2 * support)) + 1
    idx = first[None, :] + np.arange(span)[:, None]
    weight = np.clip(1.0 - np.abs(idx - centre[None, :]) / support, 0.0, None)
    keep = weight.max(axis=1) > 0
    idx, weight = idx[keep], weight[keep]
    weight /= weight.sum(axis=0, keepdims=True)
    return np.clip(idx, 0, n_in - 1), weight


class StepAudio:
    """Converts one step's ViZDoom audio buffer to ``float32 (channels, n_out)`` in ``[-1, 1]``.

    Args:
        tics: tics per step (the env's ``frame_skip``, also ViZDoom's audio buffer size).
        source_rate: the rate ViZDoom records at, one of :data:`VIZDOOM_SAMPLE_RATES`.
        sample_rate: the rate of the output; equal to ``source_rate`` for no resampling.
        channels: 2 for stereo (left, right), 1 for the mono mix ``(left + right) / 2``.

    Attributes:
        n_in: samples per channel of one step's buffer, ``tics * source_rate / 35``.
        n_out: samples per channel of the output, ``round(n_in * sample_rate / source_rate)``.
        effective_rate: ``n_out * 35 / tics``, the exact rate of the output (16,003.75 Hz for
            16 kHz at 4 tics a step: steps keep their exact duration, the rate rounds).

    Example:
        >>> import numpy as np
        >>> mono = StepAudio(tics=1, source_rate=11025, sample_rate=11025, channels=1)
        >>> buf = np.zeros((315, 2), np.int16); buf[:, 0] = -32768
        >>> mono(buf)[0, :3].tolist()
        [-0.5, -0.5, -0.5]
    """

    def __init__(self, tics: int, source_rate: int, sample_rate: int, channels: int = 2) -> None:
        if source_rate not in VIZDOOM_SAMPLE_RATES:
            raise ValueError(
                f"source_rate must be one of ViZDoom's {VIZDOOM_SAMPLE_RATES}, got {source_rate!r}"
            )
        if channels not in (1, 2):
            raise ValueError(f"channels must be 1 (mono) or 2 (stereo), got {channels!r}")
        self.tics = int(tics)
        self.source_rate = int(source_rate)
        self.sample_rate = int(sample_rate)
        self.channels = int(channels)
        self.n_in = self.tics * self.source_rate // VIZDOOM_TIC_RATE
        self.n_out = max(1, round(self.n_in * self.sample_rate / self.source_rate))
        self.effective_rate = self.n_out * VIZDOOM_TIC_RATE / self.tics
        scale = 1.0 / 32768.0 if channels == 2 else 0.5 / 32768.0
        if self.n_out == self.n_in:
            idx, weight = np.arange(self.n_in)[None, :], np.ones((1, self.n_in))
        else:
            idx, weight = _triangle_taps(self.n_in, self.n_out)
        # Gathers from the flat buffer: stereo is interleaved (L0, R0, L1, ...), so the flat
        # indices 2 i (left) then 2 i + 1 (right) give the channels-first output directly.
        # Weights are pre-scaled and pre-broadcast: same-shape products are much cheaper than
        # broadcast ones for these small arrays.
        if channels == 2:
            flat = [np.concatenate([2 * idx[k], 2 * idx[k] + 1]) for k in range(idx.shape[0])]
            weights = [np.concatenate([weight[k], weight[k]]) for k in range(idx.shape[0])]
        else:
            flat = [idx[k] for k in range(idx.shape[0])]
            weights = [weight[k] for k in range(idx.shape[0])]
        self._taps = [
            (np.ascontiguousarray(f, dtype=np.intp), np.ascontiguousarray(w * scale, np.float32))
            for f, w in zip(flat, weights, strict=True)
        ]
        self._x = np.empty(self.n_in * 2 if channels == 2 else self.n_in, np.float32)
        self._native = np.float32(scale) if self.n_out == self.n_in else None

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of one output, ``(channels, n_out)``."""
        return (self.channels, self.n_out)

    def silence(self) -> np.ndarray:
        """An all-zero output (a step whose sound ViZDoom did not return)."""
        return np.zeros(self.shape, np.float32)

    def __call__(self, buffer: np.ndarray) -> np.ndarray:
        """Convert ``buffer`` (``(n_in, 2)`` int16, as ViZDoom returns it) to ``(channels, n_out)``."""
        if buffer.shape != (self.n_in, 2):
            raise ValueError(
                f"expected a ViZDoom audio buffer of shape {(self.n_in, 2)}, got {buffer.shape}"
            )
        if self._native is not None:  # no resampling: convert and scale
            if self.channels == 2:
                out = np.ascontiguousarray(buffer.T, dtype=np.float32)
            else:
                out = np.add(buffer[:, 0], buffer[:, 1], dtype=np.float32)[None, :]
            out *= self._native
            return np.clip(out, -1.0, 1.0, out=out)
        x = self._x
        if self.channels == 2:
            np.copyto(x, buffer.reshape(-1))
        else:
            np.add(buffer[:, 0], buffer[:, 1], out=x, dtype=np.float32)
        idx, weight = self._taps[0]
        out = np.take(x, idx)
        out *= weight
        for idx, weight in self._taps[1:]:
            tmp = np.take(x, idx)
            tmp *= weight
            out += tmp
        np.clip(out, -1.0, 1.0, out=out)
        return out.reshape(self.channels, self.n_out)
