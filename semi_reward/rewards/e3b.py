"""E3B: Exploration via Elliptical Episodic Bonuses (Henaff, Raileanu, Jiang & Rocktaschel, NeurIPS 2022).

An embedding ``phi`` is learned by inverse dynamics. Within an episode the reward keeps the
inverse of ``C_t = lambda I + sum_{i <= t} phi_i phi_i^T`` over the embeddings seen so far, and
rewards the next observation by how far it lies outside their ellipse:

    b_t = phi(O_{t+1})^T C_t^{-1} phi(O_{t+1}),
    C_{t+1}^{-1} = C_t^{-1} - (u u^T) / (1 + b_t),   u = C_t^{-1} phi(O_{t+1})   (Sherman-Morrison),

so each step costs one ``F x F`` rank-one update. ``C^{-1}`` restarts at ``I / lambda`` with each
episode (:mod:`semi_reward.episodes`).

Choices where the paper is silent or ours differ:

* ``ridge=0.1`` (the paper's lambda) and the inverse-dynamics loss as in ICM
  (:meth:`semi_reward.validation.ActionCodec.imitation_loss`); no forward model, as in E3B;
* the episode's first observation ``O_0`` enters ``C`` before the first step is scored: our
  transitions reward ``O_{t+1}``, so ``O_0`` is seen but never scored;
* the embeddings in ``C`` come from the encoder as it was when each was seen (as in the paper's
  online agent); multisensory: one encoder per modality, fused by their mean
  (:class:`semi_reward.rewards.embedding.EmbeddingReward`).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> from semi_reward.episodes import Episodes
    >>> space = spaces.Dict({"v": spaces.Box(-1, 1, (4,), np.float32)})
    >>> e3b = E3B(space, spaces.Discrete(2), feature_dim=8, seed=0)
    >>> o = {"v": np.zeros((1, 4), np.float32)}
    >>> n = {"v": np.ones((1, 4), np.float32)}
    >>> first = e3b.score(o, np.zeros(1, int), n, episodes=Episodes.of_envs([True]))["total"]
    >>> again = e3b.score(n, np.zeros(1, int), n, episodes=Episodes.of_envs([False]))["total"]
    >>> bool(again[0] < first[0])  # the same observation again lies inside the ellipse
    True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces

from semi_reward.episodes import Episodes
from semi_reward.rewards.embedding import EmbeddingReward

__all__ = ["E3B", "elliptical_update"]


def elliptical_update(inverse: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """The bonus ``phi^T C^{-1} phi`` of one embedding, and ``C^{-1}`` updated with it, in place.

    Example:
        >>> inv = torch.eye(2) / 0.5  # C = 0.5 I
        >>> bonus = elliptical_update(inv, torch.tensor([1.0, 0.0]))  # C = diag(1.5, 0.5)
        >>> round(float(bonus), 3), [round(v, 3) for v in inv.diagonal().tolist()]
        (2.0, [0.667, 2.0])
    """
    u = inverse @ phi
    bonus = phi @ u
    inverse -= torch.outer(u, u) / (1.0 + bonus)
    return bonus


class E3B(EmbeddingReward):
    """Elliptical episodic bonus over an inverse-dynamics embedding (Henaff et al. 2022).

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        ridge: lambda, ``C_0 = lambda I``.
        **kwargs: :class:`semi_reward.rewards.embedding.EmbeddingReward` arguments (``keys``,
            ``hidden_dim``, encoders) and :class:`semi_reward.base.IntrinsicReward` ones.

    Components: ``elliptical``, the bonus ``b_t``.
    """

    name = "e3b"
    component_names = ("elliptical",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "next_obs")
    episodic = True

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, ridge: float = 0.1, **kwargs: Any):
        if not float(ridge) > 0:
            raise ValueError(f"ridge is lambda of C_0 = lambda I and must be > 0, got {ridge!r}")
        kwargs.pop("learned", None)  # E3B's embedding is always learned
        super().__init__(observation_space, action_space, learned=True, **kwargs)
        self.ridge = float(ridge)
        self.setup_optimizer()
        self.nets.eval()

    def _fresh_inverse(self, phi_first: torch.Tensor) -> torch.Tensor:
        inverse = torch.eye(self.feature_dim, device=self.device) / self.ridge
        elliptical_update(inverse, phi_first.float())
        return inverse

    def _score(self, obs, actions, next_obs, episodes: Episodes | None = None) -> dict[str, torch.Tensor]:
        phi_next = self.embed(next_obs).float()
        first = self._fresh_features(obs, episodes, phi_next.shape[0])
        bonus = self.memory.run(episodes, phi_next.shape[0], begin=lambda i: self._fresh_inverse(first[i]),
                                step=lambda inverse, i: elliptical_update(inverse, phi_next[i]))
        return {"elliptical": torch.stack(bonus)}

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        loss, _, _, metrics = self._inverse_loss(batch)
        return loss, {"loss": loss.item(), **metrics}
