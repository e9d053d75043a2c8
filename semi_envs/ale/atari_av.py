"""Atari games that see and hear: ale-py with every emulated frame's sound kept.

ale-py's ``sound_obs=True`` returns the 512 audio samples of the *last* emulated frame only, so
with the usual frameskip of 4 three quarters of the sound is lost (a pellet eaten in frame 2 of 4
is silent). :class:`AtariAVEnv` drives the ALE itself at one frame per ``act`` call, ``frameskip``
times per step, sums the rewards and concatenates the frames' sound.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from semi_envs.options import image_size as parse_image_size

__all__ = ["ALE_FRAME_RATE", "ALE_SAMPLES_PER_FRAME", "ALE_SAMPLE_RATE", "AtariAVEnv"]

#: Audio samples the ALE produces per emulated frame (``ALEInterface.getAudioSize()``).
ALE_SAMPLES_PER_FRAME = 512
#: Emulated frames per second of the NTSC games (nominal).
ALE_FRAME_RATE = 60
#: Nominal sample rate of the returned audio: 512 samples per 1/60 s frame, so that audio and video
#: durations match exactly when an episode is played back or recorded.
ALE_SAMPLE_RATE = ALE_SAMPLES_PER_FRAME * ALE_FRAME_RATE

_INSTALL_HINT = (
    'ale-py is not installed: install the optional extra with pip install "semi-gym[ale]"'
)


def _import_ale() -> Any:
    try:
        import ale_py
    except ImportError as exc:  # pragma: no cover - exercised by monkeypatching in tests
        raise gym.error.DependencyNotInstalled(_INSTALL_HINT) from exc
    if not hasattr(ale_py.ALEInterface, "getAudio"):
        raise gym.error.DependencyNotInstalled(
            f"ale-py {getattr(ale_py, '__version__', '?')} has no sound observations "
            '(ALEInterface.getAudio): upgrade with pip install -U "semi-gym[ale]" (tested with ale-py 0.12.1)'
        )
    return ale_py


def _area_weights(src: int, dst: int) -> tuple[np.ndarray, np.ndarray]:
    """Taps of an area-average resize of ``src`` pixels to ``dst``: ``(dst, K)`` indices and weights.

    Output pixel ``i`` averages the input over ``[i, i + 1) * src / dst``, each input pixel weighted
    by its overlap (the box filter of ``cv2.INTER_AREA`` / PIL ``BOX``); weights sum to 1.
    """
    scale = src / dst
    lo = np.arange(dst) * scale
    hi = lo + scale
    first = np.floor(lo).astype(np.intp)
    taps = int(np.ceil(scale)) + 1
    idx = np.minimum(first[:, None] + np.arange(taps), src - 1)
    left = np.maximum(lo[:, None], first[:, None] + np.arange(taps))
    right = np.minimum(hi[:, None], first[:, None] + np.arange(taps) + 1)
    weight = np.clip(right - left, 0.0, None) / scale
    return idx, weight.astype(np.float32)


class AtariAVEnv(gym.Env, EzPickle):
    """An Atari 2600 game through ale-py, observed as image + the full sound of each step.

    Each step repeats the action for ``frameskip`` emulated frames (one ``ALEInterface.act`` per
    frame, so sticky actions apply per frame as in Machado et al., 2018), sums the rewards, and
    concatenates the 512 sound samples of every frame: nothing the game plays is dropped. The
    registered ids are ``SEMI/<Game>-ALE-AV-v0`` for MsPacman, Assault, AirRaid, Alien,
    SpaceInvaders, Breakout and BeamRider, the games of the SEMI paper.

    ## Observation Space

    | Key     | Shape                         | Dtype   | Range     | Meaning                                        |
    |---------|-------------------------------|---------|-----------|------------------------------------------------|
    | `image` | `(size, size, 3)` (or `, 1`)  | uint8   | [0, 255]  | screen, area-averaged to the size; max of the step's last two frames if `max_pool` |
    | `audio` | `(frameskip * 512,)`          | float32 | [-1, 1]   | every emulated frame's sound, in order, at 30,720 Hz |
    | `audio` with `audio_history=K` | `(K, frameskip * 512)` | float32 | [-1, 1] | the last K steps' sound, oldest first (zeros before the episode start) |

    Default `image` is `(84, 84, 3)` RGB; `grayscale=True` gives `(84, 84, 1)`;
    `image_size=None` keeps the native screen (210x160, AirRaid 250x160). The ALE's unsigned 8-bit
    samples (128 = silence) become `(s - 128) / 128`, so silence is exactly 0. The reset
    observation's audio is all zeros (nothing has been played yet).
    `metadata["modalities"] = {"image": "image", "audio": "audio"}`.

    ## Action Space

    | Space                 | Meaning                                                                 |
    |-----------------------|-------------------------------------------------------------------------|
    | `Discrete(n)`         | the game's minimal action set (`getMinimalActionSet`), e.g. 9 for MsPacman, 4 for Breakout |
    | `Discrete(18)`        | with `full_action_space=True`: every joystick/fire combination           |

    `env.unwrapped.get_action_meanings()` names each action.

    ## Rewards

    | Reward          | Meaning                                                        |
    |-----------------|----------------------------------------------------------------|
    | game score gain | sum of the score increments over the step's `frameskip` frames |

    Episodes terminate at game over and truncate after `max_num_frames_per_episode` emulated
    frames (108,000 by default, 30 minutes of play, as ale-py's v5 ids). `info` has `lives`,
    `score` (the episode's score so far) and `episode_frame_number`.

    Determinism: ``reset(seed=s)`` seeds the ALE (sticky actions) from ``s`` and reloads the ROM,
    because the emulator's sound generator is not part of ``cloneState`` and only a reload restarts
    it; a seeded reset therefore costs about 0.15-0.25 s, an unseeded one a plain ``reset_game``.
    No-op starts (``noop_max``) are drawn from ``self.np_random``. Default ``noop_max=0``: sticky
    actions already make starts stochastic (Machado et al., 2018).

    Args:
        game: ale-py ROM id in snake_case, e.g. ``"ms_pacman"``.
        frameskip: emulated frames per step (>= 1); audio length is ``frameskip * 512``.
        repeat_action_probability: sticky-action probability per emulated frame (0.25 as v5).
        full_action_space: use all 18 actions instead of the game's minimal set.
        image_size: side of the square image, a ``(height, width)`` pair, or None for native.
        grayscale: luminance image with one channel instead of RGB.
        max_pool: max over the last two emulated frames of the step (removes sprite flicker).
        noop_max: at reset, play a uniform number in ``[0, noop_max]`` of no-op steps.
        max_num_frames_per_episode: truncation limit in emulated frames (None: no limit).
        mode: game mode (None: the ROM's default).
        difficulty: game difficulty (None: the ROM's default).
        render_mode: ``"rgb_array"`` returns the native RGB screen, or None.
        audio_history: None for this step's audio ``(L,)``, or K >= 1 for the last K steps'
            ``(K, L)`` (the SEMI paper feeds 5 consecutive frames; same option as the arcade games).

    Example:
        >>> import gymnasium as gym
        >>> import semi_envs
        >>> env = gym.make("SEMI/Breakout-ALE-AV-v0", frameskip=4)  # doctest: +SKIP
        >>> obs, info = env.reset(seed=0)  # doctest: +SKIP
        >>> obs["image"].shape, obs["audio"].shape  # doctest: +SKIP
        ((84, 84, 3), (2048,))
    """

    metadata: dict[str, Any] = {
        "render_modes": ["rgb_array"],
        "render_fps": ALE_FRAME_RATE // 4,
        "modalities": {"image": "image", "audio": "audio"},
        "audio_sample_rate": ALE_SAMPLE_RATE,
    }

    def __init__(
        self,
        game: str = "ms_pacman",
        frameskip: int = 4,
        repeat_action_probability: float = 0.25,
        full_action_space: bool = False,
        image_size: int | tuple[int, int] | None = 84,
        grayscale: bool = False,
        max_pool: bool = True,
        noop_max: int = 0,
        max_num_frames_per_episode: int | None = 108_000,
        mode: int | None = None,
        difficulty: int | None = None,
        render_mode: str | None = None,
        audio_history: int | None = None,
    ) -> None:
        EzPickle.__init__(
            self,
            game=game,
            frameskip=frameskip,
            repeat_action_probability=repeat_action_probability,
            full_action_space=full_action_space,
            image_size=image_size,
            grayscale=grayscale,
            max_pool=max_pool,
            noop_max=noop_max,
            max_num_frames_per_episode=max_num_frames_per_episode,
            mode=mode,
            difficulty=difficulty,
            render_mode=render_mode,
            audio_history=audio_history,
        )
        ale_py = _import_ale()
        if (
            isinstance(frameskip, bool)
            or not isinstance(frameskip, (int, np.integer))
            or frameskip < 1
        ):
            raise ValueError(f"frameskip must be an integer >= 1, got {frameskip!r}")
        if not 0.0 <= float(repeat_action_probability) <= 1.0:
            raise ValueError(
                f"repeat_action_probability must lie in [0, 1], got {repeat_action_probability!r}"
            )
        if (
            isinstance(noop_max, bool)
            or not isinstance(noop_max, (int, np.integer))
            or noop_max < 0
        ):
            raise ValueError(f"noop_max must be an integer >= 0, got {noop_max!r}")
        if audio_history is not None and (
            isinstance(audio_history, bool)
            or not isinstance(audio_history, (int, np.integer))
            or audio_history < 1
        ):
            raise ValueError(
                f"audio_history={audio_history!r} must be None (audio shape (L,)) or an int >= 1 "
                "(audio shape (K, L): the last K steps' sound)"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported: use 'rgb_array' or None"
            )
        available = ale_py.roms.get_all_rom_ids()
        if game not in available:
            raise ValueError(
                f"unknown ALE game {game!r}: use a snake_case ROM id such as 'ms_pacman' "
                f"(ale_py.roms.get_all_rom_ids() lists {len(available)})"
            )
        self.game = game
        self.frameskip = int(frameskip)
        self.repeat_action_probability = float(repeat_action_probability)
        self.grayscale = bool(grayscale)
        self.max_pool = bool(max_pool)
        self.noop_max = int(noop_max)
        self.render_mode = render_mode
        self._mode = mode
        self._difficulty = difficulty
        self._max_frames = max_num_frames_per_episode

        self.ale = ale_py.ALEInterface()
        self.ale.setLoggerMode(ale_py.LoggerMode.Error)
        self.ale.setFloat("repeat_action_probability", self.repeat_action_probability)
        self.ale.setBool("sound_obs", True)
        if max_num_frames_per_episode is not None:
            if max_num_frames_per_episode < 1:
                raise ValueError(
                    "max_num_frames_per_episode must be >= 1 or None, "
                    f"got {max_num_frames_per_episode!r}"
                )
            self.ale.setInt("max_num_frames_per_episode", int(max_num_frames_per_episode))
        self._load(int(np.random.SeedSequence().generate_state(1)[0] >> 1))

        self._action_set = (
            self.ale.getLegalActionSet() if full_action_space else self.ale.getMinimalActionSet()
        )
        self.action_space = spaces.Discrete(len(self._action_set))
        native_h, native_w = self.ale.getScreenDims()
        self._native_hw = (int(native_h), int(native_w))
        out_hw = self._native_hw if image_size is None else parse_image_size(
            image_size, low=8, high=1024, hint="Or image_size=None for the native screen.")
        self._out_hw = out_hw
        self._resize = (
            _area_weights(self._native_hw[0], out_hw[0]),
            _area_weights(self._native_hw[1], out_hw[1]),
        )
        channels = 1 if self.grayscale else 3
        self.audio_length = self.frameskip * ALE_SAMPLES_PER_FRAME
        self.audio_history = None if audio_history is None else int(audio_history)
        audio_shape = (
            (self.audio_length,)
            if self.audio_history is None
            else (self.audio_history, self.audio_length)
        )
        self._history = None if self.audio_history is None else np.zeros(audio_shape, np.float32)
        self.sample_rate = ALE_SAMPLE_RATE
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (*out_hw, channels), np.uint8),
                "audio": spaces.Box(-1.0, 1.0, audio_shape, np.float32),
            }
        )
        self.metadata = {**self.metadata, "render_fps": max(1, ALE_FRAME_RATE // self.frameskip)}
        shape = self._native_hw if self.grayscale else (*self._native_hw, 3)
        self._frames = np.zeros((2, *shape), np.uint8)
        self._score = 0.0

    # ------------------------------------------------------------------ internals
    def _load(self, ale_seed: int) -> None:
        ale_py = _import_ale()
        self.ale.setInt("random_seed", int(ale_seed))
        self.ale.loadROM(ale_py.roms.get_rom_path(self.game))
        if self._mode is not None:
            self.ale.setMode(self._mode)
        if self._difficulty is not None:
            self.ale.setDifficulty(self._difficulty)

    def _grab(self, slot: int) -> None:
        if self.grayscale:
            self.ale.getScreenGrayscale(self._frames[slot])
        else:
            self.ale.getScreenRGB(self._frames[slot])

    def _image(self, pooled: bool) -> np.ndarray:
        frame = np.maximum(self._frames[0], self._frames[1]) if pooled else self._frames[1]
        if self.grayscale:
            frame = frame[..., None]
        if not pooled and self._out_hw == self._native_hw:
            frame = frame.copy()  # a view of the grab buffer, which the next step overwrites
        if self._out_hw != self._native_hw:
            (ri, rw), (ci, cw) = self._resize  # separable area average: a few taps per axis
            rows = frame[ri[:, 0]] * rw[:, 0, None, None]
            for k in range(1, ri.shape[1]):
                rows += frame[ri[:, k]] * rw[:, k, None, None]
            out = rows[:, ci[:, 0]] * cw[:, 0, None]
            for k in range(1, ci.shape[1]):
                out += rows[:, ci[:, k]] * cw[:, k, None]
            frame = np.rint(out, out=out).astype(np.uint8)
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def _stack(self, audio: np.ndarray, reset: bool = False) -> np.ndarray:
        """The step's audio, or with ``audio_history=K`` the last K steps' (oldest first)."""
        if self._history is None:
            return audio
        if reset:
            self._history[:] = 0.0
        self._history[:-1] = self._history[1:]
        self._history[-1] = audio
        return self._history.copy()

    def _info(self) -> dict[str, Any]:
        return {
            "lives": int(self.ale.lives()),
            "score": float(self._score),
            "episode_frame_number": int(self.ale.getEpisodeFrameNumber()),
        }

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new game; a seed reseeds sticky actions and restarts the sound chip."""
        super().reset(seed=seed)
        if seed is not None:
            self._load(int(self.np_random.integers(0, 2**31 - 1)))
        self.ale.reset_game()
        noop = _import_ale().Action.NOOP
        n_noops = int(self.np_random.integers(0, self.noop_max + 1)) if self.noop_max else 0
        for _ in range(n_noops * self.frameskip):
            self.ale.act(noop)
            if self.ale.game_over():
                self.ale.reset_game()
        self._score = 0.0
        self._grab(1)
        self._frames[0] = self._frames[1]
        obs = {
            "image": self._image(pooled=False),
            "audio": self._stack(np.zeros(self.audio_length, np.float32), reset=True),
        }
        return obs, self._info()

    def step(
        self, action: int | np.integer
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Play ``frameskip`` frames with ``action``; return the image and all their sound."""
        if not self.action_space.contains(action):
            raise ValueError(
                f"invalid action {action!r}: expected an integer in [0, {self.action_space.n})"
            )
        ale_action = self._action_set[int(action)]
        audio = np.empty((self.frameskip, ALE_SAMPLES_PER_FRAME), np.uint8)
        reward = 0.0
        played = 0
        second_last = False
        for k in range(self.frameskip):
            reward += self.ale.act(ale_action)
            audio[k] = self.ale.getAudio()
            played = k + 1
            if self.ale.game_over():
                break
            if self.max_pool and k == self.frameskip - 2:
                self._grab(0)
                second_last = True
        if played < self.frameskip:  # the game ended mid-step: the remaining frames are silent
            audio[played:] = 128
        self._grab(1)
        pooled = second_last
        self._score += reward
        obs = {
            "image": self._image(pooled=pooled),
            "audio": self._stack((audio.reshape(-1).astype(np.float32) - 128.0) / 128.0),
        }
        terminated = bool(self.ale.game_over(with_truncation=False))
        truncated = bool(self.ale.game_truncated()) and not terminated
        return obs, float(reward), terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """Return the native RGB screen for ``render_mode="rgb_array"``, else None."""
        if self.render_mode == "rgb_array":
            return self.ale.getScreenRGB()
        return None

    def get_action_meanings(self) -> list[str]:
        """Names of the actions of this env's action set, in index order."""
        return [action.name for action in self._action_set]
