"""Weighted sums of intrinsic rewards, and building rewards from a string such as ``"semi-pa+icm"``.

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

:func:`make_reward` parses the command-line form::

    spec   := term ("+" term)*
    term   := [weight "*"] name          e.g.  "semi-pa+disagreement", "0.5*icm + semi-p", "rnd"

with the registered names below (case-insensitive; :func:`register_reward` adds your own).
Weights must be finite and positive: a negative weight would reward familiarity, and a zero weight
is a term that does nothing (drop it). A spec of one unweighted name returns that reward itself.

==================  =============================================================================
name                reward
==================  =============================================================================
``semi-p``          :class:`semi_reward.SEMI` with ``use_action=False``: perceptual incongruity only
``semi-pa``         :class:`semi_reward.SEMI`: perceptual + action incongruity (alias ``semi``)
``icm``             :class:`semi_reward.icm.ICM`, curiosity (Pathak et al. 2017) (alias ``curiosity``)
``icm-random``      :class:`semi_reward.icm.ICM` with random features (Burda et al. 2018)
``disagreement``    :class:`semi_reward.disagreement.Disagreement` (Pathak et al. 2019)
``rnd``             :class:`semi_reward.rnd.RND` (Burda et al. 2018)
==================  =============================================================================

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    >>> reward = make_reward("0.5*rnd+icm", space, spaces.Discrete(3), feature_dim=16, seed=0)
    >>> [(name, w) for name, w, _ in reward.terms()]
    [('rnd', 0.5), ('icm', 1.0)]
    >>> obs = {"image": np.zeros((2, 16, 16, 3), np.uint8), "audio": np.zeros((2, 256), np.float32)}
    >>> sorted(reward.score(obs, np.zeros(2, dtype=np.int64), obs))
    ['icm/forward_error', 'icm/total', 'rnd/prediction_error', 'rnd/total', 'total']
    >>> make_reward("icm+rdn", space, spaces.Discrete(3))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ValueError: unknown reward 'rdn' in spec 'icm+rdn' (did you mean 'rnd'?)...
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from semi_reward.base import IntrinsicReward, _check_reward_state, rebuild_reward
from semi_reward.modalities import resolve_modalities

__all__ = [
    "CombinedReward",
    "make_reward",
    "parse_spec",
    "register_reward",
    "unregister_reward",
    "available_rewards",
]


# ---------------------------------------------------------------------------------- combination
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
        >>> from semi_reward.rnd import RND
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
            _check_weight(weight, name or reward.name)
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

    # -- scoring and learning
    def score(self, obs, actions, next_obs) -> dict[str, np.ndarray]:
        """Every part's components as ``"<term>/<component>"`` plus ``"total"`` (weighted raw sum)."""
        return self._merge_scores([reward.score(obs, actions, next_obs) for _, _, reward in self._parts])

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

    def score_and_observe(self, obs, actions, next_obs) -> tuple[dict[str, np.ndarray], dict[str, float] | None]:
        """Each part's :meth:`~IntrinsicReward.score_and_observe` (its fused path where it has one).

        Returns what :meth:`score` and :meth:`observe` return. The batch is validated for every
        part before any part scores or stores it, so a bad batch changes nothing.
        """
        for _, _, reward in self._parts:
            reward._validate(obs, actions, next_obs, reward.score_fields)
            reward._validate_for_observe(obs, actions, next_obs)
        part_scores, merged, trained = [], {}, False
        for name, _, reward in self._parts:
            scores, m = reward.score_and_observe(obs, actions, next_obs)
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
            specs.append({"name": name, "weight": weight, "class": st["class"],
                          "init_args": st["init_args"], "init_kwargs": st["init_kwargs"]})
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
        _check_reward_state(state, what)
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


def _check_weight(weight: Any, name: str, spec: str | None = None) -> None:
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


# ---------------------------------------------------------------------------------- registry
@dataclass(frozen=True)
class _Entry:
    target: str | Callable[..., IntrinsicReward]  # "module:Class" (imported lazily) or a callable
    defaults: Mapping[str, Any] = field(default_factory=dict)
    min_modalities: int = 1
    description: str = ""

    def resolve(self) -> Callable[..., IntrinsicReward]:
        if callable(self.target):
            return self.target
        module, _, name = self.target.partition(":")
        return getattr(importlib.import_module(module), name)


