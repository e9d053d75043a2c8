"""The arcade engine: games whose rules are compiled once for the single and the batched vector env.

Each game is one small module in :mod:`semi_envs.arcade.games`: a subclass of
:class:`~semi_envs.arcade.game.ArcadeGame` that declares its actions, events, sounds, palette
size and per-env state arrays, and two numba-compiled functions that loop over the envs, one
applying the **rules** of one step to each env (``update``), one drawing each env's picture
(``draw``). :class:`ArcadeEnv` (a ``gymnasium.Env``) runs them on arrays of one env,
:class:`ArcadeVectorEnv` (a ``gymnasium.vector.VectorEnv``, the id's ``vector_entry_point``) on
``num_envs``: one definition of the rules serves both, so vector env ``i`` reset with ``seed=s``
plays exactly like the single env reset with ``seed=s + i`` (the SyncVectorEnv seeding rule).
Levels are drawn in Python (``generate``, from ``np_random``); a kernel that needs Python work in
the middle of a game (a new level, a cell drawn from ``np_random``) sets ``e.request[i]`` and the
game's ``on_request`` runs after the step, before drawing. ``docs/writing-a-game.md`` walks
through a complete game; :mod:`semi_envs.arcade.kernels` lists what a kernel may call.

The kernels are compiled on first use and cached on disk (numba ``cache=True``, in the package's
``__pycache__``): the first process that plays a game compiles it (seconds), later ones load it.

Layout: :mod:`~semi_envs.arcade.game` (the game base class: state, reset, step, mixing, render),
:mod:`~semi_envs.arcade.envs` (the two Gymnasium adapters), :mod:`~semi_envs.arcade.kernels`
(what compiled rules call), :mod:`~semi_envs.arcade.streams` (the per-env random streams),
:mod:`~semi_envs.arcade.audio` (sound design and mixing), :mod:`~semi_envs.arcade.raster`
(palettes and numpy drawing helpers). This module re-exports the public names.

Randomness while playing comes only from ``rand(e, i)``: each env's own counter-based stream
(SplitMix64 over a 64-bit key drawn from its ``np_random`` at reset), so an env's numbers never
depend on the other envs; levels and anything ``on_request`` draws come from ``np_random``.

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
  sight then learns one association across all parallel envs and episodes (the reward probe's
  figures for both designs: docs/environments.md). ``sound_design="per_seed"``: an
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

from semi_envs.arcade.envs import SOUND_DESIGNS, ArcadeEnv, ArcadeVectorEnv
from semi_envs.arcade.game import DEFAULT_SAMPLE_RATE, STEP_SECONDS, ArcadeGame

__all__ = [
    "DEFAULT_SAMPLE_RATE",
    "SOUND_DESIGNS",
    "STEP_SECONDS",
    "ArcadeEnv",
    "ArcadeGame",
    "ArcadeVectorEnv",
]
