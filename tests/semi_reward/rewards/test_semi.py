"""SEMI: Eq. 2 against a hand computation, action incongruity, learning, save/load, hooks, errors."""

from __future__ import annotations

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from _semi_reward_envs import CELLS, GridAV
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

from semi_reward import SEMI, IntrinsicReward, VectorIntrinsicRewardWrapper
from semi_reward.nets.fusion import fuse
from semi_reward.nets.incongruity import (
    action_incongruity,
    false_negative_mask,
    perceptual_losses,
    perceptual_reward,
)

SMALL = {"feature_dim": 16, "batch_size": 16, "learning_starts": 16, "train_freq": 16, "buffer_size": 500}


def cos(a, b):
    return float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))


def eq2_by_hand(f, k, i, j, tau, include_self, ref=None):
    """Eq. 2 literally: denominator over all n (the N observations) and all m (modalities)."""
    anchor = f[k, i]
    if ref is None:
        streams = [(n, m, f[n, m]) for n in range(f.shape[0]) for m in range(f.shape[1])]
        me = k
    else:  # N = itself + the reference observations
        allobs = np.concatenate([f[k:k + 1], ref], 0)
        streams = [(n, m, allobs[n, m]) for n in range(allobs.shape[0]) for m in range(allobs.shape[1])]
        me = 0
    den = sum(math.exp(cos(anchor, v) / tau) for n, m, v in streams if include_self or (n, m) != (me, i))
    return -math.log(math.exp(cos(anchor, f[k, j]) / tau) / den)


@pytest.mark.parametrize("include_self", [False, True])
@pytest.mark.parametrize("use_ref", [False, True])
def test_eq2_matches_hand_computation(include_self, use_ref):
    rng = np.random.default_rng(0)
    f = rng.standard_normal((3, 3, 4))
    ref = rng.standard_normal((4, 3, 4)) if use_ref else None
    tau = 0.5
    got = perceptual_losses(torch.tensor(f), tau, None if ref is None else torch.tensor(ref), include_self).numpy()
    for k, i, j in itertools.product(range(3), range(3), range(3)):
        want = 0.0 if i == j else eq2_by_hand(f, k, i, j, tau, include_self, ref)
        assert got[k, i, j] == pytest.approx(want, rel=1e-6, abs=1e-9)
    rp = perceptual_reward(torch.tensor(got)).numpy()
    for k in range(3):  # r^p = sum over i < j, anchor i
        assert rp[k] == pytest.approx(got[k, 0, 1] + got[k, 0, 2] + got[k, 1, 2], rel=1e-6)


def test_eq4_matches_hand_computation():
    acts = torch.tensor([[[1.0, 0.0]], [[0.0, 1.0]], [[0.5, 0.5]]])  # S=3 subsets, B=1, A=2
    mean = np.array([0.5, 0.5])
    want = np.mean([np.sum((np.array(a) - mean) ** 2) for a in ([1, 0], [0, 1], [0.5, 0.5])])
    assert action_incongruity(acts).item() == pytest.approx(want)


def semi_for(env_space, action_space=None, **kw):
    action_space = spaces.Discrete(5) if action_space is None else action_space
    return SEMI(env_space, action_space, **{**SMALL, "seed": 0, **kw})


def grid_batch(cells, seed=0):
    env, rng = GridAV(), np.random.default_rng(seed)
    obs = [env.observe_cell(int(c), rng) for c in cells]
    return {k: np.stack([o[k] for o in obs]) for k in obs[0]}


def test_scores_do_not_depend_on_batch_composition():
    env = GridAV()
    semi = semi_for(env.observation_space, metadata=env.metadata)
    data = grid_batch(np.arange(40) % CELLS)
    semi.observe(data, np.zeros(40, int), data)
    probe = grid_batch([0, 1, 2, 3, 4, 5], seed=1)
    full = semi.score(None, None, probe)
    part = semi.score(None, None, {k: v[:2] for k, v in probe.items()})
    np.testing.assert_allclose(part["total"], full["total"][:2], rtol=1e-5)
    # the reference batch has a fixed size: N = reference_size + 1 in Eq. 2
    assert semi._reference()[0].shape == (semi.reference_size, 3, 16)


