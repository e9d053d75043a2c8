"""Scoring, mixing, normalizing and online training shared by the env wrappers (single, vector, SB3).

:class:`RewardMixer` turns a batch of valid transitions into the intrinsic reward the agent sees:

``r_int = sum over reward.terms() of weight * normalized(term total)``, each term normalized on its
own (:class:`semi_reward.normalization.RewardNormalizer`, per env, forward-filtered, non-episodic),
and the returned reward is ``intrinsic_coef * r_int + extrinsic_coef * r_ext``.

One reward call per step: ``reward.score_and_observe(..., exact=True)`` when training (the batch
validated once, scored, stored, trained on when due; the fused path only where its numbers are
those of ``score`` then ``observe``), ``reward.score`` otherwise; then the normalizers update. A
reward of several terms answers that call with every term's components prefixed ``"<term>/"``
(:class:`semi_reward.CombinedReward` does); one that does not override ``score_and_observe`` has
each term scored, then ``reward.observe`` called. A
bad batch raises before any state changes. Rows that are not valid transitions (the fake
``NEXT_STEP`` autoreset step) are neither scored, stored, trained on nor counted by the
normalizers; their intrinsic reward is 0. When every row is valid the batch goes to the reward as
it is (no copy of the valid rows). An episodic reward also gets, for every row, its env's index
and whether its ``O_t`` began an episode (``starts``, which the wrappers track:
:mod:`semi_reward.episodes`); the others get the same call as before. :meth:`RewardMixer.rollout` takes many steps at once (SB3's
rollout scoring) with the same numbers.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from semi_reward.base import IntrinsicReward
from semi_reward.episodes import Episodes
from semi_reward.normalization import RewardNormalizer
from semi_reward.persistence import read_file, write_file
from semi_reward.registry import make_reward
from semi_reward.rewards.combined import score_part

__all__ = [
    "RewardMixer",
    "MixerAPI",
    "as_reward",
    "check_mixing",
    "check_observation_space",
    "copy_obs",
    "with_rows_replaced",
]


def as_reward(reward: Any, observation_space: spaces.Space, action_space: spaces.Space,
              metadata: Mapping | None) -> IntrinsicReward:
    """Return ``reward`` if it is an :class:`IntrinsicReward`; build it from a spec string otherwise."""
    if isinstance(reward, IntrinsicReward):
        return reward
    if isinstance(reward, str):
        return make_reward(reward, observation_space, action_space, metadata=metadata)
    raise TypeError(
        f"reward must be an IntrinsicReward (e.g. semi_reward.SEMI(...)) or a spec string such as "
        f"'semi', got {type(reward).__name__}"
    )


def check_observation_space(reward: IntrinsicReward, observation_space: spaces.Space) -> None:
    """Raise a clear error when the env's observations do not match what the reward was built for."""
    if not isinstance(observation_space, spaces.Dict):
        raise TypeError(
            f"intrinsic reward wrappers need a Dict observation space, the env has "
            f"{type(observation_space).__name__}. Fix: wrap a pixel env with "
            "gymnasium.wrappers.AddRenderObservation(env, render_only=False)."
        )
    for key in reward.modality_keys:
        want = reward.observation_space.spaces[key]
        have = observation_space.spaces.get(key)
        if have is None or tuple(have.shape) != tuple(want.shape) or have.dtype != want.dtype:
            raise ValueError(
                f"the reward was built for observation key {key!r} = {want}, the env has "
                f"{have}. Fix: build the reward from this env's (single) observation space."
            )


def _finite_number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__}). Fix: pass a float.")
    return float(value)


