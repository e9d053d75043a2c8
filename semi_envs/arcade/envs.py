"""The Gymnasium adapters of the arcade engine: the single env and the batched vector env.

Both wrap an :class:`~semi_envs.arcade.game.ArcadeGame` (1 or ``num_envs`` envs in its arrays)
and run the same compiled rules; they add seeding, the sound-design and level options, autoreset
and the observation, info and render conventions (see :mod:`semi_envs.arcade.engine`).
"""

from __future__ import annotations

import copy
import pickle
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from semi_envs.arcade.game import DEFAULT_SAMPLE_RATE, STEP_SECONDS, ArcadeGame

__all__ = ["SOUND_DESIGNS", "ArcadeEnv", "ArcadeVectorEnv"]

SOUND_DESIGNS = ("shared", "per_seed", "per_level")
_SOUND_KEY = 0x534F554E44  # spawn key of the sound-design generator derived from an env's seed


def _check_options(name: str, options: dict[str, Any] | None, allowed: tuple[str, ...]) -> dict[str, Any]:
    options = {} if options is None else dict(options)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"{name}.reset got unknown option(s) {unknown}; valid reset options are {list(allowed)}")
    return options


def _level_rng(fixed_level: bool, level_seed: int, rng: np.random.Generator) -> np.random.Generator:
    return np.random.default_rng(level_seed) if fixed_level else rng


def _check_level_args(fixed_level: Any, level_seed: Any, sound_design: Any = "shared", sound_seed: Any = 0) -> None:
    if not isinstance(fixed_level, (bool, np.bool_)):
        raise TypeError(f"fixed_level={fixed_level!r} must be True or False (pick the level with level_seed=)")
    if not isinstance(level_seed, (int, np.integer)) or isinstance(level_seed, bool) or level_seed < 0:
        raise ValueError(f"level_seed={level_seed!r} must be an int >= 0")
    if not isinstance(sound_design, str) or sound_design not in SOUND_DESIGNS:
        raise ValueError(
            f"sound_design={sound_design!r} is not one of {list(SOUND_DESIGNS)}: 'shared' (default) gives "
            f"every env of the game the sounds of sound_seed, 'per_seed' draws each env's sounds from its "
            f"seed and keeps them across resets, 'per_level' draws new sounds at every reset"
        )
    if not isinstance(sound_seed, (int, np.integer)) or isinstance(sound_seed, bool) or sound_seed < 0:
        raise ValueError(f"sound_seed={sound_seed!r} must be an int >= 0 (the seed of the shared sound design)")


def _sound_generators(design: str, fixed_level: bool, sound_seed: int, rngs: Sequence[np.random.Generator],
                      sources: list[Any], envs: Sequence[int]) -> list[np.random.Generator | None] | None:
    """The sound generator of each env to reset (``None`` in the list: keep its bank).

    ``sources[i]`` remembers what env ``i``'s bank was drawn from (updated here): ``"shared"`` or
    the ``np_random`` it belongs to. ``None`` (no list): the level generator draws the sounds.
    """
    if fixed_level or design == "per_level":
        return None
    out: list[np.random.Generator | None] = []
    for i in envs:
        source = "shared" if design == "shared" else rngs[i]
        drawn = sources[i] == "shared" if design == "shared" else sources[i] is source
        if drawn:  # the bank was drawn from this source already: keep it
            out.append(None)
        elif design == "shared":
            out.append(np.random.default_rng(np.random.SeedSequence(sound_seed, spawn_key=(_SOUND_KEY,))))
        else:
            out.append(_sound_rng(rngs[i]))
        sources[i] = source
    return out


def _sound_rng(rng: np.random.Generator) -> np.random.Generator:
    """The generator of the per-seed sound design that belongs to an env's ``np_random``.

    A child of the generator's seed sequence (for ``reset(seed=s)``: ``SeedSequence(s,
    spawn_key=(_SOUND_KEY,))``); ``rng`` itself does not advance.
    """
    ss = getattr(rng.bit_generator, "seed_seq", None)
    if isinstance(ss, np.random.SeedSequence):
        return np.random.default_rng(
            np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, _SOUND_KEY), pool_size=ss.pool_size)
        )
    return np.random.default_rng(copy.deepcopy(rng).integers(2**63))  # no seed sequence: from its state