def test_empty_buffer_scores_against_own_batch():
    env = GridAV()
    semi = semi_for(env.observation_space, use_action=False)
    probe = grid_batch([0, 1, 2], seed=1)
    out = semi.score(None, None, probe)
    assert set(out) == {"perceptual", "total"} and np.all(np.isfinite(out["total"])) and np.all(out["total"] > 0)
    np.testing.assert_allclose(out["total"], out["perceptual"])


@given(b=st.integers(1, 7), m=st.integers(2, 4), use_action=st.booleans(),
       action=st.sampled_from(["discrete", "box", "multidiscrete", "multibinary"]))
def test_score_shapes(b, m, use_action, action):
    space = spaces.Dict({f"k{i}": spaces.Box(-1, 1, (3 + i,), np.float32) for i in range(m)})
    aspace = {"discrete": spaces.Discrete(3), "box": spaces.Box(-2, 2, (2,), np.float32),
              "multidiscrete": spaces.MultiDiscrete([2, 3]), "multibinary": spaces.MultiBinary(3)}[action]
    semi = SEMI(space, aspace, use_action=use_action, feature_dim=8, batch_size=4, seed=1)
    obs = {k: np.zeros((b, *s.shape), np.float32) for k, s in space.spaces.items()}
    out = semi.score(obs, None, obs)
    assert all(v.shape == (b,) and v.dtype == np.float32 for v in out.values())
    if use_action:
        assert np.all(out["action"] >= 0)
        np.testing.assert_allclose(out["total"], out["perceptual"] + semi.action_weight * out["action"], rtol=1e-5)
    acts = np.stack([aspace.sample() for _ in range(b)])
    assert semi.observe(obs, acts, obs) is None  # learning_starts not reached


def grid_semi():
    """SEMI in the vector wrapper over 8 GridAVs; ``play(n)`` steps n times with a cell-dependent policy
    (the action is the cell's index mod 5, 70% of the time)."""
    envs = gym.vector.SyncVectorEnv([GridAV for _ in range(8)])
    semi = SEMI(envs.single_observation_space, envs.single_action_space, metadata=GridAV.metadata,
                feature_dim=32, batch_size=64, learning_starts=64, train_freq=16, buffer_size=2000,
                sync_every=256, seed=0)
    wrapped = VectorIntrinsicRewardWrapper(envs, semi)
    state = {"info": wrapped.reset(seed=0)[1], "rng": np.random.default_rng(0)}

    def play(steps):
        rng = state["rng"]
        for _ in range(steps):
            acts = np.where(rng.random(8) < 0.7, state["info"]["cell"] % 5, rng.integers(0, 5, 8))
            state["info"] = wrapped.step(acts)[4]

    return semi, wrapped, play


def test_learning_planted_incongruent_states_score_higher():
    """Online training through the vector wrapper; incongruent (planted) cells end up scoring higher.

    The agent's action depends on its cell (70% of the time), so SEMI's imitation head learns it
    from every modality; in planted cells the sound and position name another cell, so the subsets
    of modalities suggest different actions (action incongruity) and do not align (perceptual).
    """
    semi, wrapped, play = grid_semi()
    probe_cells = np.repeat(np.arange(CELLS), 8)
    probe = grid_batch(probe_cells, seed=1)
    planted = np.isin(probe_cells, [5, 10])
    before = semi.score(None, None, probe)
    play(200)
    m = wrapped.metrics
    assert m["semi/updates"] >= 90
    assert m["semi/alignment_accuracy"] > 5 * m["semi/alignment_chance"]
    after = semi.score(None, None, probe)
    p = after["perceptual"]
    assert p[planted].mean() > 1.3 * p[~planted].mean()
    assert np.percentile(p[planted], 25) > np.percentile(p[~planted], 90)
    assert p[~planted].mean() < before["perceptual"][~planted].mean()  # aligned states became familiar
    a = after["action"]
    # 200 steps of training: the ratio of means moves with the CPU's float rounding (3.5x-5x seen
    # across machines); the medians keep the planted cells well apart
    assert a[planted].mean() > 2.5 * a[~planted].mean()
    assert np.median(a[planted]) > 4 * np.median(a[~planted])


