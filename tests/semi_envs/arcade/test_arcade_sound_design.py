"""Sound design across resets (``sound_design``) and the incongruity knob (``incongruity``, ``sound_dropout``)."""

from __future__ import annotations

import itertools
import pickle

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.arcade.audio import mix

ARCADE_IDS = sorted(
    i for i, spec in gym.registry.items()
    if i.startswith("SEMI/") and str(spec.entry_point).startswith("semi_envs.arcade.")
)
MULTI_SOUND_IDS = [i for i in ARCADE_IDS if i != "SEMI/Paddle-AV-v0"]  # Paddle has one sound
MAZE = "SEMI/MazeChase-AV-v0"
SPARSE, SPARSE_STEPS = {"SEMI/Rooms-AV-v0", "SEMI/Paddle-AV-v0"}, 1500  # random play seldom makes their (sounded) events: play longer


def _sound_rows(game) -> tuple[list[int | None], list[int]]:
    """(row of each event's sound in the bank, or None if silent; the distinct sound rows)."""
    names = [game.event_sounds.get(e, e if e in game.sounds else None) for e in game.events]
    first: dict[str, int] = {}
    for k, n in enumerate(names):
        if n is not None:
            first.setdefault(n, k)
    return [None if n is None else first[n] for n in names], sorted(first.values())


def _congruent_audio(game, counts: np.ndarray, i: int = 0) -> np.ndarray:
    """The audio env ``i``'s events would make without the knob."""
    rep, _ = _sound_rows(game)
    pooled = np.zeros((1, len(rep)), np.int64)
    for k, c in enumerate(counts.tolist()):
        if c and rep[k] is not None:
            pooled[0, rep[k]] += c
    return mix(pooled, game.bank[i : i + 1], game.sound_cap)[0]


def _occurrences(game, counts: np.ndarray) -> list[int]:
    """The event index of every occurrence with a sound in a step (one entry per occurrence)."""
    rep, _ = _sound_rows(game)
    return [k for k, c in enumerate(counts.tolist()) if rep[k] is not None for _ in range(c)]