class ArcadeEnv(gym.Env):
    """Single-env adapter: an :class:`ArcadeGame` of one env (``B = 1``); subclass per game.

    Subclasses set :attr:`game_class` and document the spaces in their docstring.

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (the frame upscaled 4x from the native canvas).
        image_size: image size, int or ``(H, W)`` (default 64).
        audio_history: ``None`` (audio ``(L,)``) or ``K >= 1`` (audio ``(K, L)``).
        sample_rate: audio samples per second (default 16,000; the window is 64 ms).
        fixed_level: draw the same level, palette and sounds at every reset.
        level_seed: the seed of that fixed level.
        sound_design: ``"shared"`` (default): every env of the game plays the sounds of
            ``sound_seed``; ``"per_seed"``: each env's sounds are drawn from its seed (when a seed
            is given, or at the first reset) and kept across resets; ``"per_level"``: drawn again
            at every reset.
        sound_seed: the seed of the shared sound design (default 0).
        incongruity: probability in [0, 1] that an event occurrence sounds like another of the
            game's sounds (default 0).
        sound_dropout: probability in [0, 1] that an event occurrence makes no sound (default 0;
            ``incongruity + sound_dropout <= 1``).
        **options: game options.

    Example:
        >>> import gymnasium as gym
        >>> import semi_envs
        >>> env = gym.make("SEMI/Paddle-AV-v0", image_size=84, audio_history=5)
        >>> obs, info = env.reset(seed=0)
        >>> obs["image"].shape, obs["audio"].shape, sorted(info)
        ((84, 84, 3), (5, 1024), ['events', 'incongruent', 'lives', 'score'])
    """

    game_class: ClassVar[type[ArcadeGame]]
    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 1.0 / STEP_SECONDS,
        "modalities": {"image": "image", "audio": "audio"},
    }
    render_scale: ClassVar[int] = 4

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        image_size: int | tuple[int, int] = 64,
        audio_history: int | None = None,
        sample_rate: int = DEFAULT_SAMPLE_RATE,
        fixed_level: bool = False,
        level_seed: int = 0,
        sound_design: str = "shared",
        sound_seed: int = 0,
        incongruity: float = 0.0,
        sound_dropout: float = 0.0,
        **options: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not supported; use None or 'rgb_array'")
        _check_level_args(fixed_level, level_seed, sound_design, sound_seed)
        self.game = self.game_class(
            1,
            image_size=image_size,
            audio_history=audio_history,
            sample_rate=sample_rate,
            incongruity=incongruity,
            sound_dropout=sound_dropout,
            **options,
        )
        self.render_mode = render_mode
        self.fixed_level = bool(fixed_level)
        self.level_seed = int(level_seed)
        self.sound_design, self.sound_seed = sound_design, int(sound_seed)
        self._perturb = self.game._perturb
        self._sound_src: list[Any] = [None]  # what the bank was drawn from (see _sound_generators)
        self.observation_space = self.game.single_observation_space()
        self.action_space = spaces.Discrete(len(self.game_class.actions))
        self._n_actions = len(self.game_class.actions)
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a new episode (new level unless ``fixed_level``; new sounds as ``sound_design`` says)."""
        super().reset(seed=seed)
        _check_options(type(self).__name__, options, ())
        rng = self.np_random
        self.game.rngs[0] = rng
        sounds = _sound_generators(self.sound_design, self.fixed_level, self.sound_seed, [rng], self._sound_src, [0])
        self.game.reset_envs([0], [_level_rng(self.fixed_level, self.level_seed, rng)], sounds)
        self._needs_reset = False
        obs = self.game.observe()
        return {"image": obs["image"][0], "audio": obs["audio"][0]}, self._info()

    def _info(self) -> dict[str, Any]:
        g = self.game
        return {
            "score": int(g.score[0]),
            "lives": int(g.lives[0]),
            "events": g.event_names(0),
            "incongruent": bool(g.incongruent[0]),
        }

    def step(self, action: Any):
        """Advance one step; the reward is the change of score."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before the first step()")
        try:
            a = int(action)
            ok = a == action and 0 <= a < self._n_actions
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(
                f"action {action!r} is not in Discrete({self._n_actions}); valid actions are "
                + ", ".join(f"{k}={n}" for k, n in enumerate(self.game_class.actions))
            )
        g = self.game
        reward, terminated, truncated = g.step_one(a)
        obs = g.observe()
        return (
            {"image": obs["image"][0], "audio": obs["audio"][0]},
            reward,
            terminated,
            truncated,
            {
                "score": g.score.item(),
                "lives": g.lives.item(),
                "events": g.event_names(0),
                "incongruent": self._perturb and g.incongruent.item(),
            },
        )

    def get_state(self) -> bytes:
        """The whole game (level, sprites, sounds ringing, RNGs) as bytes, for :meth:`set_state`
        (:mod:`semi_envs.env_state`)."""
        return pickle.dumps((self.game, self._sound_src, self._needs_reset))

    def set_state(self, state: bytes) -> dict[str, np.ndarray]:
        """Continue from :meth:`get_state`'s bytes exactly as the env that wrote them would; the
        observation of that state."""
        self.game, self._sound_src, self._needs_reset = pickle.loads(state)
        self._np_random = self.game.rngs[0]  # one generator, as reset() makes it
        obs = self.game.observe()
        return {"image": obs["image"][0].copy(), "audio": obs["audio"][0].copy()}

    def render(self) -> np.ndarray | None:
        """Return the current frame, upscaled 4x from the native canvas, as ``(4h, 4w, 3)`` uint8."""
        if self.render_mode is None:
            return None
        s = self.render_scale
        return self.game.frame()[0].repeat(s, 0).repeat(s, 1)


