"""Noisy Agents (Gan, Chen, Isola, Torralba & Tenenbaum 2020): curiosity about the next sound event.

Sounds heard early are clustered into auditory event classes. A forward model then predicts,
from what is seen and done, the class of the sound that follows, and the reward is its
cross-entropy on the class that came:

    r_t = -log p(c(O_t+1) | v_t, a_t),

high where the agent cannot tell which sound its action will make. Class 0 is silence; classes
1..K are the K-means clusters of the audio features of the first ``cluster_steps`` sounded steps
that the reward observed. Until they are clustered, the reward is 0 and nothing trains.

Choices where the paper is silent:

* audio features: those of See, Hear, Explore (:func:`semi_reward.rewards.see_hear_explore.audio_features`:
  log FFT magnitudes condensed to ``audio_bins`` bands by their maximum);
* a step is sounded when the standard deviation of its audio, scaled to [-1, 1] by the space's
  bounds, is above ``silence``; the silent steps are class 0 (the paper counts only sound classes);
* K-means: k-means++ seeding from the reward's generator, then 25 Lloyd iterations, once, and again
  every ``recluster_every`` observed transitions (0: never) on the sounded steps of the replay buffer;
* visual features: a fixed random encoder per image or depth key, fused by their mean (as
  See, Hear, Explore's); the forward model: an MLP of two hidden layers of ``hidden_dim``.

Needs an audio key and at least one image or depth key.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (128,), np.float32)})
    >>> na = NoisyAgents(space, spaces.Discrete(2), feature_dim=16, clusters=2, cluster_steps=8, seed=0)
    >>> obs = {"image": np.zeros((8, 16, 16, 3), np.uint8),
    ...        "audio": np.sin(np.arange(8 * 128).reshape(8, 128) / 3.0).astype(np.float32)}
    >>> float(na.score(obs, np.zeros(8, np.int64), obs)["total"].max())  # nothing clustered yet
    0.0
    >>> _ = na.observe(obs, np.zeros(8, np.int64), obs)
    >>> na.clustered
    True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from semi_reward.base import IntrinsicReward
from semi_reward.nets.baseline_encoders import build_baseline_encoder, fused_features
from semi_reward.nets.layers import mlp
from semi_reward.rewards.see_hear_explore import audio_features, audio_visual_keys
from semi_reward.validation import require_int

__all__ = ["NoisyAgents", "kmeans"]


def kmeans(x: torch.Tensor, k: int, generator: torch.Generator, iterations: int = 25) -> torch.Tensor:
    """``(k, D)`` centroids of the rows of ``x`` (k-means++ seeding, then Lloyd's iterations).

    Example:
        >>> x = torch.tensor([[0.0], [0.1], [10.0], [10.1]])
        >>> sorted(round(c, 2) for c in kmeans(x, 2, torch.Generator().manual_seed(0))[:, 0].tolist())
        [0.05, 10.05]
    """
    centroids = x[torch.randint(len(x), (1,), generator=generator)]
    for _ in range(1, k):
        d2 = torch.cdist(x, centroids).min(dim=1).values.pow(2)
        weights = d2 if float(d2.sum()) > 0 else torch.ones_like(d2)
        centroids = torch.cat([centroids, x[torch.multinomial(weights, 1, generator=generator)]])
    for _ in range(iterations):
        assign = torch.cdist(x, centroids).argmin(dim=1)
        for j in range(k):
            members = x[assign == j]
            if len(members):  # an empty cluster keeps its centroid
                centroids[j] = members.mean(dim=0)
    return centroids


class NoisyAgents(IntrinsicReward):
    """Noisy Agents (Gan et al. 2020): the forward model's surprise at the next sound's event class.

    Args:
        observation_space: ``Dict`` with an audio key and at least one image or depth key.
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        clusters: auditory event classes K (silence is one more class).
        cluster_steps: sounded steps collected before the clustering.
        silence: audio standard deviation (scaled to [-1, 1]) at or below which a step is silent.
        recluster_every: observed transitions between re-clusterings on the buffer (0: never).
        audio_bins: bands of the audio features.
        hidden_dim: hidden width of the forward model (two hidden layers).
        image_encoder: ``"nature"`` or ``"semi"`` (:mod:`semi_reward.nets.baseline_encoders`).
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (modalities, schedule, seed...).

    Components: ``event_surprise``, the cross-entropy of the next step's event class.
    """

    name = "noisy-agents"
    component_names = ("event_surprise",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "actions", "next_obs")
    min_modalities = 2

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, clusters: int = 8,
                 cluster_steps: int = 1000, silence: float = 1e-3, recluster_every: int = 0, audio_bins: int = 64,
                 hidden_dim: int = 256, image_encoder: str = "nature", **kwargs: Any):
        for name, value, low in (("clusters", clusters, 1), ("cluster_steps", cluster_steps, 1),
                                 ("recluster_every", recluster_every, 0), ("audio_bins", audio_bins, 1),
                                 ("hidden_dim", hidden_dim, 1)):
            require_int(name, value, low)
        if not (np.isfinite(silence) and silence >= 0):
            raise ValueError(f"silence must be a finite number >= 0, got {silence!r}")
        super().__init__(observation_space, action_space, **kwargs)
        self.audio_keys, self.visual_keys = audio_visual_keys(self.modalities, "Noisy Agents")
        if int(cluster_steps) < int(clusters):
            raise ValueError(f"cluster_steps ({cluster_steps}) must be at least clusters ({clusters}): K-means "
                             "needs a sounded step per cluster.")
        self.clusters, self.cluster_steps, self.silence = int(clusters), int(cluster_steps), float(silence)
        self.recluster_every, self.audio_bins = int(recluster_every), int(audio_bins)
        self._scale = {k: float(np.max(np.abs([observation_space.spaces[k].low.min(), observation_space.spaces[k].high.max()])))
                       or 1.0 for k in self.audio_keys}
        bins = sum(min(self.audio_bins, int(observation_space.spaces[k].shape[-1]) // 2 + 1) for k in self.audio_keys)
        visual = {k: self.modalities[k] for k in self.visual_keys}
        with self.seeded():
            self.nets["visual"] = build_baseline_encoder(observation_space, visual, self.feature_dim, image_encoder)
            self.nets["forward_model"] = mlp([self.feature_dim + self.action_codec.dim, int(hidden_dim), int(hidden_dim),
                                              self.clusters + 1])
        self.nets["visual"].requires_grad_(False)
        # the event classes live with the networks, so that save and load carry them
        self.nets["events"] = nn.Module()
        self.nets["events"].register_buffer("centroids", torch.zeros(self.clusters, bins))
        self.nets["events"].register_buffer("fitted", torch.zeros((), dtype=torch.bool))
        self.setup_optimizer(self.nets["forward_model"].parameters())
        self.nets.eval()
        self._pool: list[torch.Tensor] = []  # sounded steps' audio features before the clustering
        self._since_cluster = 0

    @property
    def clustered(self) -> bool:
        """Whether the event classes exist (the reward is 0 before)."""
        return bool(self.nets["events"].fitted)

    def _sound(self, obs: Mapping[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        """Audio features ``(B, bins)`` and whether each step is sounded ``(B,)``."""
        audio = {k: torch.as_tensor(obs[k], device=self.device).float() / self._scale[k] for k in self.audio_keys}
        feats = torch.cat([audio_features(a, self.audio_bins) for a in audio.values()], dim=-1)
        loud = torch.stack([a.reshape(a.shape[0], -1, a.shape[-1]).std(dim=-1).amax(dim=-1) for a in audio.values()])
        return feats, loud.amax(dim=0) > self.silence

    def event_class(self, obs: Mapping[str, Any]) -> torch.Tensor:
        """``(B,)`` event classes of the observations' sounds: 0 silent, 1..K the nearest cluster."""
        feats, sounded = self._sound(obs)
        nearest = torch.cdist(feats, self.nets["events"].centroids).argmin(dim=1) + 1
        return torch.where(sounded, nearest, torch.zeros_like(nearest))

    def _logits(self, obs: Mapping[str, torch.Tensor], actions: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            sight = fused_features(self.nets["visual"], {k: obs[k] for k in self.visual_keys})
        return self.nets["forward_model"](torch.cat([sight, self.action_codec.encode(actions)], dim=-1))

    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        if not self.clustered:
            return {"event_surprise": torch.zeros(actions.shape[0], device=self.device)}
        ce = nn.functional.cross_entropy(self._logits(obs, actions), self.event_class(next_obs), reduction="none")
        return {"event_surprise": ce}

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        logits = self._logits(batch["obs"], batch["actions"])
        if not self.clustered:  # nothing to predict yet: a loss of 0 that leaves the weights as they are
            return logits.sum() * 0.0, {"loss": 0.0}
        target = self.event_class(batch["next_obs"])
        loss = nn.functional.cross_entropy(logits, target)
        accuracy = (logits.argmax(dim=1) == target).float().mean()
        return loss, {"loss": loss.item(), "accuracy": accuracy.item()}

    def _fit(self, feats: torch.Tensor) -> None:
        self.nets["events"].centroids.copy_(kmeans(feats, self.clusters, self.generator))
        self.nets["events"].fitted.fill_(True)
        self._pool, self._since_cluster = [], 0

    def _on_observe(self, num_new: int) -> None:
        self._since_cluster += num_new
        if not self.clustered:
            idx = (self.buffer.pos - num_new + np.arange(num_new)) % self.buffer.capacity  # the new rows, in order
            feats, sounded = self._sound(self.buffer.get(idx)["next_obs"])
            self._pool.append(feats[sounded].cpu())
            pool = torch.cat(self._pool)
            if len(pool) >= self.cluster_steps:
                self._fit(pool[: self.cluster_steps].to(self.device))
        elif self.recluster_every and self._since_cluster >= self.recluster_every:
            feats, sounded = self._sound(self.buffer.get(np.arange(len(self.buffer)))["next_obs"])
            if int(sounded.sum()) >= self.clusters:
                self._fit(feats[sounded])

    def _scoring_state(self) -> Any:
        return self.clustered, self._since_cluster

    def _observe_changes_scores(self, state, observed, since, b, rounds):
        # before the clustering, any batch may hold the sounded step that completes the pool
        clustered, count = state[0], state[1] + b
        if not clustered:
            return True, state
        if self.recluster_every and count >= self.recluster_every:
            return True, (True, 0)
        return False, (True, count)

    def _extra_state(self) -> dict:
        return {"pool": torch.cat(self._pool) if self._pool else None, "since_cluster": self._since_cluster}

    def _load_extra_state(self, state: Mapping) -> None:
        pool = state.get("pool")
        self._pool = [] if pool is None else [torch.as_tensor(pool)]
        self._since_cluster = int(state.get("since_cluster", 0))
