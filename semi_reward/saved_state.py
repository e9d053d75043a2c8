"""What a reward saves and loads: its state, the options it was trained with, and its files.

:class:`SavedState` is the persistence half of :class:`semi_reward.base.IntrinsicReward` (which
inherits it): ``state_dict`` / ``load_state_dict``, ``save`` / ``load_file`` / ``load`` (the
constructor's arguments are saved, so ``IntrinsicReward.load(path)`` rebuilds the right class),
and the checks that refuse, changing nothing, a state of another class, format, observation space,
option or network shape. The file format, checksums and rebuilding are :mod:`semi_reward.persistence`'s.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Mapping
from typing import Any, Self

import torch
from gymnasium import spaces

from semi_reward.feature_cache import FeatureCache
from semi_reward.persistence import (
    RUNTIME_OPTIONS,
    check_reward_state,
    check_saved_spaces,
    plain_value,
    read_file,
    rebuild_reward,
    saved_hyperparameters,
    write_file,
)

__all__ = ["STATE_FORMAT", "SavedState"]

#: the format of :meth:`SavedState.state_dict`
STATE_FORMAT = 1


class SavedState:
    """State, options and files of a reward (mixed into :class:`semi_reward.base.IntrinsicReward`).

    It reads the reward's ``nets``, ``optimizer``, ``buffer``, ``generator``, counters and metrics,
    and the constructor arguments that ``IntrinsicReward.__new__`` keeps in ``_init_args``.
    """

    #: constructor kwargs that are not saved (e.g. callables); set them again after ``load``.
    unsaved_kwargs: tuple[str, ...] = ()

    def state_dict(self, include_buffer: bool = False) -> dict:
        """Everything needed to rebuild this reward: constructor args, nets, optimizer, counters, RNGs.

        ``include_buffer=True`` also stores the replay buffer's rows (large for image envs).
        """
        args, kwargs = self._init_args
        kwargs = {k: v for k, v in kwargs.items() if k not in self.unsaved_kwargs}
        kwargs["device"] = str(kwargs.get("device", "cpu"))
        return {
            "format": STATE_FORMAT,
            "class": f"{type(self).__module__}:{type(self).__qualname__}",
            "init_args": args,
            "init_kwargs": kwargs,
            "hyperparameters": self.hyperparameters(),
            "modality_spaces": self.modality_spaces(),
            "nets": {k: v.detach().cpu().clone() for k, v in self.nets.state_dict().items()},
            "optimizer": None if self.optimizer is None else self.optimizer.state_dict(),
            "counters": {"num_observed": self.num_observed, "num_updates": self.num_updates,
                         "since_train": self._since_train, "untrained": self._untrained},
            "metrics": dict(self._metrics),
            "generator": self.generator.get_state(),
            "buffer": self.buffer.state_dict(include_data=include_buffer),
            "extra": self._extra_state(),
            "feature_cache": self._feature_cache().state_dict() if include_buffer and self._feature_cache() else None,
        }

    def hyperparameters(self) -> dict[str, Any]:
        """Every constructor option with a plain value (number, string, bool, ``None``, tuples or lists
        of these) as this reward received it: passed, or the default of its class at the time.

        Saved with the state, so a file keeps the options it was trained with when a default
        changes later (:meth:`load` rebuilds with them, :meth:`check_state_dict` refuses a reward
        built otherwise).
        """
        passed = self._init_args[1]
        out: dict[str, Any] = {}
        for klass in type(self).__mro__:
            init = klass.__dict__.get("__init__")
            if init is None or klass is object:
                continue
            for name, p in inspect.signature(init).parameters.items():
                if name in out or name == "self" or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                    continue
                # the value in use (a subclass may set a base option's default itself), else as given
                value = getattr(self, name, passed.get(name, p.default))
                if not plain_value(value):
                    value = passed.get(name, p.default)
                if value is not inspect.Parameter.empty and plain_value(value):
                    out[name] = value
        return out

    def _feature_cache(self) -> FeatureCache | None:
        cache = getattr(self, "cache", None)
        return cache if isinstance(cache, FeatureCache) else None

    def modality_spaces(self) -> dict[str, spaces.Space]:
        """``{key: space}`` of the observation keys the reward reads (saved, and checked on load)."""
        return {k: self.observation_space.spaces[k] for k in self.modality_keys}

    def check_state_dict(self, state: Any, what: str = "the state") -> None:
        """Raise a clear error, changing nothing, when ``state`` cannot be loaded into this reward.

        Checks that ``state`` is a reward state (not a wrapper's), of this reward's class, format,
        observation space (the modality keys' spaces) and network shapes.
        """
        check_reward_state(state, what)
        mine = f"{type(self).__module__}:{type(self).__qualname__}"
        if state["class"] != mine:
            raise ValueError(
                f"{what} holds a {state['class']}, this reward is a {mine}. Fix: load it with "
                "semi_reward.IntrinsicReward.load(path), which rebuilds the saved class."
            )
        if state.get("format") != STATE_FORMAT:
            raise ValueError(
                f"unknown reward state format {state.get('format')!r} (this version reads format {STATE_FORMAT}). "
                "Fix: load a file written by IntrinsicReward.save / state_dict() of this semi_reward version."
            )
        check_saved_spaces(state.get("modality_spaces"), self.modality_spaces(), what)
        mine = self.hyperparameters()
        differ = {k: (v, mine[k]) for k, v in saved_hyperparameters(state).items()
                  if k in mine and k not in RUNTIME_OPTIONS and v != mine[k]}
        if differ:
            listed = ", ".join(f"{k}={saved!r} (here {have!r})" for k, (saved, have) in sorted(differ.items()))
            passing = ", ".join(f"{k}={saved!r}" for k, (saved, _) in sorted(differ.items()))
            raise ValueError(
                f"{what} was trained with {listed}. Fix: build the reward with {passing}, or rebuild it "
                "from the file with IntrinsicReward.load(path)."
            )
        capacity = (state.get("buffer") or {}).get("capacity", self.buffer.capacity)
        if int(capacity) != self.buffer.capacity:
            raise ValueError(
                f"{what} was saved with buffer_size={capacity}, this reward has {self.buffer.capacity}. Fix: "
                f"build the reward with buffer_size={capacity}, or rebuild it with IntrinsicReward.load(path)."
            )
        have = self.nets.state_dict()
        saved = state.get("nets")
        if not isinstance(saved, Mapping):
            raise ValueError(f"{what} has no network weights ('nets'). Fix: pass a state from state_dict().")
        missing, unexpected = sorted(set(have) - set(saved)), sorted(set(saved) - set(have))
        wrong = [f"{k}: saved {tuple(saved[k].shape)}, here {tuple(v.shape)}" for k, v in have.items()
                 if k in saved and tuple(getattr(saved[k], "shape", ())) != tuple(v.shape)]
        if missing or unexpected or wrong:
            details = "; ".join(filter(None, [
                f"missing {missing[:4]}" if missing else "", f"unexpected {unexpected[:4]}" if unexpected else "",
                f"shape mismatch {wrong[:4]}" if wrong else ""]))
            raise ValueError(
                f"{what} was saved by a {type(self).__name__} built with other options ({details}). Fix: build "
                "the reward with the options it was saved with, or rebuild it with IntrinsicReward.load(path)."
            )

    def load_state_dict(self, state: Mapping) -> None:
        """Restore :meth:`state_dict` into this (identically constructed) reward.

        The state is checked first (:meth:`check_state_dict`): a mismatch raises and changes nothing.
        """
        self.check_state_dict(state)
        self.nets.load_state_dict(state["nets"])
        if self.optimizer is not None and state.get("optimizer") is not None:
            self.optimizer.load_state_dict(state["optimizer"])
        c = state["counters"]
        self.num_observed, self.num_updates, self._since_train = (
            int(c["num_observed"]), int(c["num_updates"]), int(c["since_train"]))
        self._metrics = dict(state.get("metrics", {}))
        self.generator.set_state(state["generator"])
        self.buffer.load_state_dict(state["buffer"])
        self._untrained = min(int(c.get("untrained", 0)), len(self.buffer))
        self._load_extra_state(state.get("extra", {}))
        if state.get("feature_cache") is not None and self._feature_cache() is not None:
            self._feature_cache().load_state_dict(state["feature_cache"])  # type: ignore[union-attr]
        self.nets.eval()

    def save(self, path: str | os.PathLike, include_buffer: bool = False) -> None:
        """Write :meth:`state_dict` to one file, tagged ``"reward"`` with a checksum
        (:mod:`semi_reward.persistence`)."""
        write_file(path, "reward", self.state_dict(include_buffer=include_buffer))

    def load_file(self, path: str | os.PathLike) -> None:
        """Load a file :meth:`save` wrote into this (identically built) reward.

        Refuses, changing nothing, a damaged file, a wrapper's file, a file of another reward
        class or options, or one saved for another observation space.
        """
        state = read_file(path, "reward", f"{type(self).__name__}.load_file")
        self.check_state_dict(state, what=repr(os.fspath(path)))
        self.load_state_dict(state)

    @classmethod
    def load(cls, path: str | os.PathLike, device: str | torch.device | None = None, *,
             observation_space: spaces.Dict | None = None) -> Self:
        """Rebuild a saved reward (its own class) from ``path``; ``device`` overrides the saved one.

        Args:
            path: a file written by :meth:`save` (not a wrapper's ``save``: load that with
                ``wrapper.load(path)``).
            device: where to put the rebuilt reward (default: the saved device).
            observation_space: when given, the env's observation space: a file saved for other
                observations is refused.

        The file is unpickled (it holds the Gymnasium spaces): load only files you trust.
        """
        what = repr(os.fspath(path))
        state = read_file(path, "reward", f"{cls.__name__}.load")
        check_reward_state(state, what)
        if observation_space is not None:
            keys = state.get("modality_spaces")
            if isinstance(keys, Mapping):
                have = {k: observation_space.spaces.get(k) for k in keys} if isinstance(observation_space, spaces.Dict) else {}
                check_saved_spaces(keys, have, what)
        return cls.from_state(state, device, what=what)

    @classmethod
    def from_state(cls, state: Mapping, device: str | torch.device | None = None, *, what: str = "the state") -> Self:
        """Rebuild a reward from a saved state (a file's, or the one inside a wrapper's file)."""
        obj = rebuild_reward(state, cls, device, what=what)
        obj.check_state_dict(state, what)
        obj.load_state_dict(state)
        return obj

    def _extra_state(self) -> dict:
        """A subclass's own state to save beside the base's (e.g. a reference batch)."""
        return {}

    def _load_extra_state(self, state: Mapping) -> None:  # noqa: B027
        """Restore what :meth:`_extra_state` saved."""
