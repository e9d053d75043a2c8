"""Noisy Agents (semi_reward.rewards.noisy_agents): K-means against a brute-force check, the event
classes (silence, clusters), the clustering after exactly ``cluster_steps`` sounded steps, the
forward model learning which sound an action brings, errors, and save/load halfway through."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from semi_reward import IntrinsicReward, make_reward
from semi_reward.rewards.noisy_agents import NoisyAgents, kmeans

SPACE = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
                     "audio": spaces.Box(-1.0, 1.0, (128,), np.float32)})
SMALL = {"feature_dim": 16, "batch_size": 32, "learning_starts": 32, "train_freq": 32, "seed": 0}
TONES = (4, 20, 40)


def _tone(n: int, which: np.ndarray, loud: np.ndarray) -> np.ndarray:
    t = np.arange(128) / 128
    return (0.8 * loud[:, None] * np.sin(2 * np.pi * np.asarray(TONES)[which][:, None] * t)).astype(np.float32)


def _batch(n: int, rng: np.random.Generator, actions: np.ndarray | None = None):
    """The action decides the sound: action 0 silence, 1 the low tone, 2 the high one; the frame is noise."""
    actions = rng.integers(0, 3, n) if actions is None else actions
    image = rng.integers(0, 256, (n, 16, 16, 3), dtype=np.uint8)
    audio = _tone(n, np.where(actions == 2, 2, 0), (actions > 0).astype(float))
    obs = {"image": image, "audio": np.zeros_like(audio)}
    return obs, actions, {"image": image, "audio": audio}


def test_kmeans_finds_separated_clusters_and_beats_a_random_partition():
    gen = torch.Generator().manual_seed(0)
    centres = torch.tensor([[0.0, 0.0], [5.0, 5.0], [0.0, 9.0]])
    x = torch.cat([c + 0.1 * torch.randn(50, 2, generator=gen) for c in centres])
    found = kmeans(x, 3, torch.Generator().manual_seed(1))
    assert torch.cdist(centres, found).min(dim=1).values.max() < 0.1
    inertia = torch.cdist(x, found).min(dim=1).values.pow(2).sum()
    assert inertia < torch.cdist(x, x[torch.randperm(len(x), generator=gen)[:3]]).min(dim=1).values.pow(2).sum()


def test_classes_are_silence_then_the_nearest_cluster_after_exactly_cluster_steps_sounded_steps():
    na = NoisyAgents(SPACE, spaces.Discrete(3), clusters=2, cluster_steps=40, **SMALL)
    rng = np.random.default_rng(0)
    sounded = 0
    while not na.clustered:
        obs, act, nxt = _batch(8, rng)
        before = sounded
        sounded += int((act > 0).sum())
        na.observe(obs, act, nxt)
        assert na.clustered == (sounded >= 40), (before, sounded)
    obs, act, nxt = _batch(64, rng)
    classes = na.event_class({k: torch.as_tensor(v) for k, v in nxt.items()}).numpy()
    assert (classes[act == 0] == 0).all() and (classes[act > 0] > 0).all()
    assert len(set(classes[act == 1])) == 1 and len(set(classes[act == 2])) == 1
    assert set(classes[act == 1]) != set(classes[act == 2])


def test_the_reward_is_zero_until_clustered_and_then_the_cross_entropy():
    na = NoisyAgents(SPACE, spaces.Discrete(3), clusters=2, cluster_steps=16, **SMALL)
    rng = np.random.default_rng(1)
    obs, act, nxt = _batch(16, rng)
    assert not na.score(obs, act, nxt)["event_surprise"].any()
    na.observe(*_batch(64, rng))
    scores = na.score(obs, act, nxt)["event_surprise"]
    o = {k: torch.as_tensor(v) for k, v in obs.items()}
    with torch.no_grad():
        logits = na._logits(o, torch.as_tensor(act))
        target = na.event_class({k: torch.as_tensor(v) for k, v in nxt.items()})
    expected = -torch.log_softmax(logits, dim=1)[torch.arange(16), target]
    np.testing.assert_allclose(scores, expected.numpy(), rtol=1e-5)


def test_after_training_an_unexpected_sound_scores_higher():
    na = make_reward("noisy-agents", SPACE, spaces.Discrete(3), clusters=2, cluster_steps=64,
                     **{**SMALL, "gradient_steps": 4, "learning_rate": 3e-3})
    rng = np.random.default_rng(2)
    for _ in range(60):
        na.observe(*_batch(32, rng))
    obs, act, nxt = _batch(256, rng)
    expected = na.score(obs, act, nxt)["event_surprise"]
    other = (act + 1) % 3  # the sound another action brings
    wrong = na.score(obs, act, {"image": nxt["image"], "audio": _batch(256, rng, other)[2]["audio"]})["event_surprise"]
    assert wrong.mean() > 3 * expected.mean()


def test_bad_envs_and_options_are_clear_errors():
    rgbd = spaces.Dict({"rgb": spaces.Box(0, 255, (16, 16, 3), np.uint8), "depth": spaces.Box(0, 10, (16, 16, 1), np.float32)})
    with pytest.raises(ValueError, match="needs an audio key and an image or depth key"):
        make_reward("auditory-events", rgbd, spaces.Discrete(2), **SMALL)
    with pytest.raises(ValueError, match="cluster_steps .* must be at least clusters"):
        NoisyAgents(SPACE, spaces.Discrete(2), clusters=8, cluster_steps=4, **SMALL)
    with pytest.raises(ValueError, match="silence"):
        NoisyAgents(SPACE, spaces.Discrete(2), silence=float("nan"), **SMALL)


def test_save_and_load_halfway_through_the_clustering_continue_the_same(tmp_path):
    def fresh():
        return NoisyAgents(SPACE, spaces.Discrete(3), clusters=2, cluster_steps=48, **SMALL)

    a, rng = fresh(), np.random.default_rng(3)
    a.observe(*_batch(32, rng))  # part of the pool
    assert not a.clustered
    a.save(tmp_path / "a.pt", include_buffer=True)  # with the buffer: an exact resume
    b = IntrinsicReward.load(tmp_path / "a.pt")
    for _ in range(4):
        batch = _batch(32, rng)
        a.observe(*batch)
        b.observe(*batch)
    assert a.clustered and b.clustered
    assert torch.equal(a.nets["events"].centroids, b.nets["events"].centroids)
    probe = _batch(16, rng)
    np.testing.assert_array_equal(a.score(*probe)["total"], b.score(*probe)["total"])


def test_score_changes_marks_every_batch_until_clustered():
    na = NoisyAgents(SPACE, spaces.Discrete(3), clusters=2, cluster_steps=16, **{**SMALL, "train_freq": 64,
                                                                                    "learning_starts": 64})
    assert na.score_changes([8, 8, 8]) == [0, 1, 2]
    rng = np.random.default_rng(4)
    while not na.clustered:
        na.observe(*_batch(8, rng))
    assert na.score_changes([1, 1]) == []
