"""Curiosity: the Intrinsic Curiosity Module (Pathak et al. 2017), on multisensory observations.

An encoder phi maps an observation to features; an inverse model predicts a_t from
(phi(O_t), phi(O_{t+1})) and a forward model predicts phi(O_{t+1}) from (phi(O_t), a_t). The reward
is the forward model's error in feature space,

    r_t = 1/2 * || f(phi(O_t), a_t) - phi(O_{t+1}) ||^2,

and the networks minimise ``(1 - beta) * L_inverse + beta * L_forward`` with ``beta = 0.2``.

Multisensory: phi is one encoder per modality (:func:`semi_reward.nets.baseline_encoders.build_baseline_encoder`)
whose features are fused by their mean (the SEMI paper's Eq. 3 with every modality present), so
the forward model predicts the fused features of sight and sound together.

Defaults and choices (the paper's where it gives them):

* ``beta=0.2`` (Pathak et al.), Adam ``learning_rate=1e-3`` (theirs); forward loss
  ``1/2 ||.||^2`` summed over features and averaged over the batch; inverse loss: cross-entropy
  for ``Discrete`` (and per component for ``MultiDiscrete``), binary cross-entropy for
  ``MultiBinary``, squared error of ``tanh`` outputs against actions scaled to [-1, 1] for ``Box``
  (:meth:`semi_reward.validation.ActionCodec.imitation_loss`).
* Both losses train the encoder, as in Pathak et al.'s code (the inverse loss keeps the features
  from collapsing); the reward scale itself (their ``eta``) is left to the wrappers' normalization.
* Forward model ``[phi, a] -> 256 -> F``, inverse model ``[phi_t, phi_t+1] -> 256 -> |A|``
  (ReLU; Pathak et al. use one hidden layer of 256 for both).
* Image trunk: the nature CNN (``image_encoder="nature"``, used by the large-scale curiosity study
  that the SEMI paper cites with Pathak et al.), or SEMI's 5-layer ConvNet (``"semi"``).
* ``random_features=True`` is the random-features variant of Burda et al. 2018 (large-scale
  curiosity): phi is frozen at its random initialisation, there is no inverse model, and only the
  forward model trains. Its name becomes ``"icm-random"``.
* Schedule (from :class:`semi_reward.base.IntrinsicReward`): one minibatch of 256 transitions every
  256 new transitions, i.e. each stored transition is trained on about once, like one epoch over a
  rollout (Pathak et al. train once on each A3C rollout).
* Minibatches are made of ``batch_size / segment_length`` segments of ``segment_length=64``
  consecutively stored transitions (Pathak et al. train ICM on each worker's contiguous 20-step
  rollout); ``segment_length=1`` samples transitions independently.
* Speed, exact: inside a minibatch every distinct frame is encoded once (within a segment, O_{t+1}
  of one transition is O_t of the next one of the same env, so a segment of L transitions of B
  envs has L + B frames, not 2L); when scoring, features of frames already encoded with the
  current weights are reused (:class:`semi_reward.feature_cache.FeatureCache`: O_t at step t is
  O_{t+1} of step t-1), so scoring encodes each frame once. With random features the cache also
  serves training.
* Speed, rollouts: with ``train_on="new"`` (one epoch over each rollout, Pathak et al.'s and
  rllte's schedule; segments of ``segment_length`` rows shuffled), :meth:`score_and_observe` on a
  rollout takes each transition's reward, the forward error, from the training forward pass of its
  minibatch before that minibatch's gradient step (see :mod:`semi_reward.base`): no separate
  scoring pass, which is about a quarter of the work. Its segments follow each env's own
  trajectory (transitions chained where one's O_t is another's O_{t+1}), so a segment of 64
  transitions has 65 distinct frames however the envs' rows interleave (64 + n_envs for segments
  of consecutive rows): about 8% less training work with 8 envs; the frame digests are computed
  once per rollout.
* Audio goes through :class:`semi_reward.nets.baseline_encoders.LogMelAudioEncoder` (40 log-mel bands into
  a 32-channel 1D ConvNet; ``audio_encoder="stft"`` for SEMI's encoder).

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    >>> icm = ICM(space, spaces.Discrete(3), feature_dim=16, batch_size=8, learning_starts=8,
    ...           train_freq=8, seed=0)
    >>> rng = np.random.default_rng(0)
    >>> obs = {"image": rng.integers(0, 256, (8, 16, 16, 3), dtype=np.uint8),
    ...        "audio": rng.uniform(-1, 1, (8, 256)).astype(np.float32)}
    >>> r = icm.score(obs, np.zeros(8, dtype=np.int64), obs)
    >>> sorted(r), r["total"].shape
    (['forward_error', 'total'], (8,))
    >>> sorted(icm.observe(obs, np.zeros(8, dtype=np.int64), obs))
    ['icm/forward_loss', 'icm/inverse_loss', 'icm/loss', 'icm/updates']
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from semi_reward.base import IntrinsicReward
from semi_reward.buffer import ReplayBuffer
from semi_reward.feature_cache import FeatureCache
from semi_reward.fused import FusedRound
from semi_reward.nets.baseline_encoders import build_baseline_encoder, fused_features
from semi_reward.nets.layers import mlp
from semi_reward.validation import require_int

__all__ = ["ICM", "SegmentReplayBuffer"]


class SegmentReplayBuffer(ReplayBuffer):
    """A :class:`semi_reward.buffer.ReplayBuffer` whose minibatches are runs of consecutive rows.

    ``sample_indices(n)`` returns ``ceil(n / segment_length)`` distinct, non-overlapping segments of
    ``segment_length`` consecutive rows (truncated to ``n``), aligned to a random phase so that
    every row can be drawn; with too few rows it falls back to independent rows.

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> space = spaces.Dict({"v": spaces.Box(0, 1, (1,))})
        >>> buf = SegmentReplayBuffer(space, ["v"], spaces.Discrete(2), 100, segment_length=4, seed=0)
        >>> buf.add({"v": np.zeros((40, 1), np.float32)}, np.zeros(40, int), {"v": np.zeros((40, 1), np.float32)})
        >>> idx = buf.sample_indices(8)
        >>> [int(d) for d in np.diff(idx[:4])], [int(d) for d in np.diff(idx[4:])]
        ([1, 1, 1], [1, 1, 1])
    """

    def __init__(self, *args: Any, segment_length: int = 64, **kwargs: Any):
        super().__init__(*args, **kwargs)
        require_int("segment_length", segment_length, 1)
        self.segment_length = int(segment_length)

    def _epoch_order(self, rows: np.ndarray) -> np.ndarray:
        """Runs of ``segment_length`` consecutive ``rows`` (an epoch uses every row: no phase), shuffled."""
        seg = max(1, self.segment_length)
        pieces = [rows[c:c + seg] for c in range(0, len(rows), seg)]
        return np.concatenate([pieces[i] for i in self.rng.permutation(len(pieces))])

    def sample_indices(self, batch_size: int, replace: bool = False) -> np.ndarray:
        size, seg = len(self), min(self.segment_length, batch_size)
        n_seg = -(-batch_size // seg)
        if replace or seg <= 1 or size < seg * n_seg:
            return super().sample_indices(batch_size, replace)
        phase = int(self.rng.integers(0, seg))
        blocks = (size - phase) // seg
        if blocks < n_seg:
            phase, blocks = 0, size // seg
        starts = phase + seg * self.rng.choice(blocks, n_seg, replace=False)
        return (starts[:, None] + np.arange(seg)[None, :]).reshape(-1)[:batch_size]


class ICM(FusedRound, IntrinsicReward):
    """Intrinsic Curiosity Module (Pathak et al. 2017); ``random_features=True``: Burda et al. 2018.

    Args:
        observation_space: ``Dict`` observation space (one or more modalities).
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        beta: weight of the forward loss against the inverse loss (``(1-beta) L_I + beta L_F``).
        hidden_dim: hidden width of the forward and inverse models.
        random_features: freeze the encoder at random initialisation and drop the inverse model.
        segment_length: consecutive stored transitions per minibatch segment (1: independent).
        image_encoder: ``"nature"`` or ``"semi"`` (see :mod:`semi_reward.nets.baseline_encoders`).
        audio_encoder: ``"logmel"`` (:class:`semi_reward.nets.baseline_encoders.LogMelAudioEncoder`) or
            ``"stft"`` (SEMI's :class:`semi_reward.nets.encoders.AudioEncoder`).
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (modalities, schedule, seed...).

    Components: ``forward_error`` (= ``total``), the forward model's squared error / 2.
    """

    name = "icm"
    component_names = ("forward_error",)
    buffer_fields = ("obs", "actions", "next_obs")
    score_fields = ("obs", "actions", "next_obs")
    min_modalities = 1

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        *,
        beta: float = 0.2,
        hidden_dim: int = 256,
        random_features: bool = False,
        image_encoder: str = "nature",
        audio_encoder: str = "logmel",
        segment_length: int = 64,
        **kwargs: Any,
    ):
        if not (0.0 <= float(beta) <= 1.0):
            raise ValueError(f"beta weighs the forward against the inverse loss and must lie in [0, 1], got {beta!r}")
        require_int("hidden_dim", hidden_dim, 1)
        super().__init__(observation_space, action_space, **kwargs)
        rng = self.buffer.rng
        self.buffer = SegmentReplayBuffer(observation_space, self.modality_keys, action_space, self.buffer_size,
                                          self.buffer_fields, segment_length=segment_length)
        self.buffer.rng = rng  # keep the base class's seeded sampling stream
        self.beta = float(beta)
        self.random_features = bool(random_features)
        if self.random_features:
            self.name = "icm-random"
        f, a = self.feature_dim, self.action_codec.dim
        with self.seeded():
            self.nets["encoder"] = build_baseline_encoder(observation_space, self.modalities, f, image_encoder, audio_encoder)
            self.nets["forward_model"] = mlp([f + a, int(hidden_dim), f])
            if not self.random_features:
                self.nets["inverse_model"] = mlp([2 * f, int(hidden_dim), a])
        if self.random_features:
            self.nets["encoder"].requires_grad_(False)
            self.setup_optimizer(self.nets["forward_model"].parameters())
        else:
            self.setup_optimizer()
        self.nets.eval()
        self.cache = FeatureCache(self.modality_keys, capacity=2 * self.buffer_size + 1024)

    def _encode(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return fused_features(self.nets["encoder"], obs)

    def _encode_distinct(self, frames: Mapping[str, torch.Tensor], digests: list[bytes] | None = None) -> torch.Tensor:
        """Features of a batch of frames (with gradients), encoding each distinct frame once."""
        first: dict[bytes, int] = {}
        rows: list[int] = []
        inverse: list[int] = []
        for i, d in enumerate(self.cache.digests(frames) if digests is None else digests):
            j = first.get(d)
            if j is None:
                j = first[d] = len(rows)
                rows.append(i)
            inverse.append(j)
        if len(rows) == len(inverse):
            return self._encode(frames)
        device = next(iter(frames.values())).device
        unique = torch.as_tensor(rows, device=device)
        feats = self._encode({k: v.index_select(0, unique) for k, v in frames.items()})
        return feats.index_select(0, torch.as_tensor(inverse, device=device))

    def _cached(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            return self.cache.features(obs, self._encode)

    def _forward_error(self, phi: torch.Tensor, actions: torch.Tensor, phi_next: torch.Tensor) -> torch.Tensor:
        pred = self.nets["forward_model"](torch.cat([phi, self.action_codec.encode(actions)], dim=1))
        return 0.5 * (pred - phi_next).pow(2).sum(dim=1)

    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        phi, phi_next = self._cached(obs), self._cached(next_obs)
        return {"forward_error": self._forward_error(phi, actions, phi_next)}

    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        loss, metrics, _ = self._loss_and_errors(batch)
        return loss, metrics

    def _loss_and_score(self, batch, positions, context):
        # the forward errors of the training pass, before its gradient step, are the rewards
        digests = None
        if context is not None:
            d_obs, d_next = context
            digests = [d_obs[i] for i in positions] + [d_next[i] for i in positions]
        loss, metrics, errors = self._loss_and_errors(batch, digests)
        return loss, metrics, {"forward_error": errors.detach()}

    def _fused_scores_exact(self) -> bool:
        # one minibatch: its forward errors are computed before the gradient step, as score()'s
        return True

    def _fused_context(self, obs, actions, next_obs):
        # one digest per frame of the rollout, reused by every minibatch's de-duplication
        if self.random_features:
            return None
        return self.cache.digests(obs), self.cache.digests(next_obs)

    def _epoch_batches(self, rows: np.ndarray, steps: int, context: Any) -> list[np.ndarray]:
        """A fused rollout's epoch in segments that follow each environment's own trajectory.

        Transitions are chained where one's O_t is another's O_{t+1} (same frame digests), so a
        segment of ``segment_length`` transitions of one env has ``segment_length + 1`` distinct
        frames wherever the envs' rows sit in the batch (8 interleaved envs: 65 instead of 72
        frames per 64 transitions). Segments are shuffled, then cut into minibatches, as in
        :meth:`SegmentReplayBuffer.epoch_indices`. Without digests, or for a single minibatch: the
        buffer's own epoch.
        """
        if context is None or steps == 1:
            # no digests, or one minibatch, which a fused round fills with every row (the chaining
            # cannot change its frames): the buffer's own epoch, the one an unfused round draws
            return super()._epoch_batches(rows, steps, None)
        d_obs, d_next = context
        successors: dict[bytes, list[int]] = {}
        for j in range(len(rows) - 1, -1, -1):
            successors.setdefault(d_obs[j], []).append(j)  # popped in row order below
        has_pred = np.zeros(len(rows), dtype=bool)
        nexts = set(d_next)
        for j, d in enumerate(d_obs):
            has_pred[j] = d in nexts
        visited = np.zeros(len(rows), dtype=bool)
        chains: list[list[int]] = []
        for start in list(np.flatnonzero(~has_pred)) + list(range(len(rows))):
            if visited[start]:
                continue
            chain, i = [], int(start)
            while True:
                visited[i] = True
                chain.append(i)
                nxt = successors.get(d_next[i])
                while nxt and visited[nxt[-1]]:
                    nxt.pop()
                if not nxt:
                    break
                i = nxt.pop()
            chains.append(chain)
        seg = max(1, self.buffer.segment_length)
        pieces = [np.asarray(c[k:k + seg]) for c in chains for k in range(0, len(c), seg)]
        size = min(self.batch_size, len(rows))
        out: list[np.ndarray] = []
        order = np.empty(0, dtype=np.int64)
        while len(out) < steps:
            if len(order) < size:
                shuffled = np.concatenate([pieces[i] for i in self.buffer.rng.permutation(len(pieces))])
                order = np.concatenate([order, shuffled])
            out.append(rows[order[:size]])
            order = order[size:]
        return out

    def _loss_and_errors(self, batch: Mapping[str, Any], digests: list[bytes] | None = None
                         ) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
        obs, actions, next_obs = batch["obs"], batch["actions"], batch["next_obs"]
        if self.random_features:
            phi, phi_next = self._cached(obs), self._cached(next_obs)
            errors = self._forward_error(phi, actions, phi_next)
            forward = errors.mean()
            return forward, {"loss": forward.item(), "forward_loss": forward.item()}, errors
        n = actions.shape[0]
        both = {k: torch.cat([obs[k], next_obs[k]], dim=0) for k in self.modality_keys}
        feats = self._encode_distinct(both, digests)
        phi, phi_next = feats[:n], feats[n:]
        errors = self._forward_error(phi, actions, phi_next)
        forward = errors.mean()
        logits = self.nets["inverse_model"](torch.cat([phi, phi_next], dim=1))
        inverse = self.action_codec.imitation_loss(logits, actions)
        loss = (1.0 - self.beta) * inverse + self.beta * forward
        return loss, {"loss": loss.item(), "forward_loss": forward.item(), "inverse_loss": inverse.item()}, errors

    def _after_update(self) -> None:
        if not self.random_features:  # the encoder changed: cached features are stale
            self.cache.clear()

    def _load_extra_state(self, state: Mapping) -> None:
        self.cache.clear()