def test_imitation_head_learns_and_sync_copies():
    space = spaces.Dict({"a": spaces.Box(-1, 1, (4,), np.float32), "b": spaces.Box(-1, 1, (4,), np.float32)})
    semi = SEMI(space, spaces.Discrete(2), feature_dim=16, batch_size=64, learning_starts=10_000,
                sync_every=10_000, learning_rate=3e-3, policy_hidden=64, seed=0)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (256, 4)).astype(np.float32)
    obs = {"a": x, "b": x.copy()}
    acts = (x[:, 0] > 0).astype(int)  # the agent's action is readable from both modalities

    def head_accuracy():
        with torch.no_grad():
            f = torch.nn.functional.normalize(semi.nets["encoder"].stacked(
                {k: torch.as_tensor(v) for k, v in obs.items()}), dim=-1)
            pred = semi.nets["policy"](fuse(f, torch.tensor([True, True]))).argmax(-1).numpy()
        return float(np.mean(pred == acts))

    semi.observe(obs, acts, obs)
    before = head_accuracy()
    semi.update(80)
    assert "semi/imitation_loss" in semi.metrics
    assert head_accuracy() > max(0.85, before + 0.2)
    lagged = semi.score(obs, acts, obs)["action"]
    semi.sync_policy()
    for p, q in zip(semi.nets["policy"].parameters(), semi.nets["lagged_policy"].parameters(), strict=True):
        assert torch.equal(p, q)
    assert not np.allclose(semi.score(obs, acts, obs)["action"], lagged)
    # automatic sync after sync_every transitions
    auto = SEMI(space, spaces.Discrete(2), feature_dim=8, batch_size=8, learning_starts=8, train_freq=8,
                sync_every=16, seed=0)
    auto.observe({k: v[:8] for k, v in obs.items()}, acts[:8], {k: v[:8] for k, v in obs.items()})
    auto.update(5)
    assert not torch.equal(next(auto.nets["policy"].parameters()), next(auto.nets["lagged_policy"].parameters()))
    auto.observe({k: v[:8] for k, v in obs.items()}, acts[:8], {k: v[:8] for k, v in obs.items()})
    assert auto._since_sync == 0


def test_policy_hook():
    space = spaces.Dict({"a": spaces.Box(-1, 1, (2,), np.float32), "b": spaces.Box(-1, 1, (2,), np.float32)})
    seen = []

    def agrees(obs, mask):
        seen.append(mask.tolist())
        return torch.full((obs["a"].shape[0], 3), 1 / 3)

    semi = SEMI(space, spaces.Discrete(3), policy=agrees, feature_dim=8, batch_size=4, seed=0)
    assert semi.buffer.fields == ("next_obs",) and semi.policy is agrees
    obs = {"a": np.zeros((2, 2), np.float32), "b": np.zeros((2, 2), np.float32)}
    assert np.allclose(semi.score(None, None, obs)["action"], 0.0)
    assert sorted(seen) == [[False, True], [True, False], [True, True]]

    def by_mask(obs, mask):  # only modality "a" present -> action 0, otherwise action 1
        p = torch.tensor([1.0, 0.0, 0.0]) if mask.tolist() == [True, False] else torch.tensor([0.0, 1.0, 0.0])
        return p.expand(obs["a"].shape[0], 3)

    semi.set_policy(by_mask)
    mean = np.array([1, 2, 0]) / 3
    want = np.mean([np.sum((np.array(p) - mean) ** 2) for p in ([1, 0, 0], [0, 1, 0], [0, 1, 0])])
    np.testing.assert_allclose(semi.score(None, None, obs)["action"], want, rtol=1e-6)
    with pytest.raises(ValueError, match="without policy="):
        semi.set_policy(None)


