"""Building, starting and closing one ViZDoom game for :class:`~semi_envs.vizdoom.doom_av.DoomAVEnv`.

What this module takes care of, so that the env stays about observations:

* **Dependencies.** :func:`import_vizdoom` raises ``DependencyNotInstalled`` naming
  ``pip install "semi-gym[vizdoom]"``; :func:`check_openal` names ``apt-get install libopenal1``
  when the system OpenAL library, which ViZDoom loads for its sound, is missing.
* **The OpenAL 1.19.1 mixer bug.** With its EFX extension on (the engine's default), openal-soft
  1.19.1 (Debian's ``libopenal1``) aborts the game process at sound init with
  ``BiquadFilter_setParams: Assertion 'gain > 0.00001f' failed``. Every game is started with
  ``+snd_efx 0`` (:data:`EFX_WORKAROUND`): no environmental reverb, which the scenarios do not use.
* **No dither.** openal-soft dithers its 16-bit output by default: +-1 step of noise on every
  sample, silence included, drawn from a generator whose state depends on everything mixed
  since the device opened. Every game's OpenAL reads a config (``ALSOFT_CONF``, in its private
  folder) with ``dither = false``: silence is exact zeros and the samples are the plain mix
  (a ``ALSOFT_CONF`` of the user's own is therefore not read by the engine; the system's and the
  user's ``alsoft.conf`` files still are, this one last).
* **Music.** ``music=False`` adds ``+snd_musicvolume 0``. Measured with vizdoom 1.3.2 on Linux,
  the audio buffer carries no music in any bundled scenario even with music on (the buffers of
  ``music=True`` and ``music=False`` are identical, and ``my_way_home`` is exact silence at rest):
  the setting is there so that no build or configuration can mix music into the observation.
* **A private engine configuration.** The engine reads and rewrites its ``.ini`` (every console
  variable, sound volumes included) in the working directory by default, so one run's settings
  leak into the next, and it creates a ``./_vizdoom`` folder. Each game gets its own temporary
  folder: the ``.ini`` lives there and the engine process is started from it (the Python
  process's working directory is switched for the duration of ``DoomGame.init`` under a lock);
  :func:`close_game` ends the process and removes the folder.

Example:
    >>> game_args(music=False, cheats=False)
    '+snd_efx 0 +snd_musicvolume 0'
    >>> game_args(music=True, cheats=True)
    '+snd_efx 0 +sv_cheats 1'
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import shutil
import sys
import tempfile
import threading
from collections.abc import Iterator, Sequence
from types import ModuleType
from typing import Any

import gymnasium as gym

__all__ = [
    "EFX_WORKAROUND",
    "OPENAL_CONFIG",
    "OPENAL_HINT",
    "check_openal",
    "close_game",
    "configure_game",
    "game_args",
    "import_vizdoom",
    "new_workdir",
    "openal_available",
    "pick_resolution",
    "screen_resolutions",
    "start_game",
]

#: Game argument that keeps openal-soft 1.19.1's EFX mixer from aborting the engine at sound init.
EFX_WORKAROUND = "+snd_efx 0"

_INSTALL_HINT = (
    'vizdoom is not installed: install the optional extra with pip install "semi-gym[vizdoom]" '
    "(tested with vizdoom 1.3.2)"
)
#: The fix named when OpenAL is missing.
OPENAL_HINT = (
    "ViZDoom's sound needs the system OpenAL library (libopenal.so.1), which was not found: "
    "install it with apt-get install libopenal1 (Debian/Ubuntu; elsewhere the openal-soft package)"
)

_CWD_LOCK = threading.Lock()


def import_vizdoom() -> ModuleType:
    """Import and return ``vizdoom``, or raise ``DependencyNotInstalled`` naming the extra."""
    try:
        import vizdoom
    except ImportError as exc:
        raise gym.error.DependencyNotInstalled(_INSTALL_HINT) from exc
    return vizdoom


def openal_available() -> bool:
    """Whether the OpenAL library ViZDoom loads (``libopenal.so.1`` on Linux) can be loaded.

    Only checked on Linux, where the wheels rely on the system library; elsewhere True (the
    engine reports a missing library itself, see :func:`start_game`).
    """
    if not sys.platform.startswith("linux"):
        return True
    try:
        ctypes.CDLL("libopenal.so.1")
    except OSError:
        return ctypes.util.find_library("openal") is not None
    return True


def check_openal() -> None:
    """Raise ``DependencyNotInstalled`` naming ``apt-get install libopenal1`` if OpenAL is missing."""
    if not openal_available():
        raise gym.error.DependencyNotInstalled(OPENAL_HINT)


def game_args(*, music: bool, cheats: bool) -> str:
    """The engine arguments every game is started with.

    Args:
        music: keep the engine's music volume (else ``+snd_musicvolume 0``).
        cheats: enable console cheats (``+sv_cheats 1``), needed to ``warp`` the player.
    """
    args = [EFX_WORKAROUND]
    if not music:
        args.append("+snd_musicvolume 0")
    if cheats:
        args.append("+sv_cheats 1")
    return " ".join(args)


def screen_resolutions(vzd: ModuleType) -> dict[str, tuple[int, int]]:
    """ViZDoom's screen resolutions: name (``"RES_160X120"``) -> ``(height, width)``."""
    out = {}
    for name in vzd.ScreenResolution.__members__:
        width, height = name.removeprefix("RES_").split("X")
        out[name] = (int(height), int(width))
    return out


