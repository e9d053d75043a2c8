"""The arcade engine: batch-native games with an event bus, a raster and a sound bank per env.

Every game is written **once, batch-native**: its state is numpy arrays with a leading env
dimension ``B``, and one ``update`` call advances all ``B`` games by one step. The engine wraps it
twice: :class:`ArcadeEnv` (a ``gymnasium.Env``, the ``B = 1`` case, sped up by the game's optional
scalar twins, see below) and :class:`ArcadeVectorEnv` (a ``gymnasium.vector.VectorEnv`` that steps
``num_envs`` games as arrays, registered as the id's ``vector_entry_point``). Both give the same episodes: vector env ``i`` reset with ``seed=s`` plays
exactly like the single env reset with ``seed=s + i`` (the SyncVectorEnv seeding rule).

Writing a game (see ``semi_envs/arcade/games/paddle.py`` for a complete, small example)
-------------------------------------------------------------------------------------
Subclass :class:`ArcadeGame` and set the class attributes, then implement four hooks::

    class MyGame(ArcadeGame):
        actions = ("NOOP", "LEFT", "RIGHT")            # Discrete(3), minimal action set
        events = ("hit", "miss")                       # event names (info["events"], the bus)
        sounds = {"hit": SoundRange(kinds=("chirp",), freq=(400, 900))}
        event_sounds = {"hit": "hit", "miss": None}    # event -> sound name; None = silent
        n_colors = 6                                   # palette size (index 0 = background)
        canvas_shape = (64, 64)                        # native drawing resolution
        start_lives = 3
        option_defaults = {"n_enemies": 4}             # game options (gym.make kwargs)

        def allocate(self):                 # create state arrays, leading dim self.num_envs
            self.pos = self.zeros(2)        # (B, 2) float64
        def generate(self, i, rng):         # draw env i's level from rng (reset; loop over envs ok)
            self.pos[i] = rng.uniform(0, 64, 2)
        def update(self, actions):          # (B,) int actions; advance ALL envs, no env loop
            hit = ...                       # (B,) bool
            self.emit("hit", hit)           # event counts -> sound in THIS step's audio
            self.score += 10 * hit          # reward = score change, computed by the engine
            self.lives -= miss              # lives <= 0 terminates; or set self.terminated
        def draw(self, canvas):             # canvas: new (B, h, w, 3) uint8 RGB: fill every pixel
            canvas[:] = self.background     # a static (B, h, w, 3) layer kept by the game
            blit(canvas, SPRITE, y, x, self.rgb(2), alive=mask)  # role 2's colour per env

State the engine keeps for the game (all ``(B,)`` unless noted): ``score`` (int64), ``lives``
(int64), ``steps`` (int64, steps since reset), ``terminated`` (bool, cleared before each update),
``palettes`` ``(B, n_colors, 3)`` uint8 (drawn by :meth:`ArcadeGame.make_palette`, override it to
assign colour roles) and ``packed``, its 3-byte-per-colour view, ``opts`` (the validated game
options), ``num_envs``, ``rngs`` (each env's generator: level generation only, e.g. a new maze).

Helpers: :meth:`ArcadeGame.emit` (event bus), :meth:`ArcadeGame.rand` (``(B, k)`` uniforms from
each env's own counter-based stream, keyed at reset from its ``np_random``: the only randomness to
use while stepping; for a conditional draw pass ``mask=`` the envs that use it, so no env's stream
depends on the others), :meth:`ArcadeGame.zeros`, :meth:`ArcadeGame.rgb` (``(B, 3)`` colour of a
palette role), :meth:`ArcadeGame.color` (the same, packed: fastest for ``blit_at``) and the batched
drawing helpers of :mod:`semi_envs.arcade.raster` (``blit_at`` at flat pixel positions ``y * 64 +
x``, ``blit`` with clamping, ``sprite_pixels``/``put_pixels`` to redraw a cached layer, ``plot``,
``fill_rect``, ``hspan``, ``sprite``, ``random_palette``). Views of state arrays must be made in
:meth:`ArcadeGame.make_views` (pickling copies views). Keep ``update`` and ``draw`` to a few dozen
numpy calls: at ``B = 1`` each call costs one to a few microseconds, and that sets single-env
speed unless the game has scalar twins; guard rare branches with ``if np.count_nonzero(mask):`` (several times cheaper than
``mask.any()`` on small arrays), and move entities with table lookups rather than ``np.stack``.

Single-env speed: scalar twins
------------------------------
A numpy call on a 1-element array costs about a microsecond; the same arithmetic on Python
scalars costs a tenth of that. So a game may also implement :meth:`ArcadeGame.update_one` (and
:meth:`ArcadeGame.draw_one`): the same rules as ``update`` (``draw``) for the single game, written
with Python scalars over element 0 of the same state arrays, using :meth:`ArcadeGame.emit_one`,
:meth:`ArcadeGame.rand_one` and :func:`~semi_envs.arcade.raster.blit_one`. The single env calls the
twins; the vector env calls the batched hooks. A twin must change every state array exactly as
the batched hook does: ``tests/test_arcade_twins.py`` steps both side by side and compares all
state, the audio and the frame after every step (gymnasium's ``CartPoleEnv`` and
``CartPoleVectorEnv`` are the same pattern). Games without twins fall back to the batched hooks.

Timing, audio and image
-----------------------
* One step lasts :data:`STEP_SECONDS` = 64 ms (15.625 steps per second of game time). Its audio
  window has ``round(sample_rate * 0.064)`` samples: 1024 at the default 16 kHz.
* The engine draws, for every sound of the game, a waveform from its
  :class:`~semi_envs.arcade.audio.SoundRange` (kind, pitch, sweep, duration, attack, gain, timbre)
  into a bank ``(B, n_events, window)`` (the sound design, see below). A step's audio is
  ``clip(counts @ bank, -1, 1)``: every event of the step adds its own sound, starting at the
  window's first sample and ending inside it; no event means exact silence (zeros), except
  sustained background sounds a game emits on purpose.
* ``sound_design="shared"`` (default): every env of the game, whatever its seed, plays the same
  sounds, drawn from ``sound_seed`` (default 0; ``SeedSequence(sound_seed, spawn_key=(0x534F554E44,))``),
  as a cartridge game has one sound per event. A model that learns which sound goes with which
  sight then learns one association across all parallel envs and episodes: measured with the
  reward probe (8 envs, 3 seeds), SEMI's AUC for sounds swapped by the incongruity knob rose from
  0.41 / 0.66 / 0.64 with a sound design per env seed to 0.65 / 0.78 / 0.87 with one shared design
  (MazeChase / FormationShooter / LaneShooter). ``sound_design="per_seed"``: an
  env's bank is drawn from a generator derived from the seed sequence of its ``np_random`` (after
  ``reset(seed=s)``: ``SeedSequence(s, spawn_key=(0x534F554E44,))``), so it is drawn again only
  when ``np_random`` is replaced: ``reset(seed=...)``, the first reset (seeded or not), or
  assigning ``env.np_random``; vector env ``i`` reset with ``seed=s`` has the sounds of the single
  env reset with ``seed=s + i``. In both, resets without a seed and autoresets keep each event's
  sound. ``sound_design="per_level"``: the bank is drawn again at every reset, from the level
  generator (between palette and level). The level generator advances the same in all designs
  (the others skip the sound draws without rendering them), so a seed gives the same palettes,
  levels and dynamics in all; only the sounds differ. With ``fixed_level=True`` the sounds are the
  level seed's in every design.
* ``incongruity=p`` and ``sound_dropout=q`` (probabilities, ``p + q <= 1``, default 0): every
  occurrence of an event that has a sound draws ``u`` uniform in [0, 1): ``u < q``: it makes no
  sound; ``q <= u < q + p``: it makes another of the game's sounds, uniformly among the distinct
  sounds other than its own (``p > 0`` needs a game with at least two; Paddle has one); else its
  own. The occurrences are then mixed as above (per sound, at most ``sound_cap`` copies).
  ``info["incongruent"]`` (``(B,)`` bool in the vector env) is True on the steps whose audio window
  differs from the congruent one, i.e. whose capped counts per sound changed (a dropped copy hidden
  by the cap, or two events that trade sounds, leave the audio as it was and are not flagged); it
  is False at reset and whenever the knob is off. ``info["events"]``/``event_counts`` still name
  the events that happened. The numbers are SplitMix64 at counter (step, event, occurrence, draw)
  under a key derived from the env's :meth:`ArcadeGame.rand` stream key: no stream advances, so the
  game (images, rewards, events, the ``rand`` stream) plays exactly as without the knob, and
  determinism and the vector-single equality hold; with ``p = q = 0`` nothing is drawn.
* ``audio_history=None`` (default): ``audio`` has shape ``(window,)``; ``audio_history=K`` (int
  >= 1): shape ``(K, window)``, the last K windows, oldest first, zeros before the episode start
  (``K = 1`` gives ``(1, window)``: the shape rule depends only on whether the option is set).
* The image is the RGB canvas, resized (nearest neighbour) to ``image_size``
  (default 64 x 64; any ``(H, W)`` from the native canvas size up to 1024 x 1024).
* Procedural generation: each reset draws palette and level from ``np_random`` (and the sound bank
  as ``sound_design`` says); with ``fixed_level=True`` palette, sounds and level come from a
  generator seeded with ``level_seed`` instead, so every reset shows the same level and sounds (the
  dynamics' randomness still follows ``np_random``).

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> env = gym.make("SEMI/Paddle-AV-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs["image"].shape, obs["audio"].shape, info["lives"]
    ((64, 64, 3), (1024,), 3)
    >>> env.close()
"""