def test_save_load_same_rewards_and_training_resumes(tmp_path):
    env = GridAV()
    semi = semi_for(env.observation_space, metadata=env.metadata)
    data = grid_batch(np.arange(48) % CELLS)
    semi.observe(data, np.arange(48) % 5, data)
    assert semi.num_updates > 0
    probe = grid_batch([0, 5, 7], seed=3)
    before = semi.score(None, None, probe)
    path = tmp_path / "semi.pt"
    semi.save(path, include_buffer=True)
    back = IntrinsicReward.load(path)
    assert isinstance(back, SEMI) and back.modalities == semi.modalities and back.num_updates == semi.num_updates
    after = back.score(None, None, probe)
    for k in before:
        np.testing.assert_array_equal(after[k], before[k])
    more = grid_batch(np.arange(16), seed=4)
    m1 = semi.observe(more, np.zeros(16, int), more)
    m2 = back.observe(more, np.zeros(16, int), more)
    assert m1 is not None and m2 is not None and m1["semi/updates"] == m2["semi/updates"]
    np.testing.assert_allclose(back.score(None, None, probe)["total"], semi.score(None, None, probe)["total"],
                               rtol=1e-4, atol=1e-5)
    # without the buffer: same rewards, empty buffer, counters kept
    semi.save(path)
    light = SEMI.load(path)
    assert len(light.buffer) == 0 and light.num_observed == semi.num_observed
    np.testing.assert_array_equal(light.score(None, None, probe)["total"], semi.score(None, None, probe)["total"])


def test_cartpole_pixels_and_state():
    env = gym.wrappers.AddRenderObservation(gym.make("CartPole-v1", render_mode="rgb_array"), render_only=False)
    semi = SEMI(env.observation_space, env.action_space, feature_dim=16, batch_size=4, learning_starts=4,
                train_freq=4, seed=0)
    assert semi.modalities == {"pixels": "image", "state": "vector"}
    obs, _ = env.reset(seed=0)
    rows = []
    for _ in range(4):
        a = env.action_space.sample()
        nxt, *_ = env.step(a)
        rows.append((obs, a, nxt))
        obs = nxt
    o = {k: np.stack([r[0][k] for r in rows]) for k in obs}
    n = {k: np.stack([r[2][k] for r in rows]) for k in obs}
    a = np.array([r[1] for r in rows])
    assert semi.score(o, a, n)["total"].shape == (4,)
    assert semi.observe(o, a, n)["semi/updates"] == semi.gradient_steps == 4  # SEMI trains 4 minibatches a round
    env.close()


def test_bad_inputs_raise_and_keep_state():
    env = GridAV()
    semi = semi_for(env.observation_space, metadata=env.metadata)
    with pytest.raises(TypeError, match="Dict"):
        SEMI(spaces.Box(0, 1, (3,)), spaces.Discrete(2))
    with pytest.raises(ValueError, match="at least 2"):
        SEMI(env.observation_space, spaces.Discrete(2), modalities={"image": "image"})
    with pytest.raises(ValueError, match="does not have"):
        SEMI(env.observation_space, spaces.Discrete(2), modalities={"image": "image", "smell": "vector"})
    with pytest.raises(ValueError, match="temperature"):
        SEMI(env.observation_space, spaces.Discrete(2), temperature=0.0)
    data = grid_batch(np.arange(16))
    semi.observe(data, np.zeros(16, int), data)
    snapshot = {k: v.clone() for k, v in semi.nets.state_dict().items()}
    counters = (semi.num_observed, semi.num_updates, len(semi.buffer))
    bad = {**data, "audio": data["audio"].copy()}
    bad["audio"][3, 7] = np.nan
    for args in ((data, np.zeros(16, int), bad), (data, np.zeros(16, int) + 9, data),
                 ({**data, "image": data["image"].astype(np.float32)}, np.zeros(16, int), data),
                 (data, np.zeros(16, int), {k: v[0] for k, v in data.items()})):
        with pytest.raises(ValueError):
            semi.observe(*args)
    with pytest.raises(ValueError, match="NaN"):
        semi.score(None, None, bad)
    assert (semi.num_observed, semi.num_updates, len(semi.buffer)) == counters
    assert all(torch.equal(v, semi.nets.state_dict()[k]) for k, v in snapshot.items())


