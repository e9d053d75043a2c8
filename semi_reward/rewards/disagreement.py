"""Disagreement (Pathak et al. 2019): the variance of an ensemble of forward models, multisensory.

An ensemble of ``K`` forward models predicts the features of O_{t+1} from those of O_t and a_t;
the reward is their disagreement, the variance of the predictions across the ensemble averaged over
feature dimensions:

    r_t = mean_d Var_k[ f_k(phi(O_t), a_t)_d ].

Where the models have been trained they agree, whatever the environment's noise, so (unlike the
forward error of curiosity) the reward fades on stochastic but familiar transitions.

Defaults and choices, after the authors' code (``pathak22/exploration-by-disagreement``):

* ``ensemble_size=5`` models (their ``num_dynamics``), population variance across them
  (their ``var_output``), averaged over feature dimensions;
* features phi from a randomly initialised, frozen encoder (their default ``feat_learning="none"``,
  random features as in Burda et al. 2018), here one encoder per modality fused by the mean of
  the modalities' features (the SEMI paper's Eq. 3 with every modality present);
* each model trains on every minibatch with a per-model random ``keep_prob=0.8`` of the
  transitions (their dropout on the per-sample losses, a cheap bootstrap that keeps the members
  diverse); squared error averaged over feature dimensions;
* forward models: MLPs ``[phi, a] -> 256 -> 256 -> F`` with the action concatenated to the input
  of every layer and leaky ReLUs (theirs: 512 wide with residual blocks), evaluated together as
  one batched matrix product (:class:`semi_reward.nets.layers.EnsembleMLP`);
* Adam ``learning_rate=1e-3`` (the base default; theirs is 1e-4 with 3 PPO epochs per rollout);
* schedule from :class:`semi_reward.base.IntrinsicReward`: one minibatch of 256 every 256 new
  transitions.
* Speed: the encoder is frozen, so the features of every frame are computed once and reused for
  scoring and training (:class:`semi_reward.feature_cache.FeatureCache`, exact). With
  ``train_on="new"``, :meth:`score_and_observe` on a rollout encodes its frames once, trains the
  epoch on those features (no cache lookups) and takes each reward, the ensemble's variance, from
  the training forward pass of its minibatch before the gradient step (see :mod:`semi_reward.base`).
* Audio goes through :class:`semi_reward.nets.baseline_encoders.LogMelAudioEncoder` (``audio_encoder="stft"``
  for SEMI's encoder).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "state": spaces.Box(-1.0, 1.0, (4,), np.float32)})
    >>> dis = Disagreement(space, spaces.Box(-1, 1, (2,)), feature_dim=16, batch_size=8,
    ...                    learning_starts=8, train_freq=8, seed=0)
    >>> rng = np.random.default_rng(0)
    >>> obs = {"image": rng.integers(0, 256, (8, 16, 16, 3), dtype=np.uint8),
    ...        "state": rng.uniform(-1, 1, (8, 4)).astype(np.float32)}
    >>> act = rng.uniform(-1, 1, (8, 2)).astype(np.float32)
    >>> r = dis.score(obs, act, obs)
    >>> sorted(r), bool((r["total"] > 0).all())
    (['ensemble_variance', 'total'], True)
    >>> sorted(dis.observe(obs, act, obs))
    ['disagreement/loss', 'disagreement/updates']
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from torch import nn

from semi_reward.base import IntrinsicReward
from semi_reward.feature_cache import FeatureCache
from semi_reward.fused import FusedRound
from semi_reward.nets.baseline_encoders import build_baseline_encoder, fused_features
from semi_reward.nets.layers import EnsembleMLP
from semi_reward.validation import require_int

__all__ = ["Disagreement", "ActionConditionedEnsemble", "ensemble_variance"]


def ensemble_variance(preds: torch.Tensor) -> torch.Tensor:
    """``(K, B, F)`` predictions -> ``(B,)``: population variance across members, mean over features.

    Written out (mean, squared deviations, mean) because ``Tensor.var(dim=0)`` is slow on CPU:
    about 5x slower for 8 rows and 40x for 1,024 (5 members x 128 features, one core).

    Example:
        >>> ensemble_variance(torch.tensor([[[0.0, 2.0]], [[2.0, 2.0]]])).tolist()
        [0.5]
    """
    return (preds - preds.mean(dim=0, keepdim=True)).square_().mean(dim=(0, 2))


class ActionConditionedEnsemble(nn.Module):
    """``K`` forward models ``(phi, a) -> phi'``, the action fed to every layer (batched).

    Example:
        >>> ens = ActionConditionedEnsemble(3, feature_dim=4, action_dim=2, hidden_dim=8)
        >>> tuple(ens(torch.zeros(5, 4), torch.zeros(5, 2)).shape)
        (3, 5, 4)
    """

    def __init__(self, k: int, feature_dim: int, action_dim: int, hidden_dim: int = 256,
                 negative_slope: float = 0.01):
        super().__init__()
        self.negative_slope = float(negative_slope)
        self.layers = nn.ModuleList([
            EnsembleMLP(k, [feature_dim + action_dim, hidden_dim]),
            EnsembleMLP(k, [hidden_dim + action_dim, hidden_dim]),
            EnsembleMLP(k, [hidden_dim + action_dim, feature_dim]),
        ])
        self.k = int(k)

    def forward(self, phi: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``phi (B, F)``, ``action (B, A)`` -> predictions ``(K, B, F)``."""
        a = action.unsqueeze(0).expand(self.k, -1, -1)
        x = phi.unsqueeze(0).expand(self.k, -1, -1)
        for i, layer in enumerate(self.layers):
            x = layer(torch.cat([x, a], dim=-1))
            if i < len(self.layers) - 1:
                x = nn.functional.leaky_relu(x, self.negative_slope)
        return x


