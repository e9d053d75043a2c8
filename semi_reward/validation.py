"""Input validation and conversion shared by every reward (numpy in, torch out).

Every public entry point (``score``, ``observe``) validates the whole batch **before** changing any
state, so a bad batch raises a ``ValueError`` that names the key and the fix, and nothing learned
is lost.

Rules for a batch of ``B`` observations (a dict ``{key: array}``):

* every modality key must be present (extra keys are ignored);
* shape ``(B, *space.shape)``: one leading batch axis (an unbatched observation is an error that
  says to add ``[None]``);
* integer spaces (``uint8`` images, ``int16`` audio) need exactly that dtype, because a float
  image in [0, 1] stored in a ``uint8`` space would be silently mis-scaled; float spaces accept any
  float dtype (cast to ``float32``) but not integers or bools;
* floats must be finite (no NaN / inf).

Actions: ``Box`` -> finite floats ``(B, *shape)``; ``Discrete(n)`` -> integers in ``[start, start+n)``,
shape ``(B,)`` or ``(B, 1)``; ``MultiDiscrete`` -> integers ``(B, *nvec.shape)`` in range;
``MultiBinary`` -> 0/1 ``(B, *shape)``.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"a": spaces.Box(0, 1, (2,)), "b": spaces.Box(0, 255, (4, 4, 1), np.uint8)})
    >>> out = validate_observations({"a": np.zeros((3, 2)), "b": np.zeros((3, 4, 4, 1), np.uint8)},
    ...                             space, ["a", "b"])
    >>> out["a"].dtype, out["b"].dtype
    (dtype('float32'), dtype('uint8'))
    >>> validate_observations({"a": np.full((1, 2), np.nan), "b": np.zeros((1, 4, 4, 1), np.uint8)},
    ...                       space, ["a", "b"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ValueError: observation key 'a' contains NaN or inf ...
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from semi_reward.devices import to_device

__all__ = [
    "validate_observations",
    "validate_actions",
    "to_tensor_dict",
    "batch_size_of",
    "require_int",
    "usable_bounds",
]

#: bounds at or beyond this magnitude are treated as unbounded (e.g. ``np.finfo(np.float32).max``).
BOUND_LIMIT = 1e6


def _as_numpy(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def require_int(name: str, value: Any, low: int, why: str = "") -> int:
    """``int(value)`` after checking that ``value`` is a whole number ``>= low``.

    Raises ``ValueError`` (``TypeError`` for ``None`` and other non-numbers) that names the argument, the bound, the
    reason ``why`` when given, and the value passed. Whole floats such as ``2.0`` are accepted.

    Example:
        >>> require_int("hidden_dim", 64.0, 1)
        64
        >>> require_int("ensemble_size", 1, 2, "a variance needs two models")
        Traceback (most recent call last):
        ValueError: ensemble_size must be an integer >= 2 (a variance needs two models), got 1
    """
    reason = f" ({why})" if why else ""
    try:
        whole = int(value) == value
    except TypeError:
        raise TypeError(f"{name} must be an integer >= {low}{reason}, got {value!r}") from None
    except (ValueError, OverflowError):  # a non-numeric string, inf
        raise ValueError(f"{name} must be an integer >= {low}{reason}, got {value!r}") from None
    if not whole or value < low:
        raise ValueError(f"{name} must be an integer >= {low}{reason}, got {value!r}")
    return int(value)


def usable_bounds(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Element-wise mask of the dimensions whose ``[low, high]`` can scale values.

    True where both bounds are finite, below :data:`BOUND_LIMIT` in magnitude, and ``high > low``.
    The encoders, :class:`ActionCodec` and the RND observation normalizer all use this one rule.

    Example:
        >>> usable_bounds(np.array([0.0, -np.inf, 0.0, 1.0]), np.array([1.0, 1.0, 1e9, 1.0])).tolist()
        [True, False, False, False]
    """
    return (np.isfinite(low) & np.isfinite(high) & (high > low)
            & (np.abs(low) < BOUND_LIMIT) & (np.abs(high) < BOUND_LIMIT))


def batch_size_of(obs: Mapping) -> int:
    """Leading dimension of the first array of an observation batch."""
    return int(_as_numpy(next(iter(obs.values()))).shape[0])