def test_reference_batch_grows_with_buffer_then_follows_training():
    env = GridAV()
    semi = SEMI(env.observation_space, env.action_space, metadata=env.metadata, feature_dim=8, batch_size=21,
                learning_starts=10**6, seed=0)
    assert semi.reference_size == 20
    first = grid_batch(np.arange(10), seed=5)
    semi.observe(first, np.zeros(10, int), first)
    probe = grid_batch([1, 2], seed=6)
    semi.score(None, None, probe)
    assert semi._ref_feats.shape[0] == 10
    more = grid_batch(np.arange(15), seed=7)
    semi.observe(more, np.zeros(15, int), more)
    got = semi.score(None, None, probe)["perceptual"]
    ref = semi._ref_feats
    assert ref.shape[0] == 20  # all 10 old rows + the first 10 new ones
    direct, direct_digests = semi._encode_rows(np.arange(20))
    dist = torch.cdist(ref.flatten(1), direct.flatten(1))  # same rows, in any order
    assert torch.all(dist.min(0).values < 1e-5) and torch.all(dist.min(1).values < 1e-5)
    u = torch.nn.functional.normalize(semi.nets["encoder"].stacked({k: torch.as_tensor(v) for k, v in probe.items()}), dim=-1)
    exclude = false_negative_mask(semi._digests(probe), direct_digests)  # same cells: identical images
    assert exclude.any()
    want = perceptual_reward(perceptual_losses(u, semi.temperature, direct, exclude=exclude)).detach().numpy()
    np.testing.assert_allclose(got, want, rtol=1e-5)
    semi.update(1)  # the reference becomes the last minibatch (20 of its 21 rows)
    assert semi._ref_feats.shape[0] == 20 and not semi._ref_stale


@pytest.mark.parametrize("lag_encoder", [False, True])
def test_pi_r_uses_lagged_copies(lag_encoder):
    env = GridAV()
    semi = SEMI(env.observation_space, env.action_space, metadata=env.metadata, feature_dim=8, batch_size=16,
                learning_starts=10**6, sync_every=10**6, lag_encoder=lag_encoder, seed=0)
    assert ("lagged_encoder" in semi.nets) == lag_encoder
    data = grid_batch(np.arange(32) % CELLS)
    semi.observe(data, np.arange(32) % 5, data)
    probe = grid_batch([0, 3, 9], seed=2)
    before = semi.score(None, None, probe)["action"]
    for p in semi.nets["policy"].parameters():  # the live head changes, pi_r must not
        p.data.add_(0.5)
    after = semi.score(None, None, probe)["action"]
    np.testing.assert_allclose(after, before, rtol=1e-6)
    semi.sync_policy()
    assert not np.allclose(semi.score(None, None, probe)["action"], before)


def test_semi_envs_arcade_env():
    semi_envs = pytest.importorskip("semi_envs")
    assert semi_envs  # registers the SEMI/ ids
    from semi_reward import IntrinsicRewardWrapper

    env = gym.make("SEMI/Paddle-AV-v0")
    semi = SEMI(env.observation_space, env.action_space, metadata=env.unwrapped.metadata, batch_size=8,
                learning_starts=8, train_freq=8, seed=0)
    assert set(semi.modalities.values()) == {"image", "audio"}
    w = IntrinsicRewardWrapper(env, semi)
    w.reset(seed=0)
    for _ in range(9):
        _, r, term, trunc, info = w.step(w.action_space.sample())
        assert np.isfinite(r)
        if term or trunc:
            w.reset()
    assert semi.num_updates >= 1
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["SEMI/FetchReach-RGBD-v0", "SEMI/MsPacman-ALE-AV-v0", "SEMI/Rooms-AV-v0"])
def test_semi_envs_families(env_id):
    semi_envs = pytest.importorskip("semi_envs")
    if env_id not in semi_envs.registered_ids():
        pytest.skip(f"{env_id} is not registered in this build")
    from semi_reward import IntrinsicRewardWrapper

    env = gym.make(env_id)
    semi = SEMI(env.observation_space, env.action_space, metadata=env.unwrapped.metadata, batch_size=8,
                learning_starts=8, train_freq=8, seed=0)
    w = IntrinsicRewardWrapper(env, semi)
    w.reset(seed=0)
    for _ in range(17):
        _, r, term, trunc, info = w.step(w.action_space.sample())
        assert np.isfinite(r) and info["reward_components"]["perceptual"] >= 0  # 0 only for the very first step
        if term or trunc:
            w.reset()
    assert semi.num_updates >= 2
    env.close()


