"""The contract every intrinsic reward implements: :class:`IntrinsicReward`.

It owns what does not depend on a reward's maths: the modalities of a ``Dict`` observation space
(:mod:`semi_reward.modalities`); validating every batch **before** any state changes
(:mod:`semi_reward.validation`: a bad batch raises a ``ValueError`` naming the key and the fix,
and nothing learned is lost); a bounded replay buffer (:mod:`semi_reward.buffer`) and the online
schedule (``learning_starts``, ``train_freq``, ``gradient_steps``, ``batch_size``, counted in
transitions, so training per env step does not depend on how many envs step together); one Adam
optimizer with gradient clipping and a non-finite-loss guard; metrics; and, through
:class:`semi_reward.saved_state.SavedState`, state, options and files. The fused
``score_and_observe`` of ICM, RND and Disagreement is :mod:`semi_reward.fused`. The schedule's
semantics and the reasons behind them: docs/rewards.md, "The reward contract".

Why it is long: it is the whole contract in one place (validation, the schedule, the training
loop, fused and episodic scoring hooks); split, a reward's author would read five files to learn it.

A new reward sets ``name`` and ``component_names``, builds its networks into ``self.nets`` inside
``with self.seeded():``, calls ``self.setup_optimizer()``, and implements two hooks:
``_score(obs, actions, next_obs) -> {component: Tensor (B,)}`` and
``_loss(batch) -> (loss, {metric: float})``.

Example:
    >>> import numpy as np, torch
    >>> from gymnasium import spaces
    >>> class Norm(IntrinsicReward):
    ...     name, component_names, score_fields = "norm", ("size",), ("next_obs",)
    ...     def __init__(self, observation_space, action_space, **kwargs):
    ...         super().__init__(observation_space, action_space, **kwargs)
    ...         with self.seeded():
    ...             self.nets["w"] = torch.nn.Linear(2, 1)
    ...         self.setup_optimizer()
    ...     def _score(self, obs, actions, next_obs):
    ...         return {"size": self.nets["w"](next_obs["a"]).squeeze(-1).abs()}
    ...     def _loss(self, batch):
    ...         loss = self.nets["w"](batch["next_obs"]["a"]).pow(2).mean()
    ...         return loss, {"loss": loss.item()}
    >>> space = spaces.Dict({"a": spaces.Box(-1, 1, (2,)), "b": spaces.Box(-1, 1, (2,))})
    >>> r = Norm(space, spaces.Discrete(2), batch_size=4, learning_starts=4, train_freq=4, seed=0)
    >>> o = {"a": np.ones((4, 2), np.float32), "b": np.zeros((4, 2), np.float32)}
    >>> sorted(r.score(o, np.zeros(4, int), o))
    ['size', 'total']
    >>> sorted(r.observe(o, np.zeros(4, int), o))
    ['norm/loss', 'norm/updates']
"""

from __future__ import annotations

import abc
import contextlib
import copy
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from semi_reward.action_codec import ActionCodec
from semi_reward.buffer import ReplayBuffer
from semi_reward.devices import bf16_native, resolve_device, to_device
from semi_reward.episodes import Episodes, check_episodes
from semi_reward.modalities import resolve_modalities
from semi_reward.saved_state import SavedState
from semi_reward.validation import (
    batch_size_of,
    require_int,
    to_tensor_dict,
    validate_actions,
    validate_observations,
)

__all__ = ["IntrinsicReward", "TRAIN_ON"]

TRAIN_ON: tuple[str, ...] = ("replay", "new")

