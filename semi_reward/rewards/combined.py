"""Weighted sums of intrinsic rewards (:class:`CombinedReward`).

The SEMI paper combines its reward with curiosity and with disagreement ("Curiosity + SEMI (PA)",
"Disagreement + SEMI (PA)", Table 1) by summing them. :class:`CombinedReward` is such a sum:

* its :meth:`~CombinedReward.terms` are its parts ``[(name, weight, reward)]``, so the wrappers
  (:mod:`semi_reward.wrappers`, :mod:`semi_reward.sb3`) normalize **each term on its own** (running
  RMS of its forward-filtered returns) before the weighted sum, and report every component of
  every term as ``"<term>/<component>"`` in ``info["reward_components"]``;
* :meth:`~CombinedReward.observe` feeds every part (each keeps its own buffer and schedule) after
  validating the batch for all of them, so a bad batch changes nothing;
* its own :meth:`~CombinedReward.score` returns every part's components (prefixed) and ``"total"``,
  the weighted sum of the parts' raw (unnormalized) totals.

Combinations are usually built from a spec string such as ``"semi-pa+icm"`` by
:func:`semi_reward.make_reward` (:mod:`semi_reward.registry`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from semi_reward.base import IntrinsicReward
from semi_reward.persistence import check_reward_state, rebuild_reward

__all__ = ["CombinedReward", "check_term_weight", "score_part"]


def score_part(reward: IntrinsicReward, obs, actions, next_obs, episodes=None) -> dict[str, np.ndarray]:
    """``reward.score`` of a batch, with ``episodes`` where the reward is episodic (the others'
    ``score`` may be a user's own, without that keyword)."""
    if reward.episodic:
        return reward.score(obs, actions, next_obs, episodes=episodes)
    return reward.score(obs, actions, next_obs)


class CombinedReward(IntrinsicReward):
    """A weighted sum of intrinsic rewards, each kept, trained and normalized on its own.

    Args:
        terms: ``[(reward, weight), ...]`` (or ``[(name, reward, weight), ...]`` to name the
            terms); weights finite and > 0. Every reward must be built for the same observation
            and action spaces.
        device: only used when rebuilding a saved combination (:meth:`IntrinsicReward.load`).

    Term names default to each reward's ``name``; repeated names get ``-2``, ``-3`` suffixes.

    Example:
        >>> import numpy as np
        >>> from gymnasium import spaces
        >>> from semi_reward.rewards.rnd import RND
        >>> space = spaces.Dict({"v": spaces.Box(-1.0, 1.0, (4,), np.float32)})
        >>> a, b = RND(space, spaces.Discrete(2), seed=0), RND(space, spaces.Discrete(2), seed=1)
        >>> [(n, w) for n, w, _ in CombinedReward([(a, 1.0), (b, 2.0)]).terms()]
        [('rnd', 1.0), ('rnd-2', 2.0)]
    """

    name = "combined"

    def __init__(self, terms: Sequence[Any], *, device: Any = None):  # noqa: D107 - see class docstring
        parts: list[tuple[str, float, IntrinsicReward]] = []
        for i, item in enumerate(terms):
            if isinstance(item, Mapping):  # a saved term being rebuilt by IntrinsicReward.load
                name, reward, weight = item["name"], rebuild_reward(item, IntrinsicReward, device, what=f"saved term {i}"), item["weight"]
            elif len(item) == 3:
                name, reward, weight = item
            elif len(item) == 2:
                reward, weight = item
                name = None
            else:
                raise ValueError(f"term {i} must be (reward, weight) or (name, reward, weight), got {item!r}")
            if not isinstance(reward, IntrinsicReward):
                raise TypeError(f"term {i} is a {type(reward).__name__}, not an IntrinsicReward")
            if isinstance(reward, CombinedReward):
                raise TypeError("nest combinations by listing their terms instead: CombinedReward(a.terms() + ...)")
            check_term_weight(weight, name or reward.name)
            parts.append((name, float(weight), reward))
        if not parts:
            raise ValueError("CombinedReward needs at least one (reward, weight) term")
        first = parts[0][2]
        for name, _, reward in parts[1:]:
            if reward.observation_space != first.observation_space or reward.action_space != first.action_space:
                raise ValueError(
                    f"term {name or reward.name!r} was built for other spaces than {first.name!r}. "
                    "Fix: build every term from the same env's observation and action spaces."
                )
        used: dict[str, int] = {}
        named = []
        for name, weight, reward in parts:
            base = name or reward.name
            used[base] = used.get(base, 0) + 1
            named.append((base if used[base] == 1 else f"{base}-{used[base]}", weight, reward))
        if len({n for n, _, _ in named}) != len(named):
            raise ValueError(f"term names must be unique, got {[n for n, _, _ in named]}")
        self._parts = named
        self.observation_space = first.observation_space
        self.action_space = first.action_space
        keys = [k for k in first.observation_space.spaces if any(k in r.modalities for _, _, r in named)]
        self.modalities = {k: next(r.modalities[k] for _, _, r in named if k in r.modalities) for k in keys}
        self.modality_keys = list(self.modalities)
        self.device = first.device
        self.name = "+".join(n for n, _, _ in named)
        self.component_names = tuple(f"{n}/{c}" for n, _, r in named for c in (*r.component_names, "total"))
        self.score_fields = tuple(f for f in ("obs", "actions", "next_obs") if any(f in r.score_fields for _, _, r in named))
        self.buffer_fields = tuple(f for f in ("obs", "actions", "next_obs") if any(f in r.buffer_fields for _, _, r in named))
        self.min_modalities = max(r.min_modalities for _, _, r in named)
        self.episodic = any(r.episodic for _, _, r in named)

    # -- the parts
    def terms(self) -> list[tuple[str, float, IntrinsicReward]]:
        """``[(name, weight, reward)]`` for every part, in order."""
        return list(self._parts)

    @property
    def num_observed(self) -> int:  # type: ignore[override]
        return max(r.num_observed for _, _, r in self._parts)

    @property
    def num_updates(self) -> int:  # type: ignore[override]
        return sum(r.num_updates for _, _, r in self._parts)

    def score_changes(self, batch_sizes) -> list[int]:
        """The batches after which any part's scores would change (each part keeps its own schedule)."""
        sizes = list(batch_sizes)
        return sorted(set().union(*(r.score_changes(sizes) for _, _, r in self._parts)))

    # -- scoring and learning
    def score(self, obs, actions, next_obs, *, episodes=None) -> dict[str, np.ndarray]:
        """Every part's components as ``"<term>/<component>"`` plus ``"total"`` (weighted raw sum);
        ``episodes`` goes to the episodic parts."""
        return self._merge_scores([score_part(reward, obs, actions, next_obs, episodes) for _, _, reward in self._parts])

    def _merge_scores(self, part_scores: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        total = None
        for (name, weight, _), scores in zip(self._parts, part_scores, strict=True):
            for c, v in scores.items():
                out[f"{name}/{c}"] = v
            part = weight * scores["total"].astype(np.float64)
            total = part if total is None else total + part
        out["total"] = np.asarray(total, dtype=np.float32)
        return out

    def score_and_observe(self, obs, actions, next_obs, *, exact: bool = False, episodes=None,
                          ) -> tuple[dict[str, np.ndarray], dict[str, float] | None]:
        """Each part's :meth:`~IntrinsicReward.score_and_observe` (its fused path where it has one;
        ``exact`` as there; ``episodes`` to the episodic parts).

        Returns what :meth:`score` and :meth:`observe` return. The batch is validated once for
        every part before any part scores or stores it, so a bad batch changes nothing.
        """
        validated = [reward._validate(obs, actions, next_obs, reward._score_and_observe_fields(obs, actions, next_obs))
                     for _, _, reward in self._parts]
        part_scores, merged, trained = [], {}, False
        for (name, _, reward), batch in zip(self._parts, validated, strict=True):
            if reward._base_entry_points():
                part_episodes = reward._episodes_for(episodes, batch[0], batch[2])
                scores, m = reward._score_and_observe_validated(*batch, exact, part_episodes)
            elif reward.episodic:  # a part with its own score(), observe() or score_and_observe() gets the batch as given
                scores, m = reward.score_and_observe(obs, actions, next_obs, exact=exact, episodes=episodes)
            else:
                scores, m = reward.score_and_observe(obs, actions, next_obs, exact=exact)
            part_scores.append(scores)
            if m is not None:
                trained = True
                merged.update(self._rename(name, reward, m))
        return self._merge_scores(part_scores), (merged if trained else None)

    def observe(self, obs, actions, next_obs) -> dict[str, float] | None:
        """Validate the batch for every part (each part's batch is validated once), then let each
        store it and train when due."""
        validated = [reward._validate_for_observe(obs, actions, next_obs) for _, _, reward in self._parts]
        merged: dict[str, float] = {}
        trained = False
        for (name, _, reward), batch in zip(self._parts, validated, strict=True):
            if type(reward).observe is IntrinsicReward.observe:
                m = reward._observe_validated(*batch)
            else:  # a part with its own observe() gets the batch as given
                m = reward.observe(obs, actions, next_obs)
            if m is not None:
                trained = True
                merged.update(self._rename(name, reward, m))
        return merged if trained else None

    def update(self, gradient_steps: int | None = None) -> dict[str, float]:
        """Train every part now (see :meth:`IntrinsicReward.update`)."""
        merged: dict[str, float] = {}
        for name, _, reward in self._parts:
            merged.update(self._rename(name, reward, reward.update(gradient_steps)))
        return merged

    @staticmethod
    def _rename(name: str, reward: IntrinsicReward, metrics: Mapping[str, float]) -> dict[str, float]:
        prefix = f"{reward.name}/"
        return {(f"{name}/{k[len(prefix):]}" if k.startswith(prefix) else f"{name}/{k}"): v for k, v in metrics.items()}

    @property
    def metrics(self) -> dict[str, float]:
        """Every part's metrics, prefixed by the term's name."""
        merged: dict[str, float] = {}
        for name, _, reward in self._parts:
            merged.update(self._rename(name, reward, reward.metrics))
        return merged

    # -- persistence
    def state_dict(self, include_buffer: bool = False) -> dict:
        """Constructor specs of the parts (for :meth:`IntrinsicReward.load`) and their states."""
        specs, states = [], []
        for name, weight, reward in self._parts:
            st = reward.state_dict(include_buffer=include_buffer)
            specs.append({"name": name, "weight": weight, "class": st["class"], "init_args": st["init_args"],
                          "init_kwargs": st["init_kwargs"], "hyperparameters": st["hyperparameters"]})
            states.append(st)
        return {
            "format": 1,
            "class": f"{type(self).__module__}:{type(self).__qualname__}",
            "init_args": (specs,),
            "init_kwargs": {},
            "modality_spaces": self.modality_spaces(),
            "terms": states,
        }

    def check_state_dict(self, state: Any, what: str = "the state") -> None:
        """Raise, changing nothing, unless ``state`` is a combination with the same terms, each loadable."""
        check_reward_state(state, what)
        mine_class = f"{type(self).__module__}:{type(self).__qualname__}"
        mine = [n for n, _, _ in self._parts]
        if state["class"] != mine_class or "terms" not in state:
            raise ValueError(
                f"{what} holds a single {state['class']}, this reward is a combination of {mine}. Fix: "
                "load it with semi_reward.IntrinsicReward.load(path), or load it into that term only "
                f"(e.g. combined.terms()[0][2].load_file(path))."
            )
        saved = [s["name"] for s in state["init_args"][0]]
        if saved != mine:
            raise ValueError(f"{what}: saved combination has terms {saved}, this one {mine}. Fix: build the same spec.")
        for (name, _, reward), st in zip(self._parts, state["terms"], strict=True):
            reward.check_state_dict(st, f"{what} (term {name!r})")

    def load_state_dict(self, state: Mapping) -> None:
        """Restore :meth:`state_dict` into an identically built combination (checked first)."""
        self.check_state_dict(state)
        for (_, _, reward), st in zip(self._parts, state["terms"], strict=True):
            reward.load_state_dict(st)

    # -- IntrinsicReward's hooks are the parts' business
    def _score(self, obs, actions, next_obs):  # pragma: no cover - score() is overridden
        raise NotImplementedError

    def _loss(self, batch):  # pragma: no cover - update() is overridden
        raise NotImplementedError

    def __repr__(self) -> str:
        inner = ", ".join(f"{w:g}*{n}" for n, w, _ in self._parts)
        return f"CombinedReward({inner})"


def check_term_weight(weight: Any, name: str, spec: str | None = None) -> None:
    """Raise ``ValueError`` unless ``weight`` is a finite number > 0 (``spec``: named in the message)."""
    where = f" in spec {spec!r}" if spec else ""
    try:
        w = float(weight)
    except (TypeError, ValueError):
        raise ValueError(f"weight of {name!r}{where} must be a number, got {weight!r}") from None
    if math.isnan(w) or math.isinf(w):
        raise ValueError(f"weight of {name!r}{where} is {weight!r}. Fix: use a finite positive number such as 0.5.")
    if w < 0:
        raise ValueError(
            f"weight of {name!r}{where} is negative ({w:g}): every term is a novelty bonus, and a negative "
            "weight would reward familiar states. Fix: use a positive weight, or drop the term."
        )
    if w == 0:
        raise ValueError(f"weight of {name!r}{where} is 0, so the term would do nothing. Fix: drop it from the spec.")