# ------------------------------------------------------------------ false negatives (duplicates)
@given(d=st.lists(st.lists(st.integers(0, 2), min_size=2, max_size=3).map(tuple), min_size=2, max_size=6),
       use_ref=st.booleans())
def test_false_negative_mask_matches_the_rule(d, use_ref):
    m = min(len(row) for row in d)
    digests = torch.tensor([row[:m] for row in d])
    ref = torch.flip(digests, [0]) if use_ref else None
    got = false_negative_mask(digests, ref).numpy()
    other = digests if ref is None else ref
    for k, i, n, mm in itertools.product(range(len(digests)), range(m), range(len(other)), range(m)):
        copy_of_own = bool(other[n, mm] == digests[k, mm])      # a copy of o^m_k (positive, anchor, ...)
        anchor_twin = bool(other[n, i] == digests[k, i])        # n's anchor-modality stream copies the anchor
        assert got[k, i, n, mm] == (copy_of_own or anchor_twin)


@given(seed=st.integers(0, 2**16), use_ref=st.booleans())
def test_eq2_with_excluded_streams_matches_hand_computation(seed, use_ref):
    rng = np.random.default_rng(seed)
    f = rng.standard_normal((3, 2, 4))
    ref = rng.standard_normal((4, 2, 4)) if use_ref else None
    n_other = 4 if use_ref else 3
    exclude = rng.random((3, 2, n_other, 2)) < 0.4
    got = perceptual_losses(torch.tensor(f), 0.5, None if ref is None else torch.tensor(ref),
                            exclude=torch.tensor(exclude)).numpy()
    other = f if ref is None else ref
    for k, i in itertools.product(range(3), range(2)):
        j = 1 - i
        den = math.exp(cos(f[k, i], f[k, j]) / 0.5)  # the positive (own observation, m != i)
        for n, mm in itertools.product(range(n_other), range(2)):
            if (ref is None and n == k) or exclude[k, i, n, mm]:
                continue
            den += math.exp(cos(f[k, i], other[n, mm]) / 0.5)
        assert got[k, i, j] == pytest.approx(-math.log(math.exp(cos(f[k, i], f[k, j]) / 0.5) / den), rel=1e-6)


SOUNDING = {3: 9.0, 6: 17.0, 12: 29.0}  # the only cells that make a sound (an exact tone each)


def sparse_sound_batch(cells):
    """Grid cells seen as a lit block; heard only in SOUNDING cells, silence (exact zeros) elsewhere."""
    img = np.zeros((len(cells), 16, 16, 3), np.uint8)
    aud = np.zeros((len(cells), 256), np.float32)
    t = np.arange(256) / 256
    for n, c in enumerate(cells):
        r, col = divmod(int(c), 4)
        img[n, 4 * r:4 * r + 4, 4 * col:4 * col + 4] = (255, 200, 50)
        if c in SOUNDING:
            aud[n] = 0.8 * np.sin(2 * np.pi * SOUNDING[c] * t)
    return {"image": img, "audio": aud}


