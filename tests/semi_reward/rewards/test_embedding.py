"""E3B, RE3, RIDE, NGU and pseudo-counts: each bonus against a hand computation, a planted novelty, every family.

The hand computations take the reward's own embedding (``reward.embed``) or hash codes and redo
the paper's formula directly: E3B's rank-one updates against ``torch.linalg.inv`` of the summed
outer products, RE3's k-th neighbour against a brute-force distance matrix, RIDE's and the
pseudo-counts' visit counts by hand, NGU's kernel and modulator term by term.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from semi_reward import Episodes, IntrinsicRewardWrapper, make_reward
from semi_reward.nets.simhash import ObservationVector, SimHash
from semi_reward.rewards.e3b import elliptical_update
from semi_reward.rewards.ngu import episodic_novelty
from semi_reward.rewards.re3 import knn_distance

SPACE = spaces.Dict({"v": spaces.Box(-3, 3, (6,), np.float32), "w": spaces.Box(-3, 3, (4,), np.float32)})
ACTIONS = spaces.Discrete(3)
NAMES = ["e3b", "re3", "ride", "ngu", "pseudo-counts", "pseudo-counts-episodic"]
SMALL = {"feature_dim": 8, "batch_size": 16, "learning_starts": 16, "train_freq": 16, "seed": 0}


def frames(rng: np.random.Generator, n: int, centre: float = 0.0, spread: float = 0.1) -> dict[str, np.ndarray]:
    return {"v": (centre + spread * rng.standard_normal((n, 6))).astype(np.float32),
            "w": (centre + spread * rng.standard_normal((n, 4))).astype(np.float32)}


def rows(x: dict[str, np.ndarray], sl) -> dict[str, np.ndarray]:
    return {k: v[sl] for k, v in x.items()}


def embedded(reward, x: dict[str, np.ndarray]) -> torch.Tensor:
    with torch.no_grad():
        return reward.embed({k: torch.as_tensor(v) for k, v in x.items()}).float()


# ---------------------------------------------------------------------------------- E3B
@given(seed=st.integers(0, 2**16), steps=st.integers(1, 12), ridge=st.sampled_from([0.1, 1.0]))
@settings(max_examples=30, deadline=None)
def test_e3b_rank_one_updates_equal_the_direct_inverse(seed, steps, ridge):
    g = torch.Generator().manual_seed(seed)
    phis = torch.randn(steps, 5, generator=g, dtype=torch.float64)
    inverse = torch.eye(5, dtype=torch.float64) / ridge
    cov = ridge * torch.eye(5, dtype=torch.float64)
    for phi in phis:
        want = phi @ torch.linalg.inv(cov) @ phi
        assert float(elliptical_update(inverse, phi)) == pytest.approx(float(want), rel=1e-9)
        cov += torch.outer(phi, phi)
        torch.testing.assert_close(inverse, torch.linalg.inv(cov))


def test_e3b_scores_an_episode_as_the_paper_does():
    reward = make_reward("e3b", SPACE, ACTIONS, **SMALL)
    x = frames(np.random.default_rng(0), 6, spread=1.0)
    phi = embedded(reward, x).double()
    cov = reward.ridge * torch.eye(8, dtype=torch.float64) + torch.outer(phi[0], phi[0])  # O_0 is seen at the start
    for t in range(5):
        got = reward.score(rows(x, slice(t, t + 1)), np.zeros(1, int), rows(x, slice(t + 1, t + 2)),
                           episodes=Episodes.of_envs([t == 0]))["elliptical"][0]
        want = phi[t + 1] @ torch.linalg.inv(cov) @ phi[t + 1]
        assert got == pytest.approx(float(want), rel=1e-4)
        cov += torch.outer(phi[t + 1], phi[t + 1])


# ---------------------------------------------------------------------------------- RE3
@given(seed=st.integers(0, 2**16), q=st.integers(1, 6), p=st.integers(0, 9), k=st.integers(1, 4))
@settings(max_examples=40, deadline=None)
def test_knn_distance_is_the_kth_smallest_of_the_distance_matrix(seed, q, p, k):
    rng = np.random.default_rng(seed)
    queries, points = rng.standard_normal((q, 3)), rng.standard_normal((p, 3))
    got = knn_distance(torch.tensor(queries), torch.tensor(points), k).numpy()
    for i in range(q):
        d = sorted(np.linalg.norm(points - queries[i], axis=1))
        assert got[i] == pytest.approx(d[min(k, p) - 1] if p else 0.0, rel=1e-5, abs=1e-6)
    within = knn_distance(torch.tensor(queries), torch.tensor(queries), k, exclude_self=True).numpy()
    for i in range(q):
        d = sorted(np.linalg.norm(np.delete(queries, i, axis=0) - queries[i], axis=1))
        assert within[i] == pytest.approx(d[min(k, q - 1) - 1] if q > 1 else 0.0, rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("neighbours", ["buffer", "batch"])
def test_re3_is_log_of_one_plus_the_kth_neighbour_distance(neighbours):
    reward = make_reward("re3", SPACE, ACTIONS, neighbours=neighbours, buffer_size=20, **SMALL)
    rng = np.random.default_rng(0)
    seen, new = frames(rng, 30, spread=1.0), frames(rng, 5, spread=1.0)
    reward.observe(seen, np.zeros(30, int), seen)
    got = reward.score(new, np.zeros(5, int), new)["knn_entropy"]
    y, bank = embedded(reward, new).numpy(), embedded(reward, rows(seen, slice(10, 30))).numpy()  # the newest 20
    pool = bank if neighbours == "buffer" else y
    for i in range(5):
        d = np.linalg.norm(pool - y[i], axis=1)
        d = np.sort(d if neighbours == "buffer" else np.delete(d, i))
        assert got[i] == pytest.approx(math.log1p(d[2]), rel=1e-4)
    assert reward.num_updates == 0 and not any(p.requires_grad for p in reward.nets.parameters())


# ---------------------------------------------------------------------------------- hashing and counts
def test_simhash_codes_are_the_packed_signs_of_the_projection():
    g = torch.Generator().manual_seed(0)
    h = SimHash(5, 10, g)
    x = torch.randn(7, 5, generator=g)
    bits = (x @ h.projection.T > 0).long()
    want = [sum(int(b) << j for j, b in enumerate(row)) for row in bits]
    assert h(x).tolist() == want
    with pytest.raises(ValueError, match="bits"):
        SimHash(5, 64, g)


def test_observation_vector_pools_images_and_centres_by_the_bounds():
    space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8), "audio": spaces.Box(-1, 1, (100,), np.float32)})
    vec = ObservationVector(space, {"image": "image", "audio": "audio"}, max_dims=48)
    assert vec.dim == 3 * 4 * 4 + 48
    mid = vec({"image": torch.full((1, 16, 16, 3), 127.5).to(torch.uint8), "audio": torch.zeros(1, 100)})
    assert mid.abs().max() < 0.02  # the middle of the bounds maps to 0


@pytest.mark.parametrize("features", ["random", "pixels", "learned"])
def test_pseudo_counts_bonus_is_one_over_the_root_of_the_visits(features):
    # coarse buckets, shared by several frames; no training here, so learned codes stay those counted
    reward = make_reward("pseudo-counts", SPACE, ACTIONS, features=features, bits=4, **{**SMALL, "learning_starts": 10**6})
    rng = np.random.default_rng(0)
    seen = frames(rng, 40, spread=1.0)
    reward.observe(seen, np.zeros(40, int), seen)
    codes_seen = reward.codes({k: torch.as_tensor(v) for k, v in seen.items()})
    new = frames(rng, 6, spread=1.0)
    got = reward.score(new, np.zeros(6, int), new)["count_bonus"]
    for i, c in enumerate(reward.codes({k: torch.as_tensor(v) for k, v in new.items()})):
        assert got[i] == pytest.approx(1 / math.sqrt(codes_seen.count(c) + 1), rel=1e-6)


def test_ride_divides_the_impact_by_the_root_of_the_episodic_count():
    reward = make_reward("ride", SPACE, ACTIONS, count_bits=3, **SMALL)
    x = frames(np.random.default_rng(2), 9, spread=1.0)
    phi = embedded(reward, x)
    codes = reward.codes({k: torch.as_tensor(v) for k, v in x.items()})
    for t in range(8):
        got = reward.score(rows(x, slice(t, t + 1)), np.zeros(1, int), rows(x, slice(t + 1, t + 2)),
                           episodes=Episodes.of_envs([t == 0]))["impact"][0]
        visits = codes[: t + 2].count(codes[t + 1])  # the episode's frames so far, O_0 included
        want = float((phi[t + 1] - phi[t]).norm()) / math.sqrt(visits)
        assert got == pytest.approx(want, rel=1e-4)


# ---------------------------------------------------------------------------------- NGU
@given(seed=st.integers(0, 2**16), n=st.integers(1, 12), mean_sq=st.floats(0.01, 10.0))
@settings(max_examples=40, deadline=None)
def test_ngu_kernel_term_by_term(seed, n, mean_sq):
    d2 = np.random.default_rng(seed).uniform(0, 5, n)
    kernel = [1e-3 / (max(d / mean_sq - 0.008, 0.0) + 1e-3) for d in d2]
    s = math.sqrt(sum(kernel)) + 1e-3
    want = 0.0 if s > 8 else 1 / s
    assert episodic_novelty(torch.tensor(d2), mean_sq) == pytest.approx(want, rel=1e-5)


def test_ngu_is_the_episodic_novelty_times_the_clipped_modulator():
    reward = make_reward("ngu", SPACE, ACTIONS, k=2, **SMALL)
    rng = np.random.default_rng(3)
    warm = frames(rng, 32, spread=1.0)
    reward.observe(warm, np.zeros(32, int), warm)  # trains the embedding and RND, fills RND's error statistics
    x = frames(rng, 5, spread=1.0)
    f = embedded(reward, x)
    memory, mean_sq = [f[0]], reward.mean_sq
    for t in range(4):
        out = reward.score(rows(x, slice(t, t + 1)), np.zeros(1, int), rows(x, slice(t + 1, t + 2)),
                           episodes=Episodes.of_envs([t == 0]))
        sq = torch.stack(memory).sub(f[t + 1]).pow(2).sum(1).sort().values[:2]
        assert out["episodic"][0] == pytest.approx(episodic_novelty(sq, mean_sq.mean), rel=1e-4)
        memory.append(f[t + 1])
        with torch.no_grad():
            err = float(reward.lifelong.score(None, None, rows(x, slice(t + 1, t + 2)))["prediction_error"][0])
        alpha = 1 + (err - reward.errors.mean) / reward.errors.std
        assert out["lifelong"][0] == pytest.approx(min(max(alpha, 1.0), 5.0), rel=1e-4)
        assert out["total"][0] == pytest.approx(out["episodic"][0] * out["lifelong"][0], rel=1e-6)


# ---------------------------------------------------------------------------------- planted novelty
def _familiar_transitions(rng, n):
    # actions move the observation a little, so inverse dynamics has something to learn
    actions = rng.integers(0, 3, n)
    obs = frames(rng, n)
    nxt = {k: v + 0.2 * (actions[:, None] - 1) for k, v in obs.items()}
    return obs, actions, {k: v.astype(np.float32) for k, v in nxt.items()}


@pytest.mark.parametrize("name", NAMES)
def test_a_planted_novelty_scores_above_the_familiar(name):
    """Trained (or filled) on one region of observation space for 320 transitions, each reward
    scores a frame from far away above one from that region, inside an episode of familiar frames."""
    reward = make_reward(name, SPACE, ACTIONS, **{**SMALL, "feature_dim": 16}, **({"k": 3} if name == "ngu" else {}))
    rng = np.random.default_rng(0)
    for _ in range(20):
        o, a, n = _familiar_transitions(rng, 16)
        reward.score_and_observe(o, a, n, episodes=Episodes.of_envs(np.zeros(16, bool)))
    if reward.learned and reward.gradient_steps:
        assert reward.num_updates >= 10
    o, a, n = _familiar_transitions(rng, 8)  # one env's episode of familiar frames
    for t in range(8):
        reward.score(rows(o, slice(t, t + 1)), a[t:t + 1], rows(n, slice(t, t + 1)),
                     episodes=Episodes([99], np.array([t == 0])))
    familiar, novel = frames(rng, 1), frames(rng, 1, centre=2.0)
    score = lambda x: float(reward.score(rows(n, slice(7, 8)), a[:1], x, episodes=Episodes([99], np.array([False])))["total"][0])  # noqa: E731
    low, high = score(familiar), score(novel)
    assert high > low, (name, low, high)


# ---------------------------------------------------------------------------------- every family
FAMILY_IDS = ["SEMI/FetchReach-RGBD-v0", "SEMI/MazeChase-AV-v0", "SEMI/MsPacman-ALE-AV-v0", "SEMI/BasicAudio-VizDoom-AV-v0"]


@pytest.mark.parametrize("env_id", FAMILY_IDS)
@pytest.mark.parametrize("name", ["e3b", "re3", "ride", "ngu", "pseudo-counts"])
def test_every_family_of_ids(name, env_id):
    import semi_envs

    if env_id not in semi_envs.registered_ids():
        pytest.skip(f"{env_id} is not registered in this build")
    env = gym.make(env_id)
    reward = make_reward(name, env.observation_space, env.action_space, metadata=env.unwrapped.metadata,
                         batch_size=8, learning_starts=8, train_freq=8, seed=0)
    assert set(reward.modality_keys) == set(env.observation_space.spaces) & set(reward.modalities)
    wrapped = IntrinsicRewardWrapper(env, reward)
    wrapped.reset(seed=0)
    wrapped.action_space.seed(0)
    totals = []
    for _ in range(10):
        _, r, term, trunc, info = wrapped.step(wrapped.action_space.sample())
        assert np.isfinite(r)
        totals.append(info["reward_components"]["total"])
        if term or trunc:
            wrapped.reset()
    if name == "pseudo-counts":  # ten new frames may well be ten new buckets: 1 / sqrt(1) each
        assert all(0 < t <= 1 for t in totals)
    else:
        assert np.ptp(totals) > 0  # the reward moves with what it sees
    if reward.learned and reward.gradient_steps:
        assert reward.num_updates >= 1
    env.close()


def test_keys_restrict_a_reward_to_some_modalities():
    reward = make_reward("e3b", SPACE, ACTIONS, keys=["w"], **SMALL)
    assert reward.modality_keys == ["w"]
    x = frames(np.random.default_rng(0), 2)
    y = {"v": x["v"] + 5.0, "w": x["w"]}  # only the ignored key changes
    np.testing.assert_array_equal(reward.score(x, np.zeros(2, int), x)["total"], reward.score(y, np.zeros(2, int), y)["total"])
    with pytest.raises(ValueError, match="keys= names \\['sound'\\].*Fix"):
        make_reward("re3", SPACE, ACTIONS, keys=["sound"], **SMALL)


def test_misconfigurations_are_clear_errors():
    with pytest.raises(ValueError, match="nothing to train"):
        make_reward("re3", SPACE, ACTIONS, gradient_steps=2)
    with pytest.raises(ValueError, match="neighbours must be one of"):
        make_reward("re3", SPACE, ACTIONS, neighbours="all")
    with pytest.raises(ValueError, match="ridge"):
        make_reward("e3b", SPACE, ACTIONS, ridge=0.0)
    with pytest.raises(ValueError, match="features must be one of"):
        make_reward("pseudo-counts", SPACE, ACTIONS, features="learnt")
    with pytest.raises(ValueError, match="max_modulator"):
        make_reward("ngu", SPACE, ACTIONS, max_modulator=0.5)