def pick_resolution(vzd: ModuleType, min_hw: tuple[int, int]) -> str:
    """The smallest 4:3 ViZDoom resolution at least ``min_hw`` (else the largest 4:3 one)."""
    four_three = sorted(
        (hw[0] * hw[1], name)
        for name, hw in screen_resolutions(vzd).items()
        if hw[1] * 3 == hw[0] * 4
    )
    for _, name in four_three:
        height, width = screen_resolutions(vzd)[name]
        if height >= min_hw[0] and width >= min_hw[1]:
            return name
    return four_three[-1][1]


def configure_game(
    vzd: ModuleType,
    config: str,
    *,
    workdir: str,
    resolution: str,
    frame_skip: int,
    source_rate: int,
    variables: Sequence[Any],
    music: bool,
    cheats: bool,
    episode_timeout: int | None,
) -> Any:
    """A ``vizdoom.DoomGame`` set up from ``config`` (a ``.cfg`` path), not started yet.

    The scenario's ``.cfg`` is loaded first; then the window is hidden, the screen set to RGB24
    at ``resolution``, the audio buffer enabled for ``frame_skip`` tics at ``source_rate``, the
    game variables replaced by ``variables`` and the engine's ``.ini`` moved to ``workdir``.
    """
    game = vzd.DoomGame()
    if not game.load_config(config):
        raise ValueError(f"ViZDoom could not load the scenario config {config!r}")
    wad = game.get_doom_scenario_path()
    if wad and not os.path.isabs(wad):
        game.set_doom_scenario_path(os.path.join(os.path.dirname(os.path.abspath(config)), wad))
    game.set_doom_config_path(os.path.join(workdir, "vizdoom.ini"))
    game.set_window_visible(False)
    game.set_mode(vzd.Mode.PLAYER)
    game.set_screen_format(vzd.ScreenFormat.RGB24)
    game.set_screen_resolution(getattr(vzd.ScreenResolution, resolution))
    game.set_audio_buffer_enabled(True)
    game.set_audio_sampling_rate(getattr(vzd.SamplingRate, f"SR_{source_rate}"))
    game.set_audio_buffer_size(int(frame_skip))
    game.set_available_game_variables(list(variables))
    if episode_timeout is not None:
        game.set_episode_timeout(int(episode_timeout))
    game.add_game_args(game_args(music=music, cheats=cheats))
    return game


#: openal-soft settings of every game: no dither (see the module docstring).
OPENAL_CONFIG = "[general]\ndither = false\n"


@contextlib.contextmanager
def _engine_environment(workdir: str) -> Iterator[None]:
    """Run from ``workdir`` with ``ALSOFT_CONF`` naming its OpenAL config, then restore both."""
    with _CWD_LOCK:
        previous_dir = os.getcwd()
        previous_conf = os.environ.get("ALSOFT_CONF")
        os.environ["ALSOFT_CONF"] = os.path.join(workdir, "alsoft.conf")
        os.chdir(workdir)
        try:
            yield
        finally:
            os.chdir(previous_dir)
            if previous_conf is None:
                os.environ.pop("ALSOFT_CONF", None)
            else:
                os.environ["ALSOFT_CONF"] = previous_conf


def start_game(vzd: ModuleType, game: Any, workdir: str) -> None:
    """Start the engine process of ``game`` from ``workdir``; translate a missing OpenAL.

    ``workdir`` is emptied first: the engine writes its ``.ini`` when it exits, and a process
    started from a previous one's ``.ini`` mixes its sound slightly differently (samples off by
    one step of 16 bits) from a process started from none.
    """
    check_openal()
    for entry in os.listdir(workdir):
        path = os.path.join(workdir, entry)
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                os.remove(path)
    with open(os.path.join(workdir, "alsoft.conf"), "w") as f:
        f.write(OPENAL_CONFIG)
    try:
        with _engine_environment(workdir):
            game.init()
    except vzd.ViZDoomNoOpenALSoundException as exc:
        raise gym.error.DependencyNotInstalled(OPENAL_HINT) from exc


def new_workdir() -> str:
    """A fresh private folder for one game's engine files."""
    return tempfile.mkdtemp(prefix="semi_vizdoom_")


def close_game(game: Any, workdir: str | None) -> None:
    """End the engine process of ``game`` (if any) and remove its private folder."""
    if game is not None:
        with contextlib.suppress(Exception):
            game.close()
    if workdir:
        shutil.rmtree(workdir, ignore_errors=True)
