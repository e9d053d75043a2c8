"""Audio synthesizer of the arcade engine: per-event sound design drawn per env, mixed per step.

A game names its sounds and gives, for each, a :class:`SoundRange`: the *ranges* its sound design
is drawn from (kind, pitch, sweep, duration, attack, gain, partials). The engine draws one concrete
waveform per sound and environment (:func:`synthesize`; once for the game, per seed, or at every reset with
``sound_design="per_level"``, see :mod:`semi_envs.arcade.engine`) and stores them in a bank of
shape ``(num_envs, n_events, window)``; a step's audio is then the sum of the step's events' sounds
(:func:`mix`; the engine calls its compiled form :func:`mix_step`), clipped to ``[-1, 1]``. No
synthesis happens while stepping, so audio costs a few microseconds a step.

Every sound fits inside one step window (durations are clipped to it), so a sound is heard in the
very step of its event and in no other: a step with no event is exact silence (zeros), except for
*sustained* sounds (``SoundRange(sustain=True)``), the designed background loops, whose pitch is
snapped to a whole number of cycles per window so that consecutive windows join without a click.

Kinds of sound:

* ``"tone"``: a sum of ``partials`` harmonics with random weights (the timbre), exponential decay;
* ``"square"``: odd harmonics with 1/k weights (a band-limited square wave), exponential decay;
* ``"chirp"``: a sine whose frequency sweeps from ``freq`` to ``freq * sweep``;
* ``"noise"``: a noise burst band-passed around ``freq`` (bandwidth ``freq * (sweep - 1)``, at least 200 Hz);
* ``"click"``: a 1-4 ms broadband impulse-like burst.

Example:
    >>> import numpy as np
    >>> wave = synthesize(SoundRange(kinds=("tone",)), np.random.default_rng(0), 16000, 1024)
    >>> wave.shape, wave.dtype, bool(np.abs(wave).max() <= 1.0)
    ((1024,), dtype('float32'), True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from semi_envs.arcade.streams import unit

__all__ = ["SOUND_KINDS", "SoundRange", "mix", "mix_step", "skip_sound", "synthesize"]

SOUND_KINDS = ("tone", "square", "chirp", "noise", "click")


@dataclass(frozen=True)
class SoundRange:
    """Ranges from which one event type's sound is drawn for each env (uniform within each range).

    Attributes:
        kinds: the waveform kinds to choose among (see the module docstring).
        freq: (low, high) start frequency in Hz, drawn log-uniformly.
        sweep: (low, high) end/start frequency ratio of chirps; bandwidth factor of noise.
        duration: (low, high) seconds; clipped to the step window.
        attack: (low, high) seconds of the linear attack ramp.
        gain: (low, high) peak amplitude.
        partials: (low, high) number of harmonics of tones (inclusive).
        sustain: hold the sound for the whole window (a background loop) instead of decaying.
    """

    kinds: tuple[str, ...] = ("tone",)
    freq: tuple[float, float] = (300.0, 1200.0)
    sweep: tuple[float, float] = (0.5, 2.0)
    duration: tuple[float, float] = (0.02, 0.06)
    attack: tuple[float, float] = (0.001, 0.004)
    gain: tuple[float, float] = (0.3, 0.6)
    partials: tuple[int, int] = (1, 4)
    sustain: bool = False

    def __post_init__(self) -> None:
        unknown = [k for k in self.kinds if k not in SOUND_KINDS]
        if not self.kinds or unknown:
            raise ValueError(
                f"SoundRange.kinds={self.kinds!r} has unknown kinds {unknown}: choose from {SOUND_KINDS}"
            )
        for name in ("freq", "sweep", "duration", "attack", "gain", "partials"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi):
                raise ValueError(f"SoundRange.{name}=({lo}, {hi}) must satisfy 0 < low <= high")
        if self.gain[1] > 1.0:
            raise ValueError(f"SoundRange.gain={self.gain} must stay <= 1 (a sound's peak amplitude)")


_RAMPS: dict[int, np.ndarray] = {}


def _ramp(n: int) -> np.ndarray:
    ramp = _RAMPS.get(n)
    if ramp is None:
        ramp = _RAMPS[n] = np.arange(n, dtype=np.float32)
        ramp.flags.writeable = False
    return ramp


def synthesize(spec: SoundRange, rng: np.random.Generator, sample_rate: int, window: int) -> np.ndarray:
    """Draw one concrete sound from ``spec`` and render it into a window of ``window`` samples.

    Args:
        spec: the ranges to draw from.
        rng: the generator to draw from (the env's ``np_random`` or the fixed-level generator).
        sample_rate: samples per second.
        window: samples per step window; the sound is rendered from sample 0 and never exceeds it.

    Returns:
        A float32 array of shape ``(window,)`` with peak amplitude at most the drawn gain (<= 1).
    """
    return _render(_draw(spec, rng, sample_rate, window), spec, sample_rate, window)


def skip_sound(spec: SoundRange, rng: np.random.Generator, sample_rate: int, window: int) -> None:
    """Advance ``rng`` exactly as :func:`synthesize` would, without rendering (cheap).

    The engine calls it where a level generator used to draw the sound bank and no longer does
    (``sound_design="shared"`` or ``"per_seed"``), so the palette and level drawn after it stay the same.
    """
    _draw(spec, rng, sample_rate, window)


def _draw(spec: SoundRange, rng: np.random.Generator, sample_rate: int, window: int) -> tuple:
    """Every random choice of one sound (all of :func:`synthesize`'s draws from ``rng``)."""
    u = rng.random(8).tolist()  # one draw for every scalar choice, as Python floats (cheap)

    def pick(bounds: tuple[float, float], x: float) -> float:
        return bounds[0] + (bounds[1] - bounds[0]) * x

    kind = spec.kinds[min(int(u[0] * len(spec.kinds)), len(spec.kinds) - 1)]
    lo, hi = spec.freq
    freq = min(float(lo * (hi / lo) ** u[1]), 0.45 * sample_rate)  # log-uniform
    sweep, gain, attack = pick(spec.sweep, u[2]), pick(spec.gain, u[3]), pick(spec.attack, u[4])
    win_s = window / sample_rate
    if spec.sustain:
        # Whole cycles per window: consecutive windows of the loop join without a discontinuity.
        freq = max(1.0, round(freq * win_s)) / win_s
        duration = win_s
    else:
        duration = min(pick(spec.duration, u[5]), win_s)
    if kind == "click":
        duration = min(duration, 0.001 + 0.003 * u[6])
    n = min(window, max(2, int(round(duration * sample_rate))))
    extra = None
    if kind == "tone":
        k = spec.partials[0] + min(int(u[7] * (spec.partials[1] - spec.partials[0] + 1)), spec.partials[1] - spec.partials[0])
        extra = rng.uniform(0.2, 1.0, size=k)  # the harmonics' weights (the timbre)
    elif kind in ("noise", "click"):
        extra = rng.standard_normal(n)
    return kind, freq, sweep, gain, attack, duration, n, extra


def _render(drawn: tuple, spec: SoundRange, sample_rate: int, window: int) -> np.ndarray:
    """The waveform of one sound from its drawn choices (no randomness)."""
    kind, freq, sweep, gain, attack, duration, n, extra = drawn
    ramp = _ramp(window)[:n]  # 0, 1, 2, ... as floats
    t = ramp / sample_rate

    if kind == "tone":
        harmonics = np.arange(1, len(extra) + 1, dtype=np.float32)
        weights = (extra / harmonics).astype(np.float32)
        keep = harmonics * freq < 0.45 * sample_rate
        wave = weights[keep] @ np.sin(np.float32(2 * np.pi * freq) * harmonics[keep, None] * t)
    elif kind == "square":
        harmonics = np.arange(1, 16, 2, dtype=np.float32)
        harmonics = harmonics[harmonics * freq < 0.45 * sample_rate]
        wave = (1.0 / harmonics) @ np.sin(np.float32(2 * np.pi * freq) * harmonics[:, None] * t)
    elif kind == "chirp":
        f1 = min(freq * sweep, 0.45 * sample_rate)
        c1, c2 = np.float32(2 * np.pi * freq), np.float32(np.pi * (f1 - freq) / max(duration, 1e-3))
        wave = np.sin(t * (c1 + c2 * t))
    else:  # noise or click
        wave = extra
        if kind == "noise" and n > 8:
            spectrum = np.fft.rfft(wave)
            bins = np.fft.rfftfreq(n, 1.0 / sample_rate)
            width = max(200.0, freq * abs(sweep - 1.0))
            spectrum *= np.exp(-0.5 * ((bins - freq) / width) ** 2)
            wave = np.fft.irfft(spectrum, n=n)
    n_attack = max(1, min(n - 1, int(round(attack * sample_rate))))
    if spec.sustain:
        envelope = np.minimum(ramp / n_attack, 1.0)
    else:
        # Linear attack, then exponential decay to -60 dB at the end of the sound; then silence.
        m = n - n_attack
        envelope = np.exp(np.float32(-6.9 / m) * np.maximum(ramp - np.float32(n_attack), np.float32(0.0)))
        envelope[:n_attack] = ramp[:n_attack] / n_attack
    shaped = envelope * wave
    peak = np.abs(shaped).max()
    out = np.zeros(window, np.float32)
    out[:n] = gain * shaped / (peak if peak > 0 else 1.0)  # the drawn gain is the sound's peak
    return out


def mix(counts: np.ndarray, bank: np.ndarray, cap: int = 3, out: np.ndarray | None = None) -> np.ndarray:
    """Mix one step's events into audio: ``clip(sum_e min(count_e, cap) * bank[:, e], -1, 1)``.

    Args:
        counts: ``(B, E)`` event counts of this step.
        bank: ``(B, E, L)`` float32 waveform of each event type per env (zeros for silent events).
        cap: repeats of one event type in one step add up to at most ``cap`` copies of its sound.
        out: optional ``(B, L)`` float32 output buffer.

    Returns:
        ``(B, L)`` float32 audio in ``[-1, 1]``.

    Example:
        >>> bank = np.ones((1, 2, 4), np.float32) * 0.4
        >>> mix(np.array([[1, 3]]), bank, cap=2).tolist()
        [[1.0, 1.0, 1.0, 1.0]]
    """
    counts = np.ascontiguousarray(counts, np.int64)
    b, e = counts.shape
    audio = np.empty((b, bank.shape[2]), np.float32) if out is None else out
    rows = np.arange(e, dtype=np.int64)  # every event its own sound row
    mix_step(counts, rows, np.zeros((e, 1), np.int64), np.ascontiguousarray(bank.transpose(1, 0, 2), np.float32),
             cap, 0.0, 0.0, np.zeros(b, np.uint64), np.zeros(b, np.int64), audio, np.zeros(b, np.bool_))
    return audio


@njit(cache=True)
def mix_step(counts, rep, others, bank, cap, q, pq, ikey, steps, out, incongruent):  # noqa: ANN001, ANN201
    """One step's audio of every env (compiled): what the engine calls after the game's update.

    Event ``k``'s count goes to sound row ``rep[k]`` (``-1``: silent; events sharing a sound share
    a row, so they share its cap). With ``pq = incongruity + sound_dropout > 0`` every occurrence
    draws ``u`` at counter (step, event, occurrence, 0) of env ``i``'s key ``ikey[i]``: ``u < q``
    drops it, ``q <= u < pq`` moves it to another sound row, ``others[k, pick]`` (a second draw
    picks), and ``incongruent[i]`` says whether the capped counts per row changed. Then ``out[i] =
    clip(sum_r min(pooled_r, cap) * bank[r, i], -1, 1)`` over the rows in order (``bank`` is
    event-major, ``(E, B, L)``), zeros where nothing sounds. Returns whether any event happened.
    """
    n_envs, n_events = counts.shape
    pooled = np.zeros(n_events, np.int64)
    congruent = np.zeros(n_events, np.int64)
    n_others = others.shape[1]
    any_event = False
    for i in range(n_envs):
        pooled[:] = 0
        congruent[:] = 0
        odd = False
        for k in range(n_events):
            c = counts[i, k]
            if c == 0:
                continue
            any_event = True
            r = rep[k]
            if r < 0:
                continue
            if pq <= 0.0:
                pooled[r] += c
                continue
            congruent[r] += c
            base = (np.uint64(steps[i]) * _E_SLOTS + np.uint64(k)) * _J_SLOTS
            for j in range(c):
                ctr = (base + np.uint64(j)) * np.uint64(2)
                u = unit(ikey[i], ctr)
                if u < pq:
                    odd = True
                    if u >= q:  # swapped: another sound of the game, uniformly
                        pick = min(int(unit(ikey[i], ctr + np.uint64(1)) * n_others), n_others - 1)
                        pooled[others[k, pick]] += 1
                else:
                    pooled[r] += 1
        heard = False  # heard differently? (a copy dropped under the cap, or a trade of sounds, is not)
        if odd:
            for r in range(n_events):
                heard = heard or min(pooled[r], cap) != min(congruent[r], cap)
        incongruent[i] = heard
        first, heavy = True, False
        row = out[i]
        for r in range(n_events):
            w = min(pooled[r], cap)
            if w == 0:
                continue
            wave, gain = bank[r, i], np.float32(w)
            if first:
                for t in range(row.size):
                    row[t] = gain * wave[t]
                first = False
            else:
                for t in range(row.size):
                    row[t] += gain * wave[t]
                heavy = True
            heavy = heavy or w > 1
        if first:
            row[:] = 0.0
        elif heavy:  # several sounds, or repeats of one, may exceed the range
            for t in range(row.size):
                row[t] = min(max(row[t], np.float32(-1.0)), np.float32(1.0))
    return any_event


_E_SLOTS, _J_SLOTS = np.uint64(4096), np.uint64(65536)  # counter layout: (step, event, occurrence, draw)