def check_mixing(intrinsic_coef: Any, extrinsic_coef: Any, clip: Any) -> tuple[float, float, float | None]:
    """Validate the wrappers' mixing arguments; returns ``(intrinsic_coef, extrinsic_coef, clip)`` as floats.

    Both coefficients must be finite and ``>= 0`` (like ``make_reward``'s term weights) and not both
    0 (the agent would see a reward of 0 on every step); ``clip`` is ``None`` or finite and ``> 0``.

    Example:
        >>> check_mixing(1, 0.5, None)
        (1.0, 0.5, None)
        >>> check_mixing(float("nan"), 0.0, None)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ValueError: intrinsic_coef must be a finite number >= 0, got nan. Fix: ...
    """
    coefs = []
    for name, value in (("intrinsic_coef", intrinsic_coef), ("extrinsic_coef", extrinsic_coef)):
        v = _finite_number(name, value)
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(
                f"{name} must be a finite number >= 0, got {value!r}. Fix: pass e.g. intrinsic_coef=1.0 "
                "(and extrinsic_coef=0.0 for intrinsic reward only, 1.0 to add the env's reward); to "
                "penalise novelty, negate the reward in your own code."
            )
        coefs.append(v)
    if coefs[0] == 0 and coefs[1] == 0:
        raise ValueError(
            "intrinsic_coef and extrinsic_coef are both 0: every reward the agent sees would be 0. "
            "Fix: set intrinsic_coef > 0 (or extrinsic_coef > 0 to train on the env's reward)."
        )
    if clip is not None:
        c = _finite_number("clip", clip)
        if not (np.isfinite(c) and c > 0):
            raise ValueError(
                f"clip must be a finite number > 0 or None, got {clip!r}: it clips each normalized term "
                "to [-clip, clip]. Fix: pass e.g. clip=5.0, or clip=None for no clipping."
            )
        clip = c
    return coefs[0], coefs[1], clip


def _steps(x: Any, begin: int, end: int) -> np.ndarray:
    """Steps ``[begin, end)`` of a ``(T, N, ...)`` array as ``((end - begin) * N, ...)`` rows (a view)."""
    x = np.asarray(x)
    return x[begin:end].reshape(-1, *x.shape[2:])


def copy_obs(obs: Any, owner: str) -> dict[str, np.ndarray]:
    """Copies of the array keys of a batched ``Dict`` observation (``owner`` names the caller in errors).

    The wrappers keep the copy as the next ``O_t``: an env may reuse its observation buffers.

    Example:
        >>> copy_obs({"v": np.zeros((2, 1)), "info": {}}, "MyWrapper")["v"].shape
        (2, 1)
    """
    if not isinstance(obs, Mapping):
        raise TypeError(
            f"{owner} needs Dict observations, the env returned {type(obs).__name__}. Fix: use an env "
            "with a Dict observation space (e.g. AddRenderObservation(render_only=False))."
        )
    return {k: np.array(v, copy=True) for k, v in obs.items() if not isinstance(v, Mapping)}


def with_rows_replaced(obs: Mapping[str, np.ndarray], rows: Iterable[tuple[int, Mapping[str, Any]]],
                       ) -> dict[str, np.ndarray]:
    """A copy of the batched ``obs`` in which row ``i`` of every key is set to ``row[key]``.

    The vector wrappers use it to score a done env's true final observation (Gymnasium
    ``infos["final_obs"][i]``, SB3 ``infos[i]["terminal_observation"]``) in place of the reset
    observation the env returned; ``obs`` itself (the next ``O_t``) is left unchanged.

    Example:
        >>> with_rows_replaced({"v": np.zeros((2, 1))}, [(1, {"v": [5.0]})])["v"].ravel().tolist()
        [0.0, 5.0]
    """
    out = {k: v.copy() for k, v in obs.items()}
    for i, row in rows:
        for k in out:
            out[k][i] = row[k]
    return out


class MixerAPI:
    """The ``train`` / ``metrics`` / ``save`` / ``load`` surface every wrapper exposes from ``self.mixer``.

    Mixed into :class:`~semi_reward.wrappers.IntrinsicRewardWrapper`,
    :class:`~semi_reward.wrappers.VectorIntrinsicRewardWrapper` and
    :class:`~semi_reward.sb3.VecIntrinsicReward`, which set ``self.mixer`` (a :class:`RewardMixer`).
    """

    mixer: RewardMixer

    @property
    def train(self) -> bool:
        """Whether the reward learns and the normalizers update (settable; ``False``: evaluation)."""
        return self.mixer.train

    @train.setter
    def train(self, value: bool) -> None:
        self.mixer.train = bool(value)

    @property
    def metrics(self) -> dict[str, float]:
        """The reward's latest training metrics and the normalizer scales."""
        return self.mixer.metrics

    def save(self, path: str | os.PathLike, include_buffer: bool = False) -> None:
        """Save the reward (models, optimizer, counters) and the normalizers to one file."""
        self.mixer.save(path, include_buffer)

    def load(self, path: str | os.PathLike) -> None:
        """Load what :meth:`save` wrote into this wrapper's reward and normalizers."""
        self.mixer.load(path)

    def close(self, *args: Any, **kwargs: Any) -> None:
        """Close the env below; the wrapper then refuses to step (its reward stays readable and savable)."""
        self._closed = True
        super().close(*args, **kwargs)  # type: ignore[misc]

    def _check_open(self) -> None:
        if getattr(self, "_closed", False):
            name = type(self).__name__
            raise RuntimeError(f"{name}.step() was called after close(): the env is closed, and the reward must not "
                               f"train on it. Fix: build a new {name} (its reward can be saved first: wrapper.save(path)).")


