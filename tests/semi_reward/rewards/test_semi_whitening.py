"""SEMI on near-identical frames: the regime where contrastive encoders collapse without whitening."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces

from semi_reward import SEMI
from semi_reward.nets.running_stats import RunningWhitening


def _small_object_scenes(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """RGB-D frames that differ only in where a 4x4 object stands (like a Fetch cube)."""
    rng = np.random.default_rng(seed)
    rgb = np.full((n, 32, 32, 3), 120, np.uint8)
    depth = np.full((n, 32, 32, 1), 1.5, np.float32)
    for i, (y, x) in enumerate(rng.integers(0, 28, (n, 2))):
        rgb[i, y:y + 4, x:x + 4] = (200, 30, 30)
        depth[i, y:y + 4, x:x + 4] = 1.2
    return {"rgb": rgb, "depth": depth}


def _accuracy_after_training(whiten: bool) -> tuple[float, float]:
    space = spaces.Dict({"rgb": spaces.Box(0, 255, (32, 32, 3), np.uint8),
                         "depth": spaces.Box(0.3, 3.0, (32, 32, 1), np.float32)})
    semi = SEMI(space, spaces.Discrete(2), use_action=False, batch_size=64, learning_starts=64,
                train_freq=64, feature_dim=32, whiten_inputs=whiten, seed=0)
    obs = _small_object_scenes(512)
    semi.observe(obs, np.zeros(512, np.int64), obs)
    for _ in range(100):
        metrics = semi.update()
    return metrics["semi/alignment_accuracy"], metrics["semi/alignment_chance"]


def test_whitened_encoders_align_frames_that_differ_in_a_few_pixels():
    accuracy, chance = _accuracy_after_training(whiten=True)
    assert accuracy > 10 * chance
    # the same data and schedule without whitening stays near chance (the collapse it fixes)
    raw_accuracy, _ = _accuracy_after_training(whiten=False)
    assert accuracy > 5 * max(raw_accuracy, chance)


def test_running_whitening_matches_batch_statistics():
    w = RunningWhitening((3,)).train()
    data = torch.randn(200, 3) * torch.tensor([1.0, 5.0, 0.1]) + torch.tensor([2.0, -1.0, 0.0])
    for chunk in data.split(50):
        w(chunk)
    torch.testing.assert_close(w.mean, data.mean(0), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(w.var, data.var(0, unbiased=False), atol=1e-4, rtol=1e-4)
    before = w.mean.clone()
    w.eval()(torch.full((4, 3), 100.0))  # scoring never moves the statistics
    torch.testing.assert_close(w.mean, before)
