"""Rewards by name: :func:`make_reward` builds a reward from a string such as ``"semi-pa+icm"``.

The command-line form::

    spec   := term ("+" term)*
    term   := [weight "*"] name          e.g.  "semi-pa+disagreement", "0.5*icm + semi-p", "rnd"

with the registered names below (case-insensitive; :func:`register_reward` adds your own).
Weights must be finite and positive: a negative weight would reward familiarity, and a zero weight
is a term that does nothing (drop it). A spec of one unweighted name returns that reward itself;
several terms make a :class:`semi_reward.CombinedReward`.

==================  =============================================================================
name                reward
==================  =============================================================================
``semi-p``          :class:`semi_reward.SEMI` with ``use_action=False``: perceptual incongruity only
``semi-pa``         :class:`semi_reward.SEMI`: perceptual + action incongruity (alias ``semi``)
``icm``             :class:`semi_reward.rewards.icm.ICM`, curiosity (Pathak et al. 2017) (alias ``curiosity``)
``icm-random``      :class:`semi_reward.rewards.icm.ICM` with random features (Burda et al. 2018)
``disagreement``    :class:`semi_reward.rewards.disagreement.Disagreement` (Pathak et al. 2019)
``rnd``             :class:`semi_reward.rewards.rnd.RND` (Burda et al. 2018)
``she``             :class:`semi_reward.rewards.see_hear_explore.SeeHearExplore` (Dean et al. 2020)
``she-prediction``  its audio-prediction variant
``noisy-agents``    :class:`semi_reward.rewards.noisy_agents.NoisyAgents` (Gan et al. 2020)
``e3b``             :class:`semi_reward.rewards.e3b.E3B`, elliptical episodic bonus (Henaff et al. 2022)
``re3``             :class:`semi_reward.rewards.re3.RE3`, k-NN entropy of random features (Seo et al. 2021)
``ride``            :class:`semi_reward.rewards.ride.RIDE`, impact over episodic counts (Raileanu et al. 2020)
``ngu``             :class:`semi_reward.rewards.ngu.NGU`, episodic k-NN times RND (Badia et al. 2020)
``pseudo-counts``   :class:`semi_reward.rewards.pseudo_counts.PseudoCounts`, SimHash counts (Tang et al. 2017)
``pseudo-counts-episodic``  the same, counted within each episode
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
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from gymnasium import spaces

from semi_reward.base import IntrinsicReward
from semi_reward.modalities import resolve_modalities
from semi_reward.rewards.combined import CombinedReward, check_term_weight

__all__ = ["make_reward", "parse_spec", "register_reward", "unregister_reward", "available_rewards"]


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
    "semi-p": _Entry("semi_reward.rewards.semi:SEMI", {"use_action": False}, 2, "SEMI, perceptual incongruity only"),
    "semi-pa": _Entry("semi_reward.rewards.semi:SEMI", {"use_action": True}, 2, "SEMI, perceptual + action incongruity"),
    "icm": _Entry("semi_reward.rewards.icm:ICM", {}, 1, "curiosity, Pathak et al. 2017"),
    "icm-random": _Entry("semi_reward.rewards.icm:ICM", {"random_features": True}, 1, "curiosity on random features, Burda et al. 2018"),
    "disagreement": _Entry("semi_reward.rewards.disagreement:Disagreement", {}, 1, "ensemble disagreement, Pathak et al. 2019"),
    "rnd": _Entry("semi_reward.rewards.rnd:RND", {}, 1, "random network distillation, Burda et al. 2018"),
    "she": _Entry("semi_reward.rewards.see_hear_explore:SeeHearExplore", {}, 2,
                  "See, Hear, Explore: audio-visual association, Dean et al. 2020"),
    "she-prediction": _Entry("semi_reward.rewards.see_hear_explore:SeeHearExplore", {"variant": "prediction"}, 2,
                             "See, Hear, Explore's audio-prediction variant, Dean et al. 2020"),
    "noisy-agents": _Entry("semi_reward.rewards.noisy_agents:NoisyAgents", {}, 2,
                           "Noisy Agents: surprise at the next sound's event class, Gan et al. 2020"),
    "e3b": _Entry("semi_reward.rewards.e3b:E3B", {}, 1, "elliptical episodic bonus, Henaff et al. 2022"),
    "re3": _Entry("semi_reward.rewards.re3:RE3", {}, 1, "k-NN state entropy of random features, Seo et al. 2021"),
    "ride": _Entry("semi_reward.rewards.ride:RIDE", {}, 1, "impact-driven exploration, Raileanu & Rocktaschel 2020"),
    "ngu": _Entry("semi_reward.rewards.ngu:NGU", {}, 1, "Never Give Up: episodic k-NN times RND, Badia et al. 2020"),
    "pseudo-counts": _Entry("semi_reward.rewards.pseudo_counts:PseudoCounts", {}, 1,
                            "SimHash pseudo-counts, Tang et al. 2017"),
    "pseudo-counts-episodic": _Entry("semi_reward.rewards.pseudo_counts:PseudoCounts", {"episodic": True}, 1,
                                     "SimHash pseudo-counts within each episode, Tang et al. 2017"),
}
_ALIASES: dict[str, str] = {"semi": "semi-pa", "curiosity": "icm", "see-hear-explore": "she",
                            "auditory-events": "noisy-agents", "simhash": "pseudo-counts"}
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
        >>> from semi_reward.rewards.rnd import RND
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
        check_term_weight(1.0 if weight is None else weight, name, spec)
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