class RewardMixer:
    """Scores valid transitions, mixes terms, normalizes per env, and trains the reward online.

    Args:
        reward: the intrinsic reward (its ``terms()`` are normalized one by one).
        num_envs: number of envs stepping together.
        intrinsic_coef: weight of the (normalized) intrinsic reward.
        extrinsic_coef: weight of the env's reward (0: intrinsic only, the paper's main setting;
            1: the paper's beta).
        normalize: divide each term by a running scale of its discounted returns (RewardNormalizer).
        gamma: discount of the normalizer's return filter.
        train: train the reward and update the normalizers (``False``: evaluation).
        clip: optional clip of each normalized term.
    """

    def __init__(self, reward: IntrinsicReward, num_envs: int, *, intrinsic_coef: float = 1.0,
                 extrinsic_coef: float = 0.0, normalize: bool = True, gamma: float = 0.99,
                 train: bool = True, clip: float | None = None):
        self.intrinsic_coef, self.extrinsic_coef, clip = check_mixing(intrinsic_coef, extrinsic_coef, clip)
        self.reward = reward
        self.num_envs = int(num_envs)
        self.normalize = bool(normalize)
        self.train = bool(train)
        self.terms = reward.terms()
        self.multi = len(self.terms) > 1
        # a reward of several terms that scores and observes them in one call (CombinedReward)
        self._combined_call = type(reward).score_and_observe is not IntrinsicReward.score_and_observe
        self.normalizers = {name: RewardNormalizer(self.num_envs, gamma, clip=clip) for name, _, _ in self.terms}
        self.last_metrics: dict[str, float] | None = None
        self._component_keys = [f"{name}/{c}" if self.multi else c
                                for name, _, term in self.terms for c in (*term.component_names, "total")]

    def component_keys(self) -> list[str]:
        """Keys of ``info["reward_components"]``: every term's components and ``total``
        (``"<term>/<component>"`` when the reward has several terms)."""
        return list(self._component_keys)

    def __call__(self, obs: Mapping, actions: Any, next_obs: Mapping, valid: np.ndarray | None = None,
                 starts: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Intrinsic rewards ``(num_envs,)`` and components ``{name: (num_envs,)}`` for one env step.

        ``starts``: ``(num_envs,)``, whether each env's ``O_t`` is its episode's first observation
        (for an episodic reward; ``None``: no env starts one here).
        """
        n = self.num_envs
        valid = np.ones((1, n), dtype=bool) if valid is None else np.asarray(valid, dtype=bool).reshape(1, n)
        comps, totals = self._blank(1)
        self.last_metrics = None
        idx = np.flatnonzero(valid[0])
        episodes = self._episodes(None if starts is None else np.asarray(starts, dtype=bool).reshape(1, n), 0, 1, idx)
        if idx.size == n:  # every row is a transition: the batch as it is
            self._score_into(comps, totals, 0, idx, obs, actions, next_obs, episodes)
        elif idx.size:
            take = lambda x: {k: np.asarray(v)[idx] for k, v in x.items() if not isinstance(v, Mapping)}  # noqa: E731
            self._score_into(comps, totals, 0, idx, take(obs), np.asarray(actions)[idx], take(next_obs), episodes)
        r_int = self._normalized(totals, valid)
        return r_int[0], {k: v[0] for k, v in comps.items()}

    def _episodes(self, starts: np.ndarray | None, begin: int, end: int, rows: np.ndarray) -> Episodes | None:
        """The episodes of the flat ``rows`` of steps ``[begin, end)`` (``None`` unless the reward is episodic)."""
        if not self.reward.episodic:
            return None
        flags = np.zeros(rows.size, dtype=bool) if starts is None else starts[begin:end].reshape(-1)[rows]
        return Episodes(rows % self.num_envs, flags)

    def rollout(self, obs: Mapping, actions: Any, next_obs: Mapping, valid: np.ndarray | None = None,
                starts: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``T`` env steps at once: ``{key: (T, num_envs, ...)}`` observations, ``(T, num_envs, ...)``
        actions, ``(T, num_envs)`` valid rows (and episode ``starts``, as in :meth:`__call__`) ->
        intrinsic rewards and components, ``(T, num_envs)``.

        The steps are scored and observed in chunks that end where step-by-step observing would
        change the scores (:meth:`IntrinsicReward.score_changes`: a training round, a statistic),
        so every step is scored by the model that calling this mixer once per step would have
        scored it with; then the normalizers run step by step, as they would have. A chunk whose
        rows are all valid reaches the reward as views.
        """
        actions = np.asarray(actions)
        valid = np.ones(actions.shape[:2], dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        t_steps, n = valid.shape
        if n != self.num_envs:
            raise ValueError(f"the mixer was built for {self.num_envs} envs, got steps of {n}")
        comps, totals = self._blank(t_steps)
        self.last_metrics = None
        starts = None if starts is None else np.asarray(starts, dtype=bool).reshape(t_steps, n)
        begin = 0
        for end in self._chunk_ends(valid.sum(1).tolist()) if self.train else [t_steps]:
            rows = np.flatnonzero(valid[begin:end].reshape(-1))
            if rows.size:
                # every row a transition: the chunk's views as they are
                pick = slice(None) if rows.size == (end - begin) * n else rows
                o, a, nx = ({k: _steps(v, begin, end)[pick] for k, v in obs.items()}, _steps(actions, begin, end)[pick],
                            {k: _steps(v, begin, end)[pick] for k, v in next_obs.items()})
                self._score_into(comps, totals, begin, rows, o, a, nx, self._episodes(starts, begin, end, rows))
            begin = end
        return self._normalized(totals, valid), comps

    def _blank(self, t_steps: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        comps = {k: np.zeros((t_steps, self.num_envs), dtype=np.float32) for k in self._component_keys}
        return comps, {name: np.zeros((t_steps, self.num_envs), dtype=np.float64) for name, _, _ in self.terms}

    def _score_into(self, comps: dict, totals: dict, begin: int, rows: np.ndarray, o: Mapping, a: Any, nx: Mapping,
                    episodes: Episodes | None = None) -> None:
        """Score (and observe) the valid ``rows`` of the steps from ``begin`` on, into ``comps`` / ``totals``."""
        scores, metrics = self._score_rows(o, a, nx, episodes)
        self.last_metrics = metrics if metrics is not None else self.last_metrics
        for name, _, term in self.terms:
            prefix = f"{name}/" if self.multi else ""
            for c in (*term.component_names, "total"):
                comps[prefix + c][begin:].reshape(-1)[rows] = scores[prefix + c]
            totals[name][begin:].reshape(-1)[rows] = scores[prefix + "total"]

    def _normalized(self, totals: Mapping[str, np.ndarray], valid: np.ndarray) -> np.ndarray:
        """``sum over terms of weight * normalized(total)``, step by step, ``(T, num_envs)`` float32."""
        r_int = np.zeros(valid.shape, dtype=np.float32)
        for name, w, _ in self.terms:
            for t in range(valid.shape[0]):
                total = totals[name][t]
                if self.normalize:
                    total = self.normalizers[name](total, valid[t], update=self.train)
                r_int[t] += (w * total).astype(np.float32)
        return r_int

    def _chunk_ends(self, counts: list[int]) -> list[int]:
        """Where :meth:`rollout`'s chunks end: after every step whose observing changes the scores.

        A reward whose ``observe`` is its own (not :meth:`IntrinsicReward.observe`) and that does
        not say when its scores change (``score_changes``) is taken step by step."""
        base = IntrinsicReward.observe, IntrinsicReward.score_changes
        reward = type(self.reward)
        if reward.score_changes is not base[1] or (not self.multi and reward.observe is base[0]):
            due = set(self.reward.score_changes(counts))
        elif self.multi and all(type(t).observe is base[0] for _, _, t in self.terms):
            due = set().union(*(t.score_changes(counts) for _, _, t in self.terms))
        else:
            due = set(range(len(counts)))
        return sorted({d + 1 for d in due} | {len(counts)})

    def _score_rows(self, o: Mapping, a: Any, nx: Mapping, episodes: Episodes | None = None,
                    ) -> tuple[dict[str, np.ndarray], dict[str, float] | None]:
        """One reward call on valid rows: scores, and the metrics when it trained."""
        if self.multi and not self._combined_call:  # each term scored, then the reward observes
            scores = {f"{name}/{c}": v for name, _, term in self.terms
                      for c, v in score_part(term, o, a, nx, episodes).items()}
            return scores, self.reward.observe(o, a, nx) if self.train else None
        if episodes is not None and self.train:
            return self.reward.score_and_observe(o, a, nx, exact=True, episodes=episodes)
        if self.train:
            return self.reward.score_and_observe(o, a, nx, exact=True)
        return score_part(self.reward, o, a, nx, episodes), None

    def mix(self, r_int: np.ndarray, r_ext: np.ndarray) -> np.ndarray:
        """The reward the agent sees: ``intrinsic_coef * r_int + extrinsic_coef * r_ext`` (float64)."""
        return self.intrinsic_coef * r_int + self.extrinsic_coef * np.asarray(r_ext, dtype=np.float64)

    @property
    def metrics(self) -> dict[str, float]:
        """The reward's metrics plus ``"normalizer/<term>_scale"`` (each term's current divisor)."""
        m = dict(self.reward.metrics)
        for name, norm in self.normalizers.items():
            m[f"normalizer/{name}_scale"] = float(norm.scale)
        return m

    def state_dict(self, include_buffer: bool = False) -> dict:
        """``{"reward": reward.state_dict(...), "normalizers": {term: state}}``."""
        reward_state = self.reward.state_dict(include_buffer=True) if include_buffer else self.reward.state_dict()
        return {"reward": reward_state, "normalizers": {k: v.state_dict() for k, v in self.normalizers.items()}}

    def check_state_dict(self, state: Any, what: str = "the state") -> None:
        """Raise, changing nothing, unless ``state`` is a wrapper state this mixer can load."""
        if isinstance(state, Mapping) and "class" in state and "init_args" in state:
            raise ValueError(
                f"{what} is a reward's state (IntrinsicReward.state_dict() / save()), not a wrapper's. "
                "Fix: rebuild the reward with reward = semi_reward.IntrinsicReward.load(path) and wrap it "
                "(IntrinsicRewardWrapper(env, reward)), or load it into this wrapper's reward with "
                "wrapper.reward.load_file(path) (the normalizers then start afresh)."
            )
        if not (isinstance(state, Mapping) and "reward" in state and isinstance(state.get("normalizers"), Mapping)):
            raise ValueError(
                f"{what} is not a wrapper state (got {type(state).__name__}). Fix: pass what "
                "wrapper.mixer.state_dict() returned, or load files with wrapper.load(path)."
            )
        self.reward.check_state_dict(state["reward"], what)

    def load_state_dict(self, state: Mapping) -> None:
        """Restore :meth:`state_dict` (checked first); normalizers of terms this mixer lacks are ignored."""
        self.check_state_dict(state)
        self.reward.load_state_dict(state["reward"])
        for k, v in state["normalizers"].items():
            if k in self.normalizers:
                self.normalizers[k].load_state_dict(v)

    def save(self, path: str | os.PathLike, include_buffer: bool = False) -> None:
        """Write :meth:`state_dict` to ``path``, tagged ``"wrapper"`` with a checksum."""
        write_file(path, "wrapper", self.state_dict(include_buffer))

    def load(self, path: str | os.PathLike) -> None:
        """Load a file :meth:`save` wrote; a reward's file, a damaged one, or one saved for other
        observations is refused with the call to use instead, and nothing changes."""
        state = read_file(path, "wrapper", "wrapper.load")
        self.check_state_dict(state, repr(os.fspath(path)))
        self.load_state_dict(state)
