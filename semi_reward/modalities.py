"""Which observation keys are which sensory modality.

A multisensory reward needs to know, for every key of a ``Dict`` observation, what kind of signal
it carries, so that it can pick an encoder (a 2D ConvNet for ``"image"`` and ``"depth"``, an STFT
followed by a 1D ConvNet for ``"audio"``, an MLP for ``"vector"``).

:func:`resolve_modalities` decides, in this order of priority:

1. an explicit ``modalities=`` mapping (key -> kind). Only the keys it names are used; every other
   key of the observation is ignored (this is how ``achieved_goal`` / ``desired_goal`` of a Fetch
   env are left out);
2. the environment's ``metadata["modalities"]`` (the convention of ``semi_envs``). Keys the
   metadata names but the space lacks (e.g. removed by a ``FilterObservation`` wrapper) are
   skipped; keys of the space the metadata does not name are ignored, because an env that declares
   its modalities has said which keys are sensory;
3. heuristics on the space, for envs nobody declared (documented in :func:`guess_kind`).
   A key the heuristics cannot classify is an error naming the key and the fix, never a guess.

The result is ordered like the observation space's keys, and always holds at least two modalities.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"pixels": spaces.Box(0, 255, (64, 64, 3), np.uint8),
    ...                      "state": spaces.Box(-1.0, 1.0, (4,), np.float32)})
    >>> resolve_modalities(space)
    {'pixels': 'image', 'state': 'vector'}
    >>> resolve_modalities(space, metadata={"modalities": {"state": "vector", "pixels": "image"}})
    {'pixels': 'image', 'state': 'vector'}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from gymnasium import spaces

__all__ = ["MODALITY_KINDS", "resolve_modalities", "select_modalities", "guess_kind", "image_layout"]

MODALITY_KINDS: tuple[str, ...] = ("image", "depth", "audio", "vector")

#: 1-D Boxes at least this long are treated as a raw audio buffer by the heuristics.
AUDIO_MIN_LENGTH = 256
_MAX_CHANNELS = 12

_NAME_HINTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("depth", ("depth",)),
    ("audio", ("audio", "sound", "wav", "waveform", "mic")),
    ("image", ("pixels", "image", "rgb", "camera", "frame", "vision", "screen")),
)


def image_layout(shape: tuple[int, ...]) -> str:
    """Return ``"HWC"``, ``"CHW"`` or ``"KHWC"`` for an image shape (2-D shapes count as ``HW``, i.e. HWC).

    Channels-last is preferred (Gymnasium's convention); a 3-D shape is taken as channels-first
    only when its first axis is small (at most 12 channels) and its last axis is not. A 4-D shape
    ``(K, H, W, C)`` is ``K`` stacked frames (``gymnasium.wrappers.FrameStackObservation``); the
    encoders stack them channel-wise.

    Example:
        >>> image_layout((64, 64, 3)), image_layout((3, 84, 84)), image_layout((4, 64, 64, 3))
        ('HWC', 'CHW', 'KHWC')
    """
    if len(shape) == 2:
        return "HWC"
    if len(shape) == 4 and shape[-1] <= _MAX_CHANNELS and shape[0] * shape[-1] <= 4 * _MAX_CHANNELS:
        return "KHWC"
    if len(shape) != 3:
        raise ValueError(
            f"an image needs a 2-D (HxW), 3-D (HxWxC / CxHxW) or stacked 4-D (KxHxWxC, C <= {_MAX_CHANNELS}) "
            f"shape, got {shape}. Fix: reshape the observation, or declare the key as 'vector' or 'audio' "
            "in modalities="
        )
    if shape[-1] <= _MAX_CHANNELS:
        return "HWC"
    if shape[0] <= _MAX_CHANNELS:
        return "CHW"
    raise ValueError(
        f"cannot tell the channel axis of image shape {shape}: neither the first nor the last axis "
        f"has at most {_MAX_CHANNELS} channels. Fix: give the image HxWxC or CxHxW layout with C <= "
        f"{_MAX_CHANNELS}, or declare the key as 'vector' in modalities="
    )


def _is_image_shape(shape: tuple[int, ...]) -> bool:
    if len(shape) not in (3, 4):
        return False
    try:
        layout = image_layout(shape)
    except ValueError:
        return False
    h, w = (shape[0], shape[1]) if layout == "HWC" else (shape[1], shape[2])
    return min(h, w) >= 8


def guess_kind(key: str, space: spaces.Space) -> str | None:
    """Classify one observation key by heuristics; ``None`` when it cannot be classified.

    Rules (first match wins), for ``Box`` spaces only:

    * a key name containing ``depth`` with an image-like shape (3-D as below, or 2-D with both
      sides >= 8) -> ``"depth"``; containing
      ``audio``/``sound``/``wav``/``mic`` with 1-D or 2-D shape -> ``"audio"``; containing
      ``pixels``/``image``/``rgb``/``camera``/``frame``/``vision``/``screen`` with an image-like
      shape (idem) -> ``"image"``;
    * 3-D shape ``HxWxC`` or ``CxHxW`` (C <= 12, sides >= 8): ``uint8`` -> ``"image"``, float with
      one channel -> ``"depth"``, float with several channels -> ``"image"``;
    * 1-D of length >= 256 (``AUDIO_MIN_LENGTH``) or 1-D ``uint8``/``int16`` of length >= 64 ->
      ``"audio"`` (a raw waveform buffer such as ALE's ``sound_obs``);
    * any other 1-D Box, or a 2-D Box with at most 64 entries -> ``"vector"``.

    Anything else (``Discrete``, ``Text``, nested ``Dict``, 2-D float grids, ...) returns ``None``.

    Example:
        >>> guess_kind("sound", spaces.Box(0, 255, (512,), np.uint8))
        'audio'
        >>> guess_kind("goal", spaces.Discrete(3)) is None
        True
    """
    if not isinstance(space, spaces.Box):
        return None
    shape = tuple(space.shape)
    dtype = np.dtype(space.dtype)
    name = key.lower()
    for kind, hints in _NAME_HINTS:
        if any(h in name for h in hints):
            if kind in ("image", "depth") and (_is_image_shape(shape) or len(shape) == 2 and min(shape) >= 8):
                return kind
            if kind == "audio" and len(shape) in (1, 2) and shape[-1] >= 32:
                return kind
    if _is_image_shape(shape):
        channels = shape[0] if image_layout(shape) == "CHW" else shape[-1]
        if dtype == np.uint8:
            return "image"
        if np.issubdtype(dtype, np.floating):
            return "depth" if channels == 1 else "image"
        return None
    if len(shape) == 1:
        if shape[0] >= AUDIO_MIN_LENGTH or (dtype in (np.uint8, np.int16) and shape[0] >= 64):
            return "audio"
        return "vector"
    if len(shape) == 2 and shape[0] * shape[1] <= 64:
        return "vector"
    return None


def resolve_modalities(
    observation_space: spaces.Space,
    modalities: Mapping[str, str] | None = None,
    metadata: Mapping | None = None,
    min_modalities: int = 2,
) -> dict[str, str]:
    """Return ``{key: kind}`` for the sensory keys of a ``Dict`` observation space.

    Args:
        observation_space: the environment's observation space; must be ``gymnasium.spaces.Dict``.
        modalities: explicit mapping key -> kind (highest priority); only these keys are used.
        metadata: the environment's ``metadata``; its ``"modalities"`` entry is used when given.
        min_modalities: fewest modalities accepted (2 for SEMI; single-modality baselines pass 1).

    Returns:
        An ordered dict (observation-space key order) from key to one of :data:`MODALITY_KINDS`.

    Raises:
        TypeError: the observation space is not a ``Dict``.
        ValueError: an unknown key or kind, an unclassifiable or non-``Box`` key, or fewer than
            ``min_modalities`` modalities.

    Example:
        >>> space = spaces.Dict({"a": spaces.Box(0, 1, (3,)), "b": spaces.Box(0, 1, (5,)),
        ...                      "c": spaces.Box(0, 1, (2,))})
        >>> resolve_modalities(space, modalities={"c": "vector", "a": "vector"})
        {'a': 'vector', 'c': 'vector'}
    """
    if not isinstance(observation_space, spaces.Dict):
        raise TypeError(
            "multisensory rewards need a gymnasium.spaces.Dict observation space with one key per "
            f"modality, got {type(observation_space).__name__}. Fix: return a Dict observation, e.g. "
            "wrap a pixel env with gymnasium.wrappers.AddRenderObservation(env, render_only=False) "
            "to get {'pixels', 'state'}."
        )
    keys = list(observation_space.spaces.keys())
    if modalities is not None:
        unknown = [k for k in modalities if k not in observation_space.spaces]
        if unknown:
            raise ValueError(
                f"modalities= names keys {unknown} that the observation space does not have; "
                f"the space has keys {keys}. Fix: use only those keys."
            )
        chosen = {k: modalities[k] for k in keys if k in modalities}
        source = "modalities="
    elif metadata is not None and metadata.get("modalities"):
        declared = metadata["modalities"]
        chosen = {k: declared[k] for k in keys if k in declared}
        source = 'metadata["modalities"]'
    else:
        chosen = {}
        for k in keys:
            kind = guess_kind(k, observation_space.spaces[k])
            if kind is None:
                raise ValueError(
                    f"cannot tell which modality observation key {k!r} ({observation_space.spaces[k]}) "
                    f"is. Fix: pass modalities={{key: kind}} with kinds from {MODALITY_KINDS} "
                    "(keys left out of the mapping are ignored), or declare "
                    'env.metadata["modalities"].'
                )
            chosen[k] = kind
        source = "the heuristics"
    for k, kind in chosen.items():
        if kind not in MODALITY_KINDS:
            raise ValueError(
                f"{source} gives key {k!r} the kind {kind!r}; kinds are {MODALITY_KINDS}. "
                "Fix: use one of those."
            )
        space = observation_space.spaces[k]
        if not isinstance(space, spaces.Box):
            raise ValueError(
                f"key {k!r} has space {space}; the encoders need a Box. Fix: leave the key out of "
                "modalities= or convert it to a Box observation."
            )
    if len(chosen) < min_modalities:
        raise ValueError(
            f"this reward needs at least {min_modalities} modalities, {source} gives {list(chosen)} "
            f"(observation keys: {keys}). Fix: add a second sensory key to the observation (e.g. "
            "gymnasium.wrappers.AddRenderObservation(env, render_only=False) adds 'pixels'), or "
            "use a single-modality reward such as 'rnd' or 'icm'."
        )
    return chosen


def select_modalities(observation_space: spaces.Space, keys: Sequence[str] | None,
                      modalities: Mapping[str, str] | None = None, metadata: Mapping | None = None,
                      ) -> dict[str, str] | None:
    """The modalities a reward built with ``keys=`` uses: those of :func:`resolve_modalities`
    restricted to ``keys`` (``None``: ``modalities`` unchanged, i.e. every sensory key).

    Example:
        >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
        ...                      "audio": spaces.Box(-1, 1, (512,), np.float32)})
        >>> select_modalities(space, ["audio"])
        {'audio': 'audio'}
        >>> select_modalities(space, ["sound"])  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ValueError: keys= names ['sound'], which are not sensory keys of this observation space ...
    """
    if keys is None:
        return None if modalities is None else dict(modalities)
    if isinstance(keys, str):
        keys = [keys]
    found = resolve_modalities(observation_space, modalities, metadata, 1)
    unknown = [k for k in keys if k not in found]
    if unknown or not keys:
        raise ValueError(
            f"keys= names {list(unknown) if keys else '[]'}, which are not sensory keys of this observation space "
            f"(it has {list(found)}). Fix: pass some of {list(found)}, or keys=None for all of them."
        )
    return {k: kind for k, kind in found.items() if k in keys}
