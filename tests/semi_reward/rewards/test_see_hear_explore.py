"""See, Hear, Explore (semi_reward.rewards.see_hear_explore): its audio features and reward by hand,
the discriminator learning which sound goes with which sight, the errors for envs without sound
or sight, and save/load."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from semi_reward import IntrinsicReward, make_reward
from semi_reward.rewards.see_hear_explore import SeeHearExplore, audio_features

SPACE = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
                     "audio": spaces.Box(-1.0, 1.0, (128,), np.float32)})
SMALL = {"feature_dim": 16, "batch_size": 32, "learning_starts": 32, "train_freq": 32, "seed": 0}


@settings(max_examples=20, deadline=None)
@given(st.integers(1, 3), st.integers(16, 200), st.integers(1, 40), st.integers(0, 2**31 - 1))
def test_audio_features_are_the_band_maxima_of_the_log_spectrum(channels, length, bins, seed):
    audio = np.random.default_rng(seed).uniform(-1, 1, (2, channels, length)).astype(np.float32)
    spectrum = np.log1p(np.abs(np.fft.rfft(audio, axis=-1))).max(axis=1)  # (2, F)
    bins_used = min(bins, spectrum.shape[-1])
    per = -(-spectrum.shape[-1] // bins_used)
    expected = np.stack([[row[i * per:(i + 1) * per].max() if i * per < len(row) else 0.0 for i in range(bins_used)]
                         for row in spectrum])
    np.testing.assert_allclose(audio_features(torch.from_numpy(audio), bins).numpy(), expected, rtol=1e-4, atol=1e-5)


def test_the_reward_is_minus_log_d_of_the_real_triple():
    she = SeeHearExplore(SPACE, spaces.Discrete(3), **SMALL)
    rng = np.random.default_rng(0)
    obs = {"image": rng.integers(0, 256, (5, 16, 16, 3), dtype=np.uint8),
           "audio": rng.uniform(-1, 1, (5, 128)).astype(np.float32)}
    actions = np.array([0, 1, 2, 1, 0])
    scores = she.score(obs, actions, obs)["surprise"]
    o = {k: torch.as_tensor(v) for k, v in obs.items()}
    with torch.no_grad():
        sight = she._sight(o)
        logits = she.nets["head"](torch.cat([sight, torch.eye(3)[actions], audio_features(o["audio"], 64)], -1))[:, 0]
    np.testing.assert_allclose(scores, -np.log(torch.sigmoid(logits).numpy()), rtol=1e-4)


def _sight_and_sound(n: int, rng: np.random.Generator, matched: bool):
    """Four colours, each with its own tone: the sound of a frame is its colour's (or another's)."""
    colour = rng.integers(0, 4, n)
    heard = colour if matched else (colour + rng.integers(1, 4, n)) % 4
    palette = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0]], np.uint8)
    image = np.broadcast_to(palette[colour][:, None, None, :], (n, 16, 16, 3)).copy()
    t = np.arange(128) / 128
    audio = (0.8 * np.sin(2 * np.pi * (4 + 12 * heard)[:, None] * t)).astype(np.float32)
    return {"image": image, "audio": audio}


def test_after_training_a_sound_that_does_not_belong_scores_higher():
    she = make_reward("she", SPACE, spaces.Discrete(2), **{**SMALL, "gradient_steps": 4, "learning_rate": 3e-3})
    rng = np.random.default_rng(0)
    for _ in range(80):
        batch = _sight_and_sound(32, rng, matched=True)
        she.observe(batch, rng.integers(0, 2, 32), batch)
    matched, mismatched = _sight_and_sound(256, rng, True), _sight_and_sound(256, rng, False)
    acts = rng.integers(0, 2, 256)
    aligned = she.score(matched, acts, matched)["surprise"]
    # the sight of O_t with the sound of O_{t+1}: keep the matched frames' images, swap in other sounds
    wrong = she.score(matched, acts, {"image": matched["image"], "audio": mismatched["audio"]})["surprise"]
    # a quarter of the shuffled negatives are matched by chance: 7/8 is the best accuracy there is
    assert wrong.mean() > 1.5 * aligned.mean()
    assert she.metrics["she/accuracy"] > 0.6


def test_an_env_without_sound_or_sight_is_a_clear_error():
    rgbd = spaces.Dict({"rgb": spaces.Box(0, 255, (16, 16, 3), np.uint8), "depth": spaces.Box(0, 10, (16, 16, 1), np.float32)})
    with pytest.raises(ValueError, match=r"needs an audio key and an image or depth key.*'depth'.*'rgb'"):
        make_reward("she", rgbd, spaces.Discrete(2), **SMALL)
    sound_only = spaces.Dict({"audio": spaces.Box(-1, 1, (128,), np.float32), "state": spaces.Box(-1, 1, (4,), np.float32)})
    with pytest.raises(ValueError, match="needs an audio key and an image or depth key"):
        make_reward("see-hear-explore", sound_only, spaces.Discrete(2), **SMALL)


@pytest.mark.parametrize("spec", ["she", "she-prediction"])
def test_save_and_load_give_the_same_scores(spec, tmp_path):
    reward = make_reward(spec, SPACE, spaces.Discrete(2), **SMALL)
    rng = np.random.default_rng(1)
    for _ in range(3):
        batch = _sight_and_sound(32, rng, matched=True)
        reward.observe(batch, rng.integers(0, 2, 32), batch)
    reward.save(tmp_path / "r.pt")
    again = IntrinsicReward.load(tmp_path / "r.pt")
    probe = _sight_and_sound(16, rng, matched=False)
    a = reward.score(probe, np.zeros(16, np.int64), probe)
    b = again.score(probe, np.zeros(16, np.int64), probe)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
