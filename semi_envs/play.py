"""Play an audio-visual env with the keyboard, seeing the upscaled frame and hearing its sound.

:func:`play` is the library call; the command is ``semi-play --env SEMI/<Name>-AV-v0`` (or an
``-ALE-AV-v0`` id; :mod:`semi_gym.play`). Needs pygame, the optional extra
``pip install "semi-gym[play]"``.

Keys: arrows or WASD move, SPACE fires; actions whose names are not a direction/fire combination
(e.g. ``USE``) get the number keys 1-9 in order (the mapping is printed at start). ViZDoom's
buttons map onto the same controls (:data:`BUTTON_CONTROLS`: ``TURN_LEFT`` and ``MOVE_LEFT`` are
left, ``MOVE_FORWARD`` up, ``ATTACK`` fire); an action whose controls an earlier action already
has (``MOVE_LEFT`` after ``TURN_LEFT``) gets a number key. With no key
pressed the env gets its no-op action. R resets, P pauses, ESC or closing the window quits.
The game runs at its own pace: ``sample_rate / window`` steps per second (15.6 for the arcade
games), each step's audio window queued on one mixer channel so sound and picture stay together.
Stereo envs (``metadata["audio_channels"] == 2``, the ViZDoom ids) are played in stereo.

The key-to-action core (:func:`parse_action`, :func:`action_from_keys`, :class:`KeyMap`) is plain
Python, independent of pygame.

Example:
    >>> names = ["NOOP", "FIRE", "UP", "RIGHT", "LEFT", "DOWN", "UPRIGHT", "UPFIRE"]
    >>> keymap = KeyMap(names)
    >>> keymap.action({"up", "right"}), keymap.action({"up", "fire"}), keymap.action(set())
    (6, 7, 0)
    >>> keymap.action({"left", "right"})  # opposite directions cancel
    0
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "BUTTON_CONTROLS",
    "CONTROLS",
    "KeyMap",
    "action_from_keys",
    "action_names",
    "parse_action",
    "play",
    "to_pcm",
]

#: The control words an action name is made of (ALE style: ``UPLEFTFIRE`` = up + left + fire).
CONTROLS = ("up", "down", "left", "right", "fire")
_NOOP_NAMES = ("NOOP", "NONE", "STAY", "IDLE")
#: ViZDoom button names -> the controls that press them (turning and strafing share left/right:
#: the first of them in the action order gets the arrows, the other a number key).
BUTTON_CONTROLS: dict[str, frozenset[str]] = {
    "ATTACK": frozenset({"fire"}),
    "MOVE_FORWARD": frozenset({"up"}),
    "MOVE_BACKWARD": frozenset({"down"}),
    "TURN_LEFT": frozenset({"left"}),
    "TURN_RIGHT": frozenset({"right"}),
    "MOVE_LEFT": frozenset({"left"}),
    "MOVE_RIGHT": frozenset({"right"}),
}


def parse_action(name: str) -> frozenset[str] | None:
    """The set of controls an action name combines, or None if it is not such a combination.

    ``"UPLEFTFIRE"`` -> ``{"up", "left", "fire"}``; ``"NOOP"`` -> ``set()``; ``"USE"`` -> None.
    Underscores and case are ignored (``"up_left"`` works too).
    """
    rest = name.upper().replace("_", "").replace("-", "")
    if rest in _NOOP_NAMES:
        return frozenset()
    found: set[str] = set()
    while rest:
        for word in ("UP", "DOWN", "LEFT", "RIGHT", "FIRE", "SHOOT"):
            if rest.startswith(word):
                found.add("fire" if word == "SHOOT" else word.lower())
                rest = rest[len(word) :]
                break
        else:
            return None
    return frozenset(found)


def action_from_keys(pressed: Iterable[str], names: Sequence[str]) -> int:
    """The action index for the pressed controls (see :class:`KeyMap`, which caches the parse)."""
    return KeyMap(names).action(pressed)


class KeyMap:
    """Maps the set of pressed controls (and number keys) to one of an env's actions.

    The exact combination wins; otherwise the largest combination made only of pressed controls
    (so UP+RIGHT+FIRE in a game without diagonals gives UP+FIRE or RIGHT+FIRE, never an unpressed
    direction); with nothing pressed, the no-op. Opposite directions cancel each other.
    Actions that are not control combinations (ViZDoom buttons count as the controls of
    :data:`BUTTON_CONTROLS`), and actions whose combination an earlier action already has, are
    reached with ``"1"`` ... ``"9"``.

    Args:
        names: the env's action names, in index order.
    """

    def __init__(self, names: Sequence[str]) -> None:
        if not names:
            raise ValueError("an env with no actions cannot be played: names is empty")
        self.names = list(names)
        self.combos: dict[int, frozenset[str]] = {}
        self.extra: dict[str, int] = {}
        for index, name in enumerate(self.names):
            combo = parse_action(name)
            if combo is None:
                combo = BUTTON_CONTROLS.get(name.upper())
            if combo is None or combo in self.combos.values():
                if len(self.extra) < 9:
                    self.extra[str(len(self.extra) + 1)] = index
            else:
                self.combos[index] = combo
        noop = [i for i, c in self.combos.items() if not c]
        self.noop = noop[0] if noop else 0

    def action(self, pressed: Iterable[str]) -> int:
        """Action index for the pressed keys (control words and number keys)."""
        pressed = set(pressed)
        for key, index in sorted(self.extra.items()):
            if key in pressed:
                return index
        want = pressed & set(CONTROLS)
        for a, b in (("up", "down"), ("left", "right")):
            if a in want and b in want:
                want -= {a, b}
        best, best_size = self.noop, -1
        for index, combo in self.combos.items():
            if combo == want:
                return index
            if combo <= want and len(combo) > best_size:
                best, best_size = index, len(combo)
        return best

    def describe(self) -> str:
        """A human-readable table of the keys."""
        lines = ["arrows/WASD move, SPACE fires, R resets, P pauses, ESC quits"]
        lines += [f"  {key}: {self.names[index]}" for key, index in sorted(self.extra.items())]
        return "\n".join(lines)


def action_names(env: gym.Env) -> list[str]:
    """The env's action names: ``get_action_meanings()`` (ALE) or its game's ``actions`` (arcade)."""
    base = env.unwrapped
    if hasattr(base, "get_action_meanings"):
        return list(base.get_action_meanings())
    for owner in (getattr(base, "game_class", None), getattr(base, "game", None)):
        names = getattr(owner, "actions", None)
        if names:
            return list(names)
    n = getattr(env.action_space, "n", None)
    if n is None:
        raise ValueError(f"only Discrete action spaces can be played, got {env.action_space}")
    return [f"ACTION{k}" for k in range(int(n))]


def to_pcm(
    audio: np.ndarray, rate: int, mixer_rate: int, mixer_format: int, mixer_channels: int
) -> bytes:
    """One step's float audio as the mixer's 16-bit PCM bytes, resampled to its rate, per channel.

    ``audio`` is ``(L,)`` (mono) or ``(C, L)`` (channels first, e.g. left and right). The device
    may not grant the env's rate or channels; resampling keeps the pitch and the duration right:
    the window still lasts exactly one step. Mono goes to every mixer channel; ``C`` channels go
    one to one to a mixer of ``C`` channels, else their mean to every mixer channel.

    Example:
        >>> pcm = to_pcm(np.array([0.0, 1.0], np.float32), 8000, 16000, -16, 2)
        >>> np.frombuffer(pcm, np.int16).reshape(-1, 2)[:, 0].tolist()
        [0, 16384, 32767, 32767]
    """
    if abs(mixer_format) != 16:
        raise ValueError(f"the mixer runs {mixer_format}-bit audio; play needs 16-bit (size=-16)")
    audio = np.clip(np.asarray(audio, np.float64), -1.0, 1.0)
    if audio.ndim == 1:
        audio = audio[None]
    if audio.ndim != 2:
        raise ValueError(f"audio must have shape (L,) or (channels, L), got {audio.shape}")
    if len(audio) != mixer_channels:
        audio = audio.mean(axis=0, keepdims=True)
    if mixer_rate != rate:
        length = audio.shape[1]
        n = max(1, round(length * mixer_rate / rate))
        at = np.arange(n) * (rate / mixer_rate)
        audio = np.stack([np.interp(at, np.arange(length), row) for row in audio])
    pcm = np.round(audio.T * 32767).astype(np.int16)  # (n, channels): interleaved
    if pcm.shape[1] != mixer_channels:
        pcm = np.repeat(pcm, mixer_channels, axis=1)
    return np.ascontiguousarray(pcm).tobytes()


def _import_pygame() -> Any:
    try:
        import pygame
    except ImportError as exc:
        raise gym.error.DependencyNotInstalled(
            'pygame is not installed: install the optional extra with pip install "semi-gym[play]"'
        ) from exc
    return pygame


class NoDisplayError(RuntimeError):
    """There is no display to open the play window on."""


_NO_DISPLAY_FIX = (
    "Fix: run it in a desktop session (or over ssh -X), or record the env instead: "
    "semi-record --env ID --out PATH --steps 300 (video and sound files); for "
    "scripted runs without a window set SDL_VIDEODRIVER=dummy."
)


def check_display(pygame: Any | None = None) -> None:
    """Raise :class:`NoDisplayError` (naming the fix) when no window can be shown.

    A video driver chosen through ``SDL_VIDEODRIVER`` is respected (``dummy`` for scripted runs).
    Otherwise, on Linux, ``DISPLAY`` or ``WAYLAND_DISPLAY`` must be set; and once ``pygame`` is
    given and initialised, SDL must not have fallen back to its windowless drivers.
    """
    if os.environ.get("SDL_VIDEODRIVER"):
        return
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoDisplayError(
            "semi_envs.play opens a window, and this machine has no display (DISPLAY and "
            f"WAYLAND_DISPLAY are unset). {_NO_DISPLAY_FIX}"
        )
    if pygame is not None and pygame.display.get_init():
        driver = pygame.display.get_driver()
        if driver in ("dummy", "offscreen"):
            raise NoDisplayError(
                f"semi_envs.play opens a window, but SDL found no display (video driver {driver!r}). "
                f"{_NO_DISPLAY_FIX}"
            )


def _pressed_controls(pygame: Any) -> set[str]:
    keys = pygame.key.get_pressed()
    table = {
        "up": (pygame.K_UP, pygame.K_w),
        "down": (pygame.K_DOWN, pygame.K_s),
        "left": (pygame.K_LEFT, pygame.K_a),
        "right": (pygame.K_RIGHT, pygame.K_d),
        "fire": (pygame.K_SPACE,),
    }
    pressed = {name for name, codes in table.items() if any(keys[c] for c in codes)}
    for digit in range(1, 10):
        if keys[getattr(pygame, f"K_{digit}")]:
            pressed.add(str(digit))
    return pressed


def _frame(env: gym.Env, obs: dict[str, np.ndarray]) -> np.ndarray:
    frame = env.render() if getattr(env, "render_mode", None) == "rgb_array" else None
    frame = np.asarray(obs["image"] if frame is None else frame, np.uint8)
    if frame.ndim == 2 or frame.shape[-1] == 1:
        frame = np.repeat(frame.reshape(*frame.shape[:2], 1), 3, axis=-1)
    return frame


def play(
    env: gym.Env | str,
    *,
    seed: int | None = None,
    scale: int | None = None,
    fps: float | None = None,
    sound: bool = True,
    max_steps: int | None = None,
    key_source: Callable[[], set[str]] | None = None,
) -> dict[str, Any]:
    """Open a window and play ``env`` (an env or an id) with the keyboard until ESC.

    Args:
        env: the env, or an id made with ``render_mode="rgb_array"``.
        seed: first reset's seed.
        scale: window size as a multiple of the frame (default: about 512 pixels high).
        fps: steps per second (default ``sample_rate / window``, the game's own pace).
        sound: play each step's audio.
        max_steps: stop after this many steps (for scripted runs and tests).
        key_source: returns the pressed controls each step (default: the keyboard).

    Returns:
        ``{"steps": int, "episodes": int, "returns": [float, ...]}`` (finished episodes' returns,
        then the running one).
    """
    pygame = _import_pygame()
    check_display()  # before the env is built or any device is opened
    if isinstance(env, str):  # the ids are registered: this module's package is imported
        made = gym.make(env, render_mode="rgb_array")
        try:  # an env made here is closed here (ViZDoom: ends its engine process)
            return play(made, seed=seed, scale=scale, fps=fps, sound=sound, max_steps=max_steps,
                        key_source=key_source)  # fmt: skip
        finally:
            made.close()
    from semi_envs.recording import env_audio_channels, env_sample_rate

    keymap = KeyMap(action_names(env))
    print(keymap.describe())
    obs, _ = env.reset(seed=seed)
    rate = env_sample_rate(env)
    channels = env_audio_channels(env)  # > 1: channels-first audio (C, L), played as such
    window = obs["audio"].shape[-1]
    pace = fps if fps is not None else rate / window
    frame = _frame(env, obs)
    if scale is None:
        scale = max(1, 512 // frame.shape[0])
    if sound:  # before pygame.init(), which would open the mixer at its default rate
        pygame.mixer.pre_init(frequency=int(rate), size=-16, channels=channels, buffer=512)
    pygame.init()
    try:
        check_display(pygame)
    except NoDisplayError:
        pygame.quit()
        raise
    channel, mixer = None, None
    if sound:
        try:
            if not pygame.mixer.get_init():
                pygame.mixer.init(frequency=int(rate), size=-16, channels=channels, buffer=512)
            mixer = pygame.mixer.get_init()  # (rate, format, channels) the device really gave
            channel = pygame.mixer.Channel(0)
        except pygame.error as exc:  # no audio device: play silently
            print(f"sound disabled: {exc}")
    screen = pygame.display.set_mode((frame.shape[1] * scale, frame.shape[0] * scale))
    pygame.display.set_caption(str(getattr(env.spec, "id", type(env.unwrapped).__name__)))
    clock = pygame.time.Clock()
    steps, episodes, ret, returns, paused = 0, 0, 0.0, [], False
    try:
        while max_steps is None or steps < max_steps:
            reset = False
            for event in pygame.event.get():
                if event.type == pygame.QUIT or (
                    event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE
                ):
                    return {"steps": steps, "episodes": episodes, "returns": [*returns, ret]}
                if event.type == pygame.KEYDOWN and event.key == pygame.K_p:
                    paused = not paused
                if event.type == pygame.KEYDOWN and event.key == pygame.K_r:
                    reset = True
            if reset:
                obs, _ = env.reset()
                returns.append(ret)
                ret = 0.0
            elif not paused:
                pressed = key_source() if key_source is not None else _pressed_controls(pygame)
                obs, reward, terminated, truncated, _ = env.step(keymap.action(pressed))
                steps += 1
                ret += float(reward)
                if channel is not None and mixer is not None:
                    audio = np.asarray(obs["audio"], np.float32)
                    if channels == 1:  # (L,), or (K, L) stacked windows: the newest
                        audio = audio.reshape(-1, window)[-1]
                    channel.queue(pygame.mixer.Sound(buffer=to_pcm(audio, rate, *mixer)))
                if terminated or truncated:
                    episodes += 1
                    returns.append(ret)
                    ret = 0.0
                    obs, _ = env.reset()
            frame = _frame(env, obs)
            surface = pygame.surfarray.make_surface(frame.swapaxes(0, 1))
            screen.blit(pygame.transform.scale(surface, screen.get_size()), (0, 0))
            pygame.display.flip()
            clock.tick(pace)
    finally:
        pygame.quit()
    return {"steps": steps, "episodes": episodes, "returns": [*returns, ret]}