from __future__ import annotations

import copy
import warnings
from collections import namedtuple
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from semi_envs.arcade.kernels import Engine
from semi_envs.arcade.audio import SoundRange, mix_event_major, mix_one, skip_sound, synthesize
from semi_envs.arcade.raster import nearest_index, pack_rgb, random_palette

__all__ = [
    "DEFAULT_SAMPLE_RATE",
    "STEP_SECONDS",
    "ArcadeEnv",
    "ArcadeGame",
    "ArcadeVectorEnv",
]

STEP_SECONDS = 0.064
DEFAULT_SAMPLE_RATE = 16000
_MAX_SIZE = 1024
# SplitMix64 constants (Steele, Lea and Flood 2014) for the per-env counter-based streams.
_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = (np.uint64(v) for v in (30, 27, 31, 11))
_TO_UNIT = 2.0**-53
_GAMMA_STEPS: dict[int, np.ndarray] = {}
_BLOCK = 1024  # numbers the single env draws ahead per stream block (a refill costs about as much for 64)
_REWIND = np.arange(_BLOCK + 1, dtype=np.uint64) * _GAMMA  # stream steps back to unread numbers (wraps)
# The single game's actions as the read-only (1,) arrays the batched update takes (games must not write them).
_ACTION_ARRAYS = [np.array([k]) for k in range(64)]
for _a in _ACTION_ARRAYS:
    _a.flags.writeable = False
