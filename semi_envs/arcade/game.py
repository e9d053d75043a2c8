"""The game base class of the arcade engine: state, reset, step, audio mixing and rendering.

Why it is long: it is the one class every game subclasses, with its option checks; what it calls
is in :mod:`semi_envs.arcade.kernels`, :mod:`semi_envs.arcade.audio` and :mod:`semi_envs.arcade.streams`.
See :mod:`semi_envs.arcade.engine` for the engine's behaviour and ``docs/writing-a-game.md`` for
how to write a game.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from typing import Any, ClassVar

import numba
import numpy as np
from gymnasium import spaces

from semi_envs.arcade.audio import SoundRange, mix_step, skip_sound, synthesize
from semi_envs.arcade.kernels import Engine
from semi_envs.arcade.raster import nearest_index, pack_rgb, random_palette
from semi_envs.arcade.streams import GAMMA, mix64_int, units
from semi_envs.options import image_size as parse_image_size
from semi_envs.options import sample_rate as parse_sample_rate

__all__ = ["DEFAULT_SAMPLE_RATE", "STEP_SECONDS", "ArcadeGame"]

STEP_SECONDS = 0.064
DEFAULT_SAMPLE_RATE = 16000
_MAX_SIZE = 1024
_MAX_ACTIONS = 64
_ENGINE_OPTIONS = (
    "image_size", "audio_history", "sample_rate", "fixed_level", "level_seed", "render_mode",
    "sound_design", "sound_seed", "incongruity", "sound_dropout",
)
_ITAG = 0x494E434F4E475255  # mixed into an env's stream key for the incongruity numbers
_COUNTERS: dict[int, np.ndarray] = {}


def _check_rate(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(
            f"{name}={value!r} must be a number in [0, 1] (a probability per event sound), e.g. {name}=0.2"
        )
    v = float(value)
    if not 0.0 <= v <= 1.0:  # NaN fails this too
        raise ValueError(f"{name}={value!r} must be in [0, 1] (a probability per event sound), e.g. {name}=0.2")
    return v


def _entry(kernel: Any, *args: Any) -> Any:
    """``kernel``'s compiled entry point for the types of ``args`` (compiled, or loaded from the cache)."""
    return kernel.compile(tuple(numba.typeof(a) for a in args))


