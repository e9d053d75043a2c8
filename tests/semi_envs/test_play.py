"""semi_envs.play: key -> action core, and a headless scripted session (SDL dummy drivers)."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from semi_envs.play import CONTROLS, KeyMap, action_names, parse_action, play, to_pcm

ALE_FULL = [
    "NOOP", "FIRE", "UP", "RIGHT", "LEFT", "DOWN", "UPRIGHT", "UPLEFT", "DOWNRIGHT", "DOWNLEFT",
    "UPFIRE", "RIGHTFIRE", "LEFTFIRE", "DOWNFIRE", "UPRIGHTFIRE", "UPLEFTFIRE", "DOWNRIGHTFIRE",
    "DOWNLEFTFIRE",
]  # fmt: skip


def test_parse_action_names():
    assert parse_action("UPLEFTFIRE") == {"up", "left", "fire"}
    assert parse_action("noop") == frozenset()
    assert parse_action("move_left") is None
    assert parse_action("SHOOT") == {"fire"}


def test_full_ale_set_every_combination_reachable():
    keymap = KeyMap(ALE_FULL)
    for index, name in enumerate(ALE_FULL):
        assert keymap.action(parse_action(name)) == index


def test_minimal_sets_fall_back_to_pressed_subset():
    breakout = KeyMap(["NOOP", "FIRE", "RIGHT", "LEFT"])
    assert breakout.action({"up", "right"}) == 2  # no UP: RIGHT, never an unpressed control
    assert breakout.action({"down"}) == 0
    assert breakout.action({"left", "right"}) == 0
    extra = KeyMap(["NOOP", "LEFT", "RIGHT", "USE", "WAIT"])
    assert extra.extra == {"1": 3, "2": 4}
    assert extra.action({"1", "left"}) == 3
    assert "1: USE" in extra.describe()
    with pytest.raises(ValueError, match="no actions"):
        KeyMap([])


@given(st.sets(st.sampled_from(CONTROLS)), st.sets(st.sampled_from(ALE_FULL[1:])))
def test_chosen_action_never_adds_a_control(pressed, others):
    names = ["NOOP", *sorted(others, key=ALE_FULL.index)]
    chosen = parse_action(names[KeyMap(names).action(pressed)])
    want = set(pressed)
    for a, b in (("up", "down"), ("left", "right")):
        if {a, b} <= want:
            want -= {a, b}
    assert chosen <= want  # never an unpressed control
    if any(parse_action(n) == want for n in names):
        assert chosen == want  # the exact combination wins when the game has it
    else:  # otherwise no available combination of pressed controls is larger
        assert all(len(parse_action(n)) <= len(chosen) for n in names if parse_action(n) <= want)


class Walker(gym.Env):
    """Records the actions it gets; beeps every other step."""

    metadata = {"render_modes": ["rgb_array"], "modalities": {"image": "image", "audio": "audio"}}

    def __init__(self, render_mode=None):
        self.render_mode = render_mode
        self.sample_rate = 8000
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
                "audio": spaces.Box(-1, 1, (200,), np.float32),
            }
        )
        self.action_space = spaces.Discrete(4)
        self.received: list[int] = []

    def get_action_meanings(self):
        return ["NOOP", "FIRE", "RIGHT", "LEFT"]

    def _obs(self):
        audio = np.full(200, 0.5 * (len(self.received) % 2), np.float32)
        return {
            "image": np.full((16, 16, 3), 10 * len(self.received) % 255, np.uint8),
            "audio": audio,
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs(), {}

    def step(self, action):
        self.received.append(int(action))
        return self._obs(), float(action == 1), len(self.received) % 7 == 0, False, {}

    def render(self):
        return np.zeros((32, 32, 3), np.uint8)


def test_headless_scripted_session(monkeypatch):
    pytest.importorskip("pygame", reason='pygame is not installed (pip install "semi-gym[play]")')
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    import pygame

    env = Walker(render_mode="rgb_array")
    script = iter([{"right"}, {"fire"}, {"left", "up"}, set()] * 3)
    mixers = []

    def keys():
        mixers.append(pygame.mixer.get_init())
        return next(script)

    result = play(env, seed=0, max_steps=10, fps=1000, key_source=keys)
    assert mixers[0] is not None and mixers[0][0] == 8000  # the mixer runs at the env's rate
    assert env.received == [2, 1, 3, 0, 2, 1, 3, 0, 2, 1]
    assert result["steps"] == 10 and result["episodes"] == 1
    assert result["returns"] == [2.0, 1.0]


def test_action_names_of_registered_envs():
    pytest.importorskip("ale_py", reason='ale-py is not installed (pip install "semi-gym[ale]")')
    import semi_envs  # noqa: F401

    names = action_names(gym.make("SEMI/Breakout-ALE-AV-v0"))
    assert names == ["NOOP", "FIRE", "RIGHT", "LEFT"]


def test_missing_pygame_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(gym.error.DependencyNotInstalled, match=r'pip install "semi-gym\[play\]"'):
        play(Walker(), max_steps=1)


def test_to_pcm_resamples_to_the_mixer_and_keeps_the_duration():
    audio = np.sin(np.linspace(0, 2 * np.pi * 4, 1024, endpoint=False)).astype(np.float32)
    same = np.frombuffer(to_pcm(audio, 16000, 16000, -16, 1), np.int16)
    np.testing.assert_array_equal(same, np.round(audio * 32767).astype(np.int16))
    stereo = np.frombuffer(to_pcm(audio, 16000, 44100, -16, 2), np.int16).reshape(-1, 2)
    assert len(stereo) == round(1024 * 44100 / 16000)  # 64 ms at either rate
    np.testing.assert_array_equal(stereo[:, 0], stereo[:, 1])
    assert abs(int(stereo[:, 0].max()) - 32767) < 200  # same loudness, same waveform
    with pytest.raises(ValueError, match="16-bit"):
        to_pcm(audio, 16000, 16000, 8, 1)


def test_to_pcm_keeps_stereo_channels_and_folds_them_for_other_mixers():
    left = np.linspace(-0.5, 0.5, 100, dtype=np.float32)
    stereo = np.stack([left, -left])  # (2, L), channels first as the ViZDoom envs give it
    pcm = np.frombuffer(to_pcm(stereo, 16000, 16000, -16, 2), np.int16).reshape(-1, 2)
    np.testing.assert_array_equal(pcm[:, 0], np.round(left.astype(np.float64) * 32767))
    np.testing.assert_array_equal(pcm[:, 1], -pcm[:, 0])
    wide = np.frombuffer(to_pcm(stereo, 16000, 32000, -16, 2), np.int16).reshape(-1, 2)
    assert len(wide) == 200 and np.array_equal(wide[:, 1], -wide[:, 0])
    mono = np.frombuffer(to_pcm(stereo, 16000, 16000, -16, 1), np.int16)
    np.testing.assert_array_equal(mono, np.zeros(100, np.int16))  # the mean of the channels
    with pytest.raises(ValueError, match="channels"):
        to_pcm(np.zeros((2, 2, 8), np.float32), 16000, 16000, -16, 2)


def test_vizdoom_buttons_get_the_arrows_and_fire():
    basic = KeyMap(["NOOP", "MOVE_LEFT", "MOVE_RIGHT", "ATTACK"])
    assert (basic.action({"left"}), basic.action({"right"}), basic.action({"fire"})) == (1, 2, 3)
    assert basic.extra == {}
    home = KeyMap(["NOOP", "TURN_LEFT", "TURN_RIGHT", "MOVE_FORWARD", "MOVE_LEFT", "MOVE_RIGHT"])
    assert (home.action({"left"}), home.action({"right"}), home.action({"up"})) == (1, 2, 3)
    assert home.extra == {"1": 4, "2": 5}  # strafing: left/right already turn
    assert "1: MOVE_LEFT" in home.describe()