class Disagreement(FusedRound, IntrinsicReward):
    """Self-supervised exploration via disagreement (Pathak et al. 2019).

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        ensemble_size: number of forward models (at least 2).
        hidden_dim: hidden width of each forward model.
        keep_prob: fraction of each minibatch every model trains on (drawn per model).
        image_encoder: ``"nature"`` or ``"semi"`` (see :mod:`semi_reward.nets.baseline_encoders`).
        audio_encoder: ``"logmel"`` (:class:`semi_reward.nets.baseline_encoders.LogMelAudioEncoder`) or
            ``"stft"`` (SEMI's :class:`semi_reward.nets.encoders.AudioEncoder`).
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (modalities, schedule, seed...).

    Components: ``ensemble_variance`` (= ``total``).
    """

    name = "disagreement"
    component_names = ("ensemble_variance",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "actions")
    min_modalities = 1

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        *,
        ensemble_size: int = 5,
        hidden_dim: int = 256,
        keep_prob: float = 0.8,
        image_encoder: str = "nature",
        audio_encoder: str = "logmel",
        **kwargs: Any,
    ):
        require_int("ensemble_size", ensemble_size, 2, "disagreement is a variance across models")
        if not (0.0 < float(keep_prob) <= 1.0):
            raise ValueError(f"keep_prob is the fraction of each minibatch a model trains on: in (0, 1], got {keep_prob!r}")
        require_int("hidden_dim", hidden_dim, 1)
        super().__init__(observation_space, action_space, **kwargs)
        self.ensemble_size = int(ensemble_size)
        self.keep_prob = float(keep_prob)
        f, a = self.feature_dim, self.action_codec.dim
        with self.seeded():
            self.nets["encoder"] = build_baseline_encoder(observation_space, self.modalities, f, image_encoder, audio_encoder)
            self.nets["ensemble"] = ActionConditionedEnsemble(self.ensemble_size, f, a, int(hidden_dim))
        self.nets["encoder"].requires_grad_(False)
        self.setup_optimizer(self.nets["ensemble"].parameters())
        self.nets.eval()
        self.cache = FeatureCache(self.modality_keys, capacity=2 * self.buffer_size + 1024)

    def _features(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            return self.cache.features(obs, lambda o: fused_features(self.nets["encoder"], o))

    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        preds = self.nets["ensemble"](self._features(obs), self.action_codec.encode(actions))
        return {"ensemble_variance": ensemble_variance(preds)}

    def _load_extra_state(self, state: Mapping) -> None:
        self.cache.clear()  # the loaded encoder weights make every cached feature stale

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        phi, phi_next = self._features(batch["obs"]), self._features(batch["next_obs"])
        loss, metrics, _ = self._ensemble_loss(phi, batch["actions"], phi_next)
        return loss, metrics

    def _fused_context(self, obs, actions, next_obs):
        # the frozen features of the whole batch, each distinct frame encoded once, serve every
        # minibatch of the epoch (no lookups, no hashing in training)
        return self._features(obs), self._features(next_obs)

    def _loss_and_score(self, batch, positions, context):
        pos = torch.as_tensor(positions, device=self.device)
        phi, phi_next = context[0].index_select(0, pos), context[1].index_select(0, pos)
        loss, metrics, preds = self._ensemble_loss(phi, batch["actions"], phi_next)
        return loss, metrics, {"ensemble_variance": ensemble_variance(preds.detach())}

    def _fused_scores_exact(self) -> bool:
        # one minibatch: its training pass predicts with the weights score() uses, on the same features
        return True

    def _ensemble_loss(self, phi: torch.Tensor, actions: torch.Tensor, phi_next: torch.Tensor):
        preds = self.nets["ensemble"](phi, self.action_codec.encode(actions))
        err = (preds - phi_next.unsqueeze(0)).pow(2).mean(dim=2)  # (K, B)
        if self.keep_prob < 1.0:
            mask = (torch.rand(err.shape, generator=self.generator) < self.keep_prob).to(err.device, err.dtype)
            loss = ((err * mask).sum(dim=1) / mask.sum(dim=1).clamp_min(1.0)).sum()
        else:
            loss = err.mean(dim=1).sum()
        return loss, {"loss": loss.item() / self.ensemble_size}, preds
