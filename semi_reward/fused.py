"""The fused path of ``score_and_observe``: a round's training pass also scores its transitions.

With ``train_on="new"``, when the round that a batch triggers trains on exactly that batch (e.g. a
1,024-transition rollout with the defaults), a reward that mixes in :class:`FusedRound` and
implements :meth:`FusedRound._loss_and_score` takes every transition's reward from the training
forward pass of the minibatch that holds it, computed before that minibatch's gradient step: no
separate scoring pass. Each reward is then that of a model not yet trained on the transition, as
with ``score`` first, but the model has taken the gradient steps of the earlier minibatches of the
same rollout (rllte-core scores the whole rollout before its epoch). Otherwise
``score_and_observe`` is exactly ``score`` then ``observe``. ICM, RND and Disagreement use it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from semi_reward.validation import batch_size_of

__all__ = ["FusedRound"]


class FusedRound:
    """Mixed in before :class:`semi_reward.base.IntrinsicReward` by the rewards whose training pass
    can score: ``class RND(FusedRound, IntrinsicReward)``."""

    def _score_and_observe_validated(self, o, a, n, exact: bool = False, episodes=None):
        b = batch_size_of(n if n is not None else o)
        if self._fuses(b, exact):  # a fused reward is not episodic: ``episodes`` is None here
            return self._fused_score_and_observe(o, a, n, b)
        return super()._score_and_observe_validated(o, a, n, exact, episodes)

    def _fuses(self, b: int, exact: bool = False) -> bool:
        """Whether the round that ``b`` new rows trigger trains on exactly those rows, in one epoch
        (``exact``: in one minibatch, and the fused scores are :meth:`score`'s)."""
        if self.train_on != "new":
            return False
        if self._untrained or self._since_train or b > self.buffer.capacity or self.gradient_steps == 0:
            return False
        if self.num_observed + b < self.learning_starts or b % self.train_freq:
            return False
        steps = self.gradient_steps * (b // self.train_freq)
        if exact and not (steps == 1 and self._fused_scores_exact()):
            return False
        return steps * self.batch_size >= b

    def _fused_scores_exact(self) -> bool:
        """Whether a fused round of one minibatch gives :meth:`score`'s rewards and :meth:`observe`'s
        training (the reward says so; default ``False``)."""
        return False

    def _fused_score_and_observe(self, o, a, n, b: int):
        self._store(o, a, n, b)
        rounds = self._since_train // self.train_freq
        self._since_train -= rounds * self.train_freq
        rows = self._round_rows()  # exactly this batch's rows (_fuses: nothing else was untrained)
        context = self._fused_context(*self._to_device(o, a, n))
        collected: dict[str, np.ndarray] = {}
        seen = np.zeros(b, dtype=bool)

        def take(positions: np.ndarray, comps: Mapping[str, torch.Tensor]) -> None:
            new = ~seen[positions]
            if not new.any():
                return
            scores = self._to_numpy_scores({k: v.detach() for k, v in comps.items()})
            for k, v in scores.items():
                collected.setdefault(k, np.zeros(b, np.float32))[positions[new]] = v[new]
            seen[positions[new]] = True

        position = {int(r): i for i, r in enumerate(rows)}

        def loss_and_take(batch: Mapping[str, Any], idx: np.ndarray) -> tuple[torch.Tensor, dict[str, float]]:
            pos = np.fromiter((position[int(r)] for r in idx), dtype=np.int64, count=len(idx))
            loss, metrics, comps = self._loss_and_score(batch, pos, context)
            take(pos, comps)
            return loss, metrics

        metrics = self._train(self.gradient_steps * rounds, rows, context=context, loss_fn=loss_and_take)
        if not seen.all():  # cannot happen with _fuses' epoch condition; kept as a guard
            raise RuntimeError("score_and_observe left transitions unscored; please report this")
        return collected, metrics

    def _loss_and_score(self, batch: Mapping[str, Any], positions: np.ndarray, context: Any
                        ) -> tuple[torch.Tensor, dict[str, float], dict[str, torch.Tensor]]:
        """``_loss`` plus the minibatch's reward components from the same forward pass.

        ``positions`` are the minibatch rows' places in the :meth:`score_and_observe` batch and
        ``context`` is what :meth:`_fused_context` returned for that batch.
        """
        raise NotImplementedError

    def _fused_context(self, obs, actions, next_obs) -> Any:
        """Optional: per-batch values (e.g. frozen features) for :meth:`_loss_and_score`."""
        return None
