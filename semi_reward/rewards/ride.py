"""RIDE: Rewarding Impact-Driven Exploration (Raileanu & Rocktaschel, ICLR 2020).

An embedding ``phi`` is trained with ICM's forward and inverse losses. The reward is how much a
step changes the embedding, divided by the square root of how often the episode has been in the
state it leads to:

    r_t = || phi(O_{t+1}) - phi(O_t) ||_2 / sqrt(N_ep(O_{t+1})),

``N_ep`` counting this visit too, so a first visit keeps the whole impact and a state revisited
``n`` times in the episode gets ``1/sqrt(n)`` of it.

Choices where the paper is silent or ours differ:

* counts in a continuous space: the paper counts exact MiniGrid states. Ours are SimHash buckets
  (Tang et al. 2017) of the raw observation, pooled and whitened by its bounds
  (:class:`semi_reward.nets.simhash.ObservationVector`, ``count_bits`` bits), fixed for the whole
  run, so a bucket means the same thing at every step; the episode's first observation is counted
  once before the first step;
* the loss is ``L_forward + L_inverse`` with equal weights (the paper's Eq. 5), forward error
  ``1/2 ||f(phi_t, a_t) - phi_{t+1}||^2`` as ICM's;
* multisensory: one encoder per modality, fused by their mean
  (:class:`semi_reward.rewards.embedding.EmbeddingReward`).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> from semi_reward.episodes import Episodes
    >>> space = spaces.Dict({"v": spaces.Box(-1, 1, (4,), np.float32)})
    >>> ride = RIDE(space, spaces.Discrete(2), feature_dim=8, seed=0)
    >>> a, b = ({"v": np.full((1, 4), x, np.float32)} for x in (-0.5, 0.5))
    >>> go = lambda o, n, start: float(ride.score(o, np.zeros(1, int), n, episodes=Episodes.of_envs([start]))["total"][0])
    >>> first, back, again = go(a, b, True), go(b, a, False), go(a, b, False)
    >>> round(again / first, 3)  # the second visit to b in this episode: 1/sqrt(2) of the impact
    0.707
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces

from semi_reward.episodes import Episodes
from semi_reward.nets.layers import mlp
from semi_reward.nets.simhash import ObservationVector, SimHash, count_visit
from semi_reward.rewards.embedding import EmbeddingReward
from semi_reward.validation import require_int

__all__ = ["RIDE"]


class RIDE(EmbeddingReward):
    """Impact-driven exploration with an episodic count (Raileanu & Rocktaschel 2020).

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        count_bits: SimHash code length of the episodic count's buckets.
        **kwargs: :class:`semi_reward.rewards.embedding.EmbeddingReward` arguments (``keys``,
            ``hidden_dim``, encoders) and :class:`semi_reward.base.IntrinsicReward` ones.

    Components: ``impact``, the count-discounted change of the embedding.
    """

    name = "ride"
    component_names = ("impact",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "next_obs")
    episodic = True

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, count_bits: int = 32, **kwargs: Any):
        require_int("count_bits", count_bits, 1)
        kwargs.pop("learned", None)
        super().__init__(observation_space, action_space, learned=True, **kwargs)
        hidden = int(kwargs.get("hidden_dim", 256))
        with self.seeded():
            self.nets["forward_model"] = mlp([self.feature_dim + self.action_codec.dim, hidden, self.feature_dim])
        self.nets["count_input"] = ObservationVector(observation_space, self.modalities)
        self.nets["count_hash"] = SimHash(self.nets["count_input"].dim, int(count_bits), self.generator)
        self.setup_optimizer([p for k in ("encoder", "inverse_model", "forward_model") for p in self.nets[k].parameters()])
        self.nets.eval()

    def codes(self, obs: Mapping[str, torch.Tensor]) -> list[int]:
        """The count buckets of a batch of observations."""
        return self.nets["count_hash"](self.nets["count_input"](obs)).tolist()

    def _score(self, obs, actions, next_obs, episodes: Episodes | None = None) -> dict[str, torch.Tensor]:
        phi, phi_next = self.embed(obs), self.embed(next_obs)
        rows = phi.shape[0]
        first = self._fresh_features(obs, episodes, rows, self.codes)
        nxt = self.codes(next_obs)
        counts = self.memory.run(episodes, rows, begin=lambda i: {first[i]: 1},
                                 step=lambda seen, i: count_visit(seen, nxt[i]))
        impact = (phi_next - phi).float().norm(dim=1)
        return {"impact": impact / torch.as_tensor(counts, dtype=torch.float32, device=impact.device).sqrt()}

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        inverse, phi, phi_next, metrics = self._inverse_loss(batch)
        pred = self.nets["forward_model"](torch.cat([phi, self.action_codec.encode(batch["actions"])], dim=1))
        forward = 0.5 * (pred - phi_next).pow(2).sum(dim=1).mean()
        loss = forward + inverse
        return loss, {"loss": loss.item(), "forward_loss": forward.item(), **metrics}
