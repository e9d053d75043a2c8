"""The Fetch scenes' contact sound (``SEMI/Fetch*-RGBDA-v0``, :mod:`semi_envs.fetch.sound`)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import semi_envs
from semi_envs.fetch import FETCH_AUDIO_IDS
from semi_envs.fetch import sound as sound_module
from semi_envs.fetch.rgbd import FetchRGBDEnv

UP = np.array([0.0, 0.0, 1.0, 0.0], np.float32)


def _loud(audio: np.ndarray) -> float:
    return float(np.abs(audio).max())


@pytest.mark.parametrize("env_id", list(FETCH_AUDIO_IDS))
def test_check_env_every_audio_id(env_id):
    assert env_id in semi_envs.registered_ids()
    env = gym.make(env_id, image_size=32)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"rgb", "depth", "audio"}
    assert env.unwrapped.metadata["modalities"] == {"rgb": "image", "depth": "depth", "audio": "audio"}
    assert obs["audio"].shape == (640,) and obs["audio"].dtype == np.float32 and _loud(obs["audio"]) == 0.0
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    env.close()


def _strike(speed: float, seed: int = 2) -> tuple[list[np.ndarray], list[dict], list[np.ndarray]]:
    """Lift the fingers clear of the table to block height, then drive them at the block at
    ``speed`` (action units); the audio, infos and per-slot touch readings of every step."""
    env = FetchRGBDEnv("push", include_state=True, sound=True)
    touches: list[np.ndarray] = []
    read = env._sound.read

    def read_and_record(data, slot):  # the touch sensors of the very state the sound reads
        touches.append(data.sensordata[env.sim.touch_sensor_slice()].sum() > 0)
        read(data, slot)

    env._sound.read = read_and_record
    obs, _ = env.reset(seed=seed)
    audio, infos = [], []
    for _ in range(2):  # fingertips from the table (z 0.40) to the block's middle
        obs, _, _, _, info = env.step(np.array([0.0, 0.0, 0.25, 0.0], np.float32))
        audio.append(obs["audio"]), infos.append(info)
    for _ in range(30):
        grip, obj = obs["observation"][:3], obs["observation"][3:6]
        act = np.zeros(4, np.float32)
        direction = (obj - grip)[:2] / np.linalg.norm((obj - grip)[:2])
        act[:2] = speed * direction
        obs, _, _, _, info = env.step(act)
        audio.append(obs["audio"]), infos.append(info)
        if info["interaction"]:
            break
    env.close()
    slots, steps = env._sound.substeps, touches[1:]  # the first reading is the reset's
    return audio, infos, [np.array(steps[i:i + slots]) for i in range(0, len(steps), slots)]


def test_a_strike_sounds_in_its_step_louder_when_faster_and_at_the_touch_onset():
    peaks = []
    for speed in (0.3, 1.0):
        audio, infos, touches = _strike(speed)
        hit = next(t for t, i in enumerate(infos) if i["interaction"])
        assert all(_loud(a) == 0.0 for a in audio[2:hit]), "free air before the strike must be silent"
        assert _loud(audio[hit]) > 0.01
        # the onset: the first sounded sample is where the first touching substep's slot starts
        first_slot = int(np.flatnonzero(touches[hit])[0])
        edges = FetchRGBDEnv("push", sound=True)._sound.edges
        assert int(np.flatnonzero(audio[hit])[0]) == edges[first_slot]
        peaks.append(_loud(audio[hit]))
    assert peaks[1] > 1.3 * peaks[0], peaks


def test_silence_with_the_gripper_in_free_air():
    env = FetchRGBDEnv("push", sound=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, *_ = env.step(UP)
    for _ in range(30):  # wander high above the table
        act = rng.uniform(-1, 1, 4).astype(np.float32)
        act[2] = 0.3
        obs, *_ = env.step(act)
        assert _loud(obs["audio"]) == 0.0
    env.close()


def _push_steadily(scrape_gain: float, monkeypatch) -> tuple[list[float], list[float]]:
    monkeypatch.setattr(sound_module, "SCRAPE_GAIN", scrape_gain)
    monkeypatch.setattr(sound_module, "IMPACT_GAIN", 0.0)  # only scraping can sound
    env = FetchRGBDEnv("push", include_state=True, sound=True)
    obs, _ = env.reset(seed=1)
    for _ in range(2):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.25, 0.0], np.float32))
    loud, slide = [], []
    for _ in range(40):
        grip, obj = obs["observation"][:3], obs["observation"][3:6]
        act = np.zeros(4, np.float32)
        act[:2] = np.clip((obj - grip)[:2] * 10.0, -0.5, 0.5)
        before = obj.copy()
        obs, *_ = env.step(act)
        loud.append(_loud(obs["audio"]))
        slide.append(float(np.linalg.norm(obs["observation"][3:5] - before[:2])))
    env.close()
    return loud, slide


def test_the_block_scrapes_while_it_slides(monkeypatch):
    loud, slide = _push_steadily(sound_module.SCRAPE_GAIN, monkeypatch)
    sliding = [t for t, s in enumerate(slide) if s > 0.005]  # >= 5 mm a step: > 12 cm/s
    assert len(sliding) >= 5
    assert all(loud[t] > 0.01 for t in sliding)
    quiet, _ = _push_steadily(0.0, monkeypatch)
    assert max(quiet[t] for t in sliding) == 0.0  # the sound of those steps is the scraping


def test_identical_audio_for_identical_seeds_and_the_silent_twins_episodes():
    def run(env_id, seed):
        env = gym.make(env_id)
        env.action_space.seed(0)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(25):
            obs, *_ = env.step(env.action_space.sample())
            out.append(obs)
        env.close()
        return out

    a, b = run("SEMI/FetchPush-RGBDA-v0", 5), run("SEMI/FetchPush-RGBDA-v0", 5)
    assert any(_loud(o["audio"]) > 0 for o in a)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x["audio"], y["audio"])
    silent = run("SEMI/FetchPush-RGBD-v0", 5)  # the sound draws nothing from the task's generator
    for x, y in zip(a, silent, strict=True):
        np.testing.assert_array_equal(x["rgb"], y["rgb"])


def test_pickles_with_its_sound():
    env = gym.make("SEMI/FetchPush-RGBDA-v0", image_size=32)
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=3)
    b, _ = clone.reset(seed=3)
    act = np.array([0.5, -0.5, 0.0, 0.0], np.float32)
    for _ in range(10):
        a, *_ = env.step(act)
        b, *_ = clone.step(act)
        np.testing.assert_array_equal(a["audio"], b["audio"])
    env.close(), clone.close()


def test_motor_hum_grows_with_the_arms_speed():
    env = FetchRGBDEnv("push", sound=True, motor_hum=True)
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(UP)
    moving = _loud(obs["audio"])
    for _ in range(15):
        obs, *_ = env.step(np.zeros(4, np.float32))
    assert moving > 0.02 and _loud(obs["audio"]) < 0.5 * moving
    env.close()


def test_sound_options_are_checked():
    with pytest.raises(ValueError, match="needs sound=True"):
        FetchRGBDEnv("push", motor_hum=True)
    with pytest.raises(ValueError, match=r"sample_rate.*\[4000, 48000\]"):
        FetchRGBDEnv("push", sound=True, sample_rate=100)
    with pytest.raises(TypeError, match="sound must be True or False"):
        FetchRGBDEnv("push", sound="yes")
    env = FetchRGBDEnv("push", sound=True, sample_rate=8000)
    obs, _ = env.reset(seed=0)
    assert obs["audio"].shape == (320,) and env.sample_rate == 8000
    env.close()


def test_touch_steps_sounded_and_untouchable_steps_silent():
    """The contract on random and scripted episodes (30 of each): >= 95 % of the steps on which the
    fingers touch the block are sounded, >= 95 % of those on which nothing can touch (the gripper
    10 cm from the block and 6 cm above it, or above the table's block height when the block has
    fallen to the floor; the block still) are silent."""
    from semi_gym.probe import fetch_scripted_action

    env = FetchRGBDEnv("push", sound=True)
    rng = np.random.default_rng(0)
    touched, untouchable = [], []
    for ep in range(60):
        env.reset(seed=ep)
        scripted, phase = ep % 2 == 0, rng.normal(0.0, 0.02, 3)
        d = env.sim.data
        for _ in range(50):
            act = fetch_scripted_action(env, rng, phase) if scripted else rng.uniform(-1, 1, 4).astype(np.float32)
            before = d.xpos[env._object_bodies[0]].copy()
            obs, _, _, _, info = env.step(act)
            grip, obj = d.site_xpos[env._grip_site], d.xpos[env._object_bodies[0]]
            sounded = _loud(obs["audio"]) > 0
            if info["interaction"]:
                touched.append(sounded)
            if (np.linalg.norm(grip - obj) >= 0.10 and grip[2] >= max(obj[2], 0.425) + 0.06
                    and np.linalg.norm(obj - before) < 1e-3):
                untouchable.append(not sounded)
    env.close()
    assert len(touched) > 100 and len(untouchable) > 100
    assert np.mean(touched) >= 0.95 and np.mean(untouchable) >= 0.95
