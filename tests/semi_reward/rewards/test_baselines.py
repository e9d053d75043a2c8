"""Baseline rewards (ICM, random-feature ICM, Disagreement, RND): shapes, learning signals, persistence, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from semi_reward import ICM, RND, Disagreement, IntrinsicReward
from semi_reward.feature_cache import FeatureCache
from semi_reward.nets.baseline_encoders import (
    LogMelAudioEncoder,
    NatureConvEncoder,
    build_baseline_encoder,
    mel_filterbank,
)
from semi_reward.nets.encoders import AudioEncoder, ConvEncoder
from semi_reward.nets.layers import EnsembleMLP
from semi_reward.nets.running_stats import ModalityNormalizer
from semi_reward.persistence import DamagedFileError

IMG = spaces.Box(0, 255, (16, 16, 3), np.uint8)
VEC = spaces.Box(-1.0, 1.0, (4,), np.float32)
AUD = spaces.Box(-1.0, 1.0, (256,), np.float32)
SPACE = spaces.Dict({"image": IMG, "state": VEC})
AV_SPACE = spaces.Dict({"image": IMG, "audio": AUD})
DISCRETE = spaces.Discrete(4)
BOX = spaces.Box(-1.0, 1.0, (3,), np.float32)

VARIANTS = {
    "icm": (ICM, {}),
    "icm-random": (ICM, {"random_features": True}),
    "disagreement": (Disagreement, {}),
    "rnd": (RND, {}),
}
SMALL = {"feature_dim": 16, "batch_size": 16, "learning_starts": 16, "train_freq": 16, "seed": 0}


def make(variant, space=SPACE, action_space=DISCRETE, **kw):
    cls, defaults = VARIANTS[variant]
    return cls(space, action_space, **{**SMALL, **defaults, **kw})


def obs_batch(n, rng, space=SPACE, low=0, high=256):
    out = {}
    for k, s in space.spaces.items():
        if s.dtype == np.uint8:
            out[k] = rng.integers(low, high, (n, *s.shape)).astype(np.uint8)
        else:
            out[k] = rng.uniform(-1, 1, (n, *s.shape)).astype(np.float32)
    return out


def act_batch(n, action_space):
    return np.stack([action_space.sample() for _ in range(n)])


# ------------------------------------------------------------------ shapes and interface
@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("action_space", [DISCRETE, BOX, spaces.MultiDiscrete([3, 2]), spaces.MultiBinary(3)],
                         ids=["discrete", "box", "multidiscrete", "multibinary"])
def test_score_and_observe_shapes(variant, action_space):
    action_space.seed(0)
    rng = np.random.default_rng(0)
    r = make(variant, action_space=action_space)
    o, n = obs_batch(16, rng), obs_batch(16, rng)
    a = act_batch(16, action_space)
    scores = r.score(o, a, n)
    assert set(scores) == {*r.component_names, "total"}
    for v in scores.values():
        assert v.shape == (16,) and v.dtype == np.float32 and np.isfinite(v).all()
    assert (scores["total"] >= 0).all()
    metrics = r.observe(o, a, n)  # learning_starts = train_freq = 16: trains once
    assert metrics is not None and metrics[f"{r.name}/updates"] == 1.0
    assert all(np.isfinite(v) for v in metrics.values())
    assert r.terms() == [(r.name, 1.0, r)]


def test_names_and_fields():
    assert make("icm").name == "icm" and make("icm-random").name == "icm-random"
    assert "inverse_model" in make("icm").nets and "inverse_model" not in make("icm-random").nets
    rnd = make("rnd")
    assert rnd.score_fields == ("next_obs",) and rnd.buffer_fields == ("next_obs",)
    assert make("disagreement").score_fields == ("obs", "actions")


def test_single_modality_is_enough_for_baselines():
    space = spaces.Dict({"image": IMG})
    rng = np.random.default_rng(0)
    for variant in VARIANTS:
        r = make(variant, space=space)
        o = obs_batch(4, rng, space)
        assert r.score(o, np.zeros(4, np.int64), o)["total"].shape == (4,)


@given(b=st.integers(min_value=1, max_value=40), variant=st.sampled_from(list(VARIANTS)),
       continuous=st.booleans())
def test_any_batch_size(b, variant, continuous):
    rng = np.random.default_rng(b)
    r = _cached_reward(variant, continuous)
    before = r.num_observed
    o, n = obs_batch(b, rng), obs_batch(b, rng)
    a = rng.uniform(-1, 1, (b, 3)).astype(np.float32) if continuous else rng.integers(0, 4, b)
    scores = r.score(o, a, n)
    assert all(v.shape == (b,) and np.isfinite(v).all() for v in scores.values())
    r.observe(o, a, n)
    assert r.num_observed == before + b
    assert len(r.buffer) == min(r.num_observed, r.buffer_size)


_REWARDS: dict = {}


def _cached_reward(variant, continuous):
    key = (variant, continuous)
    if key not in _REWARDS:
        _REWARDS[key] = make(variant, action_space=BOX if continuous else DISCRETE, buffer_size=64)
    return _REWARDS[key]


def test_nature_encoder_for_large_images_and_semi_option():
    space = spaces.Dict({"image": spaces.Box(0, 255, (48, 48, 3), np.uint8), "state": VEC})
    r = make("rnd", space=space)
    assert isinstance(r.nets["target"].encoders["image"], NatureConvEncoder)
    assert type(make("rnd", space=space, image_encoder="semi").nets["target"].encoders["image"]) is ConvEncoder
    # small images fall back to the 5-layer ConvNet, which handles any size
    assert type(make("icm").nets["encoder"].encoders["image"]) is ConvEncoder
    o = obs_batch(3, np.random.default_rng(0), space)
    assert np.isfinite(r.score(o, np.zeros(3, np.int64), o)["total"]).all()
    chw = spaces.Dict({"pixels": spaces.Box(0, 255, (3, 64, 64), np.uint8)})
    enc = build_baseline_encoder(chw, {"pixels": "image"}, 8)
    assert isinstance(enc.encoders["pixels"], NatureConvEncoder)
    assert tuple(enc({"pixels": torch.zeros(2, 3, 64, 64, dtype=torch.uint8)})["pixels"].shape) == (2, 8)


# ------------------------------------------------------------------ learning signals
SPACE8 = spaces.Dict({"image": spaces.Box(0, 255, (8, 8, 3), np.uint8), "state": VEC})
LEARN = {"space": SPACE8, "learning_starts": 10**9, "batch_size": 32, "learning_rate": 3e-3}


def _fixed_transitions(rng, n=32, space=SPACE8, novel=False):
    """Familiar transitions: dark images, states in [-1, -0.2]; novel ones: bright, states in [0.2, 1]."""
    def obs():
        img = rng.integers(156, 256) if novel else rng.integers(0, 100)
        out = {"image": np.clip(img + rng.integers(-20, 20, (n, *space["image"].shape)), 0, 255).astype(np.uint8)}
        lo, hi = (0.2, 1.0) if novel else (-1.0, -0.2)
        out.update({k: rng.uniform(lo, hi, (n, *s.shape)).astype(np.float32)
                    for k, s in space.spaces.items() if k != "image"})
        return out
    return obs(), rng.integers(0, 4, n), obs()


def _train_on(r, o, a, n, steps):
    r.observe(o, a, n)
    for _ in range(steps // 50):
        r.update(50)


def test_rnd_error_falls_on_seen_and_stays_high_on_novel():
    rng = np.random.default_rng(1)
    r = make("rnd", **LEARN, update_proportion=1.0)
    _, _, seen = _fixed_transitions(rng)
    before = r.score(None, None, seen)["total"].mean()
    _train_on(r, None, None, seen, 100)
    after = r.score(None, None, seen)["total"].mean()
    _, _, novel = _fixed_transitions(rng, novel=True)
    assert after < 0.3 * before
    assert r.score(None, None, novel)["total"].mean() > 2 * after


def test_icm_forward_error_falls_on_repeated_transitions():
    rng = np.random.default_rng(2)
    r = make("icm", **LEARN)
    o, a, n = _fixed_transitions(rng)
    before = r.score(o, a, n)["total"].mean()
    r.observe(o, a, n)
    first = r.update(1)
    for _ in range(2):
        last = r.update(50)
    assert r.score(o, a, n)["total"].mean() < 0.3 * before
    assert last["icm/inverse_loss"] < first["icm/inverse_loss"]  # the features learn the action
    o2, a2, n2 = _fixed_transitions(rng, novel=True)
    assert r.score(o2, a2, n2)["total"].mean() > 2 * r.score(o, a, n)["total"].mean()


def test_icm_random_features_stay_fixed_and_novel_transitions_score_higher():
    rng = np.random.default_rng(3)
    r = make("icm-random", **LEARN)
    enc_before = {k: v.clone() for k, v in r.nets["encoder"].state_dict().items()}
    o, a, n = _fixed_transitions(rng)
    before = r.score(o, a, n)["total"].mean()
    _train_on(r, o, a, n, 100)
    after = r.score(o, a, n)["total"].mean()
    assert after < 0.3 * before
    for k, v in r.nets["encoder"].state_dict().items():
        assert torch.equal(v, enc_before[k])
    o2, a2, n2 = _fixed_transitions(rng, novel=True)
    assert r.score(o2, a2, n2)["total"].mean() > 2 * after


def test_disagreement_shrinks_on_trained_data_only():
    rng = np.random.default_rng(4)
    r = make("disagreement", **LEARN)
    o, a, n = _fixed_transitions(rng)
    before = r.score(o, a, n)["total"].mean()
    _train_on(r, o, a, n, 100)
    after = r.score(o, a, n)["total"].mean()
    assert after < 0.3 * before
    o2, a2, _ = _fixed_transitions(rng, novel=True)
    assert r.score(o2, a2, None)["total"].mean() > 2 * after


def test_online_schedule_trains_as_transitions_arrive():
    rng = np.random.default_rng(5)
    r = make("rnd", learning_starts=32, train_freq=16)
    results = [r.observe(None, None, obs_batch(8, rng)) for _ in range(8)]
    trained = [m is not None for m in results]
    assert trained == [False, False, False, True, False, True, False, True]
    assert r.num_updates == 4  # the first round catches up on the 32 transitions stored: 2 steps


# ------------------------------------------------------------------ caching is exact
def test_icm_feature_cache_is_exact_and_cleared_on_update():
    rng = np.random.default_rng(6)
    r = make("icm", learning_starts=10**9)
    o, a, n = _fixed_transitions(rng, n=8, space=SPACE)
    cached_twice = [r.score(o, a, n)["total"] for _ in range(2)]
    assert r.cache.hits > 0
    r.cache.clear()
    fresh = r.score(o, a, n)["total"]
    np.testing.assert_allclose(cached_twice[1], fresh, rtol=1e-5)
    r.observe(o, a, n)
    r.update(3)
    assert len(r.cache) == 0  # weights changed: nothing stale is served
    after = r.score(o, a, n)["total"]
    r.cache.clear()
    np.testing.assert_allclose(after, r.score(o, a, n)["total"], rtol=1e-5)


def test_icm_trains_on_segments_and_encodes_each_frame_once():
    rng = np.random.default_rng(11)
    r = make("icm", learning_starts=10**9, batch_size=32, segment_length=8)
    frames = [obs_batch(2, rng) for _ in range(41)]  # 2 envs x 40 steps: next_obs[t] is obs[t+1]
    for t in range(40):
        r.observe(frames[t], rng.integers(0, 4, 2), frames[t + 1])
    idx = r.buffer.sample_indices(32)
    assert len(set(idx.tolist())) == 32 and (np.diff(idx.reshape(4, 8), axis=1) == 1).all()
    batch = {f: ({k: torch.as_tensor(v) for k, v in b.items()} if isinstance(b, dict) else torch.as_tensor(b))
             for f, b in r.buffer.get(idx).items()}
    both = {k: torch.cat([batch["obs"][k], batch["next_obs"][k]]) for k in r.modality_keys}
    calls = []
    encode = r._encode
    r._encode = lambda o: (calls.append(len(o["image"])), encode(o))[1]
    torch.testing.assert_close(r._encode_distinct(both), encode(both))  # exact, with fewer frames
    assert calls[0] < 48  # 4 segments of 8 transitions of 2 envs: at most 4 * (8 + 2) = 40 frames
    with pytest.raises(ValueError, match="segment_length"):
        make("icm", segment_length=0)


def test_feature_cache_dedupes_and_evicts():
    calls = []

    def encode(o):
        calls.append(o["x"].shape[0])
        return o["x"].float().sum(1, keepdim=True)

    cache = FeatureCache(["x"], capacity=3)
    x = torch.tensor([[1, 2], [1, 2], [3, 4]], dtype=torch.uint8)
    assert cache.features({"x": x}, encode).squeeze(1).tolist() == [3.0, 3.0, 7.0]
    assert calls == [2] and len(cache) == 2
    y = torch.tensor([[5, 5], [6, 6], [3, 4]], dtype=torch.uint8)
    assert cache.features({"x": y}, encode).squeeze(1).tolist() == [10.0, 12.0, 7.0]
    assert calls == [2, 2] and len(cache) == 3  # oldest ([1, 2]) evicted
    cache.features({"x": x[:1]}, encode)
    assert calls == [2, 2, 1]


# ------------------------------------------------------------------ building blocks
def test_modality_normalizer_matches_numpy_over_batches():
    space = spaces.Dict({"image": IMG, "state": spaces.Box(-np.inf, np.inf, (3,), np.float32)})
    norm = ModalityNormalizer(space, ["image", "state"])
    assert torch.allclose(norm.mean_image.float(), torch.full((16, 16, 3), 127.5))
    rng = np.random.default_rng(7)
    batches = [{"image": rng.integers(0, 256, (n, 16, 16, 3)).astype(np.uint8),
                "state": (rng.standard_normal((n, 3)) * 3 + 1).astype(np.float32)} for n in (5, 1, 17)]
    for b in batches:
        norm.update({k: torch.as_tensor(v) for k, v in b.items()})
    for k in ("image", "state"):
        allx = np.concatenate([b[k] for b in batches]).astype(np.float64)
        np.testing.assert_allclose(getattr(norm, f"mean_{k}").numpy(), allx.mean(0), rtol=1e-5)  # float32 batch moments
        np.testing.assert_allclose(getattr(norm, f"var_{k}").numpy(), allx.var(0), rtol=1e-4)
    out = norm.normalize({k: torch.as_tensor(v) for k, v in batches[0].items()})
    assert out["state"].dtype == torch.float32 and out["image"].abs().max() <= 5.0


def test_ensemble_members_are_independent():
    ens = EnsembleMLP(3, [4, 8, 2])
    x = torch.randn(5, 4)
    out = ens(x)
    assert not torch.allclose(out[0], out[1])
    out[0].sum().backward()
    for w in ens.weights:
        assert w.grad[0].abs().sum() > 0 and w.grad[1:].abs().sum() == 0


# ------------------------------------------------------------------ persistence
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_save_load_round_trip(variant, tmp_path):
    rng = np.random.default_rng(8)
    r = make(variant, action_space=BOX)
    for _ in range(3):
        o, n = obs_batch(16, rng), obs_batch(16, rng)
        r.observe(o, rng.uniform(-1, 1, (16, 3)).astype(np.float32), n)
    path = tmp_path / f"{variant}.pt"
    r.save(path, include_buffer=True)
    loaded = IntrinsicReward.load(path)
    assert type(loaded) is type(r) and loaded.name == r.name
    assert (loaded.num_observed, loaded.num_updates) == (r.num_observed, r.num_updates)
    o, n = obs_batch(8, rng), obs_batch(8, rng)
    a = rng.uniform(-1, 1, (8, 3)).astype(np.float32)
    np.testing.assert_allclose(loaded.score(o, a, n)["total"], r.score(o, a, n)["total"], rtol=1e-6)
    # the same RNG states and stored rows: further training stays identical
    m1, m2 = r.update(2), loaded.update(2)
    assert m1 == pytest.approx(m2)
    np.testing.assert_allclose(loaded.score(o, a, n)["total"], r.score(o, a, n)["total"], rtol=1e-5)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_load_state_dict_into_a_used_reward_serves_no_stale_features(variant):
    # the target has scored (and so cached features of) the very frames scored after the load
    rng = np.random.default_rng(13)
    source, target = make(variant, seed=0), make(variant, seed=1)
    o, n = obs_batch(8, rng), obs_batch(8, rng)
    a = act_batch(8, DISCRETE)
    before = target.score(o, a, n)["total"]
    target.load_state_dict(source.state_dict())
    after = target.score(o, a, n)["total"]
    np.testing.assert_allclose(after, source.score(o, a, n)["total"], rtol=1e-6)
    assert not np.allclose(after, before)


def test_rnd_normalizer_takes_in_rows_before_each_training_round():
    rng = np.random.default_rng(12)
    r = make("rnd", learning_starts=16, train_freq=16)
    seen = [obs_batch(4, rng) for _ in range(9)]
    counts = []
    for b in seen:
        r.observe(None, None, b)
        counts.append(float(r.normalizer.count))
    assert counts == [4, 4, 4, 16, 16, 16, 16, 32, 32]  # the first batch, then with each round
    allx = np.concatenate([b["image"] for b in seen[:8]]).astype(np.float64)
    np.testing.assert_allclose(r.normalizer.mean_image.numpy(), allx.mean(0), rtol=1e-5)


def test_rnd_normalizer_is_saved(tmp_path):
    rng = np.random.default_rng(9)
    r = make("rnd")
    r.observe(None, None, obs_batch(8, rng, low=0, high=50))
    r.save(tmp_path / "rnd.pt")
    loaded = RND.load(tmp_path / "rnd.pt")
    assert float(loaded.normalizer.count) == 8.0
    assert torch.equal(loaded.normalizer.mean_image, r.normalizer.mean_image)


# ------------------------------------------------------------------ bad input
def test_bad_arguments_name_the_problem():
    with pytest.raises(ValueError, match="beta"):
        make("icm", beta=1.5)
    with pytest.raises(ValueError, match="ensemble_size"):
        make("disagreement", ensemble_size=1)
    with pytest.raises(ValueError, match="keep_prob"):
        make("disagreement", keep_prob=0.0)
    with pytest.raises(ValueError, match="update_proportion"):
        make("rnd", update_proportion=0.0)
    with pytest.raises(ValueError, match="image_encoder"):
        make("icm", image_encoder="resnet")
    with pytest.raises(ValueError, match="image_encoder='semi'"):
        NatureConvEncoder(IMG, 8)
    with pytest.raises(TypeError, match="Dict"):
        ICM(IMG, DISCRETE)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_bad_batches_raise_and_change_nothing(variant):
    rng = np.random.default_rng(10)
    r = make(variant)
    o, a, n = _fixed_transitions(rng, n=4, space=SPACE)
    r.observe(o, a, n)
    bad = {k: v.copy() for k, v in n.items()}
    bad["state"][0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        r.observe(o, a, bad)
    with pytest.raises(ValueError, match="lacks"):
        if "next_obs" in r.score_fields:
            r.score(o, a, {"image": n["image"]})
        else:
            r.score({"image": o["image"]}, a, n)
    assert r.num_observed == 4 and len(r.buffer) == 4
    if "actions" in r.score_fields:
        with pytest.raises(ValueError, match="Discrete actions"):
            r.score(o, np.full(4, 9), n)


# ------------------------------------------------------------------ speed paths (exactness)
def test_nature_encoder_folded_scaling_matches_the_plain_path():
    enc = NatureConvEncoder(spaces.Box(0, 255, (64, 64, 3), np.uint8), 16)
    x = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (5, 64, 64, 3)).astype(np.uint8))
    plain = enc.head(enc.convs(enc.preprocess(x)).flatten(1))
    torch.testing.assert_close(enc(x), plain, rtol=1e-5, atol=1e-6)


def test_logmel_audio_encoder_shapes_frequency_and_option():
    for shape, dtype in (((1024,), np.float32), ((4, 512), np.uint8), ((200,), np.int16)):
        space = spaces.Box(-1, 1, shape, np.float32) if dtype == np.float32 else spaces.Box(0, 100, shape, dtype)
        enc = LogMelAudioEncoder(space, 12)
        x = torch.zeros((3, *shape), dtype=torch.from_numpy(np.zeros(1, dtype)).dtype)
        assert enc.spectrogram(x).shape[:2] == (3, (shape[0] if len(shape) == 2 else 1) * enc.n_mels)
        assert enc(x).shape == (3, 12)
    enc = LogMelAudioEncoder(spaces.Box(-1, 1, (1024,), np.float32), 8)
    t = torch.arange(1024) / 16000.0
    s = enc.spectrogram(torch.stack([torch.sin(2 * np.pi * 300 * t), torch.sin(2 * np.pi * 3000 * t)]))
    assert s[0].mean(-1).argmax() < s[1].mean(-1).argmax()
    # the mel power equals |STFT|^2 pooled by the filterbank (torch.stft, center=True framing)
    x = torch.randn(2, 1024)
    spec = torch.stft(x, enc.n_fft, enc.hop, window=torch.hann_window(enc.n_fft), center=True, return_complex=True)
    ref = torch.log1p(enc.filters[::2].t() @ spec.abs().square())
    torch.testing.assert_close(enc.spectrogram(x), ref, rtol=1e-4, atol=1e-4)
    assert bool((mel_filterbank(9, 40).sum(0) > 0).all())  # few bins: no band left empty
    stft = make("icm", space=AV_SPACE, audio_encoder="stft").nets["encoder"].encoders["audio"]
    assert type(stft) is AudioEncoder
    assert type(make("rnd", space=AV_SPACE).nets["target"].encoders["audio"]) is LogMelAudioEncoder
    with pytest.raises(ValueError, match="audio_encoder"):
        make("disagreement", space=AV_SPACE, audio_encoder="mfcc")


def test_epoch_indices_cover_every_row_once_per_epoch():
    from semi_reward.buffer import ReplayBuffer
    from semi_reward.rewards.icm import SegmentReplayBuffer

    rows = (np.arange(40) + 90) % 100  # a ring wrap-around
    for buf in (ReplayBuffer(SPACE, ["state"], DISCRETE, 100, seed=0),
                SegmentReplayBuffer(SPACE, ["state"], DISCRETE, 100, segment_length=4, seed=0)):
        batches = buf.epoch_indices(rows, 5, 8)
        assert [len(b) for b in batches] == [8] * 5
        assert sorted(np.concatenate(batches).tolist()) == sorted(rows.tolist())
        more = buf.epoch_indices(rows, 7, 8)  # past one epoch: a second shuffle
        assert sorted(np.concatenate(more[:5]).tolist()) == sorted(rows.tolist())
    seg = SegmentReplayBuffer(SPACE, ["state"], DISCRETE, 100, segment_length=4, seed=1)
    for b in seg.epoch_indices(np.arange(32), 4, 8):  # whole segments of consecutive rows
        assert [int(d) for d in np.diff(b[:4])] == [1, 1, 1] and [int(d) for d in np.diff(b[4:])] == [1, 1, 1]


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_train_on_new_trains_on_exactly_the_new_rows(variant):
    rng = np.random.default_rng(21)
    r = make(variant, train_on="new")
    got = []
    original = r.buffer.epoch_indices
    r.buffer.epoch_indices = lambda *args: got.extend(original(*args)) or got[-len(got):]
    r.buffer.sample_indices = None  # a replay draw would fail
    o, n = obs_batch(40, rng), obs_batch(40, rng)
    r.observe(o, act_batch(40, DISCRETE), n)  # 40 rows, train_freq 16: one round of 2 steps on all 40
    trained = np.concatenate(got)
    assert len(trained) == 32 and set(trained.tolist()) <= set(range(40)) and len(set(trained.tolist())) == 32
    got.clear()
    r.observe(obs_batch(16, rng), act_batch(16, DISCRETE), obs_batch(16, rng))
    assert sorted(np.concatenate(got).tolist()) == list(range(40, 56))
    with pytest.raises(ValueError, match="train_on"):
        make(variant, train_on="fresh")


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_score_and_observe_fused_equals_score_then_observe_on_one_minibatch(variant):
    # one minibatch (16 rows, batch_size 16): its training forward pass precedes every gradient
    # step, so the fused rewards equal score()'s, and the training is the same
    rng = np.random.default_rng(22)
    fused, plain = make(variant, train_on="new"), make(variant, train_on="new")
    for _ in range(2):
        o, n = obs_batch(16, rng), obs_batch(16, rng)
        a = act_batch(16, DISCRETE)
        before = make(variant, train_on="new")
        before.load_state_dict(fused.state_dict(include_buffer=True))
        if variant == "rnd":  # fused RND scores with the statistics that took in the batch (as rllte)
            before.normalizer.update({k: torch.as_tensor(v) for k, v in n.items()})
        ref = before.score(o, a, n)
        m_plain = plain.observe(o, a, n)
        scores, m_fused = fused.score_and_observe(o, a, n)
        assert set(scores) == set(ref)
        for k in ref:
            np.testing.assert_allclose(scores[k], ref[k], rtol=1e-4, atol=1e-6)
        assert m_fused == pytest.approx(m_plain, rel=1e-5)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_score_and_observe_on_a_rollout_scores_every_row_before_training_on_it(variant):
    rng = np.random.default_rng(23)
    r = make(variant, train_on="new")
    o, n = obs_batch(64, rng), obs_batch(64, rng)
    a = act_batch(64, DISCRETE)
    before = {k: v.detach().clone() for k, v in r.nets.state_dict().items()}
    scores, metrics = r.score_and_observe(o, a, n)  # 4 minibatches, one epoch
    assert metrics is not None and metrics[f"{r.name}/updates"] == 4.0
    assert all(np.isfinite(v).all() and v.shape == (64,) for v in scores.values())
    # rows of the first minibatch were scored by the untrained model: score() of a copy agrees on them
    fresh = make(variant, train_on="new")
    fresh.nets.load_state_dict(before)
    if variant == "rnd":
        fresh.normalizer.load_state_dict(r.normalizer.state_dict())  # the statistics fused RND scored with
    ref = fresh.score(o, a, n)["total"]
    assert np.isclose(scores["total"], ref, rtol=1e-4, atol=1e-6).sum() >= 16
    # replay schedule, or a batch that does not match a round: exactly score() then observe()
    for kw, rows in (({"train_on": "replay"}, 16), ({"train_on": "new"}, 24)):
        x, y = make(variant, **kw), make(variant, **kw)
        o, n, a = obs_batch(rows, rng), obs_batch(rows, rng), act_batch(rows, DISCRETE)
        s, m = x.score_and_observe(o, a, n)
        np.testing.assert_allclose(s["total"], y.score(o, a, n)["total"], rtol=1e-6)
        assert m == pytest.approx(y.observe(o, a, n))


def test_train_on_new_is_saved(tmp_path):
    rng = np.random.default_rng(24)
    r = make("icm", train_on="new")
    r.observe(obs_batch(8, rng), act_batch(8, DISCRETE), obs_batch(8, rng))  # 8 untrained rows
    r.save(tmp_path / "r.pt", include_buffer=True)
    loaded = IntrinsicReward.load(tmp_path / "r.pt")
    assert loaded.train_on == "new" and loaded._untrained == 8
    o, n, a = obs_batch(8, rng), obs_batch(8, rng), act_batch(8, DISCRETE)
    assert r.observe(o, a, n) == pytest.approx(loaded.observe(o, a, n))


def test_logmel_small_batches_match_the_conv1d_path():
    enc = LogMelAudioEncoder(spaces.Box(-1, 1, (2, 512), np.float32), 8)
    x = torch.randn(5, 2, 512)
    fast = enc(x)
    enc.small_batch = 0  # force F.conv1d
    torch.testing.assert_close(fast, enc(x), rtol=1e-5, atol=1e-6)


def _interleaved_rollout(rng, steps, envs, space=SPACE):
    frames = obs_batch((steps + 1) * envs, rng, space)
    o = {k: v[:-envs] for k, v in frames.items()}
    n = {k: v[envs:] for k, v in frames.items()}
    return o, act_batch(steps * envs, DISCRETE), n


def test_icm_fused_epoch_follows_each_envs_trajectory():
    # 4 envs interleaved step by step: O_t of row j is O_{t+1} of row j - 4. The fused epoch
    # chains them into segments of one env's consecutive transitions: L + 1 frames per segment.
    rng = np.random.default_rng(25)
    r = make("icm", train_on="new", batch_size=16, train_freq=64, learning_starts=64, gradient_steps=4,
             segment_length=8)
    sizes, encode = [], r._encode
    r._encode = lambda o: (sizes.append(len(next(iter(o.values())))), encode(o))[1]
    got, train = [], r._train
    r._train = lambda steps, rows, **kw: (got.append(r._epoch_batches(rows, steps, kw["context"])), train(steps, rows, **kw))[1]
    o, a, n = _interleaved_rollout(rng, 16, 4)
    scores, metrics = r.score_and_observe(o, a, n)
    assert metrics["icm/updates"] == 4.0 and np.isfinite(scores["total"]).all()
    assert len(sizes) == 4 and all(17 <= s <= 18 for s in sizes)  # 2 segments of 8: 9 frames each
    batches = got[0]
    assert sorted(np.concatenate(batches).tolist()) == list(range(64))
    for b in batches:  # within a segment, rows step by 4 (the same env)
        assert [int(d) for d in np.diff(b[:8])] == [4] * 7 and [int(d) for d in np.diff(b[8:])] == [4] * 7


def test_icm_fused_epoch_with_repeated_frames_still_covers_every_row():
    rng = np.random.default_rng(26)
    r = make("icm", train_on="new", train_freq=32, learning_starts=32, gradient_steps=2)
    still = obs_batch(1, rng)
    o = {k: np.repeat(v, 32, axis=0) for k, v in still.items()}  # one frame everywhere: cycles
    d = r.cache.digests({k: torch.as_tensor(v) for k, v in o.items()})
    batches = r._epoch_batches(np.arange(32), 2, (d, d))
    assert sorted(np.concatenate(batches).tolist()) == list(range(32))
    scores, metrics = r.score_and_observe(o, act_batch(32, DISCRETE), o)
    assert metrics["icm/updates"] == 2.0 and np.isfinite(scores["total"]).all()


def test_a_bare_state_dict_file_is_refused_with_the_fix(tmp_path):
    torch.save(make("rnd", space=AV_SPACE).state_dict(), tmp_path / "bare.pt")
    with pytest.raises(DamagedFileError, match="without the semi_reward file tag"):
        IntrinsicReward.load(tmp_path / "bare.pt")