_ENGINE_OPTIONS = (
    "image_size", "size", "audio_history", "sample_rate", "fixed_level", "level_seed", "render_mode",
    "sound_design", "sound_seed", "incongruity", "sound_dropout",
)
SOUND_DESIGNS = ("shared", "per_seed", "per_level")
_M64 = (1 << 64) - 1
_SOUND_KEY = 0x534F554E44  # spawn key of the sound-design generator derived from an env's seed
_ITAG = 0x494E434F4E475255  # mixed into an env's stream key for the incongruity numbers
_E_SLOTS, _J_SLOTS = 4096, 65536  # counter layout of the incongruity numbers: (step, event, occurrence, draw)


def _mix64_int(z: int) -> int:
    """The SplitMix64 finalizer on a Python int (the scalar twin of the numpy streams)."""
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return z ^ (z >> 31)


def _unit_int(key: int, ctr: int) -> float:
    """The uniform in [0, 1) at counter ``ctr`` of the stream keyed ``key`` (Python ints)."""
    return (_mix64_int((key + ctr * 0x9E3779B97F4A7C15) & _M64) >> 11) * _TO_UNIT


def _units(key: np.ndarray, ctr: np.ndarray) -> np.ndarray:
    """:func:`_unit_int` on uint64 arrays (bit-identical)."""
    z = key + ctr * _GAMMA
    z ^= z >> _S30
    z *= _MIX1
    z ^= z >> _S27
    z *= _MIX2
    z ^= z >> _S31
    return (z >> _S11) * _TO_UNIT


