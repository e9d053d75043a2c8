"""Checkpoints of a ``semi-explore`` run, so that an interrupted run resumes where it stopped.

A checkpoint is taken at an iteration boundary (after PPO's update, before the next rollout) and
holds what the next iterations depend on: the agent's parameters and optimizer, the reward model
with its optimizer, replay buffer, RNG and normalizers, SEMI's lagged policy pi_r, the global RNG
states (torch, numpy, random), SB3's counters, the progress rows and the episodes in progress.

The envs' own state: envs that save their state (:mod:`semi_envs.env_state`: the Fetch ids and
the arcade games) are checkpointed by it, with their wrappers' counters and ``VecMonitor``'s
episode sums, so a resume costs O(1) env steps and the checkpoint does not grow with the run.
Other envs (ALE, ViZDoom, any env without the protocol, or ``--vec subproc``) are rebuilt by
**replaying** the recorded actions from the seeded reset, exact because every ``SEMI/`` env is
deterministic under ``reset(seed=...)``. Either way the restored observation is compared with the
saved one, and a mismatch raises instead of resuming into a different run.

This is the one module that touches Stable-Baselines3's private attributes (the model's counters
and rollout position, ``PolicySyncCallback``'s copy): :data:`SB3_VERSIONS` lists the versions it
was written against, and a test fails on any other.

Files, in ``<run>/checkpoint/``: ``state.pt`` (counters, RNG, rows, env states or actions), ``agent.pt``
(``model.get_parameters()``), ``reward.pt`` (the wrapper's file with the replay buffer). They are
written to ``checkpoint.tmp/`` and swapped in, so a kill while writing leaves the previous one.
"""

from __future__ import annotations

import json
import random
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from semi_envs.env_state import get_wrapped_state, has_state, set_wrapped_state
from semi_gym.vec_wrappers import ActionRecorder

__all__ = ["CHECKPOINT_FORMAT", "SB3_VERSIONS", "CheckpointCallback", "checkpoint_dir", "checkpoint_folder", "differing_options",
           "load_checkpoint", "restore_agent", "restore_envs", "save_checkpoint", "swap_in"]

#: the layout of ``state.pt`` that this version writes and reads
CHECKPOINT_FORMAT = 2
#: the Stable-Baselines3 versions whose private attributes this module reads and writes
SB3_VERSIONS = ("2.9.2",)


def checkpoint_dir(out: Path) -> Path:
    """``<out>/checkpoint``: the run's latest checkpoint."""
    return Path(out) / "checkpoint"


#: Options that say how a run is watched or where it goes, not what it computes.
_NOT_THE_RUN = frozenset({"out", "progress", "verbose", "resume", "overwrite", "tensorboard", "video"})


def differing_options(saved: Mapping[str, Any], config: Mapping[str, Any]) -> list[str]:
    """The options (sorted) in which two run configurations differ, compared as JSON, apart from :data:`_NOT_THE_RUN`."""
    a, b = json.loads(json.dumps(dict(saved))), json.loads(json.dumps(dict(config)))
    return sorted(k for k in set(a) | set(b) if k not in _NOT_THE_RUN and a.get(k) != b.get(k))


def checkpoint_folder(out: Path) -> Path | None:
    """The folder of the run's latest complete checkpoint, or ``None`` when it has none."""
    folder = checkpoint_dir(out)
    if (folder / "state.pt").exists():
        return folder
    old = folder.with_name("checkpoint.old")  # killed between the two renames
    return old if (old / "state.pt").exists() else None


def _copy_obs(obs: Any) -> Any:
    if isinstance(obs, Mapping):
        return {k: np.array(v, copy=True) for k, v in obs.items()}
    return np.array(obs, copy=True)


def _obs_equal(a: Any, b: Any) -> bool:
    if isinstance(a, Mapping):
        return isinstance(b, Mapping) and set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