class IntrinsicReward(SavedState, abc.ABC):
    """Abstract intrinsic reward over ``Dict`` observations that learns online.

    Args:
        observation_space: the environment's ``Dict`` observation space.
        action_space: ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary``.
        modalities: explicit ``{key: kind}`` (see :func:`resolve_modalities`); others ignored.
        metadata: the env's ``metadata`` (its ``"modalities"`` entry is used when present).
        feature_dim: feature size of every modality encoder.
        buffer_size: replay buffer capacity in transitions.
        batch_size: minibatch size of one gradient step (distinct transitions).
        learning_starts: transitions to collect before the first training round.
        train_freq: train once every this many transitions (not calls).
        gradient_steps: minibatches per training round.
        learning_rate: Adam learning rate.
        weight_decay: Adam weight decay.
        max_grad_norm: gradient-norm clip (``None``: no clipping).
        device: ``"cpu"`` (default), ``"cuda"`` or ``"auto"``.
        seed: seeds the networks' initialisation, minibatch sampling and any training noise,
            without touching torch's or numpy's global RNGs.
        num_threads: when given, ``torch.set_num_threads(num_threads)`` (process-global).
        train_on: ``"replay"`` (minibatches from the whole buffer) or ``"new"`` (an epoch over the
            transitions stored since the previous round).
        autocast: run the modality encoders (the convolutions and their heads, in scoring and in
            training) under ``torch.autocast`` in bfloat16, their features handed on in fp32:
            the input whitening before them, the losses, heads and reductions after them, the
            optimizer and the reward normalizers stay fp32. ``None`` (default): on where the
            device computes bf16 natively (:func:`bf16_native`), off elsewhere.
    """

    name: str = "intrinsic"
    component_names: tuple[str, ...] = ()
    #: transition fields the replay buffer stores (and ``observe`` needs).
    buffer_fields: tuple[str, ...] = ("obs", "actions", "next_obs")
    #: fields ``score`` needs; the others may be passed as ``None``.
    score_fields: tuple[str, ...] = ("obs", "actions", "next_obs")
    #: fewest modalities the reward accepts.
    min_modalities: int = 2
    #: scores depend on the episode so far: ``_score`` takes ``episodes=`` (:mod:`semi_reward.episodes`)
    episodic: bool = False

    def __new__(cls, *args: Any, **kwargs: Any):
        obj = super().__new__(cls)
        obj._init_args = (args, dict(kwargs))
        return obj

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        *,
        modalities: Mapping[str, str] | None = None,
        metadata: Mapping | None = None,
        feature_dim: int = 128,
        buffer_size: int = 10_000,
        batch_size: int = 256,
        learning_starts: int = 256,
        train_freq: int = 256,
        gradient_steps: int = 1,
        learning_rate: float = 1e-3,
        weight_decay: float = 0.0,
        max_grad_norm: float | None = 10.0,
        device: str | torch.device = "cpu",
        seed: int | None = None,
        num_threads: int | None = None,
        train_on: str = "replay",
        autocast: bool | None = None,
    ):
        for arg, value, low in (("feature_dim", feature_dim, 1), ("buffer_size", buffer_size, 1),
                                ("batch_size", batch_size, 2), ("learning_starts", learning_starts, 0),
                                ("train_freq", train_freq, 1), ("gradient_steps", gradient_steps, 0)):
            require_int(arg, value, low)
        if int(buffer_size) < int(batch_size):
            raise ValueError(
                f"buffer_size={buffer_size} is smaller than batch_size={batch_size}: every minibatch would "
                f"hold at most {buffer_size} distinct transitions, not {batch_size}. Fix: pass "
                f"buffer_size >= batch_size (e.g. buffer_size={max(int(batch_size), 10_000)}) or a smaller batch_size."
            )
        if not learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {learning_rate!r}")
        if train_on not in TRAIN_ON:
            raise ValueError(
                f"train_on must be one of {TRAIN_ON} (minibatches from the whole replay buffer, or an "
                f"epoch over the transitions stored since the last round), got {train_on!r}"
            )
        self.train_on = str(train_on)
        # Copies: wrappers above the env may rewrite its space objects in place (SB3's VecNormalize
        # turns a Dict's uint8 Boxes into float32), while this reward keeps seeing the env's own data.
        observation_space, action_space = copy.deepcopy(observation_space), copy.deepcopy(action_space)
        self.observation_space = observation_space
        self.action_space = action_space
        self.modalities = resolve_modalities(observation_space, modalities, metadata, self.min_modalities)
        self.modality_keys: list[str] = list(self.modalities)
        self.action_codec = ActionCodec(action_space)
        self.feature_dim = int(feature_dim)
        self.buffer_size = int(buffer_size)
        self.batch_size = int(batch_size)
        self.learning_starts = int(learning_starts)
        self.train_freq = int(train_freq)
        self.gradient_steps = int(gradient_steps)
        self.learning_rate = float(learning_rate)
        self.weight_decay = float(weight_decay)
        self.max_grad_norm = max_grad_norm
        self.device = resolve_device(device)
        self.autocast = bf16_native(self.device) if autocast is None else bool(autocast)
        if num_threads is not None:
            torch.set_num_threads(int(num_threads))
        self.seed = seed
        seed_seq = np.random.SeedSequence(seed)
        init_seed, buffer_seed, torch_seed = (int(s.generate_state(1)[0]) for s in seed_seq.spawn(3))
        self._init_seed = init_seed
        self.generator = torch.Generator("cpu").manual_seed(torch_seed)
        self.buffer = ReplayBuffer(observation_space, self.modality_keys, action_space, self.buffer_size,
                                   self.buffer_fields, seed=buffer_seed)
        self.nets = nn.ModuleDict()
        self.optimizer: torch.optim.Optimizer | None = None
        self.num_observed = 0
        self.num_updates = 0
        self._since_train = 0
        self._untrained = 0  # newest stored rows not yet trained on (train_on="new")
        self._metrics: dict[str, float] = {}

    # ----------------------------------------------------------------- construction helpers
    @contextlib.contextmanager
    def seeded(self) -> Iterator[None]:
        """Context in which network initialisation is seeded without touching global RNG state."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self._init_seed)
            yield

    def setup_optimizer(self, params=None) -> None:
        """Create Adam over ``params`` (default: all of ``self.nets``; none for a reward that does
        not train), move nets to the device, and set the encoders' precision (:attr:`autocast`)."""
        from semi_reward.nets.encoders import MultiModalEncoder

        self.nets.to(self.device)
        for module in self.nets.modules():
            if isinstance(module, MultiModalEncoder):
                module.autocast = self.autocast
        params = list(self.nets.parameters()) if params is None else list(params)
        self.optimizer = torch.optim.Adam(params, lr=self.learning_rate, weight_decay=self.weight_decay) if params else None

    # ----------------------------------------------------------------- input handling
    def _validate(self, obs, actions, next_obs, fields: tuple[str, ...]):
        """Validate ``fields`` (required) and every other field passed; one row count for all.

        Returns ``(obs, actions, next_obs)`` with the fields not in ``fields`` set to ``None``.
        """
        b = None
        out = {}
        given = {"obs": obs is not None, "actions": actions is not None, "next_obs": next_obs is not None}
        for field, value in (("next_obs", next_obs), ("obs", obs)):
            if field in fields or given[field]:
                if value is None:
                    raise ValueError(f"{type(self).__name__} needs {field}; pass the batch of observations")
                out[field] = validate_observations(value, self.observation_space, self.modality_keys, field, b)
                b = batch_size_of(out[field])
            else:
                out[field] = None
        if "actions" in fields or given["actions"]:
            if actions is None:
                raise ValueError(f"{type(self).__name__} needs the actions; pass one action per transition")
            if b is None:
                b = len(np.asarray(actions))
            a = np.asarray(actions) if not isinstance(actions, torch.Tensor) else actions.detach().cpu().numpy()
            if a.ndim == 0 or a.shape[0] != b:
                raise ValueError(
                    f"actions have {a.shape[0] if a.ndim else 'no'} rows but the observations have {b}. "
                    "Fix: pass one action per transition (obs, actions and next_obs with the same first axis)."
                )
            out["actions"] = validate_actions(actions, self.action_space, b)
        else:
            out["actions"] = None
        if b == 0:
            raise ValueError(
                f"{type(self).__name__} got a batch of 0 transitions. Fix: skip the call when there is "
                "nothing to score (the env wrappers do), or pass at least one row."
            )
        return tuple(out[f] if f in fields else None for f in ("obs", "actions", "next_obs"))

    def _to_device(self, obs, actions, next_obs):
        o = None if obs is None else to_tensor_dict(obs, self.device)
        a = None if actions is None else to_device(actions, self.device)
        n = None if next_obs is None else to_tensor_dict(next_obs, self.device)
        return o, a, n

    # ----------------------------------------------------------------- public API
    def score(self, obs, actions, next_obs, *, episodes: Episodes | None = None) -> dict[str, np.ndarray]:
        """Reward components of a batch of ``B`` transitions, without training (no grad).

        Args:
            obs: ``{key: (B, ...)}`` observations O_t (may be ``None`` if not in ``score_fields``).
            actions: ``(B, ...)`` actions a_t (idem).
            next_obs: ``{key: (B, ...)}`` observations O_{t+1}.
            episodes: each row's episode (:class:`semi_reward.episodes.Episodes`), for an :attr:`episodic` reward.

        Returns:
            ``{component: (B,) float32}`` for every name in ``component_names``, plus ``"total"``.
        """
        o, a, n = self._validate(obs, actions, next_obs, self.score_fields)
        return self._score_validated(o, a, n, self._episodes_for(episodes, o, n))

    def _episodes_for(self, episodes: Any, o, n) -> Episodes | None:
        """``episodes`` checked against the batch when this reward is episodic (else ``None``)."""
        rows = batch_size_of(n if n is not None else o)
        return check_episodes(episodes, rows, type(self).__name__) if self.episodic else None

    def _score_validated(self, o, a, n, episodes: Episodes | None = None) -> dict[str, np.ndarray]:
        with torch.no_grad():
            tensors = self._to_device(o, a, n)
            comps = self._score(*tensors, episodes=episodes) if self.episodic else self._score(*tensors)
        return self._to_numpy_scores(comps)

    def _to_numpy_scores(self, comps: Mapping[str, torch.Tensor]) -> dict[str, np.ndarray]:
        with torch.no_grad():
            total = self._combine(comps)
        out = {k: v.detach().float().cpu().numpy() for k, v in comps.items()}
        out["total"] = total.detach().float().cpu().numpy()
        return out

    def score_and_observe(self, obs, actions, next_obs, *, exact: bool = False, episodes: Episodes | None = None,
                          ) -> tuple[dict[str, np.ndarray], dict[str, float] | None]:
        """:meth:`score` a batch, then :meth:`observe` it (store, train when due), in one call.

        The batch is validated once. With ``train_on="new"``, when the training round this batch
        triggers covers exactly this batch, the rewards come from the training forward passes
        (see the module docstring).

        Args:
            obs, actions, next_obs, episodes: as in :meth:`score` and :meth:`observe`.
            exact: take the fused path only where its numbers are those of :meth:`score` then
                :meth:`observe`: one minibatch holds the whole batch, and the reward's training
                pass scores as :meth:`score` does (:meth:`_fused_scores_exact`). The env wrappers
                pass ``True``.

        Returns:
            ``(scores, metrics)``: what :meth:`score` and :meth:`observe` return.

        A subclass that overrides :meth:`score` or :meth:`observe` gets them called, in that order.
        """
        if not self._base_entry_points():
            kw = {"episodes": episodes} if self.episodic else {}
            return self.score(obs, actions, next_obs, **kw), self.observe(obs, actions, next_obs)
        o, a, n = self._validate(obs, actions, next_obs, self._score_and_observe_fields(obs, actions, next_obs))
        return self._score_and_observe_validated(o, a, n, exact, self._episodes_for(episodes, o, n))

    def _base_entry_points(self) -> bool:
        """Whether ``score``, ``observe`` and ``score_and_observe`` are this class's own (not overridden)."""
        cls = type(self)
        return (cls.score is IntrinsicReward.score and cls.observe is IntrinsicReward.observe
                and cls.score_and_observe is IntrinsicReward.score_and_observe)

    def _score_and_observe_fields(self, obs, actions, next_obs) -> tuple[str, ...]:
        """Fields :meth:`score_and_observe` validates: those scored, those stored, and any passed."""
        given = {f for f, v in (("obs", obs), ("actions", actions), ("next_obs", next_obs)) if v is not None}
        return tuple(f for f in ("obs", "actions", "next_obs")
                     if f in self.buffer_fields or f in self.score_fields or f in given)

    def _score_and_observe_validated(self, o, a, n, exact: bool = False, episodes: Episodes | None = None,
                                     ) -> tuple[dict[str, np.ndarray], dict[str, float] | None]:
        """:meth:`score_and_observe` after validation: score, then observe (a reward with a fused
        path overrides it: :class:`semi_reward.fused.FusedRound`)."""
        scores = self._score_validated(o, a, n, episodes)
        return scores, self._observe_validated(o, a, n)

    def observe(self, obs, actions, next_obs) -> dict[str, float] | None:
        """Store ``B`` valid transitions and train when due; returns metrics if it trained.

        Every field passed is validated (also those this reward does not store); fields in
        ``buffer_fields`` are required.
        """
        return self._observe_validated(*self._validate_for_observe(obs, actions, next_obs))

    def _validate_for_observe(self, obs, actions, next_obs):
        """:meth:`observe`'s validation: every field passed, and the ``buffer_fields`` (required)."""
        given = tuple(f for f, v in (("obs", obs), ("actions", actions), ("next_obs", next_obs)) if v is not None)
        return self._validate(obs, actions, next_obs, tuple(set(self.buffer_fields) | set(given)))

    def _observe_validated(self, o, a, n) -> dict[str, float] | None:
        """:meth:`observe` after validation: store, count, and train when due."""
        self._store(o, a, n, batch_size_of(n if n is not None else o))
        rounds, self._since_train = self._rounds_due(self.num_observed, self._since_train)
        return self.update(self.gradient_steps * rounds) if rounds else None

    def _rounds_due(self, observed: int, since: int) -> tuple[int, int]:
        """Training rounds due with ``observed`` transitions seen, ``since`` of them untrained, and the
        count of untrained ones after those rounds."""
        if observed < self.learning_starts or self.gradient_steps == 0:
            return 0, since
        rounds = since // self.train_freq
        if rounds == 0:
            return 0, since
        # "new": the round trains on every untrained row, so the count restarts from zero
        return rounds, 0 if self.train_on == "new" else since - rounds * self.train_freq

    def score_changes(self, batch_sizes: Iterable[int]) -> list[int]:
        """Which of these batches, observed in turn, would change what :meth:`score` returns after
        them: a training round, or a statistic the scores use (nothing changes here).

        :meth:`semi_reward.wrappers.RewardMixer.rollout` scores many steps in chunks that end there,
        so every step is scored by the model that step-by-step observing would have used.

        Example:
            >>> from gymnasium import spaces
            >>> from semi_reward import ICM
            >>> r = ICM(spaces.Dict({"x": spaces.Box(-1, 1, (2,))}), spaces.Discrete(2),
            ...         learning_starts=8, train_freq=8)
            >>> r.score_changes([4, 4, 4, 4, 4, 4])
            [1, 3, 5]
        """
        observed, since, due = self.num_observed, self._since_train, []
        state = self._scoring_state()
        for i, b in enumerate(batch_sizes):
            observed, since = observed + int(b), since + int(b)
            rounds, after = self._rounds_due(observed, since)
            changed, state = self._observe_changes_scores(state, observed, since, int(b), rounds)
            since = after
            if rounds or changed:
                due.append(i)
        return due

    def _scoring_state(self) -> Any:
        """What :meth:`_observe_changes_scores` follows across batches (a subclass's own)."""
        return None

    def _observe_changes_scores(self, state: Any, observed: int, since: int, b: int, rounds: int) -> tuple[bool, Any]:
        """Whether storing a batch of ``b`` (``observed`` and ``since`` counted with it, ``rounds``
        due) changes the scores apart from training, and the state after it. Default: never."""
        return False, state

    def _store(self, o, a, n, b: int) -> None:
        """Add ``b`` validated transitions to the buffer and count them (no training)."""
        self.buffer.add(o, a, n)
        self.num_observed += b
        self._since_train += b
        self._untrained = min(self._untrained + b, len(self.buffer))
        self._on_observe(b)

    def _round_rows(self) -> np.ndarray:
        """Buffer indices a ``train_on="new"`` round trains on: the untrained rows, oldest first."""
        n = min(self._untrained, len(self.buffer))
        if n == 0:  # e.g. update() called by hand right after a round: the newest minibatch's worth
            n = min(self.batch_size, len(self.buffer))
        return (self.buffer.pos - n + np.arange(n)) % self.buffer.capacity

    def update(self, gradient_steps: int | None = None) -> dict[str, float]:
        """Train now: ``gradient_steps`` (default ``self.gradient_steps``) minibatches from the buffer."""
        if self.optimizer is None:
            raise RuntimeError(f"{type(self).__name__} did not call setup_optimizer() in __init__")
        steps = self.gradient_steps if gradient_steps is None else int(gradient_steps)
        if len(self.buffer) < 2:
            raise ValueError(
                f"cannot train on {len(self.buffer)} stored transitions; observe() at least 2 first"
            )
        return self._train(steps, self._round_rows() if self.train_on == "new" else None)

    def _train(self, steps: int, rows: np.ndarray | None, context: Any = None, loss_fn=None) -> dict[str, float]:
        """``steps`` gradient steps on minibatches from the buffer (``rows``: an epoch over them).

        Gradients are switched on here: torchrl's collectors and skrl's trainers step envs under
        ``torch.no_grad()`` or ``torch.inference_mode()``, and the reward trains inside ``env.step``.
        """
        with torch.inference_mode(False), torch.enable_grad():
            return self._train_steps(steps, rows, context, loss_fn)

    def _train_steps(self, steps: int, rows: np.ndarray | None, context: Any, loss_fn) -> dict[str, float]:
        if rows is not None:
            batches = self._epoch_batches(rows, steps, context)
            self._untrained = 0
        sums: dict[str, float] = {}
        self.nets.train()
        for step in range(steps):
            idx = self.buffer.sample_indices(self.batch_size) if rows is None else batches[step]
            batch = self.buffer.get(idx)
            tb = {f: (to_tensor_dict(v, self.device) if isinstance(v, dict) else to_device(v, self.device))
                  for f, v in batch.items()}
            loss, metrics = self._loss(tb) if loss_fn is None else loss_fn(tb, idx)
            if not torch.isfinite(loss):
                raise FloatingPointError(
                    f"{type(self).__name__} loss became {loss.item()}; the step was skipped and the "
                    "parameters are unchanged. Fix: lower learning_rate or check the observations."
                )
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if self.max_grad_norm is not None:
                nn.utils.clip_grad_norm_([p for g in self.optimizer.param_groups for p in g["params"]],
                                         self.max_grad_norm)
            self.optimizer.step()
            self.num_updates += 1
            for k, v in metrics.items():
                sums[k] = sums.get(k, 0.0) + float(v)
        self.nets.eval()
        out = {f"{self.name}/{k}": v / max(steps, 1) for k, v in sums.items()}
        out[f"{self.name}/updates"] = float(self.num_updates)
        self._metrics.update(out)
        self._after_update()
        return dict(out)

    @property
    def metrics(self) -> dict[str, float]:
        """Latest training metrics (prefixed ``"<name>/"``), plus counters."""
        m = dict(self._metrics)
        m[f"{self.name}/observed"] = float(self.num_observed)
        m[f"{self.name}/buffer_size"] = float(len(self.buffer))
        return m

    def terms(self) -> list[tuple[str, float, IntrinsicReward]]:
        """The weighted parts of this reward: ``[(name, weight, reward)]``; one part here."""
        return [(self.name, 1.0, self)]

    # ----------------------------------------------------------------- subclass hooks
    @abc.abstractmethod
    def _score(self, obs, actions, next_obs) -> dict[str, torch.Tensor]:
        """Components ``{name: (B,)}`` for tensors on ``self.device`` (under ``no_grad``); an
        :attr:`episodic` reward's takes ``episodes=`` too."""

    @abc.abstractmethod
    def _loss(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss of one minibatch, and metrics to log."""

    def _epoch_batches(self, rows: np.ndarray, steps: int, context: Any) -> list[np.ndarray]:
        """Minibatch indices of a ``train_on="new"`` round over ``rows`` (``context``: of a fused call)."""
        return self.buffer.epoch_indices(rows, steps, self.batch_size)

    def _combine(self, components: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The reward's own mix of its components ("total"); default: their sum."""
        return sum(components.values())  # type: ignore[return-value]

    def _on_observe(self, num_new: int) -> None:  # noqa: B027
        """Called after new transitions were stored (before any training)."""

    def _after_update(self) -> None:  # noqa: B027
        """Called after every training round."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(modalities={self.modalities}, device={self.device})"