def _check_rate(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(
            f"{name}={value!r} must be a number in [0, 1] (a probability per event sound), e.g. {name}=0.2"
        )
    v = float(value)
    if not 0.0 <= v <= 1.0:  # NaN fails this too
        raise ValueError(f"{name}={value!r} must be in [0, 1] (a probability per event sound), e.g. {name}=0.2")
    return v


def resolve_image_size(image_size: Any, size: Any, owner: str) -> Any:
    """The image size from ``image_size`` and the deprecated alias ``size`` (which warns).

    ``size`` was the arcade games' name of the option the Fetch and ALE envs call ``image_size``;
    it is still accepted for a release, with a ``FutureWarning``.
    """
    if size is None:
        return 64 if image_size is None else image_size
    if image_size is not None:
        raise TypeError(
            f"{owner} got both image_size={image_size!r} and its deprecated alias size={size!r}. "
            f"Fix: pass image_size only."
        )
    warnings.warn(
        f"{owner}: the option 'size' is deprecated and will be removed in a future release; it is now "
        f"called 'image_size', as in the Fetch and ALE envs. Fix: pass image_size={size!r}.",
        FutureWarning,
        stacklevel=4,
    )
    return size


def _parse_size(size: Any, native: tuple[int, int]) -> tuple[int, int]:
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        hw = (int(size), int(size))
    elif (
        isinstance(size, (tuple, list))
        and len(size) == 2
        and all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in size)
    ):
        hw = (int(size[0]), int(size[1]))
    else:
        raise TypeError(
            f"image_size={size!r} must be an int or a (height, width) pair of ints. Fix: e.g. image_size=84"
        )
    if hw[0] < native[0] or hw[1] < native[1] or max(hw) > _MAX_SIZE:
        raise ValueError(
            f"image_size={size!r} cannot be drawn: this game's sprites live on a {native[0]}x{native[1]} "
            f"canvas, so height and width must be in [{native[0]}, {_MAX_SIZE}] and "
            f"[{native[1]}, {_MAX_SIZE}]; for smaller images add gymnasium.wrappers.ResizeObservation"
        )
    return hw


