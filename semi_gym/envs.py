"""The vector env of a ``semi-explore`` run: ids registered, options checked, envs seeded.

An unknown env id, or an ``--env-kwargs`` key the env does not take, is a ``ValueError`` that
names close ids or options and the fix, raised before any env process starts.
"""

from __future__ import annotations

import difflib
import inspect
import json
from collections.abc import Mapping
from typing import Any

__all__ = ["check_env_id", "check_env_kwargs", "checked_make", "env_metadata", "make_vec_env", "register_ids"]


def register_ids(env_id: str) -> None:
    import semi_envs  # noqa: F401  (registers SEMI/ ids)

    if env_id.startswith("ALE/"):
        import gymnasium as gym

        try:
            import ale_py
        except ImportError as exc:  # pragma: no cover
            raise ImportError(f"{env_id} needs ale-py: pip install 'semi-gym[ale]'.") from exc
        gym.register_envs(ale_py)


def _make_env_fn(env_id: str, env_kwargs: Mapping[str, Any]) -> Any:
    def _init() -> Any:
        import gymnasium as gym

        register_ids(env_id)
        return gym.make(env_id, **dict(env_kwargs))

    return _init


def make_vec_env(env_id: str, n_envs: int, *, seed: int = 0, env_kwargs: Mapping[str, Any] | None = None,
                 vec: str = "dummy") -> Any:
    """``VecMonitor(DummyVecEnv | SubprocVecEnv)`` of ``n_envs`` copies of ``env_id``, seeded.

    Raises:
        ValueError: if the env id is not registered (the message lists close ``SEMI/`` ids).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    check_env_id(env_id)
    env_kwargs = dict(env_kwargs or {})
    check_env_kwargs(env_id, env_kwargs)
    fns = [_make_env_fn(env_id, env_kwargs) for _ in range(n_envs)]
    if vec == "subproc":  # an env that cannot be built fails here, with its message, not in a worker
        checked_make(env_id, env_kwargs, fns[0]).close()
        venv = SubprocVecEnv(fns)
    else:
        venv = checked_make(env_id, env_kwargs, lambda: DummyVecEnv(fns))
    venv.seed(seed)
    return VecMonitor(venv)


def check_env_id(env_id: str, flag: str = "--env") -> None:
    """Register the ids, then raise ``ValueError`` naming close ids if ``env_id`` is not one of them."""
    import gymnasium as gym

    register_ids(env_id)
    if ":" not in env_id and env_id not in gym.registry:
        known = sorted(i for i in gym.registry if i.startswith("SEMI/"))
        close = difflib.get_close_matches(env_id, list(gym.registry), n=3, cutoff=0.5)
        hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(
            f"Unknown env id {env_id!r}.{hint} Registered SEMI ids: {known}. Fix: pass {flag} with one of them."
        )


def _env_options(env_id: str) -> tuple[set[str], bool]:
    """Keyword options ``gym.make(env_id, **kw)`` takes, and whether it takes any (``**kwargs``)."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    spec = gym.spec(env_id)
    creator = load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
    names = {"max_episode_steps", "disable_env_checker", *spec.kwargs}
    open_ended = False
    try:
        params = inspect.signature(creator).parameters.values()
    except (TypeError, ValueError):
        return names, True
    for p in params:
        if p.kind == p.VAR_KEYWORD:
            open_ended = True
        elif p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD):
            names.add(p.name)
    game = getattr(creator, "game_class", None)  # the arcade games: their options are the game's
    if game is not None and isinstance(getattr(game, "option_defaults", None), Mapping):
        names |= set(game.option_defaults)
        open_ended = False
    return names, open_ended


def check_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> None:
    """Raise ``ValueError`` naming the fix when ``env_kwargs`` holds an option ``env_id`` does not take."""
    if ":" in env_id:
        return
    try:
        names, open_ended = _env_options(env_id)
    except Exception:  # noqa: BLE001 - the env's own error, at gym.make, is then the message
        return
    unknown = [k for k in env_kwargs if k not in names]
    if unknown and not open_ended:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(k, sorted(names), n=1, cutoff=0.6)
            hints.append(f"{k!r} (did you mean {close[0]!r}?)" if close else repr(k))
        raise ValueError(
            f"--env-kwargs: {env_id} has no option {', '.join(hints)}; its options are "
            f"{sorted(n for n in names if not n.startswith('_'))}. Fix: correct the key in --env-kwargs."
        )


def checked_make(env_id: str, env_kwargs: Mapping[str, Any], make: Any) -> Any:
    """``make()``, with the env's ``TypeError`` for a bad option turned into a ``ValueError`` naming --env-kwargs."""
    try:
        return make()
    except TypeError as exc:
        raise ValueError(
            f"--env-kwargs {json.dumps(dict(env_kwargs))} rejected by {env_id}: {exc}. "
            "Fix: correct the key or value in --env-kwargs."
        ) from exc


def env_metadata(venv: Any) -> dict[str, Any]:
    meta = venv.get_attr("metadata", indices=[0])[0]
    return dict(meta or {})
