"""ViZDoom's 3D scenarios, seen and heard: the screen plus the stereo sound of every tic of a step.

:class:`DoomAVEnv` runs one bundled ViZDoom scenario in a headless engine process and returns, per
step of ``frame_skip`` tics, the screen (area-averaged to ``image_size``) and all the sound the
engine mixed during those tics (its audio buffer, ``frame_skip`` tics long), as float32 stereo
resampled to ``sample_rate``. See :mod:`semi_envs.vizdoom.game` for how the engine is started
(private ``.ini``, the ``+snd_efx 0`` OpenAL workaround, music off).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from semi_envs.options import image_size as parse_image_size
from semi_envs.options import sample_rate as parse_sample_rate
from semi_envs.vizdoom import game as doom
from semi_envs.vizdoom.audio import VIZDOOM_TIC_RATE, StepAudio, source_rate_for
from semi_envs.vizdoom.image import AreaResize
from semi_envs.vizdoom.scenarios import SCENARIOS

__all__ = ["EVENTS", "INFO_VARIABLES", "DoomAVEnv"]

#: ``info`` key -> ViZDoom ``GameVariable`` name, read every step (the engine's own values).
INFO_VARIABLES: dict[str, str] = {
    "health": "HEALTH",
    "armor": "ARMOR",
    "kills": "KILLCOUNT",
    "ammo": "SELECTED_WEAPON_AMMO",
    "dead": "DEAD",
    "position_x": "POSITION_X",
    "position_y": "POSITION_Y",
    "position_z": "POSITION_Z",
    "angle": "ANGLE",
}
_INT_VARIABLES = ("health", "armor", "kills", "ammo", "dead")

#: ``info["events"]`` names -> the change of the game variables over the step that marks them.
#: ViZDoom reports no sound events; these are the game events that make the engine play a sound
#: (the weapon's shot, a monster's death cry, the player's pain grunt, a pickup's chime), read
#: from the variables after the step against those before it, in this order.
EVENTS: dict[str, str] = {
    "shot": "the selected weapon's ammo fell (it fired)",
    "kill": "the kill count rose",
    "hurt": "health fell",
    "health": "health rose (a medikit or bonus picked up)",
    "armor": "armour rose (armour picked up)",
    "death": "the player died",
}


def _events(before: dict[str, Any], after: dict[str, Any]) -> frozenset[str]:
    """The :data:`EVENTS` of a step, from its game variables before and after.

    A ``frozenset``: one object whatever the number of events, so that fixed-shape buffers
    (tianshou's, torchrl's) can store the info dict.
    """
    happened = {
        "shot": after["ammo"] < before["ammo"],
        "kill": after["kills"] > before["kills"],
        "hurt": after["health"] < before["health"],
        "health": after["health"] > before["health"],
        "armor": after["armor"] > before["armor"],
        "death": bool(after["dead"]) and not before["dead"],
    }
    return frozenset(name for name in EVENTS if happened[name])


def _check_int(name: str, value: Any, low: int, high: int) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not low <= value <= high
    ):
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def _image_hw(image_size: int | tuple[int, int] | None) -> tuple[int, int] | None:
    """``None`` (the rendered screen) or the shared parser's ``(height, width)``, sides 8-1920."""
    return None if image_size is None else parse_image_size(
        image_size, low=8, high=1920, hint="Or image_size=None for the rendered screen.")