class ArcadeGame:
    """Base class of the arcade games: ``num_envs`` independent games held in arrays.

    A game declares its actions, events, sounds and per-env :attr:`state` arrays, and gives two
    compiled functions, :attr:`update_kernel` (the rules) and :attr:`draw_kernel` (the picture),
    which loop over the envs; Python hooks draw levels (:meth:`generate`) and do what a kernel asks
    for after a step (:meth:`on_request`). The engine side: :meth:`reset_envs` draws new levels for
    some envs, :meth:`step` advances all of them and mixes the audio, :meth:`observe` renders the
    images and returns the observation arrays. The single env is the ``num_envs = 1`` case.

    Args:
        num_envs: number of games ``B`` held in the arrays.
        image_size: output image size, an int or ``(H, W)``, at least :attr:`canvas_shape` (default 64).
        audio_history: ``None`` for the current window ``(L,)``, or ``K >= 1`` for ``(K, L)``.
        sample_rate: audio samples per second (4,000 to 48,000).
        max_steps: truncate an episode after this many steps (``None``: never; the single env
            leaves this to gymnasium's ``TimeLimit``).
        incongruity: probability that an event occurrence sounds like another of the game's sounds.
        sound_dropout: probability that an event occurrence makes no sound.
        **options: game options, see :attr:`option_defaults`.
    """

    actions: ClassVar[tuple[str, ...]] = ()
    events: ClassVar[tuple[str, ...]] = ()
    sounds: ClassVar[dict[str, SoundRange]] = {}
    event_sounds: ClassVar[dict[str, str | None]] = {}
    n_colors: ClassVar[int] = 8
    canvas_shape: ClassVar[tuple[int, int]] = (64, 64)
    start_lives: ClassVar[int] = 3
    sound_cap: ClassVar[int] = 3  # copies of one sound a step can hold (events sharing it pool)
    option_defaults: ClassVar[dict[str, Any]] = {}
    # The arrays the compiled rules see (``s.<name>``): name -> dtype, or (shape, dtype), per env;
    # a shape entry may name an int game option (e.g. ``("n_chasers", np.int64)``).
    state: ClassVar[dict[str, Any]] = {}
    update_kernel: ClassVar[Any] = None  # compiled: update(actions, e, s)
    draw_kernel: ClassVar[Any] = None  # compiled: draw(canvas, e, s)
    State: ClassVar[type]  # the namedtuple of :attr:`state` (made per game class)
    _state_spec: ClassVar[dict[str, tuple[tuple[Any, ...], np.dtype]]] = {}

    def __init__(
        self,
        num_envs: int,
        *,
        image_size: int | tuple[int, int] = 64,
        audio_history: int | None = None,
        sample_rate: int = DEFAULT_SAMPLE_RATE,
        max_steps: int | None = None,
        incongruity: float = 0.0,
        sound_dropout: float = 0.0,
        **options: Any,
    ) -> None:
        name = type(self).__name__
        unknown = sorted(set(options) - set(self.option_defaults))
        if unknown:
            valid = sorted(set(_ENGINE_OPTIONS) | set(self.option_defaults))
            raise TypeError(f"{name} got unknown option(s) {unknown}; valid options are {valid}")
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} must be an int >= 1")
        if audio_history is not None and (
            not isinstance(audio_history, (int, np.integer))
            or isinstance(audio_history, bool)
            or audio_history < 1
        ):
            raise ValueError(
                f"audio_history={audio_history!r} must be None (audio shape (L,)) or an int >= 1 "
                f"(audio shape (K, L), the last K step windows)"
            )
        parse_sample_rate(sample_rate)
        if max_steps is not None and (not isinstance(max_steps, (int, np.integer)) or max_steps < 1):
            raise ValueError(f"max_steps={max_steps!r} must be None or an int >= 1")
        if not 1 <= len(self.actions) <= _MAX_ACTIONS:
            raise TypeError(f"{name}.actions must name 1 to {_MAX_ACTIONS} actions, got {len(self.actions)}")
        missing = [e for e in self.events if self.event_sounds.get(e, e if e in self.sounds else None) not in (None, *self.sounds)]
        if missing:
            raise TypeError(f"{name}.event_sounds maps {missing} to sounds not in {name}.sounds")

        self.num_envs = B = int(num_envs)
        self.opts: dict[str, Any] = {**self.option_defaults, **options}
        self.validate_options(self.opts)
        native = self.canvas_shape
        self.size = parse_image_size(image_size, low=native, high=_MAX_SIZE, hint=(
            f"This game's sprites live on a {native[0]}x{native[1]} canvas; for smaller images add "
            "gymnasium.wrappers.ResizeObservation."))
        self.audio_history = None if audio_history is None else int(audio_history)
        self.sample_rate = int(sample_rate)
        self.window = int(round(self.sample_rate * STEP_SECONDS))
        self.max_steps = None if max_steps is None else int(max_steps)

        if self.update_kernel is None or self.draw_kernel is None:
            raise TypeError(f"{name} must set update_kernel and draw_kernel (see docs/writing-a-game.md)")
        self.event_index = {e: k for k, e in enumerate(self.events)}
        # Event names of a step from one integer per env: bit k set = event k happened.
        self._bits = (1 << np.arange(len(self.events), dtype=np.int64)) if len(self.events) <= 12 else None
        if self._bits is not None:
            self._names = np.empty(1 << len(self.events), dtype=object)
            for code in range(1 << len(self.events)):
                self._names[code] = frozenset(e for k, e in enumerate(self.events) if code >> k & 1)
        self._sound_of = [self.event_sounds.get(e, e if e in self.sounds else None) for e in self.events]
        E, L = len(self.events), self.window
        # Events that share one sound share its cap: their counts are pooled on one representative.
        first = {}
        for k, snd in enumerate(self._sound_of):
            if snd is not None:
                first.setdefault(snd, k)
        rep = [None if snd is None else first[snd] for snd in self._sound_of]  # event k's sound row
        self.counts = np.zeros((B, E), np.int64)
        # The incongruity knob: each event occurrence with a sound is swapped for another sound of
        # the game (probability p) or dropped (q); audio.mix_step draws the numbers.
        self.incongruity = p = _check_rate("incongruity", incongruity)
        self.sound_dropout = q = _check_rate("sound_dropout", sound_dropout)
        if p + q > 1.0 + 1e-12:
            raise ValueError(
                f"incongruity={incongruity!r} plus sound_dropout={sound_dropout!r} is {p + q:g}: the two "
                f"are probabilities of one event sound (swapped, dropped, else kept), so their sum must "
                f"be <= 1; lower one of them"
            )
        reps = sorted(first.values())  # one row per distinct sound, in event order
        if p > 0 and len(reps) < 2:
            raise ValueError(
                f"incongruity={incongruity!r} swaps an event's sound for another sound of the game, but "
                f"{name} has {len(reps)} distinct event sound(s) ({sorted(first)}); use sound_dropout= "
                f"to silence event sounds instead, or a game with several sounds"
            )
        self._perturb = p + q > 0
        self._pq = q + p  # u < q: dropped; q <= u < q + p: swapped
        self._rep = np.array([-1 if r is None else r for r in rep], np.int64)
        others = [[r for r in reps if r != k] if k is not None else [] for k in rep]
        self._others = np.array(
            [o if o else [0] * max(len(reps) - 1, 1) for o in others], np.int64
        ).reshape(E, max(len(reps) - 1, 1))
        self.incongruent = np.zeros(B, bool)  # per env: the last step swapped or dropped an event sound
        self._ikey = np.zeros(B, np.uint64)  # per env: key of its incongruity numbers (set at reset)
        self._any_event = False
        self._bank_eb = np.zeros((E, B, L), np.float32)  # event-major storage (fast mixing)
        self.bank = self._bank_eb.transpose(1, 0, 2)  # (B, E, L) view: bank[i, e] is env i's sound of event e
        self.audio = np.zeros((B, L), np.float32)
        self._hist = None if self.audio_history is None else np.zeros((B, self.audio_history, L), np.float32)

        self.score = np.zeros(B, np.int64)
        self.lives = np.zeros(B, np.int64)
        self.steps = np.zeros(B, np.int64)
        self.terminated = np.zeros(B, bool)
        self.palettes = np.zeros((B, self.n_colors, 3), np.uint8)
        self.packed = pack_rgb(self.palettes)  # (B, n_colors) 3-byte view of the palettes (live)
        h, w = self.canvas_shape
        self._resize = None
        if self.size != (h, w):
            self._resize = (nearest_index(h, self.size[0])[:, None], nearest_index(w, self.size[1])[None, :])

        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in range(B)]
        self._rstate = np.zeros(B, np.uint64)  # per-env SplitMix64 state of the kernels' rand()
        self.active: np.ndarray | None = None
        self._active = np.ones(B, bool)
        self._request = np.zeros(B, np.int64)
        for field, (shape, dtype) in self._state_spec.items():  # a str in a shape names a game option
            setattr(self, field, self.zeros(*(int(self.opts[n]) if isinstance(n, str) else n for n in shape), dtype=dtype))
        self.allocate()
        self._bind()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in ("update_kernel", "draw_kernel"):
            kernel = cls.__dict__.get(name)
            if kernel is not None and not isinstance(kernel, staticmethod):
                setattr(cls, name, staticmethod(kernel))  # a compiled function, not a method
        if "state" in cls.__dict__:
            spec = {}
            for field, decl in cls.state.items():
                shape, dtype = ((), decl) if not isinstance(decl, tuple) else decl
                spec[field] = ((shape,) if isinstance(shape, (int, str)) else tuple(shape), np.dtype(dtype))
            cls._state_spec = spec
            # A module-level-reachable class (by qualified name), so that pickles and numba's
            # on-disk cache find it again in a new process.
            cls.State = namedtuple(f"{cls.__name__}State", list(spec))
            cls.State.__qualname__ = f"{cls.__qualname__}.State"
            cls.State.__module__ = cls.__module__

    def _bind(self) -> None:
        """The namedtuples of arrays the compiled rules receive (``e``: engine, ``s``: game state),
        and the kernels' compiled entry points for their types.

        Calling an entry point skips numba's per-call type dispatch, which costs about 20 us for
        two dozen arrays in a namedtuple (more than a single env's whole update). The argument
        types never change: the arrays are made here with fixed dtypes, actions are passed as a
        C-contiguous int64 array, canvases and audio are new arrays of one dtype and layout.
        """
        self.e = Engine(self._rstate, self.counts, self.score, self.lives, self.steps, self.terminated,
                        self._request, self.palettes, self._active)
        self.s = self.State(*(getattr(self, f) for f in self.State._fields))
        B = self.num_envs
        self._action = np.zeros(1, np.int64)  # the single game's action
        self._update = _entry(self.update_kernel, np.zeros(B, np.int64), self.e, self.s)
        self._draw = _entry(self.draw_kernel, np.empty((B, *self.canvas_shape, 3), np.uint8), self.e, self.s)
        self._mix = _entry(
            mix_step, self.counts, self._rep, self._others, self._bank_eb, self.sound_cap, 0.0, 0.0,
            self._ikey, self.steps, self.audio, self.incongruent,
        )

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in ("e", "s", "_update", "_draw", "_mix"):  # rebuilt by _bind
            del state[key]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Pickling copies views; re-create them so they track their base arrays again.
        self.__dict__.update(state)
        self.packed = pack_rgb(self.palettes)
        self.bank = self._bank_eb.transpose(1, 0, 2)
        self._bind()

    # ------------------------------------------------------------------ hooks for games
    def validate_options(self, opts: dict[str, Any]) -> None:
        """Check game options (override; raise ``ValueError`` naming the option and its valid range)."""

    def allocate(self) -> None:
        """Create arrays beyond :attr:`state` (override; the state arrays exist already)."""

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s level from ``rng`` at reset (override). Palette and sounds are drawn already."""

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """Python work the kernel asked for in env ``i`` (``e.request[i] = code``) during the last
        update, e.g. a new level from ``rng`` (env ``i``'s ``np_random``). Runs before drawing."""
        raise NotImplementedError(f"{type(self).__name__}'s kernel set request {code} but the game has no on_request")

    def make_palette(self, i: int, rng: np.random.Generator) -> np.ndarray:
        """Draw env ``i``'s ``(n_colors, 3)`` uint8 palette (override to give colours roles)."""
        return random_palette(rng, self.n_colors)

    # ------------------------------------------------------------------ helpers for games
    def zeros(self, *shape: int, dtype: Any = np.float64) -> np.ndarray:
        """A zero state array of shape ``(num_envs, *shape)``."""
        return np.zeros((self.num_envs, *shape), dtype)

    def rgb(self, role: int) -> np.ndarray:
        """The ``(B, 3)`` uint8 colour of palette index ``role`` in every env (a view)."""
        return self.palettes[:, role]

    def rand(self, k: int = 1, mask: np.ndarray | None = None) -> np.ndarray:
        """``(B, k)`` uniforms in [0, 1): the next numbers of each env's stream, in numpy.

        The same numbers as ``k`` calls of the kernels' ``rand(e, i)`` (for Python hooks). Only the
        envs in ``mask`` (``(B,)`` bool, default all) advance their stream; the other rows are filler.
        """
        ctr = _COUNTERS.get(k)
        if ctr is None:
            ctr = _COUNTERS[k] = np.arange(1, k + 1, dtype=np.uint64)
        u = units(self._rstate[:, None], ctr)
        advance = ctr[-1:] * GAMMA  # an array: uint64 products wrap silently
        self._rstate += advance if mask is None else advance * mask
        return u

    # ------------------------------------------------------------------ engine
    def reset_envs(
        self,
        envs: Sequence[int],
        level_rngs: Sequence[np.random.Generator],
        sound_rngs: Sequence[np.random.Generator | None] | None = None,
    ) -> None:
        """Start new episodes in ``envs``: palette, sound bank and level from ``level_rngs``.

        ``self.rngs[i]`` must already hold env ``i``'s dynamics generator. With ``sound_rngs`` (one
        entry per env of ``envs``) the bank comes from there instead: a generator draws a new bank,
        ``None`` keeps the env's bank; the level generator then skips the sound draws (it advances
        as if it had drawn them), so palette and level are the same either way.
        """
        self.audio = self.audio.copy()  # the last observation may still hold the old array
        if sound_rngs is None:
            sound_rngs = level_rngs
            skip = False
        else:
            skip = True
            if len(sound_rngs) != len(envs):
                raise ValueError(f"reset_envs got {len(sound_rngs)} sound generators for {len(envs)} envs")
        for i, rng, srng in zip(envs, level_rngs, sound_rngs, strict=True):
            self.palettes[i] = self.make_palette(i, rng)
            if skip:
                for spec in self.sounds.values():
                    skip_sound(spec, rng, self.sample_rate, self.window)
            if srng is not None:
                self._draw_bank(i, srng)
            self.score[i] = 0
            self.lives[i] = self.start_lives
            self.steps[i] = 0
            self.terminated[i] = False
            self.counts[i] = 0
            self._any_event = bool(np.count_nonzero(self.counts))
            self.audio[i] = 0.0
            if self._hist is not None:
                self._hist[i] = 0.0
            self.incongruent[i] = False
            self.generate(i, rng)
            self._rstate[i] = key = self.rngs[i].integers(0, 2**64 - 1, dtype=np.uint64, endpoint=True)
            self._ikey[i] = mix64_int(int(key) ^ _ITAG)  # its own numbers: rand's stream is untouched

    def _draw_bank(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s sound bank: one waveform per sound of the game, from ``rng``."""
        waves = {s: synthesize(spec, rng, self.sample_rate, self.window) for s, spec in self.sounds.items()}
        for k, s in enumerate(self._sound_of):
            self.bank[i, k] = 0.0 if s is None else waves[s]

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every env one step; return ``(reward, terminated, truncated)`` arrays of shape ``(B,)``.

        ``active`` marks the envs whose step counts (the others are about to be reset: the kernels
        skip them, ``e.active[i]`` False).
        """
        self.active = active
        self.counts.fill(0)
        self.terminated.fill(False)
        before = self.score.copy()
        self.update(actions)
        self.steps += 1
        reward = np.subtract(self.score, before, dtype=np.float64)
        terminated = self.terminated | (self.lives <= 0)
        if self.max_steps is None:
            truncated = np.zeros(self.num_envs, bool)
        else:
            truncated = (self.steps >= self.max_steps) & ~terminated
        self._mix_audio()
        return reward, terminated, truncated

    def step_one(self, action: int) -> tuple[float, bool, bool]:
        """:meth:`step` for a single game (``B = 1``), with Python scalars out."""
        self.counts.fill(0)
        self.terminated[0] = False
        before = self.score.item()
        self._action[0] = action
        self.update(self._action)
        self.steps[0] += 1
        reward = float(self.score.item() - before)
        terminated = bool(self.terminated.item()) or self.lives.item() <= 0
        truncated = self.max_steps is not None and not terminated and self.steps.item() >= self.max_steps
        self._mix_audio()
        return reward, terminated, truncated

    def update(self, actions: np.ndarray) -> None:
        """Advance the active envs one step (the game's ``update_kernel``), then run :meth:`on_request`."""
        active = self.active
        if active is not None:
            self._active[:] = active
        self._update(np.ascontiguousarray(actions, np.int64), self.e, self.s)
        if active is not None:
            self._active.fill(True)
            self.active = None
        req = self._request
        if np.count_nonzero(req):
            for i in np.flatnonzero(req).tolist():
                code = int(req[i])
                req[i] = 0
                self.on_request(i, code, self.rngs[i])

    def _mix_audio(self) -> None:
        """This step's audio (and history) from its event counts (see :func:`~semi_envs.arcade.audio.mix_step`)."""
        audio = np.empty((self.num_envs, self.window), np.float32)
        self._any_event = self._mix(
            self.counts, self._rep, self._others, self._bank_eb, self.sound_cap, self.sound_dropout,
            self._pq if self._perturb else 0.0, self._ikey, self.steps, audio, self.incongruent,
        )
        self.audio = audio
        if self._hist is not None:
            self._hist[:, :-1] = self._hist[:, 1:]
            self._hist[:, -1] = audio

    def frame(self) -> np.ndarray:
        """Draw and return a new ``(B, h, w, 3)`` uint8 RGB canvas at native resolution."""
        canvas = np.empty((self.num_envs, *self.canvas_shape, 3), np.uint8)
        self._draw(canvas, self.e, self.s)
        return canvas

    def observe(self) -> dict[str, np.ndarray]:
        """Render all envs; return ``{"image": (B, H, W, 3) uint8, "audio": (B, L) or (B, K, L)}``."""
        image = self.frame()
        if self._resize is not None:
            image = image[:, self._resize[0], self._resize[1]]
        audio = self.audio if self._hist is None else self._hist.copy()
        return {"image": image, "audio": audio}

    def event_names(self, i: int) -> frozenset[str]:
        """Names of the events of env ``i`` in the last step.

        A ``frozenset``: one object whatever the number of events, so that fixed-shape buffers
        (tianshou's, torchrl's TensorDict) can store an info dict holding it, unlike a list whose
        length changes from step to step; ``event_counts`` holds the same as numbers.
        """
        if not self._any_event:
            return frozenset()
        events = self.events
        return frozenset(events[k] for k, c in enumerate(self.counts[i].tolist()) if c)

    def all_event_names(self) -> np.ndarray:
        """``(B,)`` object array: each env's ``frozenset`` of event names of the last step."""
        if self._bits is None:
            out = np.empty(self.num_envs, dtype=object)
            for i in range(self.num_envs):
                out[i] = self.event_names(i)
            return out
        names = self._names[(self.counts > 0) @ self._bits]
        out = np.empty(self.num_envs, dtype=object)
        out[:] = names
        return out

    def single_observation_space(self) -> spaces.Dict:
        """The observation space of one env."""
        audio_shape = (self.window,) if self.audio_history is None else (self.audio_history, self.window)
        return spaces.Dict(
            {
                "image": spaces.Box(0, 255, (*self.size, 3), np.uint8),
                "audio": spaces.Box(-1.0, 1.0, audio_shape, np.float32),
            }
        )
