"""CombinedReward and make_reward: parsing, routing, per-term normalization in wrappers, errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st

import semi_reward
from semi_reward import ICM, RND, SEMI, CombinedReward, Disagreement, IntrinsicReward, make_reward
from semi_reward.registry import available_rewards, parse_spec, register_reward, unregister_reward

IMG = spaces.Box(0, 255, (16, 16, 3), np.uint8)
AUD = spaces.Box(-1.0, 1.0, (256,), np.float32)
SPACE = spaces.Dict({"image": IMG, "audio": AUD})
ACT = spaces.Discrete(3)
SMALL = {"feature_dim": 16, "batch_size": 8, "learning_starts": 8, "train_freq": 8, "seed": 0}
CANONICAL = ["semi-p", "semi-pa", "icm", "icm-random", "disagreement", "rnd"]


def batch(n, seed=0):
    rng = np.random.default_rng(seed)
    return {"image": rng.integers(0, 256, (n, 16, 16, 3)).astype(np.uint8),
            "audio": rng.uniform(-1, 1, (n, 256)).astype(np.float32)}


# ------------------------------------------------------------------ parsing
def test_parse_forms():
    assert parse_spec("semi-pa+disagreement") == [("semi-pa", 1.0), ("disagreement", 1.0)]
    assert parse_spec("0.5*icm+semi-p") == [("icm", 0.5), ("semi-p", 1.0)]
    assert parse_spec(" RND ") == [("rnd", 1.0)]
    assert parse_spec("semi + 2 * curiosity") == [("semi-pa", 1.0), ("icm", 2.0)]
    assert parse_spec("1e-2*icm-random+.5*rnd") == [("icm-random", 0.01), ("rnd", 0.5)]


@given(st.lists(st.tuples(st.sampled_from(CANONICAL), st.floats(1e-3, 1e3), st.booleans()),
                min_size=1, max_size=6, unique_by=lambda t: t[0]),
       st.sampled_from(["", " ", "  "]))
def test_parse_round_trip(terms, pad):
    spec = f"{pad}+{pad}".join(name if not weighted else f"{w!r}{pad}*{pad}{name}" for name, w, weighted in terms)
    assert parse_spec(spec) == [(name, w if weighted else 1.0) for name, w, weighted in terms]


@pytest.mark.parametrize("spec, match", [
    ("icm+rdn", r"unknown reward 'rdn'.*did you mean 'rnd'"),
    ("curiousity", r"unknown reward 'curiousity'.*Known rewards"),
    ("-1*icm", r"negative.*Fix"),
    ("semi-pa+-0.5*disagreement", r"negative"),
    ("0*rnd", r"is 0.*drop it"),
    ("nan*rnd", r"finite"),
    ("inf*icm", r"finite"),
    ("icm+", r"ends with '\+'"),
    ("+icm", r"cannot parse"),
    ("icm++rnd", r"cannot parse"),
    ("icm rnd", r"expected '\+'"),
    ("2*", r"cannot parse"),
    ("", r"non-empty"),
    ("icm+curiosity", r"appears twice.*2\*icm"),
])
def test_parse_errors_name_the_fix(spec, match):
    with pytest.raises(ValueError, match=match):
        parse_spec(spec)


def test_registry_names_and_custom_rewards():
    names = available_rewards()
    assert set(CANONICAL) <= set(names) and {"semi", "curiosity"} <= set(names)
    register_reward("rnd-full", RND, defaults={"update_proportion": 1.0}, description="RND on all samples")
    try:
        r = make_reward("rnd-full", SPACE, ACT, **SMALL)
        assert isinstance(r, RND) and r.update_proportion == 1.0
        with pytest.raises(ValueError, match="already registered"):
            register_reward("rnd-full", RND)
    finally:
        unregister_reward("rnd-full")
    with pytest.raises(ValueError, match="built-in"):
        unregister_reward("rnd")
    with pytest.raises(ValueError, match="lowercase"):
        register_reward("My Reward", RND)


# ------------------------------------------------------------------ building
@pytest.mark.parametrize("spec, cls, attrs", [
    ("semi-p", SEMI, {"use_action": False}),
    ("semi-pa", SEMI, {"use_action": True}),
    ("semi", SEMI, {"use_action": True}),
    ("icm", ICM, {"random_features": False}),
    ("curiosity", ICM, {"random_features": False}),
    ("icm-random", ICM, {"random_features": True}),
    ("disagreement", Disagreement, {"ensemble_size": 5}),
    ("rnd", RND, {"update_proportion": 0.25}),
])
def test_single_name_returns_the_reward_itself(spec, cls, attrs):
    r = make_reward(spec, SPACE, ACT, **SMALL)
    assert type(r) is cls
    for k, v in attrs.items():
        assert getattr(r, k) == v


def test_combination_terms_kwargs_and_seeds():
    r = make_reward("semi-pa+0.5*disagreement", SPACE, ACT, temperature=0.2, term_kwargs={"disagreement": {"ensemble_size": 3}},
                    **SMALL)
    assert isinstance(r, CombinedReward) and r.name == "semi-pa+disagreement"
    (n1, w1, semi), (n2, w2, dis) = r.terms()
    assert (n1, w1, n2, w2) == ("semi-pa", 1.0, "disagreement", 0.5)
    assert isinstance(semi, SEMI) and isinstance(dis, Disagreement)
    assert semi.temperature == 0.2 and dis.ensemble_size == 3  # temperature went to SEMI only
    assert (semi.seed, dis.seed) == (0, 1)
    weighted_single = make_reward("0.5*rnd", SPACE, ACT, **SMALL)
    assert isinstance(weighted_single, CombinedReward) and weighted_single.terms()[0][1] == 0.5
    with pytest.raises(TypeError, match="temprature"):
        make_reward("icm+rnd", SPACE, ACT, temprature=0.1)
    with pytest.raises(ValueError, match="not a term"):
        make_reward("icm", SPACE, ACT, term_kwargs={"rnd": {}})


def test_env_without_needed_modalities_is_a_clear_error():
    image_only = spaces.Dict({"image": IMG})
    with pytest.raises(ValueError, match=r"'semi-pa'.*at least 2 modalities.*'rnd'"):
        make_reward("rnd+semi-pa", image_only, ACT)
    assert isinstance(make_reward("rnd", image_only, ACT, **SMALL), RND)  # baselines need one
    with pytest.raises(TypeError, match=r"'icm'.*Dict"):
        make_reward("icm", IMG, ACT)
    with pytest.raises(ValueError, match=r"'semi-p'.*at least 2"):
        make_reward("semi-p", SPACE, ACT, modalities={"image": "image"})


# ------------------------------------------------------------------ CombinedReward behaviour
def test_score_reports_every_component_and_weighted_total():
    r = make_reward("semi-pa+0.5*icm+2*rnd", SPACE, ACT, **SMALL)
    o, n, a = batch(8, 1), batch(8, 2), np.arange(8) % 3
    scores = r.score(o, a, n)
    assert set(scores) == {"semi-pa/perceptual", "semi-pa/action", "semi-pa/total", "icm/forward_error",
                           "icm/total", "rnd/prediction_error", "rnd/total", "total"}
    expected = scores["semi-pa/total"] + 0.5 * scores["icm/total"] + 2 * scores["rnd/total"]
    np.testing.assert_allclose(scores["total"], expected, rtol=1e-5)
    for name, _, term in r.terms():
        np.testing.assert_allclose(term.score(o, a, n)["total"], scores[f"{name}/total"], rtol=1e-5)


def test_observe_trains_every_term_and_bad_batches_change_nothing():
    r = make_reward("icm+rnd", SPACE, ACT, **SMALL)
    o, n, a = batch(8, 1), batch(8, 2), np.arange(8) % 3
    metrics = r.observe(o, a, n)
    assert {"icm/loss", "icm/inverse_loss", "rnd/loss", "rnd/updates"} <= set(metrics)
    assert all(term.num_observed == 8 for _, _, term in r.terms())
    bad = {k: v.copy() for k, v in o.items()}
    bad["audio"][3, 0] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        r.observe(bad, a, n)  # RND stores only next_obs, but ICM rejects obs: nothing may change
    assert all(term.num_observed == 8 and len(term.buffer) == 8 for _, _, term in r.terms())
    assert {"icm/observed", "rnd/observed"} <= set(r.metrics)


def test_same_class_terms_get_their_own_names_and_metrics():
    a = SEMI(SPACE, ACT, use_action=False, **SMALL)
    b = SEMI(SPACE, ACT, **SMALL)
    combo = CombinedReward([("semi-p", a, 1.0), ("semi-pa", b, 0.5)])
    assert [n for n, _, _ in combo.terms()] == ["semi-p", "semi-pa"]
    combo.observe(batch(8), np.zeros(8, np.int64), batch(8, 3))
    keys = set(combo.metrics)
    assert "semi-p/observed" in keys and "semi-pa/observed" in keys and not any(k.startswith("semi/") for k in keys)
    auto = CombinedReward([(RND(SPACE, ACT, seed=0), 1.0), (RND(SPACE, ACT, seed=1), 1.0)])
    assert [n for n, _, _ in auto.terms()] == ["rnd", "rnd-2"]


def test_combined_errors():
    rnd = RND(SPACE, ACT, seed=0)
    with pytest.raises(ValueError, match="at least one"):
        CombinedReward([])
    with pytest.raises(ValueError, match="negative"):
        CombinedReward([(rnd, -1.0)])
    with pytest.raises(ValueError, match="finite"):
        CombinedReward([(rnd, float("nan"))])
    with pytest.raises(TypeError, match="IntrinsicReward"):
        CombinedReward([("not a reward", 1.0)])
    other = RND(spaces.Dict({"image": IMG}), ACT)
    with pytest.raises(ValueError, match="same env"):
        CombinedReward([(rnd, 1.0), (other, 1.0)])


def test_save_load_round_trip(tmp_path):
    r = make_reward("semi-pa+0.5*disagreement", SPACE, ACT, **SMALL)
    o, n, a = batch(8, 1), batch(8, 2), np.arange(8) % 3
    r.observe(o, a, n)
    r.observe(n, a, o)
    r.save(tmp_path / "combo.pt")
    loaded = IntrinsicReward.load(tmp_path / "combo.pt")
    assert isinstance(loaded, CombinedReward) and repr(loaded) == repr(r)
    assert [(nm, w, type(t)) for nm, w, t in loaded.terms()] == [(nm, w, type(t)) for nm, w, t in r.terms()]
    for key, value in r.score(o, a, n).items():
        np.testing.assert_allclose(loaded.score(o, a, n)[key], value, rtol=1e-5)
    assert loaded.num_observed == 16
    wrong = make_reward("icm+rnd", SPACE, ACT, **SMALL)
    with pytest.raises(ValueError, match="terms"):
        wrong.load_state_dict(r.state_dict())


# ------------------------------------------------------------------ in the wrappers
class _AVEnv(gym.Env):
    """Tiny image + audio env: a bright square moves with the action; a tone plays when it hits a wall."""

    metadata = {"modalities": {"image": "image", "audio": "audio"}}

    def __init__(self):
        self.observation_space = SPACE
        self.action_space = ACT
        self.pos = 0

    def _obs(self):
        img = np.zeros((16, 16, 3), np.uint8)
        img[6:10, self.pos:self.pos + 4] = 255
        t = np.arange(256) / 256
        audio = (0.5 * np.sin(2 * np.pi * 20 * t) * (self.pos in (0, 12))).astype(np.float32)
        return {"image": img, "audio": audio}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = int(self.np_random.integers(0, 13))
        return self._obs(), {}

    def step(self, action):
        self.pos = int(np.clip(self.pos + (int(action) - 1) * 2, 0, 12))
        return self._obs(), 1.0, False, False, {}


def test_vector_wrapper_reports_every_component_and_normalizes_terms_apart():
    envs = gym.vector.SyncVectorEnv([_AVEnv, _AVEnv])
    envs = semi_reward.VectorIntrinsicRewardWrapper(envs, "semi-pa+disagreement")
    envs.reset(seed=0)
    for _ in range(3):
        _, r, _, _, infos = envs.step(envs.action_space.sample())
    comps = infos["reward_components"]
    assert {"semi-pa/perceptual", "semi-pa/action", "disagreement/ensemble_variance", "disagreement/total"} <= set(comps)
    assert r.shape == (2,) and np.isfinite(r).all()
    norms = envs.mixer.normalizers
    assert set(norms) == {"semi-pa", "disagreement"}  # one running normalizer per term


def test_single_env_wrapper_accepts_a_spec():
    env = semi_reward.IntrinsicRewardWrapper(_AVEnv(), "0.5*icm+rnd")
    env.reset(seed=0)
    _, r, _, _, info = env.step(2)
    assert {"icm/forward_error", "rnd/prediction_error"} <= set(info["reward_components"])
    assert np.isfinite(r)


# ------------------------------------------------------------------ score_and_observe
@pytest.mark.parametrize("train_on", ["replay", "new"])
def test_score_and_observe_equals_score_then_observe_per_part(train_on):
    """A combination's score_and_observe is each part's (fused where the part fuses), merged as score() merges."""
    kwargs = {**SMALL, "train_on": train_on}
    combo = make_reward("0.5*icm+disagreement", SPACE, ACT, **kwargs)
    # make_reward seeds term i with seed + i
    parts = [make_reward(n, SPACE, ACT, **{**kwargs, "seed": i}) for i, n in enumerate(("icm", "disagreement"))]
    rng = np.random.default_rng(1)
    for step in range(3):
        o, n = batch(16, seed=2 * step), batch(16, seed=2 * step + 1)
        a = rng.integers(0, 3, 16)
        scores, metrics = combo.score_and_observe(o, a, n)
        expected = [p.score_and_observe(o, a, n) for p in parts]
        for name, (s, _) in zip(("icm", "disagreement"), expected, strict=True):
            for c, v in s.items():
                np.testing.assert_allclose(scores[f"{name}/{c}"], v, rtol=1e-6)
        np.testing.assert_allclose(scores["total"], 0.5 * expected[0][0]["total"] + expected[1][0]["total"], rtol=1e-5)
        assert (metrics is None) == all(m is None for _, m in expected)
    assert combo.num_observed == 48 and combo.num_updates > 0


def test_score_and_observe_rejects_a_bad_batch_before_any_part_stores():
    combo = make_reward("icm+rnd", SPACE, ACT, **SMALL)
    o, n = batch(8), batch(8, seed=1)
    bad = {**n, "audio": n["audio"].copy()}
    bad["audio"][3, 7] = np.nan
    with pytest.raises(ValueError, match="NaN|nan|finite"):
        combo.score_and_observe(o, np.zeros(8, np.int64), bad)
    assert [r.num_observed for _, _, r in combo.terms()] == [0, 0]