def save_checkpoint(out: Path, *, model: Any, env: Any, recorder: ActionRecorder, exploration: Any,
                    sync: Any, config: Mapping[str, Any]) -> Path:
    """Write the run's checkpoint (atomically replacing the previous one) and return its folder."""
    final = checkpoint_dir(out)
    tmp = final.with_name("checkpoint.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    state = {
        "format": CHECKPOINT_FORMAT,
        "config": dict(config),
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "ep_info_buffer": list(model.ep_info_buffer or []),
        "ep_success_buffer": list(model.ep_success_buffer or []),
        "last_obs": _copy_obs(model._last_obs),
        "last_episode_starts": np.array(model._last_episode_starts, copy=True),
        "train_log": {k: v for k, v in model.logger.name_to_value.items() if k.startswith("train/")},
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate()},
        "env_state": (env_state := _env_state(recorder)),
        "actions": None if env_state is not None or not recorder.actions else np.stack(recorder.actions),
        "env_obs": _copy_obs(recorder.last_obs),
        "exploration": exploration.state(),
        "sync": None if sync is None or sync._copy is None else {
            "copy": {k: v.detach().clone() for k, v in sync._copy.state_dict().items()},
            "last_sync": int(sync._last_sync), "n_syncs": int(sync.n_syncs)},
    }
    if env_state is not None:
        recorder.actions.clear()  # the states stand for them: memory and files stay O(1) in the run's length
    torch.save(state, tmp / "state.pt")
    torch.save(model.get_parameters(), tmp / "agent.pt")
    if callable(getattr(env, "save", None)):
        env.save(tmp / "reward.pt", include_buffer=True)
    swap_in(tmp, final)
    return final


def swap_in(tmp: Path, final: Path) -> None:
    """Make the complete folder ``tmp`` the folder ``final``, two renames that a kill at any point
    leaves readable: ``final`` or, between the renames, ``final.old`` (:func:`checkpoint_folder`)."""
    old = final.with_name(f"{final.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)


def load_checkpoint(out: Path, config: Mapping[str, Any]) -> dict[str, Any] | None:
    """The run's checkpoint state, or ``None`` when there is none.

    Raises:
        ValueError: if the checkpoint was written by a run with another configuration (the fix:
            delete the folder or rerun with the same options).
    """
    folder = checkpoint_folder(out)
    if folder is None:
        return None
    state = torch.load(folder / "state.pt", weights_only=False)
    if state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{folder} holds a checkpoint of format {state.get('format')!r}, this version reads "
                         f"{CHECKPOINT_FORMAT}. Fix: delete {folder} to start the run afresh.")
    diff = differing_options(state["config"], config)
    if diff:
        changes = ", ".join(f"{k}: {state['config'].get(k)!r} -> {config.get(k)!r}" for k in diff[:5])
        raise ValueError(
            f"{folder} was written by a run with other options ({changes}). Fix: rerun with the same "
            f"options, or delete {folder} (or pass another --out) to start afresh."
        )
    state["folder"] = folder
    return state


