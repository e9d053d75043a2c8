"""RE3: Random Encoders for Efficient Exploration (Seo, Chen, Shin, Lee, Abbeel & Lee, ICML 2021).

A randomly initialised encoder, never trained, maps observations to ``y = f(O)``. The reward is a
particle estimate of state entropy, the distance to the k-th nearest neighbour in that space:

    r_t = log(|| y_{t+1} - y_{t+1}^{(k)} || + 1),       k = 3 (the paper's).

Neighbours are searched (``neighbours=``)

* ``"buffer"`` (default): among the embeddings of the last ``buffer_size`` observed transitions'
  ``O_{t+1}`` (a FIFO of features, not of frames). Our wrappers score one env step (a few rows)
  at a time, so a batch alone would give a degenerate estimate; the buffer plays the part of the
  paper's replay buffer (their SAC and DrQ runs) or rollout (their on-policy runs);
* ``"batch"``: among the other rows of the scored batch, the paper's form for on-policy updates
  (rllte-core's), meaningful for rollouts scored at once.

Nothing trains: the encoder stays as initialised, and the scores change only as the bank of
neighbours fills and turns over.
Multisensory: one random encoder per modality, fused by their mean
(:class:`semi_reward.rewards.embedding.EmbeddingReward`).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"v": spaces.Box(-1, 1, (4,), np.float32)})
    >>> re3 = RE3(space, spaces.Discrete(2), feature_dim=8, k=1, seed=0)
    >>> seen = {"v": np.zeros((4, 4), np.float32)}
    >>> _ = re3.observe(seen, np.zeros(4, int), seen)
    >>> new = {"v": np.stack([np.zeros(4), np.ones(4)]).astype(np.float32)}
    >>> r = re3.score(new, np.zeros(2, int), new)["total"]
    >>> round(float(r[0]), 6), bool(r[1] > 0.01)  # seen before: distance 0; a new observation: farther
    (0.0, True)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces

from semi_reward.rewards.embedding import EmbeddingReward
from semi_reward.validation import require_int

__all__ = ["RE3", "knn_distance", "NEIGHBOURS"]

NEIGHBOURS: tuple[str, ...] = ("buffer", "batch")


def knn_distance(queries: torch.Tensor, points: torch.Tensor, k: int, exclude_self: bool = False) -> torch.Tensor:
    """``(Q,)`` Euclidean distance of each query to its k-th nearest point (0 where there are no points).

    ``exclude_self``: ``points`` are the queries themselves; a row is not its own neighbour.
    With fewer than ``k`` candidates the farthest one is used.

    Example:
        >>> pts = torch.tensor([[0.0], [1.0], [3.0]])
        >>> knn_distance(torch.tensor([[0.0]]), pts, 2).tolist()
        [1.0]
        >>> knn_distance(pts, pts, 1, exclude_self=True).tolist()
        [1.0, 1.0, 2.0]
    """
    available = points.shape[0] - (1 if exclude_self else 0)
    if available <= 0:
        return torch.zeros(queries.shape[0], device=queries.device)
    d = torch.cdist(queries.float(), points.float())
    if exclude_self:
        d = d + torch.diag(torch.full((queries.shape[0],), float("inf"), device=d.device))
    kth = min(int(k), available)
    return d.topk(kth, dim=1, largest=False).values[:, -1]


class RE3(EmbeddingReward):
    """k-nearest-neighbour state entropy in a fixed random encoder's space (Seo et al. 2021).

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: any supported action space (RE3 ignores actions).
        k: which neighbour (the paper's 3).
        neighbours: ``"buffer"`` or ``"batch"`` (see the module docstring).
        **kwargs: :class:`semi_reward.rewards.embedding.EmbeddingReward` arguments (``keys``,
            encoders) and :class:`semi_reward.base.IntrinsicReward` ones (``buffer_size``: how
            many embeddings the neighbours are searched among).

    Components: ``knn_entropy``, ``log(distance + 1)``.
    """

    name = "re3"
    component_names = ("knn_entropy",)
    buffer_fields = ("next_obs",)
    score_fields = ("next_obs",)

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, k: int = 3,
                 neighbours: str = "buffer", **kwargs: Any):
        require_int("k", k, 1)
        if neighbours not in NEIGHBOURS:
            raise ValueError(f"neighbours must be one of {NEIGHBOURS} (the last buffer_size observations, or the "
                             f"scored batch itself), got {neighbours!r}")
        if kwargs.get("gradient_steps", 0):
            raise ValueError("RE3's encoder is fixed at its random initialisation, so there is nothing to train: "
                             f"gradient_steps={kwargs['gradient_steps']!r}. Fix: leave gradient_steps out.")
        kwargs.pop("learned", None)
        kwargs["gradient_steps"] = 0
        super().__init__(observation_space, action_space, learned=False, **kwargs)
        self.k, self.neighbours = int(k), str(neighbours)
        self.setup_optimizer([])
        self.nets.eval()
        self._bank = torch.zeros(0, self.feature_dim, device=self.device)  # FIFO of seen embeddings, oldest first

    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        y = self.embed(next_obs)
        if self.neighbours == "batch":
            dist = knn_distance(y, y, self.k, exclude_self=True)
        else:
            dist = knn_distance(y, self._bank, self.k)
        return {"knn_entropy": torch.log1p(dist)}

    def _store(self, o, a, n, b: int) -> None:
        # the embeddings are what RE3 keeps: a frame buffer would hold images for nothing
        self.num_observed += b
        if self.neighbours == "buffer":
            with torch.no_grad():
                y = self.embed({k: torch.as_tensor(v, device=self.device) for k, v in n.items()})
            self._bank = torch.cat([self._bank, y])[-self.buffer_size:]

    def _observe_changes_scores(self, state, observed, since, b, rounds):
        return self.neighbours == "buffer", state  # every stored row joins the neighbours

    def update(self, gradient_steps: int | None = None) -> dict[str, float]:
        """Nothing to train (the encoder stays random); returns the counters."""
        return {f"{self.name}/updates": 0.0}

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:  # pragma: no cover
        raise NotImplementedError("RE3 does not train")

    def _extra_state(self) -> dict:
        return {"bank": self._bank.detach().cpu().clone()}

    def _load_extra_state(self, state: Mapping) -> None:
        bank = state.get("bank")
        self._bank = torch.zeros(0, self.feature_dim) if bank is None else torch.as_tensor(bank)
        self._bank = self._bank.to(self.device)

    @property
    def metrics(self) -> dict[str, float]:
        m = super().metrics
        m[f"{self.name}/neighbour_bank"] = float(self._bank.shape[0])
        return m
