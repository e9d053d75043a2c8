"""Files written by ``save``: a kind tag, a checksum, and clear errors for the wrong or a damaged file;
rebuilding a reward from its state, and the checks a state passes before it is loaded.

Two kinds of file exist:

* ``"reward"``: :meth:`semi_reward.IntrinsicReward.save` (any reward, a
  :class:`~semi_reward.CombinedReward` included); read back with
  :meth:`IntrinsicReward.load(path) <semi_reward.IntrinsicReward.load>` (rebuilds the reward) or
  ``reward.load_file(path)`` (into an existing, identically built reward);
* ``"wrapper"``: ``save`` of the env wrappers (:class:`~semi_reward.wrappers.IntrinsicRewardWrapper`,
  :class:`~semi_reward.wrappers.VectorIntrinsicRewardWrapper`,
  :class:`~semi_reward.sb3.VecIntrinsicReward`): the reward plus the reward normalizers; read back
  with ``wrapper.load(path)``.

A file is ``torch.save({"semi_reward_file": kind, "file_format": 2, "sha256": digest, "state": ...})``.
The digest covers every tensor and array of the state (network weights, optimizer moments,
buffer rows, RNG states) and its numbers and strings, so a flipped byte in the weights is caught
on load instead of being loaded silently. Files written before the tag existed (a bare state
dict) still load, without the check.

The files are unpickled (they hold the Gymnasium spaces): load only files you trust.

Example:
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "x.pt")
    >>> write_file(path, "reward", {"format": 1, "class": "m:C", "nets": {"w": torch.ones(2)}})
    >>> read_file(path, "reward", "IntrinsicReward.load")["nets"]["w"].tolist()
    [1.0, 1.0]
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import inspect
import os
import pickle
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch

__all__ = ["FILE_FORMAT", "KINDS", "RUNTIME_OPTIONS", "DamagedFileError", "check_reward_state",
           "check_saved_spaces", "file_kind_of", "plain_value", "read_file", "rebuild_reward", "saved_hyperparameters",
           "state_digest", "write_file"]

R = TypeVar("R")

FILE_FORMAT = 2
#: what each file kind holds and how to read it back.
KINDS: dict[str, tuple[str, str]] = {
    "reward": ("an intrinsic reward written by IntrinsicReward.save()",
               "reward = semi_reward.IntrinsicReward.load(path) (then wrap it: "
               "IntrinsicRewardWrapper(env, reward)), or reward.load_file(path) into an identically built reward"),
    "wrapper": ("an env wrapper's reward and normalizers written by wrapper.save()",
                "wrapper.load(path) on an IntrinsicRewardWrapper / VectorIntrinsicRewardWrapper / "
                "VecIntrinsicReward built with the same reward spec"),
}


class DamagedFileError(ValueError):
    """A file that cannot be read, fails its checksum, or is not a semi_reward file."""


def _feed(h: Any, obj: Any) -> None:
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous().reshape(-1)
        h.update(f"T{t.dtype}{tuple(obj.shape)}".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    elif isinstance(obj, np.ndarray):
        if obj.dtype == object:
            h.update(b"O")
            for item in obj.reshape(-1):
                _feed(h, item)
        else:
            h.update(f"A{obj.dtype.str}{obj.shape}".encode())
            h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, Mapping):
        h.update(b"{")
        for k in sorted(obj, key=repr):
            h.update(repr(k).encode())
            _feed(h, obj[k])
        h.update(b"}")
    elif isinstance(obj, (list, tuple)):
        h.update(b"[")
        for item in obj:
            _feed(h, item)
        h.update(b"]")
    elif obj is None or isinstance(obj, (bool, int, float, str, bytes, np.generic)):
        h.update(f"{type(obj).__name__}:{obj!r}".encode())
    else:  # Gymnasium spaces and other objects: their type only (their repr need not be stable)
        h.update(f"<{type(obj).__module__}.{type(obj).__qualname__}>".encode())


def state_digest(state: Any) -> str:
    """SHA-256 (hex) over the tensors, arrays, numbers and strings of a (nested) state dict."""
    h = hashlib.sha256()
    _feed(h, state)
    return h.hexdigest()


def write_file(path: str | os.PathLike, kind: str, state: Mapping) -> None:
    """``torch.save`` ``state`` to ``path`` with its kind tag and checksum, atomically.

    The file is written to a temporary file beside ``path`` and renamed into place, so a write
    that fails halfway (a full disk, a kill) leaves the previous file at ``path`` as it was, and
    no temporary file behind.

    Raises:
        IsADirectoryError: ``path`` is a folder.
        PermissionError: the folder of ``path`` is not writable.
        FileNotFoundError: the folder of ``path`` does not exist.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown file kind {kind!r}; one of {sorted(KINDS)}")
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"cannot save to {str(target)!r}: it is a folder. Fix: name a file, e.g. "
                                f"{str(target / 'reward.pt')!r}.")
    folder = target.parent
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot save to {str(target)!r}: the folder {str(folder)!r} does not exist. "
                                "Fix: create it first, or save elsewhere.")
    if not os.access(folder, os.W_OK):
        raise PermissionError(f"cannot save to {str(target)!r}: the folder {str(folder)!r} is not writable. "
                              "Fix: save to a folder you can write to.")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save({"semi_reward_file": kind, "file_format": FILE_FORMAT, "sha256": state_digest(state),
                        "state": state}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def file_kind_of(obj: Any) -> str | None:
    """The kind of an unpickled file: ``"reward"``, ``"wrapper"`` (tagged or bare), else ``None``."""
    if isinstance(obj, Mapping):
        tag = obj.get("semi_reward_file")
        if tag is not None:
            return str(tag)
        if "class" in obj and "init_args" in obj:
            return "reward"
        if "reward" in obj and "normalizers" in obj:
            return "wrapper"
    return None


def read_file(path: str | os.PathLike, kind: str, caller: str) -> dict:
    """The state saved in ``path``, after checking it is an intact file of ``kind``.

    Args:
        path: the file.
        kind: ``"reward"`` or ``"wrapper"``: what ``caller`` reads.
        caller: the function reading it, named in the errors.

    Raises:
        FileNotFoundError: no such file.
        DamagedFileError: the file is empty, truncated, corrupted (checksum mismatch), or not a
            semi_reward file.
        ValueError: the file is intact but of the other kind (the message says what to call).
    """
    if not os.path.exists(path):
        raise FileNotFoundError(f"{caller}: no such file {os.fspath(path)!r}")
    fix = "Fix: save it again (reward.save(path) or wrapper.save(path)) or load an intact copy."
    if os.path.getsize(path) == 0:
        raise DamagedFileError(f"{caller}: {os.fspath(path)!r} is empty (0 bytes), not a saved reward. {fix}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=False)
    except (RuntimeError, EOFError, OSError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError,
            KeyError, AttributeError, ImportError, TypeError, IndexError, UnicodeDecodeError) as err:
        raise DamagedFileError(
            f"{caller}: cannot read {os.fspath(path)!r}: it is truncated, corrupted or not a torch file "
            f"({type(err).__name__}: {str(err)[:200]}). {fix}"
        ) from err
    got = file_kind_of(obj)
    if got is None or got not in KINDS:
        what = type(obj).__name__ if not isinstance(obj, Mapping) else f"a dict with keys {sorted(map(str, obj))[:8]}"
        raise DamagedFileError(
            f"{caller}: {os.fspath(path)!r} is not a file written by semi_reward (it holds {what}). "
            "Fix: pass a file written by IntrinsicReward.save() or a reward wrapper's save()."
        )
    if got != kind:
        raise ValueError(
            f"{caller}: {os.fspath(path)!r} holds {KINDS[got][0]}, not {KINDS[kind][0]}. "
            f"Fix: read it with {KINDS[got][1]}."
        )
    if "semi_reward_file" not in obj:
        raise DamagedFileError(
            f"{caller}: {os.fspath(path)!r} holds a bare state without the semi_reward file tag and "
            f"checksum (a torch.save of a state_dict?). {fix}"
        )
    if int(obj.get("file_format", -1)) > FILE_FORMAT:
        raise ValueError(
            f"{caller}: {os.fspath(path)!r} has file format {obj.get('file_format')}, newer than this "
            f"semi_reward reads ({FILE_FORMAT}). Fix: upgrade semi-gym."
        )
    state = obj.get("state")
    if not isinstance(state, Mapping) or state_digest(state) != obj.get("sha256"):
        raise DamagedFileError(
            f"{caller}: {os.fspath(path)!r} fails its checksum: its contents (weights, optimizer or "
            f"counters) changed after it was written. Nothing was loaded. {fix}"
        )
    return dict(state)


#: Constructor options that change where or how fast a reward runs, not its numbers: a state may
#: be loaded into a reward built with other values of these.
RUNTIME_OPTIONS = frozenset({"device", "num_threads", "autocast", "seed", "metadata"})

def plain_value(value: Any) -> bool:
    """Whether ``value`` is kept among a state's hyperparameters: None, a number, a string, or a
    tuple or list of those."""
    if value is None or isinstance(value, bool | int | float | str):
        return True
    return isinstance(value, tuple | list) and all(plain_value(v) for v in value)


def saved_hyperparameters(state: Mapping[str, Any]) -> dict[str, Any]:
    """The options a saved reward state was trained with: its ``hyperparameters`` (every option,
    defaults included, so that a changed default cannot change what a saved reward computes), or
    for a hand-made state without them its passed ``init_kwargs``."""
    if isinstance(state.get("hyperparameters"), Mapping):
        return dict(state["hyperparameters"])
    return {k: v for k, v in dict(state.get("init_kwargs") or {}).items() if plain_value(v)}


def rebuild_reward(spec: Mapping[str, Any], base: type[R], device: str | torch.device | None = None, *,
                   what: str = "the saved state") -> R:
    """Construct (untrained) the reward a :meth:`IntrinsicReward.state_dict` describes.

    ``spec`` needs ``"class"`` (``"module:QualName"``), ``"init_args"`` and ``"init_kwargs"``;
    ``device``, when given, overrides the saved one. The class must be a subclass of ``base``.
    Used by :meth:`IntrinsicReward.load` and by :class:`semi_reward.CombinedReward` for its terms.
    """
    module, _, qualname = str(spec["class"]).partition(":")
    klass: Any = importlib.import_module(module)
    for part in qualname.split("."):
        klass = getattr(klass, part)
    if not (isinstance(klass, type) and issubclass(klass, base)):
        raise TypeError(f"{what} holds a {spec['class']}, not a {base.__name__}")
    accepted = {name for k in klass.__mro__ if "__init__" in k.__dict__ and k is not object
                for name in inspect.signature(k.__dict__["__init__"]).parameters}
    # the options it was trained with, also those that were defaults then (a default may have changed)
    kwargs = {k: v for k, v in saved_hyperparameters(spec).items() if k in accepted and k not in RUNTIME_OPTIONS}
    kwargs.update(spec["init_kwargs"])
    if device is not None:
        kwargs["device"] = device
    return klass(*spec["init_args"], **kwargs)


def check_reward_state(state: Any, what: str) -> None:
    """Raise when ``state`` is not a reward state (e.g. a wrapper's state or something else)."""
    if isinstance(state, Mapping) and "reward" in state and "normalizers" in state:
        raise ValueError(
            f"{what} is an env wrapper's state (reward + normalizers, written by wrapper.save()), not a "
            "reward's. Fix: load it with wrapper.load(path) on an IntrinsicRewardWrapper / "
            "VectorIntrinsicRewardWrapper / VecIntrinsicReward, or pass state['reward'] here."
        )
    if not (isinstance(state, Mapping) and "class" in state and "init_args" in state):
        raise ValueError(
            f"{what} is not a reward state (got {type(state).__name__}). Fix: pass what "
            "IntrinsicReward.state_dict() returned, or load files with IntrinsicReward.load(path)."
        )


def check_saved_spaces(saved: Any, have: Mapping[str, Any], what: str) -> None:
    """Raise when the saved modality spaces differ from this reward's (``saved`` None: not recorded)."""
    if not isinstance(saved, Mapping):
        return
    if list(saved) != list(have) or any(have[k] != saved[k] for k in saved):
        diff = [f"{k!r}: saved {saved.get(k)}, here {have.get(k)}" for k in dict.fromkeys([*saved, *have])
                if saved.get(k) is None or have.get(k) is None or saved.get(k) != have.get(k)]
        raise ValueError(
            f"{what} was saved for other observations ({'; '.join(diff[:4])}). Fix: load it into a reward "
            "built for the env it was trained on (same observation keys, shapes and dtypes, e.g. the "
            "same image_size and frame stack)."
        )