_REGISTRY: dict[str, _Entry] = {
    "semi-p": _Entry("semi_reward.semi:SEMI", {"use_action": False}, 2, "SEMI, perceptual incongruity only"),
    "semi-pa": _Entry("semi_reward.semi:SEMI", {"use_action": True}, 2, "SEMI, perceptual + action incongruity"),
    "icm": _Entry("semi_reward.icm:ICM", {}, 1, "curiosity, Pathak et al. 2017"),
    "icm-random": _Entry("semi_reward.icm:ICM", {"random_features": True}, 1, "curiosity on random features, Burda et al. 2018"),
    "disagreement": _Entry("semi_reward.disagreement:Disagreement", {}, 1, "ensemble disagreement, Pathak et al. 2019"),
    "rnd": _Entry("semi_reward.rnd:RND", {}, 1, "random network distillation, Burda et al. 2018"),
}
_ALIASES: dict[str, str] = {"semi": "semi-pa", "curiosity": "icm"}
_BUILTIN = frozenset(_REGISTRY) | frozenset(_ALIASES)

_NAME_RE = re.compile(r"^[a-z][a-z0-9_\-]*$")


def register_reward(
    name: str,
    factory: str | Callable[..., IntrinsicReward],
    *,
    defaults: Mapping[str, Any] | None = None,
    min_modalities: int = 1,
    description: str = "",
    overwrite: bool = False,
) -> None:
    """Make ``name`` usable in :func:`make_reward` specs.

    Args:
        name: lowercase letters, digits, ``-`` and ``_``, starting with a letter.
        factory: a callable ``(observation_space, action_space, **kwargs) -> IntrinsicReward``
            (e.g. the class) or an import path ``"module:Class"``.
        defaults: keyword arguments the name implies (e.g. ``{"random_features": True}``).
        min_modalities: fewest modalities the reward accepts (checked before building it).
        description: one line for :func:`available_rewards`.
        overwrite: allow replacing an existing name.

    Example:
        >>> from semi_reward.rnd import RND
        >>> register_reward("rnd-full", RND, defaults={"update_proportion": 1.0})
        >>> "rnd-full" in available_rewards()
        True
        >>> unregister_reward("rnd-full")
    """
    key = name.strip().lower()
    if not _NAME_RE.match(key):
        raise ValueError(f"reward name {name!r} must be lowercase letters, digits, '-' or '_', starting with a letter")
    if (key in _REGISTRY or key in _ALIASES) and not overwrite:
        raise ValueError(f"reward name {key!r} is already registered. Fix: pick another name or pass overwrite=True")
    _ALIASES.pop(key, None)
    _REGISTRY[key] = _Entry(factory, dict(defaults or {}), int(min_modalities), description)


def unregister_reward(name: str) -> None:
    """Remove a name added by :func:`register_reward` (built-in names cannot be removed)."""
    key = name.strip().lower()
    if key in _BUILTIN:
        raise ValueError(f"{key!r} is a built-in reward name and cannot be removed")
    if key not in _REGISTRY:
        raise KeyError(f"no reward named {key!r} is registered")
    del _REGISTRY[key]


def available_rewards() -> dict[str, str]:
    """``{name: description}`` of every registered name (aliases included)."""
    out = {k: e.description for k, e in _REGISTRY.items()}
    out.update({a: f"alias of {t!r}" for a, t in _ALIASES.items()})
    return out


_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|[+-]?nan|[+-]?inf(?:inity)?"
_TERM_RE = re.compile(rf"\s*(?:(?P<weight>{_NUM})\s*\*\s*)?(?P<name>[A-Za-z][A-Za-z0-9_\-]*)\s*", re.IGNORECASE)


