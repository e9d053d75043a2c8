"""bfloat16 encoders (``autocast``): on by default only where the device computes bf16 natively,
scores within a stated tolerance of fp32 for the same model state, training in bf16, fp32 outside
the encoders; the SB3 extractor's option."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from _semi_reward_envs import GridAV

from semi_reward import make_reward
from semi_reward.devices import bf16_native
from semi_reward.nets.encoders import MultiModalEncoder

MODALITIES = {"image": "image", "audio": "audio", "state": "vector"}
SMALL = {"feature_dim": 16, "batch_size": 32, "learning_starts": 32, "train_freq": 32, "seed": 0}


def _batch(n: int = 64, seed: int = 0):
    env = GridAV()
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    rows, acts, nxt = [], [], []
    for _ in range(n):
        a = env.action_space.sample()
        o2, *_ = env.step(a)
        rows.append(obs)
        acts.append(a)
        nxt.append(o2)
        obs = o2
    stack = lambda r: {k: np.stack([x[k] for x in r]) for k in r[0]}  # noqa: E731
    return stack(rows), np.array(acts), stack(nxt)


def test_the_default_follows_native_bf16(monkeypatch):
    env = GridAV()
    r = make_reward("rnd", env.observation_space, env.action_space, modalities=MODALITIES, **SMALL)
    assert r.autocast == bf16_native(torch.device("cpu"))
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: True)
    assert bf16_native(torch.device("cpu"))
    on = make_reward("rnd", env.observation_space, env.action_space, modalities=MODALITIES, **SMALL)
    assert on.autocast and all(m.autocast for m in on.nets.modules() if isinstance(m, MultiModalEncoder))
    off = make_reward("rnd", env.observation_space, env.action_space, modalities=MODALITIES, autocast=False, **SMALL)
    assert not any(m.autocast for m in off.nets.modules() if isinstance(m, MultiModalEncoder))


@pytest.mark.parametrize("spec", ["semi-pa", "rnd", "icm", "disagreement"])
def test_bf16_scores_are_those_of_fp32_within_tolerance_and_it_trains(spec):
    env = GridAV()
    o, a, n = _batch()
    pair = [make_reward(spec, env.observation_space, env.action_space, modalities=MODALITIES, autocast=ac, **SMALL)
            for ac in (False, True)]
    for r in pair:
        r.observe(o, a, n)
        r.update(4)  # trained alike on the same minibatches; bf16 rounding makes them drift apart a little
    fp32, bf16 = (r.score(o, a, n)["total"] for r in pair)
    assert bf16.dtype == np.float32 and np.isfinite(bf16).all()
    assert not np.array_equal(bf16, fp32)  # the encoders did run in bf16
    # bf16 has 8 bits of mantissa: mean relative error within 5%, the ordering of the steps kept
    assert np.abs(bf16 - fp32).mean() <= 0.05 * np.abs(fp32).mean()
    assert np.corrcoef(bf16, fp32)[0, 1] > 0.98
    before = [p.detach().clone() for p in pair[1].nets.parameters() if p.requires_grad]
    metrics = pair[1].update(2)
    assert all(np.isfinite(v) for v in metrics.values())
    assert any(not torch.equal(b, p) for b, p in zip(before, (p for p in pair[1].nets.parameters() if p.requires_grad),
                                                        strict=True))


def test_encoder_features_come_back_in_fp32_and_the_extractor_takes_the_option():
    pytest.importorskip("stable_baselines3")
    from semi_reward.sb3 import multimodal_policy_kwargs
    from semi_reward.sb3.extractor import MultiModalExtractor

    env = GridAV()
    kw = multimodal_policy_kwargs(MODALITIES, feature_dim=16, autocast=True)["features_extractor_kwargs"]
    ext = MultiModalExtractor(env.observation_space, **kw)
    assert ext.encoder.autocast
    o, _, _ = _batch(8)
    feats = ext.modality_features({k: torch.as_tensor(v) for k, v in o.items()})
    assert feats.dtype == torch.float32 and feats.shape == (8, 3, 16)
    ext.encoder.autocast = False
    exact = ext.modality_features({k: torch.as_tensor(v) for k, v in o.items()})
    torch.testing.assert_close(feats, exact, rtol=0.05, atol=0.02)
