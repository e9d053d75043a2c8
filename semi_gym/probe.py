"""The reward probe: where is each intrinsic reward high, and does it learn at its defaults?

``semi-probe`` (or ``python -m semi_gym.probe``) answers, for one environment and a list of
rewards, the two questions to ask of any intrinsic reward before an agent is trained on it:

1. **Which steps does it score high?** It collects ``train_steps + heldout_steps`` env steps with a
   uniform random policy (Fetch envs: optionally a scripted policy that drives the gripper into the
   object in a share of the episodes, ``--scripted``), trains every reward online on the first
   ``train_steps`` **exactly as the wrappers do** (:class:`semi_reward.wrappers.common.RewardMixer`:
   score, store, train when due, normalize, step by step over ``num_envs`` envs; the fake
   transitions of ``NEXT_STEP`` autoresets are neither scored nor stored), then scores the held-out
   steps with the trained, frozen reward. For every reward component and every event flag the env
   reports it writes the mean reward on flagged and unflagged steps, their ratio and the AUC (the
   probability that a flagged step scores above an unflagged one; 0.5 = no signal, ties count one
   half).
2. **Does it learn?** The number of gradient steps, the wall time, and for SEMI the alignment
   accuracy (cross-modal retrieval among ``batch_size`` held-out observations) against chance.

Event flags (of the transition's **new** observation, the one the rewards score):

==========================  ==========================================================================
comparison                  flagged steps vs the others
==========================  ==========================================================================
``interaction``             Fetch: a gripper finger touched an object during the step (``info``)
``object moved``            Fetch: an object lies 2 cm or more (table plane) from where the episode
                            placed it (``info["object_moved"]``)
``after touch``             Fetch: any step from the episode's first touch on (``info["episode_interaction"]``)
``gripper out of view``     Fetch: the gripper's grip site projects outside the image (``info["gripper_in_view"]``)
``gripper away``            Fetch: the grip site is 15 cm or more from where the episode started it
                            (``info["gripper_travel"]``; every episode starts it at the same place, so
                            this asks whether a reward pays for leaving the most visited states)
``audible vs silent``       the new audio window is not exactly silent, vs silent steps
``touching vs sounded``     Fetch with sound (``-RGBDA``): among sounded steps, those where a finger
                            touched an object vs the others (the fingers on the table, the block
                            sliding or falling)
``event:<name>``            an arcade game's event of that type happened in the step (``info``)
``incongruent vs congruent``  among steps with a sounded event (audible, or made silent by the knob):
                            the incongruity knob swapped or dropped a sound (``info["incongruent"]``),
                            vs congruent ones
``..., same sound``         the same, counting only pairs of steps whose new audio windows are identical
                            (a swapped sound against the same sound where it belongs)
==========================  ==========================================================================

Outputs in ``--out`` (default ``runs/probe/<env>``): ``probe.csv`` (one row per seed, reward,
component and comparison), ``runs.csv`` (one row per seed and reward: gradient steps, wall times,
alignment accuracy), ``probe.png`` (AUC per comparison and component, mean and the seeds), and
``probe.json`` (both tables). Each (seed, reward) result is also kept in ``parts/``, so a rerun
skips what is finished.


Why it is long: the probe is one command (collection, training exactly as the wrappers do, the
statistics of every flag, the tables and the figure) whose parts share its data layout
(:class:`Rollout`); the rewards and envs it probes are the libraries'.
Example:
    >>> import tempfile
    >>> from semi_gym.probe import main
    >>> with tempfile.TemporaryDirectory() as d:  # doctest: +SKIP
    ...     result = main(["--env", "SEMI/Paddle-AV-v0", "--rewards", "semi-pa", "--quick", "--out", d])
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semi_gym.allocator import reuse_freed_memory
from semi_gym.cli import json_object
from semi_gym.outputs import replaced, write_csv, write_text

__all__ = ["ProbeConfig", "Rollout", "auc", "collect", "compare", "fetch_scripted_action", "main", "record_flags", "run_probe",
           "view_footprint"]

QUICK = {"train_steps": 768, "heldout_steps": 256, "num_envs": 4}

#: The ``gripper away`` flag: the grip site at least this far (metres) from its episode start.
GRIPPER_AWAY = 0.15


@dataclass
class ProbeConfig:
    """What :func:`run_probe` measures (the command line's options)."""

    env: str = "SEMI/Paddle-AV-v0"
    rewards: list[str] = field(default_factory=lambda: ["semi-pa", "icm", "disagreement", "rnd"])
    seeds: list[int] = field(default_factory=lambda: [0])
    train_steps: int = 10_000
    heldout_steps: int = 2_000
    num_envs: int = 8
    scripted: float = 0.0
    frame_stack: int = 1
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    reward_kwargs: dict[str, Any] = field(default_factory=dict)
    out: str = ""
    num_threads: int = 1

    def validate(self) -> None:
        for name in ("train_steps", "heldout_steps", "num_envs"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.train_steps < self.num_envs or self.heldout_steps < self.num_envs:
            raise ValueError("--train-steps and --heldout-steps must each be at least --num-envs")
        if not 0.0 <= self.scripted <= 1.0:
            raise ValueError(f"--scripted is a share of episodes in [0, 1], got {self.scripted}")
        if not self.rewards:
            raise ValueError("--rewards names no reward; e.g. --rewards semi-pa,icm")
        if int(self.frame_stack) < 1:
            raise ValueError(f"--frame-stack must be >= 1, got {self.frame_stack}")
        from semi_gym.envs import check_env_id, check_env_kwargs
        from semi_reward.registry import parse_spec

        for spec in self.rewards:
            parse_spec(spec)
        check_env_id(self.env)
        check_env_kwargs(self.env, self.env_kwargs)

    @property
    def out_dir(self) -> Path:
        return Path(self.out) if self.out else Path("runs") / "probe" / self.env.replace("/", "_")


# ------------------------------------------------------------------------------------ collection
@dataclass
class Rollout:
    """``T`` steps of ``B`` envs: observations ``obs[key]`` of shape ``(T + 1, B, ...)``.

    Transition ``t`` of env ``b`` is ``(obs[t, b], actions[t, b], obs[t + 1, b])``; it is a real
    transition where ``valid[t, b]`` (``False``: the fake reset step of a ``NEXT_STEP`` autoreset).
    ``flags[name]`` ``(T, B)`` bool describe the new observation ``obs[t + 1]``.
    """

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    valid: np.ndarray
    flags: dict[str, np.ndarray]

    def split(self, t: int) -> tuple[Rollout, Rollout]:
        """The first ``t`` steps and the rest."""
        def part(s: slice, o: slice) -> Rollout:
            return Rollout({k: v[o] for k, v in self.obs.items()}, self.actions[s], self.valid[s],
                           {k: v[s] for k, v in self.flags.items()})
        return part(slice(0, t), slice(0, t + 1)), part(slice(t, None), slice(t, None))

    def starts(self) -> np.ndarray:
        """``(T + 1, B)``: whether ``obs[t]`` is an episode's first observation (the rollout's first is)."""
        is_start = np.zeros((self.valid.shape[0] + 1, self.valid.shape[1]), bool)
        is_start[0] = True
        is_start[1:] = ~self.valid  # a fake (reset) step returns the next episode's first observation
        return is_start

    def stacked(self, k: int) -> Rollout:
        """Each observation as its episode's last ``k`` observations, oldest first (``(T + 1, B, k, ...)``).

        Frames before an episode's first observation repeat it, as
        ``gymnasium.wrappers.FrameStackObservation(env, k, padding_type="reset")`` does.
        """
        t_len, b = self.valid.shape[0] + 1, self.valid.shape[1]
        is_start = self.starts()
        start = np.maximum.accumulate(np.where(is_start, np.arange(t_len)[:, None], 0), axis=0)
        times = np.maximum(np.arange(t_len)[:, None, None] - np.arange(k - 1, -1, -1)[None, None, :], start[:, :, None])
        envs = np.arange(b)[None, :, None]
        obs = {key: v[times, envs] for key, v in self.obs.items()}
        return Rollout(obs, self.actions, self.valid, self.flags)

    def transitions(self) -> tuple[dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The valid transitions as flat batches in time order: ``(obs, actions, next_obs, flags)``."""
        t, b = np.nonzero(self.valid)
        obs = {k: v[t, b] for k, v in self.obs.items()}
        nxt = {k: v[t + 1, b] for k, v in self.obs.items()}
        return obs, self.actions[t, b], nxt, {k: v[t, b] for k, v in self.flags.items()}

    def episodes(self) -> Any:
        """The :meth:`transitions`' episodes (:class:`semi_reward.Episodes`): env ``b`` is stream ``b``."""
        from semi_reward import Episodes

        t, b = np.nonzero(self.valid)
        return Episodes(b, self.starts()[t, b])


def fetch_scripted_action(env: Any, rng: np.random.Generator, phase: np.ndarray) -> np.ndarray:
    """A noisy P-controller that brings the fingers to the object and pushes through it."""
    sim = env.unwrapped.sim
    grip = sim._utils.get_site_xpos(sim.model, sim.data, "robot0:grip")
    obj = sim._utils.get_site_xpos(sim.model, sim.data, "object0")
    target = obj + phase
    act = np.zeros(env.action_space.shape, np.float32)
    act[:3] = np.clip((target - grip) * 10.0 + rng.normal(0.0, 0.3, 3), -1.0, 1.0)
    act[3:] = rng.uniform(-1.0, 1.0, act.shape[0] - 3)
    return act


def collect(env_id: str, steps: int, num_envs: int, seed: int, *, env_kwargs: Mapping[str, Any] | None = None,
            scripted: float = 0.0) -> Rollout:
    """Step ``num_envs`` envs for ``ceil(steps / num_envs)`` vector steps with a random (or scripted) policy.

    The vector env is ``gymnasium.make_vec`` (the id's batched ``vector_entry_point`` where it has
    one, else ``SyncVectorEnv``) in ``NEXT_STEP`` autoreset mode, reset with ``seed``; the random
    actions come from the action space seeded with ``seed``. ``scripted`` (Fetch ids with an
    object only) is the share of episodes that follow :func:`fetch_scripted_action`.
    """
    import gymnasium as gym

    import semi_envs  # noqa: F401  (registers the SEMI/ ids)

    vec = gym.make_vec(env_id, num_envs=num_envs, **dict(env_kwargs or {}))
    try:
        vec.action_space.seed(seed)
        rng = np.random.default_rng(seed)
        first, _ = vec.reset(seed=seed)
        n_steps = -(-steps // num_envs)
        keys = list(first)
        obs = {k: np.empty((n_steps + 1, *np.asarray(first[k]).shape), np.asarray(first[k]).dtype) for k in keys}
        for k in keys:
            obs[k][0] = first[k]
        actions = np.empty((n_steps, *vec.action_space.shape), vec.action_space.dtype)
        valid = np.ones((n_steps, num_envs), bool)
        flags: dict[str, np.ndarray] = {}
        meta = vec.metadata.get("modalities") or {}
        audio_key = next((k for k, kind in meta.items() if kind == "audio"), None)
        envs = getattr(vec, "envs", None)
        script = scripted > 0 and envs is not None and hasattr(envs[0].unwrapped, "sim") \
            and envs[0].unwrapped.sim.has_object
        if scripted > 0 and not script:
            raise ValueError(f"--scripted needs a Fetch id with an object, not {env_id}")
        scripted_ep = rng.random(num_envs) < scripted
        phase = np.zeros((num_envs, 3))
        resetting = np.zeros(num_envs, bool)
        for t in range(n_steps):
            act = np.asarray(vec.action_space.sample())
            if script:
                for i in np.flatnonzero(scripted_ep):
                    act[i] = fetch_scripted_action(envs[i], rng, phase[i])
            actions[t] = act
            valid[t] = ~resetting
            nxt, _, term, trunc, info = vec.step(act)
            for k in keys:
                obs[k][t + 1] = nxt[k]
            record_flags(flags, info, t, n_steps, num_envs)
            if audio_key is not None:
                window = np.asarray(nxt[audio_key]).reshape(num_envs, -1, np.asarray(nxt[audio_key]).shape[-1])[:, -1]
                flags.setdefault("audible", np.zeros((n_steps, num_envs), bool))[t] = np.abs(window).max(-1) > 0
            resetting = np.logical_or(term, trunc)
            if script:  # a new draw for the episodes that start next step
                redraw = np.flatnonzero(resetting)
                scripted_ep[redraw] = rng.random(redraw.size) < scripted
                phase[redraw] = rng.normal(0.0, 0.02, (redraw.size, 3))
    finally:
        vec.close()
    return Rollout(obs, actions, valid, flags)


def record_flags(flags: dict[str, np.ndarray], info: Mapping[str, Any], t: int, n_steps: int, num_envs: int) -> None:
    """Step ``t``'s event flags (the module's table) from a vector env's ``info`` into ``flags``."""

    def put(name: str, values: Any) -> None:
        flags.setdefault(name, np.zeros((n_steps, num_envs), bool))[t] = np.asarray(values, bool)

    if "interaction" in info:
        put("interaction", info["interaction"])
    if "episode_interaction" in info:
        put("after touch", info["episode_interaction"])
    if "object_moved" in info:
        put("object moved", info["object_moved"])
    if "gripper_in_view" in info:
        put("gripper out of view", ~np.asarray(info["gripper_in_view"], bool))
    if "gripper_travel" in info:
        put("gripper away", np.asarray(info["gripper_travel"], float) >= GRIPPER_AWAY)
    if "incongruent" in info:
        put("incongruent", info["incongruent"])
    events = info.get("events")
    if events is not None:
        any_event = np.zeros(num_envs, bool)
        for i, names in enumerate(events):
            for name in names or ():
                flags.setdefault(f"event:{name}", np.zeros((n_steps, num_envs), bool))[t, i] = True
                any_event[i] = True
        put("event", any_event)


# ------------------------------------------------------------------------------------ statistics
def auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for the ``positive`` mask (ties count one half).

    Example:
        >>> auc(np.array([1.0, 2.0, 3.0, 3.0]), np.array([False, False, True, False]))
        0.8333333333333334
    """
    from scipy.stats import rankdata

    positive = np.asarray(positive, bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(np.asarray(scores, np.float64))
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def comparisons(flags: Mapping[str, np.ndarray], min_count: int = 10) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{name: (flagged, pool)}`` masks over the held-out steps, per the module's table.

    A comparison is kept when both sides have at least ``min_count`` steps.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    n = len(next(iter(flags.values()))) if flags else 0
    everything = np.ones(n, bool)
    for name in ("interaction", "object moved", "after touch", "gripper out of view", "gripper away"):
        if name in flags:
            out[name] = (flags[name], everything)
    if "audible" in flags:
        out["audible vs silent"] = (flags["audible"], everything)
        if "interaction" in flags:  # Fetch with sound: a touch against the other sounds (the table)
            out["touching vs sounded"] = (flags["interaction"], flags["audible"])
    for name, mask in flags.items():
        if name.startswith("event:"):
            out[name] = (mask, everything)
    if "incongruent" in flags and "event" in flags and "audible" in flags:
        sounded = flags["event"] & (flags["audible"] | flags["incongruent"])  # silent events have no sound to swap
        out["incongruent vs congruent"] = (flags["incongruent"] & sounded, sounded)
    return {k: (f & pool, pool) for k, (f, pool) in out.items()
            if (f & pool).sum() >= min_count and (pool & ~f).sum() >= min_count}


def stratified_auc(scores: np.ndarray, positive: np.ndarray, groups: np.ndarray) -> float:
    """AUC over the (positive, negative) pairs **within** each group only (ties count one half).

    Example:
        >>> stratified_auc(np.array([1.0, 2.0, 10.0, 11.0]), np.array([False, True, False, True]),
        ...                np.array([0, 0, 1, 1]))
        1.0
    """
    wins = pairs = 0.0
    for g in np.unique(groups):
        inside = groups == g
        n_pos, n_neg = int(positive[inside].sum()), int((~positive[inside]).sum())
        if n_pos and n_neg:
            wins += auc(scores[inside], positive[inside]) * n_pos * n_neg
            pairs += n_pos * n_neg
    return wins / pairs if pairs else float("nan")


def compare(scores: Mapping[str, np.ndarray], flags: Mapping[str, np.ndarray],
            sounds: np.ndarray | None = None) -> list[dict[str, Any]]:
    """One row per (component, comparison): counts, means, ratio and AUC.

    With ``sounds`` (an id per step of its exact audio window), ``incongruent vs congruent`` gets
    a twin, ``same sound``: its AUC counts only pairs of steps that sound exactly alike, so it
    asks whether the reward knows that a sound does not fit the picture, apart from which sound
    it is.
    """
    rows = []
    found = comparisons(flags)
    if sounds is not None and "incongruent vs congruent" in found:
        found["incongruent vs congruent, same sound"] = found["incongruent vs congruent"]
    for comp_name, (flagged, pool) in found.items():
        for component, values in scores.items():
            v = np.asarray(values, np.float64)
            pos, neg = v[flagged], v[pool & ~flagged]
            mean_neg = float(neg.mean())
            rows.append({"component": component, "comparison": comp_name, "n_flagged": int(pos.size),
                         "n_other": int(neg.size), "mean_flagged": float(pos.mean()), "mean_other": mean_neg,
                         "ratio": float(pos.mean() / mean_neg) if mean_neg != 0 else float("nan"),
                         "auc": stratified_auc(v[pool], flagged[pool], sounds[pool]) if comp_name.endswith("same sound")
                         else auc(v[pool], flagged[pool])})
    return rows


# ------------------------------------------------------------------------------------ training
def _train_online(reward: Any, train: Rollout, num_envs: int) -> float:
    """Feed the training rollout through the wrappers' mixer step by step; return the wall time."""
    from semi_reward.wrappers.common import RewardMixer

    mixer = RewardMixer(reward, num_envs)
    starts = train.starts()
    start = time.perf_counter()
    for t in range(train.actions.shape[0]):
        obs = {k: v[t] for k, v in train.obs.items()}
        nxt = {k: v[t + 1] for k, v in train.obs.items()}
        mixer(obs, train.actions[t], nxt, train.valid[t], starts[t])
    return time.perf_counter() - start


def _score_heldout(reward: Any, obs: Mapping[str, np.ndarray], actions: np.ndarray, nxt: Mapping[str, np.ndarray],
                   episodes: Any = None, chunk: int = 256) -> dict[str, np.ndarray]:
    """The frozen reward's components on flat batches of transitions in time order, in chunks
    (an episodic reward's memory runs on through them, each env's from the segment's start)."""
    from semi_reward.rewards.combined import score_part

    n = len(actions)
    parts: dict[str, list[np.ndarray]] = {}
    for s in range(0, n, chunk):
        sl = slice(s, min(n, s + chunk))
        out = score_part(reward, {k: v[sl] for k, v in obs.items()}, actions[sl], {k: v[sl] for k, v in nxt.items()},
                         None if episodes is None else episodes.take(sl))
        for k, v in out.items():
            parts.setdefault(k, []).append(v)
    return {k: np.concatenate(v) for k, v in parts.items()}


def _alignment(reward: Any, nxt: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Held-out alignment accuracy of the reward's SEMI term (the last one, if several), in batches of ``batch_size``."""
    from semi_reward import SEMI

    out: dict[str, float] = {}
    for _, _, term in reward.terms():
        if isinstance(term, SEMI):
            acc, chance = term.alignment_accuracy(nxt)
            out["alignment_accuracy"], out["alignment_chance"] = acc, chance
            out["train_alignment_accuracy"] = float(term.metrics.get(f"{term.name}/alignment_accuracy", float("nan")))
    return out


def view_footprint(env_id: str, env_kwargs: Mapping[str, Any] | None = None, resets: int = 100,
                   seed: int = 0) -> dict[str, float]:
    """Fetch ids: what the observation camera shows at reset, averaged over ``resets`` seeded resets.

    ``object_pixels`` (visible pixels of the goal object), ``object_occluded`` and
    ``goal_occluded`` (shares of resets with less than half of it visible), from
    :meth:`semi_envs.fetch.rgbd.FetchRGBDEnv.view_report`; ``{}`` for other ids.
    """
    import gymnasium as gym

    import semi_envs  # noqa: F401

    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        if not hasattr(env.unwrapped, "view_report"):
            return {}
        reports = []
        for i in range(resets):
            env.reset(seed=seed + i)
            reports.append(env.unwrapped.view_report())
    finally:
        env.close()
    return {k: float(np.mean([r[k] for r in reports])) for k in ("object_pixels", "object_occluded", "goal_occluded")}


def probe_one(config: ProbeConfig, spec: str, seed: int, train: Rollout, heldout: Rollout, env_meta: Mapping,
              spaces_: tuple[Any, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Train one reward on ``train`` and measure it on ``heldout``: ``(comparison rows, run row)``."""
    from semi_reward import make_reward

    reward = make_reward(spec, *spaces_, metadata=env_meta, seed=seed, **config.reward_kwargs)
    train_s = _train_online(reward, train, config.num_envs)
    start = time.perf_counter()
    obs, actions, nxt, flags = heldout.transitions()
    scores = _score_heldout(reward, obs, actions, nxt, heldout.episodes())
    score_s = time.perf_counter() - start
    audio = next((k for k, kind in (env_meta.get("modalities") or {}).items() if kind == "audio"), None)
    sounds = None
    if audio is not None:
        window = nxt[audio].reshape(len(nxt[audio]), -1, nxt[audio].shape[-1])[:, -1]
        sounds = np.unique(window, axis=0, return_inverse=True)[1].reshape(-1)
    updates = sum(term.num_updates for _, _, term in reward.terms())
    run = {"env": config.env, "reward": spec, "seed": seed, "train_transitions": int(train.valid.sum()),
           "heldout_transitions": int(heldout.valid.sum()), "gradient_steps": int(updates),
           "train_seconds": round(train_s, 2), "score_seconds": round(score_s, 2),
           "train_ms_per_step": round(1e3 * train_s / max(1, int(train.valid.sum())), 3), **_alignment(reward, nxt)}
    rows = [{"env": config.env, "reward": spec, "seed": seed, **r} for r in compare(scores, flags, sounds)]
    return rows, run


def run_probe(config: ProbeConfig, echo: Any = print) -> dict[str, Any]:
    """Collect, train and measure every reward of ``config`` for every seed; write the outputs."""
    import gymnasium as gym
    import torch

    import semi_envs  # noqa: F401

    config.validate()
    torch.set_num_threads(config.num_threads)
    reuse_freed_memory()
    out = config.out_dir
    probe = gym.make(config.env, **config.env_kwargs)
    if config.frame_stack > 1:
        probe = gym.wrappers.FrameStackObservation(probe, config.frame_stack)
    env_meta, spaces_ = dict(probe.metadata), (probe.observation_space, probe.action_space)
    probe.close()
    from semi_reward import make_reward

    for spec in config.rewards:  # a bad --reward-kwargs fails now, before anything is trained or written
        try:
            make_reward(spec, *spaces_, metadata=env_meta, seed=0, **config.reward_kwargs)
        except TypeError as exc:
            raise ValueError(f"--reward-kwargs: {exc}") from exc
    (out / "parts").mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    view = view_footprint(config.env, config.env_kwargs)
    for seed in config.seeds:
        data: tuple[Rollout, Rollout] | None = None
        collect_ms = float("nan")
        for spec in config.rewards:
            part = out / "parts" / f"s{seed}_{spec.replace('*', 'x').replace('+', '_')}.json"
            if part.exists():
                saved = json.loads(part.read_text())
                rows += saved["rows"]
                runs.append(saved["run"])
                echo(f"[probe] {config.env} {spec} seed {seed}: done before, kept")
                continue
            if data is None:
                start = time.perf_counter()
                rollout = collect(config.env, config.train_steps + config.heldout_steps, config.num_envs, seed,
                                  env_kwargs=config.env_kwargs, scripted=config.scripted)
                if config.frame_stack > 1:
                    rollout = rollout.stacked(config.frame_stack)
                data = rollout.split(-(-config.train_steps // config.num_envs))
                collect_ms = 1e3 * (time.perf_counter() - start) / max(1, int(rollout.valid.sum()))
                echo(f"[probe] {config.env} seed {seed}: collected {rollout.valid.sum()} transitions "
                     f"in {time.perf_counter() - start:.1f} s")
            r, run = probe_one(config, spec, seed, *data, env_meta, spaces_)
            run.update(env_ms_per_step=round(collect_ms, 3), **view)
            write_text(part, json.dumps({"rows": r, "run": run}, indent=1))
            rows += r
            runs.append(run)
            echo(_summary_line(run, r))
    write_csv(out / "probe.csv", rows)
    write_csv(out / "runs.csv", runs)
    write_text(out / "probe.json", json.dumps({"config": asdict(config), "runs": runs, "rows": rows}, indent=1))
    plot_probe(rows, runs, out / "probe.png", title=config.env)
    return {"rows": rows, "runs": runs, "out": out}


def _summary_line(run: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> str:
    aucs = ", ".join(f"{r['comparison']} {r['auc']:.2f}" for r in rows if r["component"] == "total")
    align = ""
    if "alignment_accuracy" in run:
        align = f" alignment {run['alignment_accuracy']:.3f} (chance {run['alignment_chance']:.4f})"
    return (f"[probe] {run['env']} {run['reward']} seed {run['seed']}: {run['gradient_steps']} gradient steps, "
            f"{run['train_seconds']:.0f} s{align}; AUC of total: {aucs}")


def plot_probe(rows: Sequence[Mapping[str, Any]], runs: Sequence[Mapping[str, Any]], path: Path, title: str = "") -> Path:
    """One panel per reward: AUC of each component per comparison (bar: mean over seeds, dots: seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rewards = list(dict.fromkeys(r["reward"] for r in rows)) or ["(none)"]
    comps = list(dict.fromkeys(r["comparison"] for r in rows))
    fig, axes = plt.subplots(1, len(rewards), figsize=(max(4.5, 1.1 * len(comps) + 2) * len(rewards), 4.2),
                             squeeze=False, sharey=True)
    for ax, spec in zip(axes[0], rewards, strict=True):
        mine = [r for r in rows if r["reward"] == spec]
        components = list(dict.fromkeys(r["component"] for r in mine))
        width = 0.8 / max(1, len(components))
        for j, component in enumerate(components):
            for i, comparison in enumerate(comps):
                vals = [r["auc"] for r in mine if r["component"] == component and r["comparison"] == comparison]
                if not vals:
                    continue
                x = i - 0.4 + width * (j + 0.5)
                ax.bar(x, np.mean(vals), width, color=f"C{j}", alpha=0.6, label=component if i == 0 else None)
                ax.plot([x] * len(vals), vals, "k.", ms=4)
        ax.axhline(0.5, color="grey", lw=0.8, ls="--")
        ax.set_xticks(range(len(comps)))
        ax.set_xticklabels(comps, rotation=35, ha="right", fontsize=8)
        ax.set_ylim(0, 1.15)
        mine_runs = [r for r in runs if r["reward"] == spec and "alignment_accuracy" in r]
        extra = ""
        if mine_runs:
            acc = np.mean([r["alignment_accuracy"] for r in mine_runs])
            chance = np.mean([r["alignment_chance"] for r in mine_runs])
            extra = f"\nheld-out alignment {acc:.3f} (chance {chance:.4f})"
        ax.set_title(f"{spec}{extra}", fontsize=9)
        if mine:
            ax.legend(fontsize=7, loc="upper right", ncol=3)
    axes[0][0].set_ylabel("AUC: flagged steps score higher (> 0.5)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with replaced(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------ command line
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="semi-probe", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--env", default=ProbeConfig.env, help="env id (any SEMI/ id)")
    p.add_argument("--rewards", default="semi-pa,icm,disagreement,rnd",
                   help="comma-separated reward specs (semi_reward.make_reward names, e.g. semi-p, 'semi-pa+icm')")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--train-steps", type=int, default=ProbeConfig.train_steps)
    p.add_argument("--heldout-steps", type=int, default=ProbeConfig.heldout_steps)
    p.add_argument("--num-envs", type=int, default=ProbeConfig.num_envs)
    p.add_argument("--scripted", type=float, default=0.0,
                   help="Fetch: share of episodes driven into the object by a scripted controller")
    p.add_argument("--frame-stack", type=int, default=1,
                   help="observe the last K observations of every key, as gymnasium's FrameStackObservation")
    p.add_argument("--env-kwargs", type=json_object, default={}, help="JSON dict for gym.make, e.g. '{\"incongruity\": 0.2}'")
    p.add_argument("--reward-kwargs", type=json_object, default={}, help="JSON dict for every reward, e.g. '{\"gradient_steps\": 1}'")
    p.add_argument("--out", default="", help="output folder (default runs/probe/<env>)")
    p.add_argument("--quick", action="store_true", help=f"a small profile for tests: {QUICK}")
    return p


def parse_args(argv: Sequence[str] | None = None) -> ProbeConfig:
    args = build_parser().parse_args(argv)
    config = ProbeConfig(env=args.env, rewards=[s.strip() for s in args.rewards.split(",") if s.strip()],
                         seeds=list(args.seeds), train_steps=args.train_steps, heldout_steps=args.heldout_steps,
                         num_envs=args.num_envs, scripted=args.scripted, frame_stack=args.frame_stack, env_kwargs=dict(args.env_kwargs),
                         reward_kwargs=dict(args.reward_kwargs), out=args.out)
    if args.quick:  # the quick profile's sizes, where the command line left the defaults
        defaults = ProbeConfig()
        for k, v in QUICK.items():
            if getattr(config, k) == getattr(defaults, k):
                setattr(config, k, v)
    return config


def main(argv: Sequence[str] | None = None) -> int:
    """``semi-probe``: run the probe; exit code 2 on bad options."""
    try:
        config = parse_args(argv)
        config.validate()
        run_probe(config)
    except ValueError as err:
        print(f"semi-probe: error: {err}", file=sys.stderr)
        return 2
    print(f"[probe] wrote {config.out_dir}/probe.csv, runs.csv, probe.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