def parse_spec(spec: str) -> list[tuple[str, float]]:
    """``"0.5*icm+semi-pa"`` -> ``[("icm", 0.5), ("semi-pa", 1.0)]`` (names canonical, aliases resolved).

    Raises ``ValueError`` for syntax errors, unknown names, repeated names, and weights that are
    not finite and positive.

    Example:
        >>> parse_spec("Semi + 2*curiosity")
        [('semi-pa', 1.0), ('icm', 2.0)]
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(
            f"a reward spec must be a non-empty string such as 'semi-pa' or 'semi-pa+disagreement', got {spec!r}"
        )
    out: list[tuple[str, float]] = []
    pos = 0
    while True:
        m = _TERM_RE.match(spec, pos)
        if m is None or m.end() == pos:
            raise ValueError(
                f"cannot parse reward spec {spec!r} at position {pos} ({spec[pos:pos + 12]!r}). "
                "Fix: write terms as [weight*]name joined by '+', e.g. '0.5*icm+semi-pa'."
            )
        raw_name = m.group("name")
        name = raw_name.lower()
        name = _ALIASES.get(name, name)
        if name not in _REGISTRY:
            close = difflib.get_close_matches(name, list(_REGISTRY) + list(_ALIASES), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"unknown reward {raw_name!r} in spec {spec!r}{hint}. Known rewards: "
                f"{', '.join(sorted(available_rewards()))}. Fix: use one of those, or register_reward() your own."
            )
        weight = m.group("weight")
        _check_weight(1.0 if weight is None else weight, name, spec)
        if any(n == name for n, _ in out):
            raise ValueError(
                f"reward {name!r} appears twice in spec {spec!r}. Fix: give it one weight, e.g. '2*{name}'."
            )
        out.append((name, 1.0 if weight is None else float(weight)))
        pos = m.end()
        if pos == len(spec):
            return out
        if spec[pos] != "+":
            raise ValueError(
                f"cannot parse reward spec {spec!r} at position {pos} ({spec[pos:pos + 12]!r}): expected '+' "
                "between terms. Fix: e.g. 'semi-pa+disagreement'."
            )
        pos += 1
        if not spec[pos:].strip():
            raise ValueError(f"reward spec {spec!r} ends with '+'. Fix: add a term after it or remove the '+'.")


def _accepted_kwargs(factory: Callable[..., Any]) -> set[str] | None:
    """Keyword names ``factory`` accepts (following ``**kwargs`` up to IntrinsicReward); None: anything."""
    names: set[str] = set()
    classes = factory.__mro__ if isinstance(factory, type) else ()
    funcs = [c.__init__ for c in classes if "__init__" in vars(c) and issubclass(c, IntrinsicReward)] or [factory]
    for fn in funcs:
        try:
            params = inspect.signature(fn).parameters.values()
        except (TypeError, ValueError):
            return None
        has_var = False
        for p in params:
            if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD):
                names.add(p.name)
            elif p.kind == p.VAR_KEYWORD:
                has_var = True
        if not has_var:
            return names
        if not isinstance(factory, type):
            return None
    return names


def make_reward(
    spec: str,
    observation_space: spaces.Space,
    action_space: spaces.Space,
    *,
    term_kwargs: Mapping[str, Mapping[str, Any]] | None = None,
    **kwargs: Any,
) -> IntrinsicReward:
    """Build the reward a spec names (see the module docstring for the grammar and the names).

    Args:
        spec: e.g. ``"semi-pa"``, ``"semi-pa+disagreement"``, ``"0.5*icm+semi-p"``.
        observation_space: the env's ``Dict`` observation space.
        action_space: the env's action space.
        term_kwargs: per-term keyword arguments, ``{name: {...}}`` (e.g. ``{"icm": {"beta": 0.1}}``).
        **kwargs: passed to every term that accepts them (``modalities``, ``metadata``,
            ``feature_dim``, ``device``, schedule...); a keyword no term accepts is an error. With
            ``seed=s``, term ``i`` gets ``s + i`` so that the parts do not share initialisations.

    Returns:
        The reward itself for a single unweighted name, else a :class:`CombinedReward`.

    Raises:
        ValueError: syntax errors, unknown names, bad weights, or an environment lacking the
            modalities a term needs (e.g. SEMI needs at least two).
        TypeError: a keyword argument that no term accepts.
    """
    terms = parse_spec(spec)
    term_kwargs = {(_ALIASES.get(k.lower(), k.lower())): dict(v) for k, v in (term_kwargs or {}).items()}
    for k in term_kwargs:
        if k not in {n for n, _ in terms}:
            raise ValueError(f"term_kwargs names {k!r}, which is not a term of spec {spec!r}")
    entries = {name: _REGISTRY[name] for name, _ in terms}
    # 1. every term can see enough modalities (one clear error, before building anything)
    for name, entry in entries.items():
        try:
            resolve_modalities(observation_space, kwargs.get("modalities"), kwargs.get("metadata"),
                               entry.min_modalities)
        except (TypeError, ValueError) as err:
            raise type(err)(f"reward {name!r} (from spec {spec!r}) cannot use this environment: {err}") from None
    # 2. route keyword arguments
    factories = {name: entry.resolve() for name, entry in entries.items()}
    accepted = {name: _accepted_kwargs(f) for name, f in factories.items()}
    for key in kwargs:
        if not any(acc is None or key in acc for acc in accepted.values()):
            known = sorted(set().union(*(acc for acc in accepted.values() if acc is not None))
                           - {"self", "observation_space", "action_space"})
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise TypeError(
                f"make_reward got keyword {key!r}{hint}, which no term of {spec!r} accepts; they accept "
                f"{known}. Fix: check its spelling, or pass it to one term with term_kwargs={{name: {{...}}}}."
            )
    built: list[tuple[str, IntrinsicReward, float]] = []
    for i, (name, weight) in enumerate(terms):
        acc = accepted[name]
        kw = {k: v for k, v in kwargs.items() if acc is None or k in acc}
        if kw.get("seed") is not None:
            kw["seed"] = int(kw["seed"]) + i
        kw.update(entries[name].defaults)
        kw.update(term_kwargs.get(name, {}))
        built.append((name, factories[name](observation_space, action_space, **kw), weight))
    if len(built) == 1 and built[0][2] == 1.0:
        return built[0][1]
    return CombinedReward(built)