def _play(env, steps: int, seed: int):
    """Random play with resets (no seed after the first): yields (obs, reward, info, counts)."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    game = env.unwrapped.game
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
        yield obs, reward, info, game.counts[0].copy()
        if term or trunc:
            env.reset()


# ------------------------------------------------------------------------------ sound design
@pytest.mark.parametrize("env_id", ARCADE_IDS)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**31 - 2))
def test_per_seed_sound_design_keeps_the_sounds_until_a_new_seed(env_id, seed):
    env = gym.make(env_id, sound_design="per_seed")
    game = env.unwrapped.game
    env.reset(seed=seed)
    bank = game.bank.copy()
    palettes = {game.palettes.tobytes()}
    for _ in range(3):
        env.reset()
        np.testing.assert_array_equal(game.bank, bank)  # same sounds ...
        palettes.add(game.palettes.tobytes())
    assert len(palettes) > 1, "... while the levels change"
    env.reset(seed=seed + 1)
    assert not np.array_equal(game.bank, bank), "another seed draws another sound design"
    env.reset(seed=seed)
    np.testing.assert_array_equal(game.bank, bank)


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_shared_sound_design_is_the_same_for_every_seed_and_env(env_id):
    banks = []
    for seed in (0, 1, 2**20):
        env = gym.make(env_id)  # sound_design="shared" is the default
        env.reset(seed=seed)
        banks.append(env.unwrapped.game.bank.copy())
        env.reset()
        np.testing.assert_array_equal(env.unwrapped.game.bank, banks[-1])
    assert all(np.array_equal(b, banks[0]) for b in banks)
    vec = gym.make_vec(env_id, num_envs=3)
    vec.reset(seed=7)
    for i in range(3):
        np.testing.assert_array_equal(vec.unwrapped.game.bank[i], banks[0][0])
    other = gym.make(env_id, sound_seed=1)
    other.reset(seed=0)
    assert not np.array_equal(other.unwrapped.game.bank, banks[0]), "another sound_seed, another design"


def test_shared_sound_design_an_event_sounds_the_same_in_every_episode():
    env = gym.make(MAZE, max_episode_steps=120)
    game = env.unwrapped.game
    pellet = game.event_index["pellet"]
    heard, episodes = [], set()
    episode = 0
    for obs, _, info, counts in _play(env, 1500, seed=4):
        if info["events"] == {"pellet"} and counts[pellet] == 1:
            heard.append(obs["audio"].copy())
            episodes.add(episode)
        episode += game.steps.item() >= 120 or info["lives"] <= 0
    assert len(episodes) >= 5 and len(heard) > 50
    assert all(np.array_equal(h, heard[0]) for h in heard)


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_per_level_sound_design_redraws_the_sounds_at_every_reset(env_id):
    env = gym.make(env_id, sound_design="per_level")
    game = env.unwrapped.game
    env.reset(seed=3)
    banks = [game.bank.copy()]
    for _ in range(3):
        env.reset()
        banks.append(game.bank.copy())
    assert all(not np.array_equal(a, b) for a, b in itertools.combinations(banks, 2))
    env.reset(seed=3)
    np.testing.assert_array_equal(game.bank, banks[0])


@pytest.mark.parametrize("design", ["shared", "per_seed"])
@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_the_sound_design_changes_the_sounds_only(env_id, design):
    """Same seed, two designs: the same palettes, levels, dynamics and random streams."""
    envs = [gym.make(env_id, sound_design=d, max_episode_steps=80) for d in (design, "per_level")]
    plays = [_play(e, 300, seed=8) for e in envs]
    differ = False
    for (oa, ra, ia, ca), (ob, rb, ib, cb) in zip(*plays, strict=True):
        np.testing.assert_array_equal(oa["image"], ob["image"])
        assert ra == rb and ia["events"] == ib["events"] and ia["lives"] == ib["lives"]
        np.testing.assert_array_equal(ca, cb)
        differ = differ or not np.array_equal(oa["audio"], ob["audio"])
    ga, gb = (e.unwrapped.game for e in envs)
    np.testing.assert_array_equal(ga._rstate, gb._rstate)
    assert ga.rngs[0].bit_generator.state == gb.rngs[0].bit_generator.state
    assert not np.array_equal(ga.bank, gb.bank) and (differ or env_id == "SEMI/Rooms-AV-v0")


def test_first_reset_without_seed_draws_the_sounds_once():
    env = gym.make(MAZE, sound_design="per_seed")
    game = env.unwrapped.game
    env.reset()
    bank = game.bank.copy()
    env.reset()
    np.testing.assert_array_equal(game.bank, bank)
    env.reset(seed=5)
    other = gym.make(MAZE, sound_design="per_seed")
    other.reset(seed=5)
    np.testing.assert_array_equal(game.bank, other.unwrapped.game.bank)


@pytest.mark.parametrize("design", ["shared", "per_seed", "per_level"])
def test_fixed_level_keeps_the_level_seeds_sounds(design):
    banks = []
    for seed in (1, 2):
        env = gym.make(MAZE, fixed_level=True, level_seed=5, sound_design=design)
        env.reset(seed=seed)
        env.reset()
        banks.append(env.unwrapped.game.bank.copy())
    ref = gym.make(MAZE, fixed_level=True, level_seed=5, sound_design="per_level")
    ref.reset(seed=0)
    for b in banks:
        np.testing.assert_array_equal(b, ref.unwrapped.game.bank)


@pytest.mark.parametrize("design", ["shared", "per_seed", "per_level"])
def test_vector_env_sound_design_is_the_single_envs(design):
    n, seed = 3, 20
    vec = gym.make_vec(MAZE, num_envs=n, sound_design=design)
    singles = [gym.make(MAZE, sound_design=design) for _ in range(n)]
    vec.reset(seed=seed)
    for i, s in enumerate(singles):
        s.reset(seed=seed + i)
        np.testing.assert_array_equal(vec.unwrapped.game.bank[i], s.unwrapped.game.bank[0])
    before = vec.unwrapped.game.bank.copy()
    vec.reset()
    for s in singles:
        s.reset()
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(vec.unwrapped.game.bank[i], s.unwrapped.game.bank[0])
    assert np.array_equal(vec.unwrapped.game.bank, before) == (design != "per_level")


# ------------------------------------------------------------------------------ incongruity knob
@pytest.mark.parametrize("env_id", MULTI_SOUND_IDS)
def test_full_incongruity_every_event_makes_another_events_sound(env_id):
    env = gym.make(env_id, incongruity=1.0, max_episode_steps=200)
    game = env.unwrapped.game
    rep, rows = _sound_rows(game)
    singles = checked = 0
    for obs, _, info, counts in _play(env, 8000, seed=2):
        if singles >= 20 and checked >= 60:
            break
        occ = _occurrences(game, counts)
        congruent = _congruent_audio(game, counts)
        assert info["incongruent"] == (not np.array_equal(obs["audio"], congruent))
        if not occ:
            assert info["incongruent"] is False
            continue
        if len(occ) == 1:  # one sound: it is one of the OTHER sounds, exactly
            own = rep[occ[0]]
            assert info["incongruent"] is True
            assert not np.array_equal(obs["audio"], game.bank[0, own])
            assert any(np.array_equal(obs["audio"], game.bank[0, r]) for r in rows if r != own)
            singles += 1
        if len(occ) <= 3:  # the mix of some choice of another sound for every occurrence
            options = [[r for r in rows if r != rep[k]] for k in occ]
            found = False
            for choice in itertools.product(*options):
                pooled = np.zeros((1, len(rep)), np.int64)
                for r in choice:
                    pooled[0, r] += 1
                if np.array_equal(obs["audio"], mix(pooled, game.bank[:1], game.sound_cap)[0]):
                    found = True
                    break
            assert found
            checked += 1
    assert singles >= 20 and checked >= singles


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_full_dropout_silences_every_event(env_id):
    env = gym.make(env_id, sound_dropout=1.0, max_episode_steps=200)
    game = env.unwrapped.game
    sounded = 0
    for obs, _, info, counts in _play(env, 8000, seed=3):
        if sounded >= 20:
            break
        assert not np.abs(obs["audio"]).any(), "every event sound is dropped"
        has_sound = bool(_occurrences(game, counts))
        assert info["incongruent"] is has_sound
        assert info["events"] == {e for k, e in enumerate(game.events) if counts[k]}
        sounded += has_sound
    assert sounded >= 20


@pytest.mark.parametrize(("p", "q"), [(0.3, 0.0), (0.0, 0.3), (0.2, 0.3)])
def test_rates_of_swapped_and_dropped_sounds(p, q):
    """One-sound steps over many envs: swapped ~ p, silent ~ q, flagged ~ p + q."""
    vec = gym.make_vec(MAZE, num_envs=32, incongruity=p, sound_dropout=q)
    game = vec.unwrapped.game
    rep, _ = _sound_rows(game)
    obs, _ = vec.reset(seed=1)
    rng = np.random.default_rng(0)
    n = swapped = dropped = flagged = 0
    for _ in range(250):
        obs, _, _, _, info = vec.step(rng.integers(5, size=32))
        for i in np.flatnonzero(info["event_counts"].sum(1) == 1):
            k = int(np.flatnonzero(info["event_counts"][i])[0])
            audio = obs["audio"][i]
            n += 1
            flagged += bool(info["incongruent"][i])
            if not np.abs(audio).any():
                dropped += 1
            elif not np.array_equal(audio, game.bank[i, rep[k]]):
                swapped += 1
    assert n >= 1000
    for got, want in ((swapped, p), (dropped, q), (flagged, p + q)):
        tol = 4.5 * np.sqrt(max(want * (1 - want), 0.01) / n)
        assert abs(got / n - want) < tol, (got / n, want, n)
    assert flagged == swapped + dropped


def test_swapped_sound_is_uniform_among_the_other_sounds():
    vec = gym.make_vec(MAZE, num_envs=32, incongruity=1.0)
    game = vec.unwrapped.game
    rep, rows = _sound_rows(game)
    pellet = game.event_index["pellet"]
    others = [r for r in rows if r != rep[pellet]]
    seen = dict.fromkeys(others, 0)
    obs, _ = vec.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(300):
        obs, _, _, _, info = vec.step(rng.integers(5, size=32))
        for i in np.flatnonzero((info["event_counts"].sum(1) == 1) & (info["event_counts"][:, pellet] == 1)):
            hits = [r for r in others if np.array_equal(obs["audio"][i], game.bank[i, r])]
            assert len(hits) == 1
            seen[hits[0]] += 1
    total = sum(seen.values())
    assert total >= 600
    expected = total / len(others)
    assert all(abs(c - expected) < 5 * np.sqrt(expected) for c in seen.values()), seen


@pytest.mark.parametrize("env_id", ARCADE_IDS)
def test_the_knob_changes_the_audio_only(env_id):
    """Same seed with and without the knob: same images, rewards, events and random streams."""
    knob = {"sound_dropout": 0.5} if env_id == "SEMI/Paddle-AV-v0" else {"incongruity": 0.4, "sound_dropout": 0.2}
    envs = [gym.make(env_id, max_episode_steps=80), gym.make(env_id, max_episode_steps=80, **knob)]
    flagged = 0
    steps = SPARSE_STEPS if env_id in SPARSE else 300
    for (oa, ra, ia, ca), (ob, rb, ib, cb) in zip(*(_play(e, steps, seed=6) for e in envs), strict=True):
        np.testing.assert_array_equal(oa["image"], ob["image"])
        assert ra == rb and ia["events"] == ib["events"] and ia["incongruent"] is False
        np.testing.assert_array_equal(ca, cb)
        if not ib["incongruent"]:
            np.testing.assert_array_equal(oa["audio"], ob["audio"])
        flagged += ib["incongruent"]
    ga, gb = (e.unwrapped.game for e in envs)
    np.testing.assert_array_equal(ga._rstate, gb._rstate)
    assert ga.rngs[0].bit_generator.state == gb.rngs[0].bit_generator.state
    assert flagged > 0


def _assert_vector_matches_singles(env_id, mode, seed, knob, n=3, steps=120, limit=40):
    steps = SPARSE_STEPS if env_id in SPARSE else steps
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=limit, autoreset_mode=mode, **knob)
    singles = [gym.make(env_id, max_episode_steps=limit, **knob) for _ in range(n)]
    obs, infos = vec.reset(seed=seed)
    assert infos["incongruent"].shape == (n,) and not infos["incongruent"].any()
    for i, s in enumerate(singles):
        so, si = s.reset(seed=seed + i)
        np.testing.assert_array_equal(obs["audio"][i], so["audio"])
        assert si["incongruent"] is False
    rng = np.random.default_rng(seed)
    pending = np.zeros(n, bool)
    flagged = ends = 0
    for _ in range(steps):
        a = rng.integers(vec.single_action_space.n, size=n)
        obs, rew, term, trunc, info = vec.step(a)
        assert info["incongruent"].dtype == bool and info["_incongruent"].all()
        for i, s in enumerate(singles):
            if pending[i]:  # NEXT_STEP: this step is env i's reset
                so, si = s.reset()
                sr, st_, sx = 0.0, False, False
            else:
                so, sr, st_, sx, si = s.step(int(a[i]))
            assert (bool(term[i]), bool(trunc[i]), float(rew[i])) == (st_, sx, sr)
            if mode == "SameStep" and (st_ or sx):
                final, finfo = info["final_obs"][i], info["final_info"]
                np.testing.assert_array_equal(final["audio"], so["audio"])
                np.testing.assert_array_equal(final["image"], so["image"])
                assert bool(finfo["incongruent"][i]) == si["incongruent"] and finfo["_incongruent"][i]
                assert finfo["events"][i] == si["events"]
                flagged += si["incongruent"]
                so, si = s.reset()
            np.testing.assert_array_equal(obs["image"][i], so["image"])
            np.testing.assert_array_equal(obs["audio"][i], so["audio"])
            assert bool(info["incongruent"][i]) == si["incongruent"]
            assert info["events"][i] == si["events"]
            flagged += si["incongruent"]
        pending = (term | trunc) if mode == "NextStep" else np.zeros(n, bool)
        ends += int((term | trunc).sum())
    assert ends >= n and flagged > 0


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
@pytest.mark.parametrize("env_id", ARCADE_IDS)
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**20), p=st.sampled_from([0.25, 0.6, 1.0]))
def test_vector_env_with_the_knob_replays_single_envs(env_id, mode, seed, p):
    knob = {"sound_dropout": p} if env_id == "SEMI/Paddle-AV-v0" else {"incongruity": p * 0.7, "sound_dropout": p * 0.3}
    _assert_vector_matches_singles(env_id, mode, seed, knob)


@settings(max_examples=40, deadline=None)
@given(
    data=st.data(),
    env_id=st.sampled_from(ARCADE_IDS),
    n=st.integers(2, 9),
    step=st.integers(1, 10**7),
    p=st.floats(0.0, 1.0),
)
def test_batched_and_scalar_mixing_are_bit_identical(data, env_id, n, step, p):
    """The vector env's mixing (_mix_perturbed) and the single env's (Python scalars) agree exactly."""
    cls = gym.make(env_id).unwrapped.game_class
    if env_id == "SEMI/Paddle-AV-v0":
        p = 0.0
    q = data.draw(st.floats(0.0, 1.0 - p), label="q")
    if p + q == 0:
        q = 0.5 * (1 - p)
    E = len(cls.events)
    counts = np.array(
        data.draw(st.lists(st.lists(st.sampled_from([0, 0, 0, 1, 1, 2, 4]), min_size=E, max_size=E), min_size=n, max_size=n)),
        np.int64,
    )
    batched = cls(n, incongruity=p, sound_dropout=q)
    batched.rngs = [np.random.default_rng(100 + i) for i in range(n)]
    batched.reset_envs(list(range(n)), [np.random.default_rng(i) for i in range(n)])
    batched.counts[:] = counts
    batched.steps[:] = step
    batched._mix_audio()
    for i in range(n):
        one = cls(1, incongruity=p, sound_dropout=q)
        one.rngs = [np.random.default_rng(100 + i)]
        one.reset_envs([0], [np.random.default_rng(i)])
        one.counts[0] = counts[i]
        one.steps[0] = step
        one._mix_audio()
        np.testing.assert_array_equal(one.audio[0], batched.audio[i])
        assert one.incongruent[0] == batched.incongruent[i]
        assert one.incongruent[0] == (not np.array_equal(one.audio[0], _congruent_audio(one, counts[i])))


def test_info_keys_and_types_with_the_knob_off():
    env = gym.make(MAZE)
    _, info = env.reset(seed=0)
    assert info["incongruent"] is False and info["events"] == set()
    for _ in range(50):
        _, _, _, _, info = env.step(1)
        assert info["incongruent"] is False and isinstance(info["events"], frozenset)
    vec = gym.make_vec(MAZE, num_envs=2)
    _, infos = vec.reset(seed=0)
    _, _, _, _, infos = vec.step(np.array([1, 2]))
    assert infos["incongruent"].shape == (2,) and infos["incongruent"].dtype == bool
    assert not infos["incongruent"].any() and infos["_incongruent"].all()
    assert "event_counts" in infos and "events" in infos


def test_knob_is_deterministic_and_pickles():
    kwargs = {"incongruity": 0.5, "sound_dropout": 0.2, "max_episode_steps": 60}
    a, b = gym.make(MAZE, **kwargs), gym.make(MAZE, **kwargs)
    for (oa, _, ia, _), (ob, _, ib, _) in zip(_play(a, 200, 9), _play(b, 200, 9), strict=True):
        np.testing.assert_array_equal(oa["audio"], ob["audio"])
        assert ia["incongruent"] == ib["incongruent"]
    a.reset(seed=4)
    for t in range(30):
        a.step(t % 5)
    clone = pickle.loads(pickle.dumps(a))
    rng = np.random.default_rng(0)
    flagged = 0
    for _ in range(200):
        act = int(rng.integers(5))
        ra, rb = a.step(act), clone.step(act)
        np.testing.assert_array_equal(ra[0]["audio"], rb[0]["audio"])
        assert ra[4] == rb[4]
        flagged += ra[4]["incongruent"]
        if ra[2] or ra[3]:
            a.reset()
            clone.reset()
            np.testing.assert_array_equal(a.unwrapped.game.bank, clone.unwrapped.game.bank)
    assert flagged > 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"incongruity": -0.1}, r"incongruity=-0.1 must be in \[0, 1\]"),
        ({"incongruity": 1.5}, r"incongruity=1.5 must be in \[0, 1\]"),
        ({"sound_dropout": 2}, r"sound_dropout=2 must be in \[0, 1\]"),
        ({"incongruity": float("nan")}, r"incongruity=nan must be in \[0, 1\]"),
        ({"incongruity": "0.3"}, "incongruity='0.3' must be a number"),
        ({"sound_dropout": None}, "sound_dropout=None must be a number"),
        ({"sound_dropout": True}, "sound_dropout=True must be a number"),
        ({"incongruity": [0.1]}, "incongruity=.* must be a number"),
        ({"incongruity": 0.7, "sound_dropout": 0.5}, "sum must be <= 1; lower one of them"),
        ({"sound_design": "per_reset"}, "sound_design='per_reset' is not one of"),
        ({"sound_design": 1}, "sound_design=1 is not one of"),
        ({"sound_seed": -1}, "sound_seed=-1 must be an int >= 0"),
        ({"sound_seed": 1.5}, "sound_seed=1.5 must be an int >= 0"),
    ],
)
@pytest.mark.parametrize("vector", [False, True])
def test_bad_knob_options_raise_at_make(kwargs, match, vector):
    with pytest.raises(ValueError, match=match):
        if vector:
            gym.make_vec(MAZE, num_envs=2, **kwargs)
        else:
            gym.make(MAZE, **kwargs)


def test_incongruity_needs_two_sounds():
    with pytest.raises(ValueError, match="only|distinct event sound.*use sound_dropout="):
        gym.make("SEMI/Paddle-AV-v0", incongruity=0.1)
    env = gym.make("SEMI/Paddle-AV-v0", sound_dropout=0.3)  # dropout alone is fine
    env.reset(seed=0)
