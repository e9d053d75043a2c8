"""What E3B, RE3, RIDE, NGU and pseudo-counts share: one encoder per modality, fused, on any ``Dict``.

:class:`EmbeddingReward` builds the baselines' per-modality encoders
(:func:`semi_reward.nets.baseline_encoders.build_baseline_encoder`: the nature CNN for images and
depth, log-mel for audio, an MLP for vectors), fuses their features by their mean as ICM's are,
and, where the reward learns its embedding, trains it by inverse dynamics (predict ``a_t`` from
``phi(O_t)`` and ``phi(O_{t+1})``: E3B's and NGU's "controllable state"). ``keys=`` restricts the
reward to some modalities (:func:`semi_reward.modalities.select_modalities`).

An episodic subclass keeps its per-episode state in ``self.memory``
(:class:`semi_reward.episodes.EpisodicMemory`), saved and loaded with the rest of the reward.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from semi_reward.base import IntrinsicReward
from semi_reward.episodes import Episodes, EpisodicMemory
from semi_reward.modalities import select_modalities
from semi_reward.nets.baseline_encoders import build_baseline_encoder, fused_features
from semi_reward.nets.layers import mlp
from semi_reward.validation import require_int

__all__ = ["EmbeddingReward"]


class EmbeddingReward(IntrinsicReward):
    """Base of the embedding rewards: fused per-modality features, optionally learned by inverse dynamics.

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        keys: the observation keys to use (``None``: every sensory key).
        learned: train the encoder by inverse dynamics (``False``: a fixed random encoder).
        hidden_dim: hidden width of the inverse model.
        image_encoder: ``"nature"`` or ``"semi"`` (:mod:`semi_reward.nets.baseline_encoders`).
        audio_encoder: ``"logmel"`` or ``"stft"``.
        max_streams: episodic rewards: most envs or episodes whose memory is kept at once.
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (schedule, seed...).
    """

    min_modalities = 1

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *,
                 keys: Sequence[str] | None = None, learned: bool = True, hidden_dim: int = 256,
                 image_encoder: str = "nature", audio_encoder: str = "logmel", max_streams: int = 4096,
                 **kwargs: Any):
        require_int("hidden_dim", hidden_dim, 1)
        require_int("max_streams", max_streams, 1)
        kwargs["modalities"] = select_modalities(observation_space, keys, kwargs.get("modalities"), kwargs.get("metadata"))
        super().__init__(observation_space, action_space, **kwargs)
        self.learned = bool(learned)
        with self.seeded():
            self.nets["encoder"] = build_baseline_encoder(observation_space, self.modalities, self.feature_dim,
                                                          image_encoder, audio_encoder)
            if self.learned:
                self.nets["inverse_model"] = mlp([2 * self.feature_dim, int(hidden_dim), self.action_codec.dim])
        if not self.learned:
            self.nets["encoder"].requires_grad_(False)
        self.memory = EpisodicMemory(int(max_streams))

    def embed(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """``(B, feature_dim)`` fused features of a batch of observations."""
        return fused_features(self.nets["encoder"], obs)

    def _inverse_loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, float]]:
        """Inverse-dynamics loss of a minibatch, with the features of ``O_t`` and ``O_{t+1}`` (with gradients)."""
        n = batch["actions"].shape[0]
        both = self.embed({k: torch.cat([batch["obs"][k], batch["next_obs"][k]]) for k in self.modality_keys})
        phi, phi_next = both[:n], both[n:]
        logits = self.nets["inverse_model"](torch.cat([phi, phi_next], dim=1))
        loss = self.action_codec.imitation_loss(logits, batch["actions"])
        return loss, phi, phi_next, {"inverse_loss": loss.item()}

    def _fresh_features(self, obs: Mapping[str, torch.Tensor], episodes: Episodes | None, rows: int,
                        encode: Callable[[Mapping[str, torch.Tensor]], Any] | None = None) -> dict[int, Any]:
        """``{row: encode(its O_t)}`` (default :meth:`embed`) for the rows whose episode state
        begins in this batch, encoded in one pass."""
        fresh = self.memory.fresh_rows(episodes, rows)
        if not len(fresh):
            return {}
        idx = torch.as_tensor(fresh, device=self.device)
        feats = (encode or self.embed)({k: v.index_select(0, idx) for k, v in obs.items()})
        return {int(r): feats[j] for j, r in enumerate(fresh.tolist())}

    def _extra_state(self) -> dict:
        return {"memory": self.memory.state_dict()}

    def _load_extra_state(self, state: Mapping) -> None:
        self.memory.load_state_dict(state.get("memory"))

    @staticmethod
    def _as_tensor(values: list[float], device: torch.device) -> torch.Tensor:
        return torch.as_tensor(np.asarray(values, dtype=np.float32), device=device)
