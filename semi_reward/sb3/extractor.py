"""An SB3 features extractor that encodes each modality and fuses with modality dropout (Eq. 3).

SEMI's policy "takes action a_t given multisensory observation O_t with modality dropout as input"
and pi_r, the lagged copy of that policy, is evaluated on all ``2**M - 1`` non-empty subsets of
the modalities (paper, Sec. 3.2-3.3). :class:`MultiModalExtractor` gives an SB3 policy exactly that
front end: one :class:`semi_reward.nets.encoders.MultiModalEncoder` branch per modality, then the mean of
the features that are present (:func:`semi_reward.nets.fusion.fuse`). SB3's MLP heads sit on top, so
``net_arch=[256, 256, 256]`` plus the output layer gives the paper's 4-layer MLP policy.

Which modalities are dropped:

* while the policy is in training mode (SB3 turns it on only inside ``train()``) each sample of a
  minibatch, with probability ``modality_dropout``, uses a subset drawn uniformly from all
  ``2**M - 1`` non-empty subsets (the full set included), and all modalities otherwise;
* in evaluation mode (rollout collection, ``predict``) all modalities are used;
* a mask set with :meth:`MultiModalExtractor.set_modality_mask` (or the
  :meth:`MultiModalExtractor.modality_mask` context manager) overrides both: this is how
  :class:`semi_reward.sb3.callbacks.PolicySyncCallback` evaluates pi_r on each subset.

Choice (the paper is silent): rollouts act on all modalities and the PPO loss sees dropped ones.
Dropping at rollout time too would make the stored log-probabilities depend on a mask that SB3's
rollout buffer cannot store; training under dropout is what makes the policy's action robust to a
missing sense, which is the property action incongruity measures. ``modality_dropout=0.25`` keeps
three quarters of each minibatch on-policy in the PPO sense.

Observation layout: SB3 transposes channels-last ``uint8`` images to channels-first
(``VecTransposeImage``) and, with ``normalize_images=True`` (its default), divides them by 255.
The extractor undoes both, so its encoders see the observations exactly as the env (and SEMI's
reward model) sees them: ``uint8``-valued HWC images. :func:`multimodal_policy_kwargs` sets
``normalize_images=False`` to skip the round trip.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from semi_reward.modalities import resolve_modalities
from semi_reward.nets.encoders import MultiModalEncoder
from semi_reward.nets.fusion import fuse, subset_masks

__all__ = ["MultiModalExtractor", "multimodal_policy_kwargs"]

MaskLike = torch.Tensor | np.ndarray | Sequence[bool] | Sequence[str] | Mapping[str, bool]


class MultiModalExtractor(BaseFeaturesExtractor):
    """Per-modality encoders fused by the mean of the present features, with modality dropout.

    Args:
        observation_space: The ``Dict`` observation space SB3 passes (possibly with images
            transposed to channels-first by ``VecTransposeImage``).
        modalities: Observation key -> kind in ``{"image", "depth", "audio", "vector"}``; keys left
            out are not seen by the policy. ``None``: the documented heuristics of
            :func:`semi_reward.modalities.resolve_modalities` (pass the env's
            ``metadata["modalities"]`` to be explicit; :func:`multimodal_policy_kwargs` does).
        feature_dim: Size of every modality's feature and of the fused output.
        modality_dropout: Probability, per sample and in training mode only, of replacing the full
            set of modalities by a uniformly drawn non-empty subset. 0 disables dropout.
        normalized_images: Whether SB3 divided ``uint8`` images by 255 before the extractor (SB3's
            ``normalize_images`` policy argument; ``True`` is SB3's default). Must match it.
        autocast: run the modality encoders in bfloat16 (``torch.autocast``; features and
            everything after them in fp32), as :class:`semi_reward.IntrinsicReward`'s option.
            Worth it only where the device computes bf16 natively
            (:func:`semi_reward.devices.bf16_native`).

    Example:
        >>> import numpy as np, torch
        >>> from gymnasium import spaces
        >>> space = spaces.Dict({"image": spaces.Box(0, 255, (3, 32, 32), np.uint8),
        ...                      "audio": spaces.Box(-1.0, 1.0, (512,), np.float32)})
        >>> ext = MultiModalExtractor(space, {"image": "image", "audio": "audio"}, feature_dim=16)
        >>> obs = {"image": torch.rand(4, 3, 32, 32), "audio": torch.zeros(4, 512)}
        >>> ext(obs).shape
        torch.Size([4, 16])
        >>> with ext.modality_mask(["audio"]):
        ...     audio_only = ext(obs)
        >>> ext.modality_keys  # gymnasium's Dict sorts plain-dict keys
        ('audio', 'image')
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        modalities: Mapping[str, str] | None = None,
        feature_dim: int = 128,
        modality_dropout: float = 0.25,
        normalized_images: bool = True,
        autocast: bool = False,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            raise TypeError(
                f"MultiModalExtractor needs a Dict observation space, got {observation_space!r}; "
                "use it with SB3's MultiInputPolicy on a Dict-observation env."
            )
        if not 0.0 <= float(modality_dropout) <= 1.0:
            raise ValueError(
                f"modality_dropout must be a probability in [0, 1], got {modality_dropout}."
            )
        super().__init__(observation_space, features_dim=int(feature_dim))
        # Images that SB3 (or the env) laid out channels-first go back to channels-last (HWC),
        # the layout the encoders (and SEMI's replay buffer) use.
        self._channels_first = tuple(
            key
            for key, space in observation_space.spaces.items()
            if is_image_space(space) and is_image_space_channels_first(space)  # type: ignore[arg-type]
        )
        raw_space = spaces.Dict(
            {
                key: _to_channels_last(space) if key in self._channels_first else space
                for key, space in observation_space.spaces.items()
            }
        )
        kinds = resolve_modalities(raw_space, modalities=modalities)
        self.modalities: dict[str, str] = dict(kinds)
        if len(self.modalities) < 1:
            raise ValueError("MultiModalExtractor needs at least one modality to encode.")
        self._uint8_keys = tuple(
            key for key in self.modalities if raw_space[key].dtype == np.uint8 and is_image_space(raw_space[key])
        )
        self.raw_observation_space = raw_space
        self.modality_dropout = float(modality_dropout)
        self.normalized_images = bool(normalized_images)
        self.encoder = MultiModalEncoder(
            spaces.Dict({key: raw_space[key] for key in self.modalities}),
            self.modalities,
            feature_dim=int(feature_dim),
        )
        self.encoder.autocast = bool(autocast)
        self.register_buffer("_subsets", subset_masks(len(self.modalities)), persistent=False)
        self._mask: torch.Tensor | None = None

    @property
    def modality_keys(self) -> tuple[str, ...]:
        """Observation keys in mask order."""
        return tuple(self.modalities)

    # -- masks ---------------------------------------------------------------------------------

    def _as_mask(self, mask: MaskLike) -> torch.Tensor:
        keys = self.modality_keys
        if isinstance(mask, Mapping):
            unknown = set(mask) - set(keys)
            if unknown:
                raise KeyError(f"Unknown modality keys {sorted(unknown)}; the extractor encodes {list(keys)}.")
            out = torch.tensor([bool(mask.get(k, False)) for k in keys])
        elif isinstance(mask, Sequence) and not isinstance(mask, str) and mask and all(isinstance(k, str) for k in mask):
            unknown = set(mask) - set(keys)
            if unknown:
                raise KeyError(f"Unknown modality keys {sorted(unknown)}; the extractor encodes {list(keys)}.")
            out = torch.tensor([k in mask for k in keys])
        elif isinstance(mask, str):
            raise TypeError(f"Pass a list of keys, e.g. [{mask!r}], not a bare string.")
        else:
            out = torch.as_tensor(np.asarray(mask, dtype=bool) if not torch.is_tensor(mask) else mask).bool()
            if out.shape != (len(keys),):
                raise ValueError(
                    f"A modality mask has one entry per modality {list(keys)} (shape ({len(keys)},)); "
                    f"got shape {tuple(out.shape)}."
                )
        if not bool(out.any()):
            raise ValueError(f"A modality mask must keep at least one of {list(keys)}; got an empty subset.")
        return out

    def set_modality_mask(self, mask: MaskLike | None) -> None:
        """Fix which modalities are fused (overrides dropout); ``None`` restores the default.

        Args:
            mask: Bool per modality in :attr:`modality_keys` order, a list of keys to keep, a
                ``{key: bool}`` mapping, or ``None``.
        """
        self._mask = None if mask is None else self._as_mask(mask)

    @contextlib.contextmanager
    def modality_mask(self, mask: MaskLike) -> Iterator[None]:
        """Context manager form of :meth:`set_modality_mask`; restores the previous mask on exit."""
        previous = self._mask
        self.set_modality_mask(mask)
        try:
            yield
        finally:
            self._mask = previous

    def _batch_mask(self, batch: int, device: torch.device) -> torch.Tensor:
        m = len(self.modalities)
        if self._mask is not None:
            return self._mask.to(device)
        if not self.training or self.modality_dropout == 0.0 or m == 1:
            return torch.ones(m, dtype=torch.bool, device=device)
        subsets = self._subsets.to(device)
        drawn = subsets[torch.randint(len(subsets), (batch,), device=device)]
        keep_all = torch.rand(batch, device=device) >= self.modality_dropout
        return torch.where(keep_all[:, None], torch.ones_like(drawn), drawn)

    def apply(self, fn: Any) -> MultiModalExtractor:  # type: ignore[override]
        """``nn.Module.apply`` that also works on conv weights kept in ``channels_last`` layout.

        SB3's orthogonal initialisation (``ortho_init=True``, PPO's default) runs
        ``module.apply(init_weights)`` on the extractor, and ``nn.init.orthogonal_`` needs
        contiguous weights; the encoders may keep 2D conv weights channels-last for speed. They are
        made contiguous for the call and put back afterwards (same parameters, new values).
        """
        channels_last = [
            m for m in self.modules()
            if isinstance(m, torch.nn.Conv2d) and not m.weight.is_contiguous()
            and m.weight.is_contiguous(memory_format=torch.channels_last)
        ]
        for m in channels_last:
            m.to(memory_format=torch.contiguous_format)
        try:
            super().apply(fn)
        finally:
            for m in channels_last:
                m.to(memory_format=torch.channels_last)
        return self

    # -- forward -------------------------------------------------------------------------------

    def raw_observations(self, observations: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """SB3-preprocessed observations back in the env's layout and scale (HWC, 0-255)."""
        out: dict[str, torch.Tensor] = {}
        for key in self.modalities:
            if key not in observations:
                raise KeyError(f"Observation key {key!r} is missing; the extractor encodes {list(self.modalities)}.")
            x = observations[key]
            if key in self._channels_first:
                x = x.permute(0, *range(2, x.dim()), 1)
            if key in self._uint8_keys and self.normalized_images:
                x = x * 255.0
            out[key] = x
        return out

    def modality_features(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Per-modality features stacked as ``(B, M, feature_dim)`` in :attr:`modality_keys` order."""
        feats = self.encoder(self.raw_observations(observations))
        return torch.stack([feats[key] for key in self.modalities], dim=1)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:  # type: ignore[override]
        stacked = self.modality_features(observations)
        return fuse(stacked, self._batch_mask(stacked.shape[0], stacked.device))


def _to_channels_last(space: spaces.Box) -> spaces.Box:
    return spaces.Box(
        low=np.moveaxis(space.low, 0, -1), high=np.moveaxis(space.high, 0, -1), dtype=space.dtype  # type: ignore[arg-type]
    )


def multimodal_policy_kwargs(
    modalities: Mapping[str, str] | None = None,
    *,
    feature_dim: int = 128,
    modality_dropout: float = 0.25,
    net_arch: Any = None,
    algorithm: str = "ppo",
    autocast: bool = False,
    **extra: Any,
) -> dict[str, Any]:
    """``policy_kwargs`` for SB3's ``MultiInputPolicy`` with :class:`MultiModalExtractor`.

    Sets ``normalize_images=False`` (the extractor wants 0-255 images) and, unless given, the
    paper's 4-layer MLP (three hidden layers of 256 plus the output layer) in the ``net_arch``
    shape ``algorithm``'s policy takes: ``dict(pi, vf)`` for PPO and A2C, one list for DQN's
    Q-network, ``dict(pi, qf)`` for SAC, TD3 and DDPG.

    Args:
        modalities: Forwarded to the extractor (pass ``env.metadata["modalities"]``).
        feature_dim: Feature size per modality and after fusion.
        modality_dropout: See :class:`MultiModalExtractor`.
        net_arch: SB3 ``net_arch``; default: the paper's MLP for ``algorithm``.
        algorithm: ``"ppo"`` (default), ``"a2c"``, ``"dqn"``, ``"sac"``, ``"td3"`` or ``"ddpg"``.
        autocast: bfloat16 encoders (see :class:`MultiModalExtractor`).
        **extra: Other policy keyword arguments, passed through.

    Example:
        >>> kw = multimodal_policy_kwargs({"rgb": "image", "depth": "depth"}, feature_dim=64)
        >>> kw["features_extractor_class"].__name__, kw["normalize_images"], sorted(kw["net_arch"])
        ('MultiModalExtractor', False, ['pi', 'vf'])
        >>> multimodal_policy_kwargs(algorithm="dqn")["net_arch"], sorted(multimodal_policy_kwargs(algorithm="sac")["net_arch"])
        ([256, 256, 256], ['pi', 'qf'])
    """
    hidden = [256, 256, 256]
    defaults = {"ppo": {"pi": hidden, "vf": hidden}, "a2c": {"pi": hidden, "vf": hidden}, "dqn": hidden,
                "sac": {"pi": hidden, "qf": hidden}, "td3": {"pi": hidden, "qf": hidden},
                "ddpg": {"pi": hidden, "qf": hidden}}
    key = str(algorithm).lower()
    if key not in defaults:
        raise ValueError(f"unknown algorithm {algorithm!r} for multimodal_policy_kwargs; use one of {sorted(defaults)} "
                         "(or pass net_arch= yourself).")
    return {
        "features_extractor_class": MultiModalExtractor,
        "features_extractor_kwargs": {
            "modalities": None if modalities is None else dict(modalities),
            "feature_dim": int(feature_dim),
            "modality_dropout": float(modality_dropout),
            "normalized_images": False,
            "autocast": bool(autocast),
        },
        "normalize_images": False,
        "net_arch": net_arch if net_arch is not None else copy.deepcopy(defaults[key]),
        **extra,
    }