@pytest.mark.parametrize("negatives", ["distinct", "literal"])
def test_rare_sounds_score_above_common_silence_only_without_false_negatives(negatives):
    """Eq. 2 read literally counts every copy of the silent window as a negative of a silent step,
    so common silent states score highest; with duplicates out of the denominator they do not."""
    from semi_gym.probe import auc

    space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
                         "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    semi = SEMI(space, spaces.Discrete(5), use_action=False, feature_dim=32, batch_size=64, learning_starts=64,
                train_freq=64, buffer_size=2000, seed=0, negatives=negatives)
    rng = np.random.default_rng(0)
    for _ in range(30):
        semi.observe(None, None, sparse_sound_batch(rng.integers(0, 16, 64)))
    cells = rng.integers(0, 16, 512)
    score = semi.score(None, None, sparse_sound_batch(cells))["perceptual"]
    sounding = np.isin(cells, list(SOUNDING))
    if negatives == "distinct":
        assert auc(score, sounding) > 0.6
        assert semi.metrics["semi/alignment_accuracy"] > 5 * semi.metrics["semi/alignment_chance"]
    else:
        assert auc(score, sounding) < 0.2


def test_action_term_is_balanced_against_the_perceptual_term():
    """r^a (a variance of probabilities, ~1e-3) would vanish next to r^p (~5) in r^p + gamma r^a;
    each is divided by its running scale first, so gamma = 1 weighs them alike."""
    semi, _, play = grid_semi()
    play(100)
    out = semi.score(None, None, grid_batch(np.repeat(np.arange(CELLS), 4), seed=3))
    scale = semi.nets["term_scale"].scale.numpy()
    assert out["action"].mean() < 0.01 * out["perceptual"].mean()  # raw scales far apart
    np.testing.assert_allclose(out["total"], out["perceptual"] / scale[0] + out["action"] / scale[1], rtol=1e-5)
    spread_p, spread_a = np.std(out["perceptual"] / scale[0]), np.std(out["action"] / scale[1])
    assert 0.2 < spread_a / spread_p < 5
    env = GridAV()
    raw = SEMI(env.observation_space, env.action_space, metadata=GridAV.metadata, balance_terms=False)
    assert "term_scale" not in raw.nets or not raw.balance_terms


@pytest.mark.parametrize("gradient_steps", [None, 1])
def test_default_schedule_learns_planted_incongruity_where_one_minibatch_a_round_does_not(gradient_steps):
    """3,072 transitions at the default batch and round sizes: 4 minibatches a round (the default)
    learn the planted cells; one minibatch per 256 transitions (replay ratio 1) barely does."""
    env = GridAV()
    kw = {} if gradient_steps is None else {"gradient_steps": gradient_steps}
    semi = SEMI(env.observation_space, env.action_space, metadata=env.metadata, use_action=False, seed=0, **kw)
    rng = np.random.default_rng(0)
    for _ in range(12):
        semi.observe(None, None, grid_batch(rng.integers(0, CELLS, 256), seed=int(rng.integers(10**6))))
    cells = np.repeat(np.arange(CELLS), 16)
    probe = grid_batch(cells, seed=99)
    p = semi.score(None, None, probe)["perceptual"]
    ratio = p[np.isin(cells, [5, 10])].mean() / p[~np.isin(cells, [5, 10])].mean()
    if gradient_steps is None:
        assert semi.num_updates == 48 and ratio > 1.5
    else:
        assert semi.num_updates == 12 and ratio < 1.3


def test_a_file_keeps_the_options_it_was_trained_with(tmp_path):
    """Defaults change (SEMI's temperature: 0.1, then 0.05); a file rebuilds at the options it was
    trained with, defaults included, and refuses a reward built otherwise."""
    env = GridAV()
    semi = semi_for(env.observation_space, metadata=env.metadata)
    state = semi.state_dict()
    assert state["hyperparameters"]["temperature"] == semi.temperature == 0.05
    old_default = {**state, "hyperparameters": {**state["hyperparameters"], "temperature": 0.1}}
    with pytest.raises(ValueError, match=r"trained with temperature=0\.1 \(here 0\.05\).*temperature=0\.1"):
        semi.load_state_dict(old_default)
    hotter = semi_for(env.observation_space, metadata=env.metadata, temperature=0.3)
    hotter.save(tmp_path / "hot.pt")
    assert IntrinsicReward.load(tmp_path / "hot.pt").temperature == 0.3
    with pytest.raises(ValueError, match=r"temperature=0\.3"):
        semi.load_file(tmp_path / "hot.pt")