def _vec_chain(recorder: ActionRecorder) -> tuple[Any, Any]:
    """``(VecMonitor, DummyVecEnv)`` below the recorder, or ``None`` for what is not there."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    monitor = dummy = None
    venv = recorder.venv
    while venv is not None:
        monitor = venv if isinstance(venv, VecMonitor) else monitor
        dummy = venv if isinstance(venv, DummyVecEnv) else dummy
        venv = getattr(venv, "venv", None)
    return monitor, dummy


def _env_state(recorder: ActionRecorder) -> dict[str, Any] | None:
    """The envs' states and the monitor's episode sums, when every env saves its state; else ``None``."""
    monitor, dummy = _vec_chain(recorder)
    if monitor is None or dummy is None or not all(has_state(e) for e in dummy.envs):
        return None
    return {"envs": [get_wrapped_state(e) for e in dummy.envs],
            "monitor": {"episode_returns": monitor.episode_returns.copy(),
                        "episode_lengths": monitor.episode_lengths.copy(), "episode_count": monitor.episode_count}}


def restore_envs(env: Any, recorder: ActionRecorder, state: Mapping[str, Any]) -> str:
    """Bring the envs to the checkpoint: from their saved states, or by replaying its actions
    through ``env`` (not training); returns how (``"states"`` or ``"replay"``).

    ``env`` is the wrapper stack above ``recorder`` (the reward wrapper, if any): a replay scores
    the replayed steps with training off; then its reward model, buffer and normalizers are
    loaded from the checkpoint.

    Raises:
        RuntimeError: if the restored observation differs from the saved one.
    """
    trainable = hasattr(env, "train") and not callable(env.train)
    if trainable:
        env.train = False
    env.reset()
    saved = state.get("env_state")
    if saved is not None:
        monitor, dummy = _vec_chain(recorder)
        restored = [set_wrapped_state(e, s) for e, s in zip(dummy.envs, saved["envs"], strict=True)]
        obs = {k: np.stack([o[k] for o in restored]) for k in restored[0]} if isinstance(restored[0], Mapping) \
            else np.stack(restored)
        for key, value in saved["monitor"].items():
            setattr(monitor, key, np.array(value, copy=True) if isinstance(value, np.ndarray) else value)
        recorder.last_obs = _copy_obs(state["env_obs"])
        if callable(getattr(env, "resume_at", None)):
            env.resume_at(state["env_obs"], state["last_episode_starts"])  # SB3's flags: O_t began an episode
        how, steps = "states", 0
    else:
        recorded = list(state["actions"]) if state["actions"] is not None else []
        for actions in recorded:
            env.step(actions)
        obs, how, steps = recorder.last_obs, "replay", len(recorded)
        recorder.actions = recorded
    if not _obs_equal(obs, state["env_obs"]):
        raise RuntimeError(
            f"Restoring the envs ({how}{f' of {steps} recorded steps' if steps else ''}) did not reproduce the "
            "checkpoint's observation: an env of this run is not deterministic under reset(seed=...), so it cannot "
            f"resume exactly. Fix: delete {state['folder']} to rerun from the start."
        )
    if trainable:
        env.load(state["folder"] / "reward.pt")
        env.train = True
    return how


def restore_agent(model: Any, state: Mapping[str, Any]) -> None:
    """Load the agent's parameters, optimizer, counters and SB3's rollout position from a checkpoint."""
    model.set_parameters(torch.load(state["folder"] / "agent.pt", weights_only=False), exact_match=True)
    model.num_timesteps = int(state["num_timesteps"])
    model._n_updates = int(state["n_updates"])
    model._episode_num = int(state["episode_num"])
    model._last_obs = _copy_obs(state["last_obs"])
    model._last_episode_starts = np.array(state["last_episode_starts"], copy=True)
    from collections import deque

    model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=model._stats_window_size)


class CheckpointCallback(BaseCallback):
    """Checkpoints every ``every`` iterations; on a resumed run, restores what lives in callbacks.

    Place it after :class:`semi_reward.sb3.PolicySyncCallback` (whose start-of-training copy of
    the policy it overwrites with the saved pi_r) and after the :class:`ExplorationCallback`.

    Args:
        every: iterations between checkpoints (0: never).
        save: called with no arguments to write a checkpoint.
        resumed: the loaded checkpoint state when resuming, else ``None``.
        sync: the run's ``PolicySyncCallback`` or ``None``.
        stop_requested: called at every iteration boundary; when it returns ``True`` a checkpoint
            is written there and training stops (``stopped`` is then ``True``).
    """

    def __init__(self, every: int, save: Any, exploration: Any, resumed: Mapping[str, Any] | None = None,
                 sync: Any = None, stop_requested: Any = None) -> None:
        super().__init__()
        self.stop_requested = stop_requested or (lambda: False)
        self.stopped = False
        self.every = int(every)
        self.save = save
        self.exploration = exploration
        self.resumed = resumed
        self.sync = sync
        self._saved_at = len(resumed["exploration"]["rows"]) if resumed else 0

    def _on_training_start(self) -> None:
        state = self.resumed
        if state is None:
            return
        if self.sync is not None and state["sync"] is not None:
            self.sync._copy.load_state_dict(state["sync"]["copy"])
            self.sync._last_sync = state["sync"]["last_sync"]
            self.sync.n_syncs = state["sync"]["n_syncs"]
        for key, value in state["train_log"].items():
            self.model.logger.record(key, value)
        rng = state["rng"]  # last, so nothing above draws from the restored streams
        torch.set_rng_state(rng["torch"])
        np.random.set_state(rng["numpy"])
        random.setstate(rng["random"])

    def _on_rollout_start(self) -> None:
        done = len(self.exploration.rows)
        due = self.every and done and done % self.every == 0
        self.stopped = bool(self.stop_requested())
        if (due or self.stopped) and done != self._saved_at:
            self.save()
            self._saved_at = done

    def _on_step(self) -> bool:
        return not self.stopped  # the one step taken after a stop's checkpoint is discarded with the run
