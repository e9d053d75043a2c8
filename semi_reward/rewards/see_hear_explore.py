"""See, Hear, Explore (Dean, Tulsiani & Gupta, NeurIPS 2020): curiosity from audio-visual association.

A discriminator D learns whether a sound belongs with what was seen and done. Its inputs are
stop-gradient visual features v_t of O_t, the action a_t (one-hot for discrete actions), and
audio features s_{t+1} of the sound that followed. It is trained with binary cross-entropy on
aligned triples (label 1) against triples whose audio is shuffled within the minibatch (label 0),
half of each. The reward is the discriminator's surprise at the real triple,

    r_t = -log D(v_t, a_t, s_{t+1}),

high where the sound is not the one the agent had learnt to expect from that sight and action.
``variant="prediction"`` is the paper's audio-prediction variant: a forward model from (v_t, a_t)
predicts s_{t+1}, rewarded and trained by its squared error.

Choices where the paper and its reference code leave room (``vdean/audio-curiosity``, TF1):

* visual features: a fixed, randomly initialised encoder per visual key (image and depth: the
  nature CNN, or the 5-layer ConvNet on small frames), fused by their mean; the paper also tries
  learned features, which are not offered here;
* audio features: the magnitude of the FFT of each audio window, log-compressed (``log1p``, so
  that loud events do not dwarf the rest), the maximum over channels or stacked windows per
  frequency, condensed to ``audio_bins`` bands by their maximum (the reference code condenses
  FFT magnitudes by max); nothing is learned on the audio side;
* the negatives: one shuffled triple for every aligned one, with audio from a random permutation
  of the minibatch (a sample may draw its own sound, as in the reference's shuffle);
* the discriminator (and the prediction variant's forward model): an MLP of two hidden layers
  of ``hidden_dim``.

Needs an audio key and at least one image or depth key (a clear error names the keys otherwise).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    >>> she = SeeHearExplore(space, spaces.Discrete(3), feature_dim=16, batch_size=8, learning_starts=8,
    ...                      train_freq=8, seed=0)
    >>> rng = np.random.default_rng(0)
    >>> obs = {"image": rng.integers(0, 256, (8, 16, 16, 3), dtype=np.uint8),
    ...        "audio": rng.uniform(-1, 1, (8, 256)).astype(np.float32)}
    >>> r = she.score(obs, np.zeros(8, np.int64), obs)
    >>> sorted(r), r["total"].shape
    (['surprise', 'total'], (8,))
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from torch import nn

from semi_reward.base import IntrinsicReward
from semi_reward.nets.baseline_encoders import build_baseline_encoder, fused_features
from semi_reward.nets.layers import mlp
from semi_reward.validation import require_int

__all__ = ["VARIANTS", "SeeHearExplore", "audio_features", "audio_visual_keys"]

#: ``variant`` values: the discriminator's surprise, or the audio forward model's error
VARIANTS = ("discriminator", "prediction")


def audio_features(audio: torch.Tensor, bins: int) -> torch.Tensor:
    """``(B, bins)``: log FFT magnitudes of ``audio`` ``(B, ..., L)``, the maximum over the leading
    axes (channels, stacked windows) per frequency, condensed to ``bins`` bands by their maximum.

    Example:
        >>> t = torch.arange(64, dtype=torch.float32)
        >>> tone = torch.sin(2 * torch.pi * 8 * t / 64)[None]  # 8 cycles in 64 samples: frequency bin 8
        >>> audio_features(tone, 11).argmax(-1).item()  # 33 frequencies in 11 bands of 3: band 2
        2
    """
    spectrum = torch.log1p(torch.fft.rfft(audio.float(), dim=-1).abs())
    spectrum = spectrum.reshape(audio.shape[0], -1, spectrum.shape[-1]).amax(dim=1)  # (B, F)
    n = spectrum.shape[-1]
    bins = min(int(bins), n)
    per = -(-n // bins)
    padded = nn.functional.pad(spectrum, (0, per * bins - n))  # magnitudes are >= 0: padding never wins a max
    return padded.reshape(audio.shape[0], bins, per).amax(dim=-1)


def audio_visual_keys(modalities: Mapping[str, str], reward: str) -> tuple[list[str], list[str]]:
    """The audio keys and the image or depth keys of ``modalities``; a ``ValueError`` naming them
    when either is missing (an audio-visual reward needs both)."""
    audio = [k for k, kind in modalities.items() if kind == "audio"]
    visual = [k for k, kind in modalities.items() if kind in ("image", "depth")]
    if not audio or not visual:
        raise ValueError(
            f"{reward} needs an audio key and an image or depth key; this env's modalities are {dict(modalities)}. "
            "Fix: use an audio-visual env (the arcade, ALE-AV, ViZDoom or Fetch RGBDA ids), or name the keys' "
            "kinds with modalities={...}."
        )
    return audio, visual


class SeeHearExplore(IntrinsicReward):
    """See, Hear, Explore (Dean et al. 2020): ``-log D`` of a discriminator of aligned sight, action and sound.

    Args:
        observation_space: ``Dict`` with an audio key and at least one image or depth key.
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        variant: ``"discriminator"`` (the paper's main method) or ``"prediction"`` (its
            audio-prediction variant: a forward model's squared error).
        audio_bins: bands the audio spectrum is condensed to (the reference code's ``feat_dim``).
        hidden_dim: hidden width of the discriminator or forward model (two hidden layers).
        image_encoder: ``"nature"`` or ``"semi"`` (:mod:`semi_reward.nets.baseline_encoders`).
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (modalities, schedule, seed...).

    Components: ``surprise`` (``-log D`` of the real triple), or ``audio_prediction_error`` with
    ``variant="prediction"``.
    """

    name = "she"
    component_names = ("surprise",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "actions", "next_obs")
    min_modalities = 2

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, variant: str = "discriminator",
                 audio_bins: int = 64, hidden_dim: int = 256, image_encoder: str = "nature", **kwargs: Any):
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        require_int("audio_bins", audio_bins, 1)
        require_int("hidden_dim", hidden_dim, 1)
        super().__init__(observation_space, action_space, **kwargs)
        self.audio_keys, self.visual_keys = audio_visual_keys(self.modalities, "See, Hear, Explore")
        self.variant = variant
        if variant == "prediction":
            self.name, self.component_names = "she-prediction", ("audio_prediction_error",)
        self.audio_bins = int(audio_bins)
        bins = sum(min(self.audio_bins, int(observation_space.spaces[k].shape[-1]) // 2 + 1) for k in self.audio_keys)
        visual = {k: self.modalities[k] for k in self.visual_keys}
        out = bins if variant == "prediction" else 1
        with self.seeded():
            self.nets["visual"] = build_baseline_encoder(observation_space, visual, self.feature_dim, image_encoder)
            self.nets["head"] = mlp([self.feature_dim + self.action_codec.dim + (0 if variant == "prediction" else bins),
                                     int(hidden_dim), int(hidden_dim), out])
        self.nets["visual"].requires_grad_(False)  # stop-gradient visual features
        self.setup_optimizer(self.nets["head"].parameters())
        self.nets.eval()

    def _sight(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            return fused_features(self.nets["visual"], {k: obs[k] for k in self.visual_keys})

    def _sound(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([audio_features(obs[k], self.audio_bins) for k in self.audio_keys], dim=-1)

    def _logits(self, sight: torch.Tensor, actions: torch.Tensor, sound: torch.Tensor) -> torch.Tensor:
        return self.nets["head"](torch.cat([sight, self.action_codec.encode(actions), sound], dim=-1)).squeeze(-1)

    def _prediction_error(self, sight: torch.Tensor, actions: torch.Tensor, sound: torch.Tensor) -> torch.Tensor:
        pred = self.nets["head"](torch.cat([sight, self.action_codec.encode(actions)], dim=-1))
        return (pred - sound).pow(2).mean(dim=-1)

    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        sight, sound = self._sight(obs), self._sound(next_obs)
        if self.variant == "prediction":
            return {"audio_prediction_error": self._prediction_error(sight, actions, sound)}
        # -log D(aligned) = softplus(-logit), exact for large logits where log(sigmoid) underflows
        return {"surprise": nn.functional.softplus(-self._logits(sight, actions, sound))}

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        sight, sound, actions = self._sight(batch["obs"]), self._sound(batch["next_obs"]), batch["actions"]
        if self.variant == "prediction":
            loss = self._prediction_error(sight, actions, sound).mean()
            return loss, {"loss": loss.item()}
        shuffled = sound[torch.randperm(sound.shape[0], generator=self.generator).to(sound.device)]
        aligned_logits = self._logits(sight, actions, sound)
        shuffled_logits = self._logits(sight, actions, shuffled)
        bce = nn.functional.binary_cross_entropy_with_logits
        loss = 0.5 * (bce(aligned_logits, torch.ones_like(aligned_logits))
                      + bce(shuffled_logits, torch.zeros_like(shuffled_logits)))
        accuracy = 0.5 * ((aligned_logits > 0).float().mean() + (shuffled_logits <= 0).float().mean())
        return loss, {"loss": loss.item(), "accuracy": accuracy.item()}
