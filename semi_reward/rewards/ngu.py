"""NGU: Never Give Up (Badia, Sprechmann, Vitvitskyi et al., ICLR 2020), its intrinsic reward.

An episodic novelty, from the k nearest neighbours of ``f(O_{t+1})`` among the embeddings seen in
the episode (``f`` learned by inverse dynamics, the paper's "controllable state"), times a
life-long novelty, from RND:

    d_i^2 = max(||f_{t+1} - f_i||^2 / d_m^2 - xi, 0)         (k = 10 nearest f_i, xi = 0.008)
    K_i = eps / (d_i^2 + eps)                                   (eps = 0.001)
    r_episodic = 1 / (sqrt(sum_i K_i) + c)   (0 where sqrt(sum_i K_i) + c > s_max)   (c = 0.001, s_max = 8)
    alpha = 1 + (err_{t+1} - mean(err)) / std(err)              (err: RND's prediction error)
    r_t = r_episodic * min(max(alpha, 1), L)                     (L = 5)

``d_m^2`` is a running mean of the k nearest squared distances (all k of them, as in the paper's
Algorithm 1), ``mean(err)`` and ``std(err)`` running statistics of RND's errors on the
observed transitions. The paper's constants are the defaults.

Choices where the paper is silent or ours differ:

* the episode's first observation enters the memory before the first step is scored; the
  memory holds every embedding of the episode (the paper's is a 30,000-slot ring);
* ``d_m^2`` is updated where the memory is, when scoring with episodes, and saved with the
  reward; RND's error statistics are updated when transitions are observed (training), so a
  frozen reward (``train=False``) scores with fixed ones;
* the life-long term is :class:`semi_reward.rewards.rnd.RND` with this reward's schedule and
  modalities (it keeps its own buffer and optimizer);
* multisensory: one encoder per modality, fused by their mean
  (:class:`semi_reward.rewards.embedding.EmbeddingReward`), for both parts.

Components: ``episodic`` (r_episodic) and ``lifelong`` (the modulator ``min(max(alpha, 1), L)``);
``total`` is their product.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> from semi_reward.episodes import Episodes
    >>> space = spaces.Dict({"v": spaces.Box(-1, 1, (4,), np.float32)})
    >>> ngu = NGU(space, spaces.Discrete(2), feature_dim=8, seed=0)
    >>> o = {"v": np.zeros((1, 4), np.float32)}
    >>> r = ngu.score(o, np.zeros(1, int), o, episodes=Episodes.of_envs([True]))
    >>> sorted(r), float(r["lifelong"][0])  # no RND statistics yet: the modulator is 1
    (['episodic', 'lifelong', 'total'], 1.0)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from semi_reward.episodes import Episodes
from semi_reward.normalization import RunningMeanStd
from semi_reward.rewards.embedding import EmbeddingReward
from semi_reward.rewards.rnd import RND
from semi_reward.validation import require_int

__all__ = ["NGU", "episodic_novelty"]

#: IntrinsicReward arguments that NGU's life-long RND shares with it
_SHARED = ("buffer_size", "batch_size", "learning_starts", "train_freq", "gradient_steps", "learning_rate",
           "weight_decay", "max_grad_norm", "device", "train_on", "autocast", "feature_dim", "image_encoder",
           "audio_encoder")


def episodic_novelty(sq_dists: torch.Tensor, mean_sq: float, *, xi: float = 0.008, eps: float = 1e-3,
                     c: float = 1e-3, s_max: float = 8.0) -> float:
    """NGU's episodic reward from the k nearest squared distances and their running mean ``d_m^2``.

    Example:
        >>> round(episodic_novelty(torch.tensor([0.0]), 1.0), 3)  # the same state again: K = 1
        0.999
        >>> round(episodic_novelty(torch.tensor([100.0]), 1.0), 2)  # far from everything seen
        240.25
    """
    d = (sq_dists / max(mean_sq, 1e-12) - xi).clamp(min=0.0)
    s = float((eps / (d + eps)).sum().sqrt()) + c
    return 0.0 if s > s_max else 1.0 / s


class NGU(EmbeddingReward):
    """Never Give Up's intrinsic reward: episodic k-NN novelty times an RND modulator (Badia et al. 2020).

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        k: neighbours of the episodic kernel.
        xi: cluster distance, eps: kernel constant, c: pseudo-count constant, s_max: maximum similarity.
        max_modulator: L, the modulator's upper clip.
        rnd_kwargs: extra arguments of the life-long :class:`~semi_reward.rewards.rnd.RND`.
        **kwargs: :class:`semi_reward.rewards.embedding.EmbeddingReward` arguments (``keys``,
            ``hidden_dim``, encoders) and :class:`semi_reward.base.IntrinsicReward` ones.
    """

    name = "ngu"
    component_names = ("episodic", "lifelong")
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "next_obs")
    episodic = True

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, *, k: int = 10, xi: float = 0.008,
                 eps: float = 1e-3, c: float = 1e-3, s_max: float = 8.0, max_modulator: float = 5.0,
                 rnd_kwargs: Mapping[str, Any] | None = None, **kwargs: Any):
        require_int("k", k, 1)
        for arg, value in (("xi", xi), ("eps", eps), ("c", c), ("s_max", s_max), ("max_modulator", max_modulator)):
            if not (np.isfinite(value) and value >= 0) or (arg in ("eps", "s_max") and value == 0):
                raise ValueError(f"{arg} must be a finite number {'> 0' if arg in ('eps', 's_max') else '>= 0'}, got {value!r}")
        if max_modulator < 1:
            raise ValueError(f"max_modulator (L) clips alpha from above and must be >= 1, got {max_modulator!r}")
        kwargs.pop("learned", None)
        super().__init__(observation_space, action_space, learned=True, **kwargs)
        self.k, self.xi, self.eps, self.c, self.s_max = int(k), float(xi), float(eps), float(c), float(s_max)
        self.max_modulator = float(max_modulator)
        shared = {key: kwargs[key] for key in _SHARED if key in kwargs}
        seed = None if self.seed is None else int(self.seed) + 1
        self.lifelong = RND(observation_space, action_space, modalities=self.modalities, seed=seed,
                            **{**shared, **dict(rnd_kwargs or {})})
        self.errors = RunningMeanStd()  # of RND's errors on observed transitions
        self.mean_sq = RunningMeanStd()  # of the k nearest squared distances (d_m^2)
        self.setup_optimizer()
        self.nets.eval()

    # -- scoring
    def _modulator(self, next_obs) -> torch.Tensor:
        err = self.lifelong._score(None, None, next_obs)["prediction_error"].float()
        if self.errors.count < 2 or self.errors.std == 0:
            return torch.ones_like(err)
        alpha = 1.0 + (err - self.errors.mean) / self.errors.std
        return alpha.clamp(1.0, self.max_modulator)

    def _knn_step(self, memory: list[torch.Tensor], x: torch.Tensor, update: bool) -> float:
        bank = torch.stack(memory)
        sq = (bank - x).pow(2).sum(dim=1)
        nearest = sq.topk(min(self.k, len(memory)), largest=False).values
        if update:
            self.mean_sq.update(nearest.cpu().numpy())
        mean_sq = self.mean_sq.mean if self.mean_sq.count else float(nearest.mean())
        memory.append(x)
        return episodic_novelty(nearest, mean_sq, xi=self.xi, eps=self.eps, c=self.c, s_max=self.s_max)

    def _score(self, obs, actions, next_obs, episodes: Episodes | None = None) -> dict[str, torch.Tensor]:
        f_next = self.embed(next_obs).float()
        first = self._fresh_features(obs, episodes, f_next.shape[0])
        novelty = self.memory.run(episodes, f_next.shape[0], begin=lambda i: [first[i].float()],
                                  step=lambda memory, i: self._knn_step(memory, f_next[i], episodes is not None))
        return {"episodic": self._as_tensor(novelty, self.device), "lifelong": self._modulator(next_obs)}

    def _combine(self, components: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return components["episodic"] * components["lifelong"]

    # -- learning: the embedding here, RND and its error statistics beside it
    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        loss, _, _, metrics = self._inverse_loss(batch)
        return loss, {"loss": loss.item(), **metrics}

    def _observe_validated(self, o, a, n) -> dict[str, float] | None:
        mine = super()._observe_validated(o, a, n)
        theirs = self.lifelong._observe_validated(o, a, n)
        with torch.no_grad():
            err = self.lifelong._score(None, None, self.lifelong._to_device(None, None, n)[2])["prediction_error"]
        self.errors.update(err.float().cpu().numpy())
        if mine is None and theirs is None:
            return None
        out = dict(mine or {})
        out.update({f"{self.name}/rnd_{k.split('/', 1)[1]}": v for k, v in (theirs or {}).items()})
        return out

    def _observe_changes_scores(self, state, observed, since, b, rounds):
        return True, state  # RND's error statistics take in every observed batch

    # -- persistence: the life-long RND and the statistics travel with the rest
    def state_dict(self, include_buffer: bool = False) -> dict:
        state = super().state_dict(include_buffer)
        state["lifelong"] = self.lifelong.state_dict(include_buffer)
        return state

    def load_state_dict(self, state: Mapping) -> None:
        self.lifelong.check_state_dict(state["lifelong"], "the state's life-long RND")
        super().load_state_dict(state)
        self.lifelong.load_state_dict(state["lifelong"])

    def _extra_state(self) -> dict:
        return {**super()._extra_state(), "errors": self.errors.state_dict(), "mean_sq": self.mean_sq.state_dict()}

    def _load_extra_state(self, state: Mapping) -> None:
        super()._load_extra_state(state)
        for stats, key in ((self.errors, "errors"), (self.mean_sq, "mean_sq")):
            if key in state:
                stats.load_state_dict(state[key])
            else:
                stats.__init__()

    @property
    def metrics(self) -> dict[str, float]:
        m = super().metrics
        m.update({f"{self.name}/rnd_{k.split('/', 1)[1]}": v for k, v in self.lifelong.metrics.items()})
        return m