class ArcadeGame:
    """Base class of batch-native arcade games: ``num_envs`` independent games stepped as arrays.

    See the module docstring for how to write a game. The engine side: :meth:`reset_envs` draws new
    levels for some envs, :meth:`step` advances all of them and mixes the audio, :meth:`observe`
    renders the images and returns the observation arrays.

    Args:
        num_envs: number of games ``B`` held in the arrays.
        image_size: output image size, an int or ``(H, W)``, at least :attr:`canvas_shape` (default 64).
        size: deprecated alias of ``image_size`` (warns).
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
    # The arrays the compiled rules see: name -> dtype or (shape, dtype) per env; a shape entry may
    # name an int game option (e.g. ``("n_chasers",)``).
    state: ClassVar[dict[str, Any]] = {}
    _state_spec: ClassVar[dict[str, tuple[tuple[int, ...], np.dtype]]] = {}
    State: ClassVar[type] = tuple
    update_kernel: ClassVar[Any] = None
    draw_kernel: ClassVar[Any] = None

    def __init__(
        self,
        num_envs: int,
        *,
        image_size: int | tuple[int, int] | None = None,
        size: int | tuple[int, int] | None = None,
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
        if not isinstance(sample_rate, (int, np.integer)) or not 4000 <= sample_rate <= 48000:
            raise ValueError(f"sample_rate={sample_rate!r} must be an int in [4000, 48000] Hz, e.g. 16000")
        if max_steps is not None and (not isinstance(max_steps, (int, np.integer)) or max_steps < 1):
            raise ValueError(f"max_steps={max_steps!r} must be None or an int >= 1")
        if not 1 <= len(self.actions) <= len(_ACTION_ARRAYS):
            raise TypeError(f"{name}.actions must name 1 to {len(_ACTION_ARRAYS)} actions, got {len(self.actions)}")
        missing = [e for e in self.events if self.event_sounds.get(e, e if e in self.sounds else None) not in (None, *self.sounds)]
        if missing:
            raise TypeError(f"{name}.event_sounds maps {missing} to sounds not in {name}.sounds")

        self.num_envs = B = int(num_envs)
        self.opts: dict[str, Any] = {**self.option_defaults, **options}
        self.validate_options(self.opts)
        self.size = _parse_size(resolve_image_size(image_size, size, name), self.canvas_shape)
        self.audio_history = None if audio_history is None else int(audio_history)
        self.sample_rate = int(sample_rate)
        self.window = int(round(self.sample_rate * STEP_SECONDS))
        self.max_steps = None if max_steps is None else int(max_steps)

        self.event_index = {e: k for k, e in enumerate(self.events)}
        # Event names of a step from one integer per env: bit k set = event k happened.
        self._bits = (1 << np.arange(len(self.events), dtype=np.int64)) if len(self.events) <= 12 else None
        if self._bits is not None:
            self._names = np.empty(1 << len(self.events), dtype=object)
            for code in range(1 << len(self.events)):
                self._names[code] = [e for k, e in enumerate(self.events) if code >> k & 1]
        self._sound_of = [self.event_sounds.get(e, e if e in self.sounds else None) for e in self.events]
        E, L = len(self.events), self.window
        # Events that share one sound share its cap: their counts are pooled on one representative.
        first = {}
        for k, snd in enumerate(self._sound_of):
            if snd is not None:
                first.setdefault(snd, k)
        # The single game pools in Python: event k's count goes to row _rep[k] (None: silent).
        self._rep = [None if snd is None else first[snd] for snd in self._sound_of]
        self._pool = None
        if len(first) < sum(snd is not None for snd in self._sound_of):
            self._pool = np.zeros((E, E), np.int64)
            for k, snd in enumerate(self._sound_of):
                if snd is not None:
                    self._pool[k, first[snd]] = 1
        self.counts = np.zeros((B, E), np.int64)
        # The incongruity knob: each event occurrence with a sound is swapped for another sound of
        # the game (probability p) or dropped (q); the numbers come from _units/_unit_int.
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
        self._others = [[r for r in reps if r != rep] if rep is not None else [] for rep in self._rep]
        self._rep_arr = np.array([-1 if r is None else r for r in self._rep], np.int64)
        self._others_tab = np.array(
            [o if o else [0] * max(len(reps) - 1, 1) for o in self._others], np.int64
        ).reshape(E, max(len(reps) - 1, 1))
        self._sounded = np.array([r is not None for r in self._rep], bool)
        self._to_rep = np.zeros((E, E), np.int64)  # counts @ _to_rep: the congruent counts per sound row
        for k, r in enumerate(self._rep):
            if r is not None:
                self._to_rep[k, r] = 1
        self.incongruent = np.zeros(B, bool)  # per env: the last step swapped or dropped an event sound
        self._ikey = np.zeros(B, np.uint64)  # per env: key of its incongruity numbers (set at reset)
        self._count_cols = {e: self.counts[:, k] for e, k in self.event_index.items()}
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
        self._rstate = np.zeros(B, np.uint64)  # per-env SplitMix64 state of rand()
        self._block = np.zeros(_BLOCK)  # single env: the next numbers of its stream, drawn ahead
        self._bptr = _BLOCK
        self.active: np.ndarray | None = None
        self._active = np.ones(B, bool)
        self._request = np.zeros(B, np.int64)
        for field, (shape, dtype) in self._state_spec.items():  # a str in a shape names a game option
            setattr(self, field, self.zeros(*(int(self.opts[n]) if isinstance(n, str) else n for n in shape), dtype=dtype))
        self.allocate()
        self.make_views()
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
        """The namedtuples of arrays the compiled rules receive: ``e`` (engine) and ``s`` (game state)."""
        self.e = Engine(self._rstate, self.counts, self.score, self.lives, self.steps, self.terminated,
                        self._request, self.palettes, self._active)
        self.s = self.State(*(getattr(self, f) for f in self.State._fields)) if self._state_spec else None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("e", None)
        state.pop("s", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Pickling copies views; re-create them so they track their base arrays again.
        self.__dict__.update(state)
        self.packed = pack_rgb(self.palettes)
        self.bank = self._bank_eb.transpose(1, 0, 2)
        self._count_cols = {e: self.counts[:, k] for e, k in self.event_index.items()}
        self.make_views()
        self._bind()

    # ------------------------------------------------------------------ hooks for games
    def make_views(self) -> None:
        """Create the game's views of its own state arrays (override; called after unpickling too)."""
    def validate_options(self, opts: dict[str, Any]) -> None:
        """Check game options (override; raise ``ValueError`` naming the option and its valid range)."""

    def allocate(self) -> None:
        """Create the game's state arrays with leading dimension ``self.num_envs`` (override)."""

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s level from ``rng`` at reset (override). Palette and sounds are drawn already."""

    def update(self, actions: np.ndarray) -> None:
        """Advance all envs one step given ``(B,)`` int actions: the game's compiled ``update_kernel``.

        Then :meth:`on_request` runs for every env whose kernel set ``e.request[i]``.
        """
        active = self._active
        if self.active is not None:
            active[:] = self.active
        self.update_kernel(actions, self.e, self.s)
        if self.active is not None:
            active.fill(True)
        req = self._request
        if np.count_nonzero(req):
            for i in np.flatnonzero(req).tolist():
                code = int(req[i])
                req[i] = 0
                self.on_request(i, code, self.rngs[i])

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """Python work a kernel asked for in env ``i`` (``e.request[i] = code``), e.g. a new level from ``rng``."""
        raise NotImplementedError(f"{type(self).__name__}'s kernel set request {code} but the game has no on_request")

    def draw(self, canvas: np.ndarray) -> None:
        """Draw all envs into ``canvas``, a new uninitialised ``(B, h, w, 3)`` uint8 array: ``draw_kernel``."""
        self.draw_kernel(canvas, self.e, self.s)

    def update_one(self, action: int) -> None:
        """Advance the single game (``B = 1``) given a Python int action (override for speed).

        The default runs :meth:`update` on a 1-element array. An override is a scalar twin of
        ``update`` (see the module docstring): plain Python over element 0 of the state arrays, with
        exactly the same effect on every array, event count and random stream.
        """
        self.update(_ACTION_ARRAYS[action])

    def draw_one(self, canvas: np.ndarray) -> None:
        """Draw the single game into ``canvas`` ``(1, h, w, 3)`` (override for speed; default :meth:`draw`)."""
        self.draw(canvas)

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

    def color(self, role: int) -> np.ndarray:
        """The packed ``(B,)`` colour of palette index ``role`` (see ``raster.pack_rgb``; fastest for ``blit_at``)."""
        return self.packed[:, role]

    def emit(self, event: str, happened: np.ndarray | bool | int) -> None:
        """Post ``event`` for every env: ``happened`` is a ``(B,)`` bool mask or int count (or a scalar)."""
        col = self._count_cols[event]  # a view of self.counts: += updates it in place
        col += happened

    def emit_one(self, event: str, count: int = 1) -> None:
        """Post ``event`` ``count`` times for the single game (the scalar twin of :meth:`emit`)."""
        self.counts[0, self.event_index[event]] += count

    def rand_one(self, k: int = 1) -> list[float]:
        """The single game's next ``k`` uniforms as Python floats: ``rand(k)[0]``, the same stream.

        Call it exactly where the batched code draws for this env (a conditional draw there,
        ``rand(k, mask)``, is a draw here only when the condition holds).
        """
        return self.rand(k)[0].tolist()

    def rand(self, k: int = 1, mask: np.ndarray | None = None) -> np.ndarray:
        """``(B, k)`` uniforms in [0, 1), each env's from its own counter-based stream.

        Env ``i``'s stream is SplitMix64 over a 64-bit key drawn from its ``np_random`` at reset,
        so it is reproducible per seed, independent of the other envs, and costs a dozen vectorised
        numpy calls for any ``B`` (the single env reads it from a block of 1024 drawn ahead).

        Args:
            k: numbers per env.
            mask: ``(B,)`` bool, the envs that use the numbers: only they advance their stream (the
                other rows are filler that is not consumed). Pass it whenever the draw is
                conditional, so that an env's stream never depends on what the other envs do; then
                vector env ``i`` replays the single env exactly.
        """
        if self.num_envs == 1:
            if mask is not None and not mask[0]:
                return np.zeros((1, k))
            ptr = self._bptr
            if ptr + k > _BLOCK:
                # Refill from the current stream position (the unread numbers are drawn again).
                self._rstate -= _REWIND[_BLOCK - ptr : _BLOCK - ptr + 1]
                self._block = self._splitmix(_BLOCK)[0]
                self._block.flags.writeable = False  # callers get views: they must not write
                ptr = 0
            self._bptr = ptr + k
            return self._block[None, ptr : ptr + k]
        return self._splitmix(k, mask)

    def _splitmix(self, k: int, mask: np.ndarray | None = None) -> np.ndarray:
        """Next ``k`` numbers of every env's stream (of the envs in ``mask``: only they advance)."""
        steps = _GAMMA_STEPS.get(k)
        if steps is None:
            steps = _GAMMA_STEPS[k] = (np.arange(1, k + 1, dtype=np.uint64) * _GAMMA)[None, :]
        z = self._rstate[:, None] + steps
        z ^= z >> _S30
        z *= _MIX1
        z ^= z >> _S27
        z *= _MIX2
        z ^= z >> _S31
        if mask is None:
            self._rstate += steps[0, -1]
        else:
            self._rstate += steps[0, -1] * mask
        return (z >> _S11) * _TO_UNIT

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
            self._ikey[i] = _mix64_int(int(key) ^ _ITAG)  # its own numbers: rand's stream is untouched
            self._bptr = _BLOCK  # the block drawn ahead belonged to the old stream

    def _draw_bank(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s sound bank: one waveform per sound of the game, from ``rng``."""
        waves = {s: synthesize(spec, rng, self.sample_rate, self.window) for s, spec in self.sounds.items()}
        for k, s in enumerate(self._sound_of):
            self.bank[i, k] = 0.0 if s is None else waves[s]

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every env one step; return ``(reward, terminated, truncated)`` arrays of shape ``(B,)``.

        ``active`` marks the envs whose step counts (the others are about to be reset; their
        results are discarded). It is available to games as ``self.active`` during ``update``
        (``None`` when every env counts), to skip work for the others if they wish.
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
        """:meth:`step` for a single game (``B = 1``) through :meth:`update_one`, with Python scalars."""
        self.counts.fill(0)
        self.terminated[0] = False
        before = self.score.item()
        self.update_one(action)
        self.steps[0] += 1
        reward = float(self.score.item() - before)
        terminated = bool(self.terminated.item()) or self.lives.item() <= 0
        truncated = self.max_steps is not None and not terminated and self.steps.item() >= self.max_steps
        self._mix_audio()
        return reward, terminated, truncated

    def _mix_audio(self) -> None:
        """This step's audio (and history) from its event counts; clears :attr:`active`."""
        if self._perturb:
            if self.num_envs == 1:
                self._mix_perturbed_one()
            else:
                self._mix_perturbed()
        elif self.num_envs == 1:  # pool and mix with Python scalars (bit-identical to the batched path)
            row = self.counts[0].tolist()
            self._any_event = any(row)
            pooled = [0] * len(row)
            if self._any_event:
                for k, c in enumerate(row):
                    if c and self._rep[k] is not None:
                        pooled[self._rep[k]] += c
            self.audio = mix_one(pooled, self._bank_eb, self.sound_cap)
        elif np.count_nonzero(self.counts):
            self._any_event = True
            counts = self.counts if self._pool is None else self.counts @ self._pool
            self.audio = mix_event_major(counts, self._bank_eb, self.sound_cap)
        else:
            self._any_event = False
            self.audio = np.zeros((self.num_envs, self.window), np.float32)
        if self._hist is not None:
            self._hist[:, :-1] = self._hist[:, 1:]
            self._hist[:, -1] = self.audio
        self.active = None

    def _mix_perturbed_one(self) -> None:
        """:meth:`_mix_perturbed` for the single game, with Python scalars (bit-identical)."""
        row = self.counts[0].tolist()
        self._any_event = any(row)
        pooled = [0] * len(row)
        congruent = [0] * len(row)
        odd = False
        if self._any_event:
            key, t = self._ikey.item(), self.steps.item()
            q, pq = self.sound_dropout, self._pq
            for k, c in enumerate(row):
                rep = self._rep[k]
                if not c or rep is None:
                    continue
                congruent[rep] += c
                base = (t * _E_SLOTS + k) * _J_SLOTS
                for j in range(c):
                    ctr = (base + j) * 2
                    u = _unit_int(key, ctr)
                    if u < pq:
                        odd = True
                        if u >= q:  # swapped: another sound of the game, uniformly
                            others = self._others[k]
                            n = len(others)
                            pooled[others[min(int(_unit_int(key, ctr + 1) * n), n - 1)]] += 1
                    else:
                        pooled[rep] += 1
        if odd:  # heard differently? (a copy dropped under the cap, or a trade of sounds, is not)
            cap = self.sound_cap
            odd = any(min(a, cap) != min(b, cap) for a, b in zip(pooled, congruent, strict=True))
        self.incongruent[0] = odd
        self.audio = mix_one(pooled, self._bank_eb, self.sound_cap)

    def _mix_perturbed(self) -> None:
        """Mix with the incongruity knob: each event occurrence with a sound draws ``u`` in [0, 1).

        ``u < sound_dropout``: no sound; ``u < sound_dropout + incongruity``: the sound of another
        of the game's sounds (a second number picks it uniformly); else its own sound. The numbers
        are SplitMix64 of the env's key at counter (step, event, occurrence, draw): no stream
        advances, so the game plays exactly as without the knob.
        """
        counts = self.counts
        B, E = counts.shape
        self._any_event = bool(np.count_nonzero(counts))
        self.incongruent.fill(False)
        if not self._any_event:
            self.audio = np.zeros((B, self.window), np.float32)
            return
        sounded = counts * self._sounded
        b, e = np.nonzero(sounded)
        c = sounded[b, e]
        bo, eo = np.repeat(b, c), np.repeat(e, c)
        j = np.arange(len(bo)) - np.repeat(np.cumsum(c) - c, c)
        ctr = ((self.steps[bo].astype(np.uint64) * _E_SLOTS + eo.astype(np.uint64)) * _J_SLOTS + j.astype(np.uint64)) * 2
        key = self._ikey[bo]
        u = _units(key, ctr)
        odd = u < self._pq
        keep = u >= self.sound_dropout
        target = self._rep_arr[eo]
        swap = odd & keep
        if np.count_nonzero(swap):
            n = self._others_tab.shape[1]
            pick = np.minimum((_units(key[swap], ctr[swap] + 1) * n).astype(np.int64), n - 1)
            target[swap] = self._others_tab[eo[swap], pick]
        pooled = np.bincount(bo[keep] * E + target[keep], minlength=B * E).reshape(B, E)
        if np.count_nonzero(odd):
            cap = self.sound_cap
            heard = np.minimum(pooled, cap) != np.minimum(counts @ self._to_rep, cap)
            self.incongruent[:] = heard.any(1)
        self.audio = mix_event_major(pooled, self._bank_eb, self.sound_cap)

    def frame(self) -> np.ndarray:
        """Draw and return a new ``(B, h, w, 3)`` uint8 RGB canvas at native resolution."""
        canvas = np.empty((self.num_envs, *self.canvas_shape, 3), np.uint8)
        if self.num_envs == 1:
            self.draw_one(canvas)
        else:
            self.draw(canvas)
        return canvas

    def observe(self) -> dict[str, np.ndarray]:
        """Render all envs; return ``{"image": (B, H, W, 3) uint8, "audio": (B, L) or (B, K, L)}``."""
        image = self.frame()
        if self._resize is not None:
            image = image[:, self._resize[0], self._resize[1]]
        audio = self.audio if self._hist is None else self._hist.copy()
        return {"image": image, "audio": audio}

    def event_names(self, i: int) -> list[str]:
        """Names of the events of env ``i`` in the last step (each name once, in ``events`` order)."""
        if not self._any_event:
            return []
        events = self.events
        return [events[k] for k, c in enumerate(self.counts[i].tolist()) if c]

    def all_event_names(self) -> np.ndarray:
        """``(B,)`` object array: each env's list of event names of the last step."""
        if self._bits is None:
            out = np.empty(self.num_envs, dtype=object)
            for i in range(self.num_envs):
                out[i] = self.event_names(i)
            return out
        names = self._names[(self.counts > 0) @ self._bits]
        return np.array([list(n) for n in names] + [None], dtype=object)[:-1]

    def single_observation_space(self) -> spaces.Dict:
        """The observation space of one env."""
        audio_shape = (self.window,) if self.audio_history is None else (self.audio_history, self.window)
        return spaces.Dict(
            {
                "image": spaces.Box(0, 255, (*self.size, 3), np.uint8),
                "audio": spaces.Box(-1.0, 1.0, audio_shape, np.float32),
            }
        )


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
    """Single-env adapter (``B = 1``) over a batch-native :class:`ArcadeGame`; subclass per game.

    Subclasses set :attr:`game_class` and document the spaces in their docstring.

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (the frame upscaled 4x from the native canvas).
        image_size: image size, int or ``(H, W)`` (default 64).
        size: deprecated alias of ``image_size`` (warns; removed in a future release).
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
        image_size: int | tuple[int, int] | None = None,
        size: int | tuple[int, int] | None = None,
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
            image_size=resolve_image_size(image_size, size, type(self).__name__),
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
        image_size: int | tuple[int, int] | None = None,
        size: int | tuple[int, int] | None = None,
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
            image_size=resolve_image_size(image_size, size, type(self).__name__),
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
            # The envs to reset advance with the others (their results are dropped); keep their
            # generators untouched by it, so each env's stream is what the single env would see.
            saved = [self._rngs[i].bit_generator.state for i in idx]
            reward, terminated, truncated = g.step(a, active=~resetting)
            for i, state in zip(idx, saved, strict=True):
                self._rngs[i].bit_generator.state = state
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