def validate_observations(
    obs: Mapping, observation_space: spaces.Dict, keys: Sequence[str], name: str = "observation",
    batch_size: int | None = None,
) -> dict[str, np.ndarray]:
    """Check a batch of observations and return ``{key: array}`` in storage dtype (see module rules)."""
    if not isinstance(obs, Mapping):
        raise ValueError(
            f"{name} must be a dict {{key: batched array}} with keys {list(keys)}, got {type(obs).__name__}. "
            "Fix: pass the Dict observation as the environment returns it (batched over envs)."
        )
    missing = [k for k in keys if k not in obs]
    if missing:
        raise ValueError(
            f"{name} lacks the modality keys {missing} (it has {list(obs)}). Fix: pass the full Dict "
            "observation; the reward was built for keys " f"{list(keys)}."
        )
    out: dict[str, np.ndarray] = {}
    b = batch_size
    for k in keys:
        space = observation_space.spaces[k]
        a = _as_numpy(obs[k])
        want = tuple(space.shape)
        if a.shape == want:
            raise ValueError(
                f"{name} key {k!r} has shape {a.shape}, the unbatched shape of its space: the reward "
                f"works on batches. Fix: add a batch axis, e.g. obs[{k!r}][None]."
            )
        if a.ndim != len(want) + 1 or tuple(a.shape[1:]) != want:
            raise ValueError(
                f"{name} key {k!r} has shape {a.shape}, expected (batch, *{want}) for space {space}. "
                "Fix: pass observations as the environment emits them, stacked along a first batch axis."
            )
        if b is None:
            b = a.shape[0]
        elif a.shape[0] != b:
            raise ValueError(
                f"{name} key {k!r} has batch size {a.shape[0]} but the batch has {b} rows. "
                "Fix: give every key (and the actions) the same number of rows."
            )
        sd = np.dtype(space.dtype)
        if np.issubdtype(sd, np.floating):
            if not np.issubdtype(a.dtype, np.floating):
                raise ValueError(
                    f"{name} key {k!r} has dtype {a.dtype} but its space is {sd}. "
                    f"Fix: convert it, e.g. obs[{k!r}].astype(np.{sd.name})."
                )
            a = a.astype(np.float32, copy=False)
            if not np.isfinite(a).all():
                raise ValueError(
                    f"{name} key {k!r} contains NaN or inf values. Fix: check the environment (or a "
                    "wrapper) for numerical blow-ups; rewards cannot score non-finite observations."
                )
        elif a.dtype != sd:
            raise ValueError(
                f"{name} key {k!r} has dtype {a.dtype} but its space is {sd}. Fix: pass the raw "
                f"{sd.name} values the environment emits (e.g. uint8 pixels in [0, 255], not floats "
                "in [0, 1])."
            )
        out[k] = a
    return out


def validate_actions(actions, action_space: spaces.Space, batch_size: int) -> np.ndarray:
    """Check a batch of actions; returns them in storage dtype (see module rules)."""
    a = _as_numpy(actions)
    if isinstance(action_space, spaces.Discrete):
        if a.shape == (batch_size, 1):
            a = a.reshape(batch_size)
        if a.shape != (batch_size,):
            raise ValueError(
                f"Discrete actions must have shape ({batch_size},), got {a.shape}. Fix: pass one integer "
                "action per transition."
            )
        if not (np.issubdtype(a.dtype, np.integer) or (np.issubdtype(a.dtype, np.floating) and np.all(a == np.round(a)))):
            raise ValueError(f"Discrete actions must be integers, got dtype {a.dtype}. Fix: cast with .astype(int).")
        a = a.astype(np.int64)
        lo, hi = int(action_space.start), int(action_space.start + action_space.n)
        if a.size and (a.min() < lo or a.max() >= hi):
            raise ValueError(
                f"Discrete actions must lie in [{lo}, {hi}), got range [{a.min()}, {a.max()}]. Fix: pass the "
                "actions the env's action space produces (mind its start)."
            )
        return a
    want = (batch_size, *action_space.shape)
    if a.shape != want:
        if a.size == int(np.prod(want)) and a.ndim >= 1 and a.shape[0] == batch_size:
            a = a.reshape(want)
        else:
            raise ValueError(
                f"actions must have shape {want} for {action_space}, got {a.shape}. Fix: stack one action "
                "per transition along the first axis."
            )
    if isinstance(action_space, spaces.Box):
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise ValueError(f"Box actions must be numeric, got dtype {a.dtype}. Fix: pass a float array.")
        a = a.astype(np.float32)
        if not np.isfinite(a).all():
            raise ValueError("actions contain NaN or inf. Fix: check the policy's outputs.")
        return a
    if isinstance(action_space, spaces.MultiDiscrete):
        a = a.astype(np.int64)
        start = np.asarray(action_space.start)
        if a.size and ((a < start).any() or (a >= start + action_space.nvec).any()):
            raise ValueError(
                f"MultiDiscrete actions out of range of the space's nvec: each must lie in [start, start + nvec) "
                f"with start={start.tolist()}, nvec={np.asarray(action_space.nvec).tolist()}, got range "
                f"[{a.min()}, {a.max()}]. Fix: pass the actions the env's action space produces."
            )
        return a
    if isinstance(action_space, spaces.MultiBinary):
        if a.size and not np.isin(a, (0, 1)).all():
            raise ValueError(
                f"MultiBinary actions must be 0 or 1, got values {np.unique(a)[:8].tolist()}. Fix: threshold "
                "probabilities, e.g. (p > 0.5).astype(np.int8)."
            )
        return a.astype(np.int8)
    raise TypeError(f"unsupported action space {action_space}: use Box, Discrete, MultiDiscrete or MultiBinary")


def to_tensor_dict(obs: Mapping[str, np.ndarray], device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """``{key: array}`` -> ``{key: tensor}`` on ``device`` (no copy on CPU when possible; pinned,
    asynchronous copies to a GPU: :func:`semi_reward.devices.to_device`)."""
    return {k: to_device(v, device) for k, v in obs.items()}