class DoomAVEnv(gym.Env):
    """A ViZDoom scenario observed as image + the stereo sound of every tic of the step.

    Registered as ``SEMI/<Name>-VizDoom-AV-v0`` for ``BasicAudio`` (``basic_audio``),
    ``MyWayHome`` (``my_way_home``, with ``start="dense" | "sparse" | "very_sparse"``),
    ``HealthGathering``, ``DefendTheCenter`` and ``DeadlyCorridor``. Each step repeats the action
    for ``frame_skip`` tics (1/35 s each) in one ``make_action`` call, sums the scenario's reward
    over them and returns the last screen and the audio buffer of all those tics.

    ## Observation Space

    | Key     | Shape                          | Dtype   | Range    | Meaning                                  |
    |---------|--------------------------------|---------|----------|------------------------------------------|
    | `image` | `(h, w, 3)`, default `(64, 64, 3)` | uint8 | [0, 255] | the screen after the step, RGB, area-averaged from the rendered resolution (160x120 for sizes up to that) |
    | `audio` | `(channels, n)`, default `(2, 1829)` | float32 | [-1, 1] | every tic's sound of the step, left then right (mono mix with `audio_channels=1`) |

    `n = round(frame_skip * sample_rate / 35)`: ViZDoom records at the lowest of 11,025 /
    22,050 / 44,100 Hz at or above `sample_rate` (22,050 Hz for the default 16 kHz) and the
    step's `frame_skip * rate / 35` samples are resampled to exactly `n` (16,003.75 Hz effective
    at 16 kHz and `frame_skip=4`; the native rates are returned unresampled: `(2, 2520)` at
    22,050 Hz). The sound is ViZDoom's own mix (OpenAL, positional: a sound to the player's left
    is louder on the left channel). The reset observation's audio is silence: at the start of an
    episode ViZDoom's buffer still holds tics from before it (the previous episode's, or the
    engine's start-up, which differ from run to run). ViZDoom returns no state after the episode
    ends: the final observation repeats the last screen with silence (the sound of the final
    step, e.g. BasicAudio's killing shot, is not returned).
    `metadata["modalities"] = {"image": "image", "audio": "audio"}`; `metadata["audio_channels"]`
    (2, or 1 for mono) tells `semi_envs.recording` and `semi_envs.play` that the audio's first
    axis holds channels, so they record and play it in stereo.

    ## Action Space

    `Discrete(1 + buttons)`: action 0 presses nothing, action `i` presses the scenario's `i`-th
    button (its `.cfg` order) for the whole step. `env.unwrapped.get_action_meanings()` names them.

    | Scenario          | Actions                                                              |
    |-------------------|----------------------------------------------------------------------|
    | `BasicAudio`      | `Discrete(4)`: NOOP, MOVE_LEFT, MOVE_RIGHT, ATTACK                    |
    | `MyWayHome`       | `Discrete(6)`: NOOP, TURN_LEFT, TURN_RIGHT, MOVE_FORWARD, MOVE_LEFT, MOVE_RIGHT |
    | `HealthGathering` | `Discrete(4)`: NOOP, TURN_LEFT, TURN_RIGHT, MOVE_FORWARD              |
    | `DefendTheCenter` | `Discrete(4)`: NOOP, TURN_LEFT, TURN_RIGHT, ATTACK                    |
    | `DeadlyCorridor`  | `Discrete(8)`: NOOP, MOVE_LEFT, MOVE_RIGHT, ATTACK, MOVE_FORWARD, MOVE_BACKWARD, TURN_LEFT, TURN_RIGHT |

    ## Rewards

    The scenario's own reward (its `.cfg` and ACS script), summed over the step's tics:

    | Scenario          | Reward                                                                 | Episode ends |
    |-------------------|------------------------------------------------------------------------|--------------|
    | `BasicAudio`      | -1 per tic, -5 per shot, +106 for killing the target                   | target killed (terminated), 300 tics (truncated) |
    | `MyWayHome`       | +1 for reaching the green armour, -0.0001 per tic                      | armour reached, 2,100 tics |
    | `HealthGathering` | +1 per tic alive, -100 on death                                        | death, 2,100 tics |
    | `DefendTheCenter` | +1 per kill, -1 on death                                               | death, 2,100 tics |
    | `DeadlyCorridor`  | change of the x position, +1,000 for the armour, -100 on death         | armour, death, 2,100 tics |

    BasicAudio's target is an invisible, immobile Cacodemon that plays its sight sound in a loop
    (the scenario's cue: it is found by ear), so its idle steps are not silent; the other
    scenarios are silent when nothing happens. The pistol fires 4 tics after ATTACK is pressed:
    at `frame_skip=4` the shot (its sound, the ammo and BasicAudio's -5) comes in the step after
    the press. Episodes that reach the scenario's timeout (`episode_timeout`, in tics) are
    truncated, all other ends terminate.

    `info` holds the engine's game variables after the step: `health`, `armor`, `kills`, `ammo`
    (of the selected weapon), `dead`, `position_x`, `position_y`, `position_z`, `angle`
    (degrees), `episode_tic`, and `events`: the step's game events of :data:`EVENTS`
    (`"shot"`, `"kill"`, `"hurt"`, `"health"`, `"armor"`, `"death"`) as a `frozenset`, read from the
    change of those variables over the step (empty at reset). ViZDoom exposes no sound events (which sound played,
    from where): these are the game events that come with a sound, and the audio is the only
    record of the sound itself. Heard in the same step: the shot (RMS about 0.3 against 0.1 to 0.17
    without events, random play), DefendTheCenter's and DeadlyCorridor's kills (about 0.3), a
    medikit picked up. Heard in the steps after: the player's pain grunt (`"hurt"`; on
    HealthGathering's acid floor the `"hurt"` step itself is silent and the grunt fills the next
    four steps, RMS 0.06, 0.16, 0.04, 0.01). Not heard: whatever ends the episode (BasicAudio's
    kill, deaths: the final step's audio is silence).

    **Determinism.** Every ``reset`` seeds the engine with ``game.set_seed`` from
    ``self.np_random`` before ``new_episode``. ViZDoom's engine is deterministic given its seed
    and the actions (synchronous ``PLAYER`` mode), with two catches: an episode inherits some
    player state from the one before it in the same engine process (the weapon's position in
    its raise, seen on screen), and the engine process takes a start-up seed (``-rngseed``) from
    the controller that changes how some sounds are mixed. So ``reset(seed=s)`` starts a fresh
    engine process (about 0.3 s) whose start-up seed also comes from ``s``; the seeded episode
    and the unseeded ones after it then repeat exactly, screens, sound and rewards, whatever was
    played before (checked by the tests, across processes and pickled copies). An unseeded
    ``reset`` is a plain ``new_episode``. This holds for one vizdoom build and one OpenAL
    library: another openal-soft version may mix slightly different samples. The random parts
    of the scenarios (spawn spots, the target's place, monsters) all follow the seed.

    **Start variants (MyWayHome).** ``start="dense"`` is the scenario (a random spawn among 17
    spots). ``"sparse"`` and ``"very_sparse"`` move the player to a fixed far spot right after
    the episode starts with the console command ``warp x y`` (the game runs with
    ``+sv_cheats 1`` for it): one extra no-op tic at the start, the facing angle stays the
    scenario's random one, the coordinates are whole map units; the spots and their distances
    are in :mod:`semi_envs.vizdoom.scenarios`.

    **Pickling** (``AsyncVectorEnv``, ``SubprocVecEnv``): the pickle holds the options; unpickling
    builds a new game from them, which starts with the next ``reset`` (the running episode is not
    carried over). The engine process starts at the first ``reset``; ``close()`` ends it.

    Args:
        scenario: a name of :data:`~semi_envs.vizdoom.scenarios.SCENARIOS` (``"BasicAudio"``), a
            ``.cfg`` stem bundled with ViZDoom (``"take_cover"``) or a path to a ``.cfg``.
        frame_skip: tics per step (>= 1, at most 350); the audio covers all of them.
        image_size: side of the square image, a ``(height, width)`` pair, or None for the
            rendered screen unchanged.
        resolution: ViZDoom's render resolution (``"RES_320X240"``); default: the smallest 4:3
            one at least ``image_size`` (160x120 up to 160x120, 120x160 when None).
        sample_rate: audio rate in Hz (4,000 to 48,000); 11,025 / 22,050 / 44,100 are ViZDoom's
            own and are not resampled.
        audio_channels: 2 for stereo (left, right), 1 for mono.
        music: keep the engine's music (off by default; see :mod:`semi_envs.vizdoom.game`).
        start: MyWayHome's start variant (``"dense"``, ``"sparse"``, ``"very_sparse"``); None for
            the scenario's own start (``"dense"`` for MyWayHome).
        episode_timeout: episode length limit in tics, None for the scenario's.
        render_mode: ``"rgb_array"`` returns the rendered screen, or None.

    Example:
        >>> import pytest; _ = pytest.importorskip("vizdoom")  # runs where vizdoom is installed
        >>> import gymnasium as gym
        >>> import semi_envs
        >>> env = gym.make("SEMI/BasicAudio-VizDoom-AV-v0")
        >>> obs, info = env.reset(seed=0)
        >>> obs["image"].shape, obs["audio"].shape, env.unwrapped.get_action_meanings()
        ((64, 64, 3), (2, 1829), ['NOOP', 'MOVE_LEFT', 'MOVE_RIGHT', 'ATTACK'])
        >>> _ = env.step(3)  # ATTACK: the pistol fires 4 tics after the press, in the next step
        >>> obs, reward, terminated, truncated, info = env.step(0)
        >>> reward, info["ammo"]  # -4 living reward, -5 for the shot
        (-9.0, 49)
        >>> env.close()
    """

    metadata: dict[str, Any] = {
        "render_modes": ["rgb_array"],
        "render_fps": VIZDOOM_TIC_RATE // 4,
        "modalities": {"image": "image", "audio": "audio"},
        "audio_sample_rate": 16000,
        "audio_channels": 2,
    }

    def __init__(
        self,
        scenario: str = "BasicAudio",
        frame_skip: int = 4,
        image_size: int | tuple[int, int] | None = 64,
        resolution: str | None = None,
        sample_rate: int = 16000,
        audio_channels: int = 2,
        music: bool = False,
        start: str | None = None,
        episode_timeout: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._options: dict[str, Any] = {
            "scenario": scenario,
            "frame_skip": frame_skip,
            "image_size": image_size,
            "resolution": resolution,
            "sample_rate": sample_rate,
            "audio_channels": audio_channels,
            "music": music,
            "start": start,
            "episode_timeout": episode_timeout,
            "render_mode": render_mode,
        }
        self.game: Any = None
        self._workdir: str | None = None
        self._started = False
        vzd = doom.import_vizdoom()
        self.frame_skip = _check_int("frame_skip", frame_skip, 1, 350)
        self.sample_rate = parse_sample_rate(sample_rate)
        self.audio_channels = _check_int("audio_channels", audio_channels, 1, 2)
        if episode_timeout is not None:
            _check_int("episode_timeout", episode_timeout, 1, 2**31 - 1)
        if not isinstance(music, (bool, np.bool_)):
            raise ValueError(f"music must be True or False, got {music!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported: use 'rgb_array' or None"
            )
        self.render_mode = render_mode
        self.scenario, config = self._resolve_scenario(vzd, scenario)
        self._warp_to = self._resolve_start(start)
        out_hw = _image_hw(image_size)
        resolutions = doom.screen_resolutions(vzd)
        if resolution is None:
            resolution = "RES_160X120" if out_hw is None else doom.pick_resolution(vzd, out_hw)
        elif not isinstance(resolution, str) or resolution.upper() not in resolutions:
            raise ValueError(
                f"unknown ViZDoom resolution {resolution!r}: use a name such as 'RES_320X240' "
                f"(vizdoom.ScreenResolution has {len(resolutions)})"
            )
        self.resolution = resolution.upper()
        self._screen_hw = resolutions[self.resolution]
        self._out_hw = self._screen_hw if out_hw is None else out_hw
        doom.check_openal()

        source_rate = source_rate_for(self.sample_rate)
        self._audio = StepAudio(self.frame_skip, source_rate, self.sample_rate, self.audio_channels)
        self._resize = AreaResize(self._screen_hw, self._out_hw)
        self._variables = [getattr(vzd.GameVariable, name) for name in INFO_VARIABLES.values()]
        self._workdir = doom.new_workdir()
        self.game = doom.configure_game(
            vzd,
            config,
            workdir=self._workdir,
            resolution=self.resolution,
            frame_skip=self.frame_skip,
            source_rate=source_rate,
            variables=self._variables,
            music=bool(music),
            cheats=self._warp_to is not None,
            episode_timeout=episode_timeout,
        )
        self._vzd = vzd
        self.buttons = [button.name for button in self.game.get_available_buttons()]
        n_buttons = len(self.buttons)
        self._button_rows = [[0.0] * n_buttons for _ in range(n_buttons + 1)]
        for i in range(n_buttons):
            self._button_rows[i + 1][i] = 1.0
        self.action_space = spaces.Discrete(n_buttons + 1)
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (*self._out_hw, 3), np.uint8),
                "audio": spaces.Box(-1.0, 1.0, self._audio.shape, np.float32),
            }
        )
        self.metadata = {
            **self.metadata,
            "render_fps": max(1, round(VIZDOOM_TIC_RATE / self.frame_skip)),
            "audio_sample_rate": self.sample_rate,
            "audio_channels": self.audio_channels,
        }
        self._screen = np.zeros((*self._screen_hw, 3), np.uint8)
        self._image = self._resize(self._screen)
        self._finished = True
        self._last_info: dict[str, Any] | None = None  # the previous step's, for info["events"]

    # ------------------------------------------------------------------ options
    @staticmethod
    def _resolve_scenario(vzd: Any, scenario: str) -> tuple[str, str]:
        import os

        if not isinstance(scenario, str) or not scenario:
            raise ValueError(f"scenario must be a non-empty string, got {scenario!r}")
        if scenario in SCENARIOS:
            stem = SCENARIOS[scenario].config
            return scenario, os.path.join(vzd.scenarios_path, f"{stem}.cfg")
        bundled = os.path.join(vzd.scenarios_path, f"{scenario}.cfg")
        if os.path.isfile(bundled):
            names = [name for name, spec in SCENARIOS.items() if spec.config == scenario]
            return (names[0] if names else scenario), bundled
        if scenario.endswith(".cfg") and os.path.isfile(scenario):
            return scenario, os.path.abspath(scenario)
        stems = sorted(f[:-4] for f in os.listdir(vzd.scenarios_path) if f.endswith(".cfg"))
        raise ValueError(
            f"unknown scenario {scenario!r}: use one of {sorted(SCENARIOS)}, a ViZDoom scenario "
            f"({', '.join(stems)}) or the path of a .cfg file"
        )

    def _resolve_start(self, start: str | None) -> tuple[int, int] | None:
        starts = SCENARIOS[self.scenario].starts if self.scenario in SCENARIOS else {}
        if start is None:
            return None
        if not starts:
            raise ValueError(
                f"start={start!r}: scenario {self.scenario!r} has no start variants "
                "(only MyWayHome has: 'dense', 'sparse', 'very_sparse')"
            )
        if start not in starts:
            raise ValueError(
                f"unknown start {start!r} for {self.scenario}: use one of {sorted(starts)}"
            )
        return starts[start]

    # ------------------------------------------------------------------ internals
    def _observe(self, state: Any) -> dict[str, np.ndarray]:
        self._screen = state.screen_buffer
        self._image = self._resize(self._screen)
        return {"image": self._image, "audio": self._audio(state.audio_buffer)}

    def _info(self, state: Any, before: dict[str, Any] | None = None) -> dict[str, Any]:
        if state is not None:
            values = state.game_variables.tolist()
        else:
            values = [self.game.get_game_variable(v) for v in self._variables]
        info: dict[str, Any] = dict(zip(INFO_VARIABLES, values, strict=True))
        for key in _INT_VARIABLES:
            info[key] = int(info[key])
        info["episode_tic"] = int(self.game.get_episode_time())
        info["events"] = frozenset() if before is None else _events(before, info)
        return info

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode, the engine seeded from ``np_random`` (see the class docstring)."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        if self.game is None:
            raise RuntimeError("the env is closed: make a new one")
        if seed is not None and self._started:
            # A fresh engine process: episodes carry player state (the weapon's position in its
            # raise, for one) over from the previous episode, so only a new process makes a
            # seeded episode independent of what was played before.
            doom.close_game(self.game, None)
            self._started = False
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        if not self._started:
            # The engine process takes its start-up seed (``-rngseed``) from the controller's
            # seed: set it first, or some of the sound mixing varies between processes.
            self.game.set_seed(episode_seed)
            doom.start_game(self._vzd, self.game, self._workdir)
            self._started = True
        self.game.set_seed(episode_seed)
        self.game.new_episode()
        if self._warp_to is not None:
            self.game.send_game_command(f"warp {self._warp_to[0]} {self._warp_to[1]}")
            self.game.advance_action(1)
        state = self.game.get_state()
        self._finished = False
        self._screen = state.screen_buffer
        self._image = self._resize(self._screen)
        self._last_info = self._info(state)
        return {"image": self._image, "audio": self._audio.silence()}, dict(self._last_info)

    def step(
        self, action: int | np.integer
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Press the action's button for ``frame_skip`` tics; return the screen and their sound."""
        if (
            isinstance(action, (int, np.integer))
            and not isinstance(action, bool)
            and 0 <= action < len(self._button_rows)
        ):
            row = self._button_rows[action]
        elif self.action_space.contains(action):
            row = self._button_rows[int(action)]
        else:
            raise ValueError(
                f"invalid action {action!r}: expected an integer in [0, {self.action_space.n}) "
                f"({', '.join(self.get_action_meanings())})"
            )
        if self._finished:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        game = self.game
        reward = game.make_action(row, self.frame_skip)
        if game.is_episode_finished():
            self._finished = True
            truncated = bool(game.is_episode_timeout_reached()) and not game.is_player_dead()
            obs = {"image": self._image, "audio": self._audio.silence()}
            self._last_info = self._info(None, self._last_info)
            return obs, float(reward), not truncated, truncated, dict(self._last_info)
        state = game.get_state()
        self._last_info = self._info(state, self._last_info)
        return self._observe(state), float(reward), False, False, dict(self._last_info)

    def render(self) -> np.ndarray | None:
        """The rendered screen (``resolution``, RGB) for ``render_mode="rgb_array"``, else None."""
        if self.render_mode == "rgb_array":
            return np.array(self._screen, copy=True)
        return None

    def close(self) -> None:
        """End the engine process and remove its private folder (idempotent)."""
        doom.close_game(self.game if self._started else None, self._workdir)
        self.game = None
        self._workdir = None
        self._started = False
        self._finished = True

    def get_action_meanings(self) -> list[str]:
        """Names of the actions in index order: ``NOOP``, then the scenario's buttons."""
        return ["NOOP", *self.buttons]

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        """The options only: a game process cannot be pickled (see the class docstring)."""
        return {"options": dict(self._options)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Build a new game from the pickled options."""
        self.__init__(**state["options"])  # type: ignore[misc]

    def __del__(self) -> None:
        # An env dropped without close(): end its engine process and remove its folder.
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass
