"""Random Network Distillation (Burda et al. 2018), on multisensory observations.

A fixed, randomly initialised target network g maps the (normalized) new observation O_{t+1} to
features; a predictor network h is trained to match it. The reward is the predictor's error,

    r_t = mean_d ( h(O_{t+1})_d - g(O_{t+1})_d )^2,

high on observations unlike those trained on, and it needs neither actions nor O_t.

Defaults and choices (Burda et al. and cleanrl's ``ppo_rnd_envpool`` where they agree):

* observation normalization per modality: each modality key is whitened element-wise by its own
  running mean and standard deviation and clipped to [-5, 5]
  (:class:`semi_reward.nets.running_stats.ModalityNormalizer`); the statistics take in the newly stored
  observations just before each training round (RND and cleanrl update them once per rollout,
  before training), at the latest every ``train_freq`` transitions, and from the very first batch
  (which replaces a prior: a uniform distribution over the space's bounds, uint8 pixels mean
  127.5, so that the first scores are on a sensible scale instead of clipped);
* target and predictor each have one encoder per modality, fused by the mean of the modalities'
  features (the SEMI paper's Eq. 3 with every modality present); the predictor adds two more layers
  on top, ``ReLU -> 256 -> ReLU -> F`` (RND's predictor has two extra dense layers);
* image trunk: the nature CNN, RND's own (``image_encoder="nature"``), or SEMI's 5-layer ConvNet
  (``"semi"``);
* the predictor trains on a random ``update_proportion=0.25`` of each minibatch (cleanrl's default
  and Burda et al.'s way of keeping the predictor's data rate fixed with many environments); the
  subset is drawn *before* the forward pass, so the other 75% cost nothing. Combined with the
  base schedule (a minibatch of 256 every 256 new transitions) that is 0.25 predictor samples per
  observation; pass ``update_proportion=1.0`` to train on all of them.
* only O_{t+1} is stored in the replay buffer (half the memory of a transition-based reward).
* audio through :class:`semi_reward.nets.baseline_encoders.LogMelAudioEncoder` (``audio_encoder="stft"``:
  SEMI's STFT encoder).
* Speed, rollouts: with ``train_on="new"`` (an epoch over each rollout, as RND and cleanrl train),
  :meth:`score_and_observe` on a rollout runs one pass per minibatch: the fixed target's features
  serve both the reward and the loss, and the predictor runs with gradients on the trained 25% and
  without on the rest, so the rewards (errors before that minibatch's gradient step) cost no
  separate scoring pass. The observation statistics take in the rollout first, then it is scored
  (rllte-core and cleanrl also update them before computing the rollout's rewards); :meth:`score`
  uses the statistics as they are.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    >>> rnd = RND(space, spaces.Discrete(3), feature_dim=16, batch_size=8, learning_starts=8,
    ...           train_freq=8, seed=0)
    >>> rng = np.random.default_rng(0)
    >>> obs = {"image": rng.integers(0, 256, (8, 16, 16, 3), dtype=np.uint8),
    ...        "audio": rng.uniform(-1, 1, (8, 256)).astype(np.float32)}
    >>> r = rnd.score(None, None, obs)
    >>> sorted(r), r["total"].shape
    (['prediction_error', 'total'], (8,))
    >>> sorted(rnd.observe(None, None, obs))
    ['rnd/loss', 'rnd/updates']
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from semi_reward.base import IntrinsicReward
from semi_reward.fused import FusedRound
from semi_reward.nets.baseline_encoders import build_baseline_encoder, fused_features
from semi_reward.nets.layers import mlp
from semi_reward.nets.running_stats import ModalityNormalizer
from semi_reward.validation import require_int

__all__ = ["RND"]


class RND(FusedRound, IntrinsicReward):
    """Random Network Distillation (Burda et al. 2018) with per-modality observation normalization.

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: any supported action space (RND ignores actions).
        update_proportion: fraction of each minibatch the predictor trains on, in (0, 1].
        hidden_dim: width of the predictor's extra layers.
        clip: observations are clipped to ``[-clip, clip]`` after whitening.
        image_encoder: ``"nature"`` or ``"semi"`` (see :mod:`semi_reward.nets.baseline_encoders`).
        audio_encoder: ``"logmel"`` (:class:`semi_reward.nets.baseline_encoders.LogMelAudioEncoder`) or
            ``"stft"`` (SEMI's :class:`semi_reward.nets.encoders.AudioEncoder`).
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (modalities, schedule, seed...).

    Components: ``prediction_error`` (= ``total``).
    """

    name = "rnd"
    component_names = ("prediction_error",)
    buffer_fields = ("next_obs",)
    score_fields = ("next_obs",)
    min_modalities = 1

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        *,
        update_proportion: float = 0.25,
        hidden_dim: int = 256,
        clip: float = 5.0,
        image_encoder: str = "nature",
        audio_encoder: str = "logmel",
        **kwargs: Any,
    ):
        if not (0.0 < float(update_proportion) <= 1.0):
            raise ValueError(
                f"update_proportion is the fraction of each minibatch the predictor trains on: in (0, 1], got {update_proportion!r}"
            )
        if not float(clip) > 0:
            raise ValueError(f"clip must be > 0, got {clip!r}")
        require_int("hidden_dim", hidden_dim, 1)
        super().__init__(observation_space, action_space, **kwargs)
        self.update_proportion = float(update_proportion)
        f = self.feature_dim
        self.normalizer = ModalityNormalizer(observation_space, self.modality_keys, clip=float(clip)).to(self.device)
        norm_space = self.normalizer.normalized_space(observation_space, self.modalities)
        with self.seeded():
            self.nets["target"] = build_baseline_encoder(norm_space, self.modalities, f, image_encoder, audio_encoder)
            self.nets["predictor"] = build_baseline_encoder(norm_space, self.modalities, f, image_encoder, audio_encoder)
            self.nets["predictor_head"] = nn.Sequential(nn.ReLU(), mlp([f, int(hidden_dim), f]))
        self.nets["target"].requires_grad_(False)
        self.setup_optimizer(list(self.nets["predictor"].parameters()) + list(self.nets["predictor_head"].parameters()))
        self.nets.eval()
        self._pending = 0  # stored rows not yet in the normalizer's statistics

    def _errors(self, normalized: Mapping[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            target = fused_features(self.nets["target"], normalized)
        pred = self.nets["predictor_head"](fused_features(self.nets["predictor"], normalized))
        return (pred - target).pow(2).mean(dim=1)

    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        return {"prediction_error": self._errors(self.normalizer.normalize(next_obs))}

    def _on_observe(self, num_new: int) -> None:
        # Like RND and cleanrl (once per rollout, before training), the statistics take in the
        # rows stored since their last update when a training round is due, after every
        # ``train_freq`` new rows, or for the very first batch (replacing the prior).
        self._pending += num_new
        due = (self.num_observed >= self.learning_starts and self._since_train >= self.train_freq
               and self.gradient_steps > 0)
        if not (due or self._pending >= self.train_freq or float(self.normalizer.count) == 0.0):
            return
        n = min(self._pending, len(self.buffer))
        idx = (self.buffer.pos - 1 - np.arange(n)) % self.buffer.capacity  # newest rows (a ring)
        rows = self.buffer.get(idx)["next_obs"]
        self.normalizer.update({k: torch.as_tensor(v, device=self.device) for k, v in rows.items()})
        self._pending = 0

    def _scoring_state(self) -> Any:
        return self._pending, float(self.normalizer.count) == 0.0

    def _observe_changes_scores(self, state, observed, since, b, rounds):
        # _on_observe's rule: the statistics the scores normalize with take in the pending rows
        pending, empty = state[0] + b, state[1]
        due = observed >= self.learning_starts and since >= self.train_freq and self.gradient_steps > 0
        if due or pending >= self.train_freq or empty:
            return True, (0, False)
        return False, (pending, empty)

    def _keep(self, n: int) -> torch.Tensor | None:
        """Rows of an ``n``-row minibatch the predictor trains on (``None``: all of them)."""
        keep = max(1, round(self.update_proportion * n))
        if keep >= n:
            return None
        return torch.randperm(n, generator=self.generator)[:keep].to(self.device)

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        next_obs = batch["next_obs"]
        idx = self._keep(next(iter(next_obs.values())).shape[0])
        if idx is not None:
            next_obs = {k: v.index_select(0, idx) for k, v in next_obs.items()}
        loss = self._errors(self.normalizer.normalize(next_obs)).mean()
        return loss, {"loss": loss.item()}

    def _loss_and_score(self, batch, positions, context):
        # One pass over the minibatch: the fixed target's features serve the reward and the loss;
        # the predictor runs with gradients on the trained subset and without on the other rows,
        # so every row's reward (its error before this gradient step) costs no extra pass.
        normalized = self.normalizer.normalize(batch["next_obs"])
        n = next(iter(normalized.values())).shape[0]
        idx = self._keep(n)
        with torch.no_grad():
            target = fused_features(self.nets["target"], normalized)
        predict = lambda obs: self.nets["predictor_head"](fused_features(self.nets["predictor"], obs))  # noqa: E731
        if idx is None:
            errors = (predict(normalized) - target).pow(2).mean(dim=1)
            loss = errors.mean()
            return loss, {"loss": loss.item()}, {"prediction_error": errors.detach()}
        rest = torch.ones(n, dtype=torch.bool, device=self.device)
        rest[idx] = False
        rest_idx = rest.nonzero().squeeze(1)
        trained = (predict({k: v.index_select(0, idx) for k, v in normalized.items()})
                   - target.index_select(0, idx)).pow(2).mean(dim=1)
        errors = torch.empty(n, device=self.device)
        errors[idx] = trained.detach()
        if len(rest_idx):
            with torch.no_grad():
                errors[rest_idx] = (predict({k: v.index_select(0, rest_idx) for k, v in normalized.items()})
                                    - target.index_select(0, rest_idx)).pow(2).mean(dim=1)
        loss = trained.mean()
        return loss, {"loss": loss.item()}, {"prediction_error": errors}

    def _extra_state(self) -> dict:
        return {"normalizer": {k: v.detach().cpu().clone() for k, v in self.normalizer.state_dict().items()},
                "pending": self._pending}

    def _load_extra_state(self, state: Mapping) -> None:
        if "normalizer" in state:
            self.normalizer.load_state_dict(state["normalizer"])
        self._pending = min(int(state.get("pending", 0)), len(self.buffer))