class ArcadeVectorEnv(VectorEnv):
    """Batched vector env: ``num_envs`` games stepped as arrays (the id's ``vector_entry_point``).

    Use ``gymnasium.make_vec("SEMI/<Name>-AV-v0", num_envs=64)``. Env ``i`` reset with ``seed=s`` is
    the single env reset with ``seed=s + i``, through autoresets. Autoreset follows Gymnasium 1.x:

    * ``NEXT_STEP`` (default): the step after an episode ends resets that env and returns its first
      observation with reward 0, ``terminated = truncated = False`` (its action is ignored);
    * ``SAME_STEP``: the ending step returns the first observation of the next episode, and the last
      one in ``infos["final_obs"]`` (object array, ``None`` elsewhere) and ``infos["final_info"]``;
    * ``DISABLED``: no autoreset; call ``reset(options={"reset_mask": mask})``.

    infos: ``score``, ``lives`` (``(B,)`` int), ``event_counts`` ``(B, n_events)``, ``events``
    (object array of name lists) and ``incongruent`` (``(B,)`` bool), each with its ``_key`` mask.

    Args:
        num_envs: number of envs.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns a tuple of frames).
        autoreset_mode: an :class:`~gymnasium.vector.AutoresetMode` or its string value.
        max_episode_steps: truncate episodes after this many steps (taken from the registration).
        **kwargs: as for the single env (image_size, audio_history, sample_rate, fixed_level, level_seed,
            sound_design, incongruity, sound_dropout, game options).

    Example:
        >>> import gymnasium as gym
        >>> import semi_envs
        >>> vec = gym.make_vec("SEMI/Paddle-AV-v0", num_envs=4)
        >>> obs, infos = vec.reset(seed=0)
        >>> obs["image"].shape, obs["audio"].shape, infos["lives"].tolist()
        ((4, 64, 64, 3), (4, 1024), [3, 3, 3, 3])
        >>> obs, rewards, terminated, truncated, infos = vec.step(vec.action_space.sample())
        >>> rewards.shape, len(infos["events"])
        ((4,), 4)
    """

    game_class: ClassVar[type[ArcadeGame]]
    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 1.0 / STEP_SECONDS,
        "modalities": {"image": "image", "audio": "audio"},
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        *,
        image_size: int | tuple[int, int] = 64,
        audio_history: int | None = None,
        sample_rate: int = DEFAULT_SAMPLE_RATE,
        fixed_level: bool = False,
        level_seed: int = 0,
        sound_design: str = "shared",
        sound_seed: int = 0,
        incongruity: float = 0.0,
        sound_dropout: float = 0.0,
        **options: Any,
    ) -> None:
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode={render_mode!r} is not supported; use None or 'rgb_array'")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode={autoreset_mode!r} is not one of {[m.value for m in AutoresetMode]}"
            ) from None
        _check_level_args(fixed_level, level_seed, sound_design, sound_seed)
        self.game = self.game_class(
            num_envs,
            image_size=image_size,
            audio_history=audio_history,
            sample_rate=sample_rate,
            max_steps=max_episode_steps,
            incongruity=incongruity,
            sound_dropout=sound_dropout,
            **options,
        )
        self.num_envs = self.game.num_envs
        self.render_mode = render_mode
        self.fixed_level = bool(fixed_level)
        self.level_seed = int(level_seed)
        self.sound_design, self.sound_seed = sound_design, int(sound_seed)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = self.game.single_observation_space()
        self.single_action_space = spaces.Discrete(len(self.game_class.actions))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._sound_src: list[Any] = [None] * self.num_envs  # see _sound_generators
        self._autoreset = np.zeros(self.num_envs, bool)
        self._all = np.ones(self.num_envs, bool)
        self._needs_reset = True

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset all envs (or those in ``options["reset_mask"]``); ``seed`` int s seeds env i with s + i."""
        options = _check_options(type(self).__name__, options, ("reset_mask",))
        B = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * B
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(B)]
        else:
            seeds = list(seed)
            if len(seeds) != B:
                raise ValueError(f"reset got {len(seeds)} seeds for {B} envs; pass one per env or an int")
        mask = options.get("reset_mask")
        if mask is None:
            mask = self._all
        else:
            mask = np.asarray(mask)
            if mask.shape != (B,) or mask.dtype != bool:
                raise ValueError(f"reset_mask must be a bool array of shape ({B},), got {mask.dtype} {mask.shape}")
        if self._rngs is None:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        else:
            for i, s in enumerate(seeds):
                if s is not None:
                    self._rngs[i] = seeding.np_random(s)[0]
        self.game.rngs = self._rngs
        self._reset_envs(np.nonzero(mask)[0])
        self._autoreset = np.zeros(B, bool)
        self._needs_reset = False
        return self.game.observe(), self._infos()

    def _reset_envs(self, envs: np.ndarray) -> None:
        assert self._rngs is not None
        sounds = _sound_generators(self.sound_design, self.fixed_level, self.sound_seed, self._rngs,
                                   self._sound_src, envs.tolist())
        self.game.reset_envs(
            envs.tolist(),
            [_level_rng(self.fixed_level, self.level_seed, self._rngs[i]) for i in envs],
            sounds,
        )

    def _infos(self, envs: np.ndarray | None = None) -> dict[str, Any]:
        g = self.game
        mask = self._all if envs is None else envs
        names = g.all_event_names()
        return {
            "score": g.score.copy(),
            "_score": mask,
            "lives": g.lives.copy(),
            "_lives": mask,
            "event_counts": g.counts.copy(),
            "_event_counts": mask,
            "events": names,
            "_events": mask,
            "incongruent": g.incongruent.copy(),
            "_incongruent": mask,
        }

    def step(self, actions: Any):
        """Step all envs with ``(num_envs,)`` int actions, autoresetting per ``autoreset_mode``."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        B = self.num_envs
        a = np.asarray(actions)
        n = len(self.game_class.actions)
        if a.shape != (B,) or not np.issubdtype(a.dtype, np.integer) or a.min() < 0 or a.max() >= n:
            raise ValueError(
                f"actions must be {B} ints in [0, {n}) (shape ({B},)), got {a.dtype} array of shape "
                f"{a.shape} with values {np.unique(a)[:8].tolist()}; actions are "
                + ", ".join(f"{k}={name}" for k, name in enumerate(self.game_class.actions))
            )
        g = self.game
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            resetting = self._autoreset
            idx = np.nonzero(resetting)[0]
            reward, terminated, truncated = g.step(a, active=~resetting)  # the kernels skip them
            self._reset_envs(idx)
            reward[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
        else:
            reward, terminated, truncated = g.step(a)
        done = terminated | truncated
        obs = g.observe()
        infos = self._infos()
        if mode == AutoresetMode.SAME_STEP and done.any():
            idx = np.nonzero(done)[0]
            final_obs = np.full(B, None, dtype=object)
            for i in idx:
                final_obs[i] = {k: v[i] for k, v in obs.items()}
            final_info = {k: (done if k.startswith("_") else v) for k, v in infos.items()}
            self._reset_envs(idx)
            obs = g.observe()
            infos = self._infos()
            infos.update({"final_obs": final_obs, "_final_obs": done, "final_info": final_info, "_final_info": done})
        elif mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, reward, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Return each env's frame upscaled 4x from the native canvas (``rgb_array``), or None."""
        if self.render_mode is None:
            return None
        return tuple(self.game.frame().repeat(4, 1).repeat(4, 2))
