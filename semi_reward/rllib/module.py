"""An RLlib ``TorchRLModule`` for PPO on ``Dict`` multisensory observations (paper Eq. 3).

RLlib's default model rejects a ``Dict`` observation holding an image. :class:`MultiModalPPOModule`
is the RLlib counterpart of :class:`semi_reward.sb3.MultiModalExtractor` with SB3's actor-critic
heads: one :class:`semi_reward.nets.encoders.MultiModalEncoder` branch per modality (the same encoders
SEMI's reward model uses), fused by the mean of the present features
(:func:`semi_reward.nets.fusion.fuse`), shared by a policy head and a value head (4-layer MLPs of 256
units each, the paper's policy).

Modality dropout follows the SB3 extractor's choice: in ``forward_train`` (the PPO loss) each
sample, with probability ``modality_dropout``, uses a uniformly drawn non-empty subset of the
modalities; rollouts (``forward_exploration`` / ``forward_inference``) and the value targets of
GAE (``compute_values``) use all of them. :meth:`MultiModalPPOModule.subset_action_outputs`
evaluates the policy on every non-empty subset at once: that is how a lagged copy of the module
serves as SEMI's ``pi_r`` (:mod:`semi_reward.rllib.reward_module`).

The batch arrives as RLlib builds it: ``batch["obs"]`` is a dict of tensors in the env's own
layout (``uint8`` HWC images, float audio); the encoders do their own preprocessing.

``model_config`` keys: ``modalities`` (``{key: kind}``; default: the heuristics of
:func:`semi_reward.modalities.resolve_modalities`), ``feature_dim`` (128), ``modality_dropout``
(0.25), ``hidden`` (256), ``layers`` (4, counting the output layer).

Example:
    >>> import numpy as np, torch
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    >>> module = MultiModalPPOModule(observation_space=space, action_space=spaces.Discrete(3),
    ...                              model_config={"feature_dim": 16, "hidden": 32})
    >>> obs = {"image": torch.zeros(5, 16, 16, 3, dtype=torch.uint8), "audio": torch.zeros(5, 256)}
    >>> module.forward_exploration({"obs": obs})["action_dist_inputs"].shape
    torch.Size([5, 3])
    >>> module.compute_values({"obs": obs}).shape
    torch.Size([5])
    >>> module.subset_action_outputs(obs).shape   # 3 subsets of 2 modalities, probabilities
    torch.Size([3, 5, 3])
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule

from semi_reward.action_codec import ActionCodec
from semi_reward.modalities import resolve_modalities
from semi_reward.nets.encoders import MultiModalEncoder
from semi_reward.nets.fusion import fuse, random_masks, subset_masks
from semi_reward.nets.layers import mlp

__all__ = ["MultiModalPPOModule", "mlp"]

_SUPPORTED_ACTIONS = (spaces.Discrete, spaces.Box)


class MultiModalPPOModule(TorchRLModule, ValueFunctionAPI):
    """Per-modality encoders, fusion with modality dropout, policy and value heads (see module doc)."""

    def setup(self) -> None:
        space = self.observation_space
        if not isinstance(space, spaces.Dict):
            raise TypeError(
                f"MultiModalPPOModule needs a Dict observation space (one key per modality), got {space!r}. "
                "Fix: use a SEMI/ env, or an env whose observations are a Dict of image/depth/audio/vector keys."
            )
        if not isinstance(self.action_space, _SUPPORTED_ACTIONS):
            raise TypeError(
                f"MultiModalPPOModule supports Discrete and Box actions, got {self.action_space!r}."
            )
        cfg: Mapping[str, Any] = self.model_config or {}
        self.modalities: dict[str, str] = dict(resolve_modalities(space, modalities=cfg.get("modalities")))
        self.feature_dim = int(cfg.get("feature_dim", 128))
        self.modality_dropout = float(cfg.get("modality_dropout", 0.25))
        if not 0.0 <= self.modality_dropout <= 1.0:
            raise ValueError(f"modality_dropout must be in [0, 1], got {self.modality_dropout}")
        hidden, layers = int(cfg.get("hidden", 256)), int(cfg.get("layers", 4))
        self.encoder = MultiModalEncoder(spaces.Dict({k: space[k] for k in self.modalities}), self.modalities,
                                         self.feature_dim)
        self.codec = ActionCodec(self.action_space)
        # Box: the diagonal Gaussian's inputs are the mean and the log-std of every dimension.
        out = self.codec.dim * (2 if isinstance(self.action_space, spaces.Box) else 1)
        self.pi = mlp([self.feature_dim, *[hidden] * (layers - 1), out])
        self.vf = mlp([self.feature_dim, *[hidden] * (layers - 1), 1])
        self.register_buffer("_subsets", subset_masks(len(self.modalities)), persistent=False)

    @property
    def modality_keys(self) -> tuple[str, ...]:
        """Observation keys in mask order."""
        return tuple(self.modalities)

    def modality_features(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """``(B, M, feature_dim)`` features in :attr:`modality_keys` order."""
        return self.encoder.stacked({k: obs[k] for k in self.modalities})

    def _dropout_mask(self, batch: int, device: torch.device) -> torch.Tensor:
        m = len(self.modalities)
        keep = torch.ones(batch, m, dtype=torch.bool, device=device)
        if self.modality_dropout == 0.0 or m == 1:
            return keep
        drawn = random_masks(batch, m, device=device)
        dropped = torch.rand(batch, device=device) < self.modality_dropout
        return torch.where(dropped[:, None], drawn, keep)

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        feats = self.modality_features(batch[Columns.OBS])
        z = fuse(feats, torch.ones(feats.shape[1], dtype=torch.bool, device=feats.device))
        return {Columns.ACTION_DIST_INPUTS: self.pi(z)}

    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        feats = self.modality_features(batch[Columns.OBS])
        z = fuse(feats, self._dropout_mask(feats.shape[0], feats.device))
        return {Columns.ACTION_DIST_INPUTS: self.pi(z), Columns.EMBEDDINGS: z}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        """Value estimates ``(B,)``; ``embeddings`` (the fused features of ``forward_train``) reused when given."""
        if embeddings is None:
            feats = self.modality_features(batch[Columns.OBS])
            embeddings = fuse(feats, torch.ones(feats.shape[1], dtype=torch.bool, device=feats.device))
        return self.vf(embeddings).squeeze(-1)

    @torch.no_grad()
    def subset_action_outputs(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The policy on every non-empty modality subset (:func:`semi_reward.nets.fusion.subset_masks` order).

        Returns:
            ``(S, B, A)``: action probabilities (``Discrete``) or the Gaussian mean clipped and
            scaled to [-1, 1] by the bounds (``Box``), the outputs whose variance over the subsets
            is SEMI's action incongruity (Eq. 4).
        """
        feats = self.modality_features(obs)
        b = feats.shape[0]
        subsets = self._subsets.to(feats.device)
        z = torch.cat([fuse(feats, m) for m in subsets], dim=0)  # Eq. 3 for every subset, one batch
        out = self.pi(z)
        if isinstance(self.action_space, spaces.Box):  # the mean, scaled to [-1, 1] and clipped
            act = self.codec.encode(out[:, : self.codec.dim])
        else:
            act = self.codec.head_activation(out)
        return act.reshape(len(subsets), b, -1)
