"""Pseudo-counts by hashing: #Exploration (Tang, Houthooft, Foote, Stooke, Chen, Duan, Schulman,
De Turck & Abbeel, NeurIPS 2017).

States are counted in buckets of a locality-sensitive hash, SimHash ``phi(O) = sgn(A g(O))`` with
a fixed Gaussian ``A`` of ``bits`` rows, and the reward is the count bonus

    r_t = 1 / sqrt(n(phi(O_{t+1}))),

``n`` counting this visit too (a first visit scores 1). ``g`` (``features=``):

* ``"random"`` (default): a fixed random encoder per modality, fused by their mean (as RE3's),
  the "random features" the issue of counting in a continuous space is usually met with;
* ``"pixels"``: the raw observation, pooled and whitened by its bounds
  (:class:`semi_reward.nets.simhash.ObservationVector`), the paper's basic SimHash on
  preprocessed frames;
* ``"learned"``: an encoder trained by inverse dynamics (the paper learns its codes with an
  autoencoder; we keep one training signal for all embedding rewards). Buckets then drift as the
  encoder trains, and old counts belong to old codes.

Counts are life-long by default: every observed transition's ``O_{t+1}`` adds one to its bucket
when the reward observes it, so scores change with every batch. ``episodic=True`` counts within
each episode instead (:mod:`semi_reward.episodes`: the first observation counted once, each
scored ``O_{t+1}`` then added), the episodic form used by RIDE and NGU's ablations.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"v": spaces.Box(-1, 1, (4,), np.float32)})
    >>> pc = PseudoCounts(space, spaces.Discrete(2), feature_dim=8, seed=0)
    >>> o = {"v": np.zeros((1, 4), np.float32)}
    >>> [float(pc.score_and_observe(o, np.zeros(1, int), o)[0]["total"][0]) for _ in range(4)]
    [1.0, 0.7071067690849304, 0.5773502588272095, 0.5]
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from semi_reward.episodes import Episodes
from semi_reward.nets.simhash import ObservationVector, SimHash, count_visit
from semi_reward.rewards.embedding import EmbeddingReward
from semi_reward.validation import require_int

__all__ = ["PseudoCounts", "FEATURES"]

FEATURES: tuple[str, ...] = ("random", "pixels", "learned")


class PseudoCounts(EmbeddingReward):
    """Count bonus ``1/sqrt(n)`` over SimHash buckets of random, raw or learned features (Tang et al. 2017).

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: any supported action space (used only by ``features="learned"``).
        bits: SimHash code length (the granularity: more bits, finer buckets).
        features: ``"random"``, ``"pixels"`` or ``"learned"`` (module docstring).
        episodic: count within episodes instead of over the whole run.
        **kwargs: :class:`semi_reward.rewards.embedding.EmbeddingReward` arguments (``keys``,
            encoders) and :class:`semi_reward.base.IntrinsicReward` ones.

    Components: ``count_bonus``.
    """

    name = "pseudo-counts"
    component_names = ("count_bonus",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "next_obs")

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, bits: int = 32,
                 features: str = "random", episodic: bool = False, **kwargs: Any):
        require_int("bits", bits, 1)
        if features not in FEATURES:
            raise ValueError(f"features must be one of {FEATURES}, got {features!r}")
        kwargs.pop("learned", None)
        learned = features == "learned"
        if not learned:  # the codes never change: nothing trains, and the buffer keeps no frames
            kwargs["gradient_steps"] = 0
        super().__init__(observation_space, action_space, learned=learned, **kwargs)
        self.features, self.episodic = str(features), bool(episodic)
        if self.features == "pixels":
            self.nets["count_input"] = ObservationVector(observation_space, self.modalities)
            width = self.nets["count_input"].dim
        else:
            width = self.feature_dim
        self.nets["hash"] = SimHash(width, int(bits), self.generator)
        self.setup_optimizer(None if learned else [])
        self.nets.eval()
        self.counts: dict[int, int] = {}  # life-long counts per bucket

    def codes(self, obs: Mapping[str, torch.Tensor]) -> list[int]:
        """The SimHash buckets of a batch of observations."""
        g = self.nets["count_input"](obs) if self.features == "pixels" else self.embed(obs)
        return self.nets["hash"](g).tolist()

    def _score(self, obs, actions, next_obs, episodes: Episodes | None = None) -> dict[str, torch.Tensor]:
        nxt = self.codes(next_obs)
        if self.episodic:
            first = self._fresh_features(obs, episodes, len(nxt), self.codes)
            n = self.memory.run(episodes, len(nxt), begin=lambda i: {first[i]: 1},
                                step=lambda seen, i: count_visit(seen, nxt[i]))
        else:
            n = [self.counts.get(c, 0) + 1 for c in nxt]
        return {"count_bonus": self._as_tensor(n, self.device).rsqrt()}

    def _store(self, o, a, n, b: int) -> None:
        if self.features == "learned":
            super()._store(o, a, n, b)
        else:  # the counts are all this reward keeps
            self.num_observed += b
        if not self.episodic:
            with torch.no_grad():
                for code in self.codes({k: torch.as_tensor(v, device=self.device) for k, v in n.items()}):
                    count_visit(self.counts, code)

    def _observe_changes_scores(self, state, observed, since, b, rounds):
        return not self.episodic, state  # every observed O_{t+1} is counted

    def update(self, gradient_steps: int | None = None) -> dict[str, float]:
        """Train the learned encoder (``features="learned"``); the other features have nothing to train."""
        if self.features != "learned":
            return {f"{self.name}/updates": 0.0}
        return super().update(gradient_steps)

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        loss, _, _, metrics = self._inverse_loss(batch)
        return loss, {"loss": loss.item(), **metrics}

    def _extra_state(self) -> dict:
        codes = np.fromiter(self.counts.keys(), np.int64, len(self.counts))
        visits = np.fromiter(self.counts.values(), np.int64, len(self.counts))
        return {**super()._extra_state(), "codes": codes, "visits": visits}

    def _load_extra_state(self, state: Mapping) -> None:
        super()._load_extra_state(state)
        self.counts = dict(zip(np.asarray(state.get("codes", [])).tolist(), np.asarray(state.get("visits", [])).tolist(),
                               strict=True))

    @property
    def metrics(self) -> dict[str, float]:
        m = super().metrics
        m[f"{self.name}/buckets"] = float(len(self.counts))
        return m
