"""Core machinery of semi_reward: modalities, encoders, fusion, buffer, IntrinsicReward base."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from semi_reward.action_codec import ActionCodec
from semi_reward.base import IntrinsicReward
from semi_reward.buffer import ReplayBuffer
from semi_reward.modalities import guess_kind, resolve_modalities
from semi_reward.nets.encoders import AudioEncoder, ConvEncoder, MultiModalEncoder, VectorEncoder
from semi_reward.nets.fusion import fuse, random_masks, subset_masks
from semi_reward.validation import validate_actions, validate_observations

IMG = spaces.Box(0, 255, (16, 16, 3), np.uint8)
AUD = spaces.Box(-1.0, 1.0, (256,), np.float32)
VEC = spaces.Box(-np.inf, np.inf, (5,), np.float32)
SPACE = spaces.Dict({"image": IMG, "audio": AUD, "state": VEC})


def batch(n, rng=None, space=SPACE):
    rng = np.random.default_rng(0) if rng is None else rng
    return {k: (rng.integers(0, 256, (n, *s.shape)).astype(np.uint8) if s.dtype == np.uint8
                else rng.standard_normal((n, *s.shape)).astype(np.float32).clip(-1, 1))
            for k, s in space.spaces.items()}


# ------------------------------------------------------------------ modalities
def test_resolve_priority_and_order():
    assert resolve_modalities(SPACE) == {"image": "image", "audio": "audio", "state": "vector"}
    assert list(resolve_modalities(SPACE)) == list(SPACE.spaces)
    meta = {"modalities": {"state": "vector", "image": "image", "gone": "audio"}}
    assert resolve_modalities(SPACE, metadata=meta) == {"image": "image", "state": "vector"}
    explicit = resolve_modalities(SPACE, modalities={"state": "vector", "audio": "vector"}, metadata=meta)
    assert list(explicit) == ["audio", "state"] and explicit["audio"] == "vector"


def test_resolve_errors_name_the_fix():
    with pytest.raises(TypeError, match="AddRenderObservation"):
        resolve_modalities(IMG)
    with pytest.raises(ValueError, match="at least 2 modalities"):
        resolve_modalities(spaces.Dict({"image": IMG}))
    with pytest.raises(ValueError, match="does not have"):
        resolve_modalities(SPACE, modalities={"image": "image", "sonar": "audio"})
    with pytest.raises(ValueError, match="kinds are"):
        resolve_modalities(SPACE, modalities={"image": "image", "audio": "smell"})
    weird = spaces.Dict({"image": IMG, "grid": spaces.Box(0, 1, (32, 32), np.float32)})
    with pytest.raises(ValueError, match="'grid'.*modalities="):
        resolve_modalities(weird)
    with pytest.raises(ValueError, match="Box"):
        resolve_modalities(spaces.Dict({"image": IMG, "d": spaces.Discrete(3)}),
                           modalities={"image": "image", "d": "vector"})


def test_guess_kind_heuristics():
    assert guess_kind("x", spaces.Box(0, 255, (3, 84, 84), np.uint8)) == "image"
    assert guess_kind("x", spaces.Box(0, 10, (48, 48, 1), np.float32)) == "depth"
    assert guess_kind("sound", spaces.Box(0, 255, (512,), np.uint8)) == "audio"
    assert guess_kind("mic", spaces.Box(-1, 1, (5, 128), np.float32)) == "audio"
    assert guess_kind("pos", spaces.Box(-1, 1, (3,), np.float32)) == "vector"
    assert guess_kind("t", spaces.Text(5)) is None


def test_add_render_observation_cartpole():
    env = gym.wrappers.AddRenderObservation(gym.make("CartPole-v1", render_mode="rgb_array"), render_only=False)
    mods = resolve_modalities(env.observation_space)
    assert mods == {"pixels": "image", "state": "vector"}
    env.close()


# ------------------------------------------------------------------ encoders
@given(b=st.integers(1, 5), h=st.integers(8, 40), w=st.integers(8, 40), c=st.sampled_from([1, 3, 4]),
       chw=st.booleans(), f=st.sampled_from([4, 16]))
def test_conv_encoder_shapes(b, h, w, c, chw, f):
    shape = (c, h, w) if chw else (h, w, c)
    enc = ConvEncoder(spaces.Box(0, 255, shape, np.uint8), f)
    out = enc(torch.randint(0, 256, (b, *shape), dtype=torch.uint8))
    assert out.shape == (b, f) and torch.isfinite(out).all()


def test_conv_encoder_downsamples_big_renders_and_scales_depth():
    enc = ConvEncoder(spaces.Box(0, 255, (400, 600, 3), np.uint8), 8)
    assert enc.preprocess(torch.zeros(1, 400, 600, 3, dtype=torch.uint8)).shape == (1, 3, 64, 96)
    depth = ConvEncoder(spaces.Box(0.0, 4.0, (16, 16, 1), np.float32), 8, kind="depth")
    x = depth.preprocess(torch.full((1, 16, 16, 1), 2.0))
    assert torch.allclose(x, torch.full_like(x, 0.5))
    unb = ConvEncoder(spaces.Box(0.0, np.inf, (16, 16, 1), np.float32), 8, kind="depth")
    assert torch.allclose(unb.preprocess(torch.full((1, 16, 16, 1), np.e - 1)), torch.ones(1, 1, 16, 16))


@given(b=st.integers(1, 4), frames=st.integers(0, 4), length=st.sampled_from([64, 200, 512, 1024]),
       dtype=st.sampled_from([np.uint8, np.int16, np.float32]))
def test_audio_encoder_shapes(b, frames, length, dtype):
    shape = (length,) if frames == 0 else (frames, length)
    enc = AudioEncoder(spaces.Box(-1, 1, shape, dtype) if dtype == np.float32 else spaces.Box(0, 100, shape, dtype), 12)
    x = torch.zeros((b, *shape), dtype=torch.float32 if dtype == np.float32 else torch.from_numpy(np.zeros(1, dtype)).dtype)
    spec = enc.spectrogram(x)
    assert spec.shape[0] == b and spec.shape[1] == max(frames, 1) * (enc.n_fft // 2 + 1)
    assert enc(x).shape == (b, 12)


def test_audio_encoder_sees_frequency():
    enc = AudioEncoder(spaces.Box(-1, 1, (512,), np.float32), 8)
    t = torch.arange(512) / 512.0
    low, high = torch.sin(2 * np.pi * 8 * t), torch.sin(2 * np.pi * 100 * t)
    s = enc.spectrogram(torch.stack([low, high]))
    assert s[0].mean(-1).argmax() < s[1].mean(-1).argmax()
    with pytest.raises(ValueError, match="vector"):
        AudioEncoder(spaces.Box(-1, 1, (8,), np.float32))


def test_vector_encoder_scales_finite_dims_only():
    enc = VectorEncoder(spaces.Box(np.array([0.0, -np.inf], np.float32), np.array([10.0, np.inf], np.float32)), 4)
    assert torch.allclose(enc.center, torch.tensor([5.0, 0.0])) and torch.allclose(enc.halfspan, torch.tensor([5.0, 1.0]))


def test_multimodal_encoder_order():
    enc = MultiModalEncoder(SPACE, resolve_modalities(SPACE), feature_dim=6)
    x = {k: torch.as_tensor(v) for k, v in batch(3).items()}
    assert enc.stacked(x).shape == (3, 3, 6)
    assert list(enc(x)) == list(SPACE.spaces)  # observation-space order


# ------------------------------------------------------------------ fusion
@given(m=st.integers(1, 5))
def test_subset_masks_all_nonempty_unique(m):
    masks = subset_masks(m)
    assert masks.shape == (2**m - 1, m) and masks.any(1).all()
    assert len({tuple(r) for r in masks.tolist()}) == 2**m - 1 and masks[-1].all()


@given(b=st.integers(1, 6), m=st.integers(1, 4), f=st.integers(1, 5), seed=st.integers(0, 100))
def test_fuse_is_mean_of_present(b, m, f, seed):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(b, m, f, generator=g)
    masks = random_masks(b, m, g)
    z = fuse(x, masks)
    for i in range(b):
        assert torch.allclose(z[i], x[i][masks[i]].mean(0), atol=1e-6)
    with pytest.raises(ValueError):
        fuse(x, torch.zeros(m, dtype=torch.bool))


# ------------------------------------------------------------------ buffer
@given(cap=st.integers(1, 10), sizes=st.lists(st.integers(0, 12), min_size=1, max_size=6))
def test_buffer_ring_keeps_newest(cap, sizes):
    space = spaces.Dict({"a": spaces.Box(-1e9, 1e9, (1,)), "b": spaces.Box(-1e9, 1e9, (2,))})
    buf = ReplayBuffer(space, ["a", "b"], spaces.Discrete(1000), cap, seed=0)
    stream = []
    for n in sizes:
        ids = np.arange(len(stream), len(stream) + n)
        stream += list(ids)
        o = {"a": ids[:, None].astype(np.float32), "b": np.zeros((n, 2), np.float32)}
        buf.add(o, ids, o)
    assert len(buf) == min(cap, len(stream))
    if len(buf):
        got = sorted(buf.get(np.arange(len(buf)))["actions"].tolist())
        assert got == stream[-len(buf):]
        s = buf.sample(3)
        assert len(set(s["actions"].tolist())) == len(s["actions"]) == min(3, len(buf))
        assert np.all(s["obs"]["a"][:, 0] == s["actions"])


def test_buffer_only_requested_fields_and_state():
    space = spaces.Dict({"a": spaces.Box(0, 1, (4,)), "b": spaces.Box(0, 1, (4,))})
    buf = ReplayBuffer(space, ["a", "b"], spaces.Box(-1, 1, (2,)), 5, fields=("next_obs",), seed=1)
    o = {"a": np.ones((2, 4), np.float32), "b": np.ones((2, 4), np.float32)}
    buf.add(None, None, o)
    assert set(buf.sample(2)) == {"next_obs"} and buf.nbytes == 2 * 5 * 4 * 4
    other = ReplayBuffer(space, ["a", "b"], spaces.Box(-1, 1, (2,)), 5, fields=("next_obs",), seed=9)
    other.load_state_dict(buf.state_dict(include_data=True))
    assert len(other) == 2 and np.array_equal(other.sample_indices(2), buf.sample_indices(2))


# ------------------------------------------------------------------ validation
def test_validate_observations_errors():
    keys = list(SPACE.spaces)
    good = batch(2)
    out = validate_observations(good, SPACE, keys)
    assert out["image"].dtype == np.uint8
    cases = [
        ({**good, "image": good["image"].astype(np.float32) / 255}, "dtype float32.*uint8"),
        ({**good, "state": good["state"][0]}, "add a batch axis"),
        ({**good, "state": good["state"][:, :3]}, "expected"),
        ({**good, "state": good["state"][:1]}, "batch size 1"),
        ({**good, "audio": np.full((2, 256), np.inf, np.float32)}, "NaN or inf"),
        ({**good, "state": np.zeros((2, 5), np.int64)}, "astype"),
        ({"image": good["image"]}, "lacks the modality keys"),
    ]
    for obs, msg in cases:
        with pytest.raises(ValueError, match=msg):
            validate_observations(obs, SPACE, keys)
    float64 = validate_observations({**good, "state": good["state"].astype(np.float64)}, SPACE, keys)
    assert float64["state"].dtype == np.float32


@pytest.mark.parametrize(
    "space,good,bad",
    [
        (spaces.Discrete(3, start=1), np.array([1, 3]), np.array([0, 1])),
        (spaces.Box(-1, 1, (2,)), np.zeros((2, 2)), np.full((2, 2), np.nan)),
        (spaces.MultiDiscrete([2, 3]), np.array([[1, 2], [0, 0]]), np.array([[2, 0], [0, 0]])),
        (spaces.MultiBinary(3), np.array([[1, 0, 1], [0, 0, 0]]), np.array([[2, 0, 1], [0, 0, 0]])),
    ],
)
def test_actions_validate_and_encode(space, good, bad):
    a = validate_actions(good, space, 2)
    codec = ActionCodec(space)
    enc = codec.encode(torch.as_tensor(a))
    assert enc.shape == (2, codec.dim)
    logits = torch.randn(2, codec.dim, requires_grad=True)
    codec.imitation_loss(logits, torch.as_tensor(a)).backward()
    assert logits.grad is not None
    with pytest.raises(ValueError):
        validate_actions(bad, space, 2)
    with pytest.raises(ValueError):
        validate_actions(good[:1], space, 2)


def test_unsupported_action_space():
    with pytest.raises(TypeError, match="Box, Discrete"):
        ActionCodec(spaces.Tuple((spaces.Discrete(2),)))


# ------------------------------------------------------------------ base
class Toy(IntrinsicReward):
    """Predicts a constant per modality; score = squared error of the state's first feature."""

    name = "toy"
    component_names = ("err",)

    def __init__(self, observation_space, action_space, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        with self.seeded():
            self.nets["enc"] = MultiModalEncoder(observation_space, self.modalities, self.feature_dim)
            self.nets["head"] = torch.nn.Linear(self.feature_dim, 1)
        self.setup_optimizer()

    def _pred(self, obs):
        return self.nets["head"](self.nets["enc"].stacked(obs).mean(1)).squeeze(-1)

    def _score(self, obs, actions, next_obs):
        return {"err": (self._pred(next_obs) - 1.0) ** 2}

    def _loss(self, batch):
        loss = ((self._pred(batch["next_obs"]) - 1.0) ** 2).mean()
        return loss, {"loss": loss.item()}


def make_toy(**kw):
    kw = {"feature_dim": 8, "batch_size": 8, "learning_starts": 8, "train_freq": 8, "seed": 0, **kw}
    return Toy(SPACE, spaces.Discrete(3), **kw)


def test_base_schedule_counts_transitions():
    r = make_toy(learning_starts=16, train_freq=8, gradient_steps=2)
    rng = np.random.default_rng(1)
    trained = []
    for _ in range(6):
        o = batch(4, rng)
        trained.append(r.observe(o, np.zeros(4, int), o) is not None)
    assert trained == [False, False, False, True, False, True]
    # at learning_starts, the 16 transitions so far count as two rounds (replay ratio kept)
    assert r.num_updates == 6 and r.metrics["toy/updates"] == 6
    o = batch(24, rng)
    r.observe(o, np.zeros(24, int), o)  # three rounds at once
    assert r.num_updates == 12


def test_base_training_reduces_loss_and_seeds_match():
    a, b = make_toy(), make_toy()
    rng = np.random.default_rng(2)
    o = batch(32, rng)
    before = a.score(o, np.zeros(32, int), o)["err"].mean()
    assert np.allclose(a.score(o, np.zeros(32, int), o)["err"], b.score(o, np.zeros(32, int), o)["err"])
    a.observe(o, np.zeros(32, int), o)
    a.update(30)
    assert a.score(o, np.zeros(32, int), o)["err"].mean() < 0.5 * before
    assert a.metrics["toy/loss"] < before


def test_base_bad_batch_changes_nothing():
    r = make_toy()
    rng = np.random.default_rng(3)
    o = batch(8, rng)
    r.observe(o, np.zeros(8, int), o)
    state = {k: v.clone() for k, v in r.nets.state_dict().items()}
    n, length = r.num_observed, len(r.buffer)
    bad = {**o, "audio": np.full_like(o["audio"], np.nan)}
    for args in ((o, np.zeros(8, int), bad), (o, np.full(8, 7), o), (o, np.zeros(3, int), o)):
        with pytest.raises(ValueError):
            r.observe(*args)
    assert r.num_observed == n and len(r.buffer) == length
    assert all(torch.equal(v, r.nets.state_dict()[k]) for k, v in state.items())


def test_base_save_load_roundtrip(tmp_path):
    r = make_toy()
    rng = np.random.default_rng(4)
    for _ in range(3):
        o = batch(8, rng)
        r.observe(o, np.zeros(8, int), o)
    probe = batch(5, rng)
    path = tmp_path / "toy.pt"
    r.save(path)
    loaded = IntrinsicReward.load(path)
    assert type(loaded) is Toy and loaded.num_updates == r.num_updates
    np.testing.assert_array_equal(loaded.score(probe, np.zeros(5, int), probe)["total"],
                                  r.score(probe, np.zeros(5, int), probe)["total"])
    # training resumes identically given the same data (buffer saved too)
    r.save(path, include_buffer=True)
    loaded = Toy.load(path)
    for x in (r, loaded):
        x.observe(probe, np.zeros(5, int), probe)
        x.update(2)
    np.testing.assert_allclose(loaded.score(probe, np.zeros(5, int), probe)["total"],
                               r.score(probe, np.zeros(5, int), probe)["total"], rtol=1e-5, atol=1e-6)


def test_base_arguments_and_device_errors():
    with pytest.raises(ValueError, match="batch_size"):
        make_toy(batch_size=1)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="device='cpu'"):
            make_toy(device="cuda")
    assert make_toy(device="auto").device.type in ("cpu", "cuda")
    r = make_toy()
    with pytest.raises(ValueError, match="observe"):
        r.update()
    assert r.terms() == [("toy", 1.0, r)]


def test_import_is_light_and_leaves_threads_alone():
    import subprocess
    import sys

    code = ("import sys, torch; n = torch.get_num_threads(); import semi_reward, semi_reward.sb3; "
            "assert 'stable_baselines3' not in sys.modules, 'sb3 imported eagerly'; "
            "assert torch.get_num_threads() == n, 'thread count changed'")
    subprocess.run([sys.executable, "-c", code], check=True)
