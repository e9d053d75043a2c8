"""semi_reward driven from outside: bad mixing arguments, malformed batches, wrapper orders, files.

Each test stops a misuse with a clear error (naming the fix, before any state changes) or makes
the combination work.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from _semi_reward_envs import GridAV
from gymnasium import spaces

from semi_reward import (
    RND,
    SEMI,
    IntrinsicReward,
    IntrinsicRewardWrapper,
    VectorIntrinsicRewardWrapper,
    make_reward,
)
from semi_reward.persistence import DamagedFileError

SMALL = {"feature_dim": 8, "batch_size": 8, "learning_starts": 8, "train_freq": 8, "seed": 0}


def grid_env():
    return GridAV(episode_length=6)


def batch(n, rng=None, space=None):
    rng = np.random.default_rng(0) if rng is None else rng
    space = grid_env().observation_space if space is None else space
    out = {}
    for k, s in space.spaces.items():
        if s.dtype == np.uint8:
            out[k] = rng.integers(0, 256, (n, *s.shape)).astype(np.uint8)
        else:
            out[k] = rng.uniform(0, 1, (n, *s.shape)).astype(np.float32)
    return out


# ----------------------------------------------------------------------------- mixing arguments
@pytest.mark.parametrize("kwargs, words", [
    ({"intrinsic_coef": math.nan}, "intrinsic_coef must be a finite number >= 0"),
    ({"intrinsic_coef": -1.0}, "intrinsic_coef must be a finite number >= 0"),
    ({"extrinsic_coef": math.inf}, "extrinsic_coef must be a finite number >= 0"),
    ({"extrinsic_coef": -0.5}, "extrinsic_coef must be a finite number >= 0"),
    ({"clip": math.nan}, "clip must be a finite number > 0"),
    ({"clip": -1.0}, "clip must be a finite number > 0"),
    ({"intrinsic_coef": 0.0, "extrinsic_coef": 0.0}, "both 0"),
])
@pytest.mark.parametrize("wrapper", ["single", "vector"])
def test_bad_mixing_arguments_raise_naming_the_fix(kwargs, words, wrapper):
    env = grid_env()
    reward = RND(env.observation_space, env.action_space, **SMALL)
    with pytest.raises(ValueError, match=words) as info:
        if wrapper == "single":
            IntrinsicRewardWrapper(env, reward, **kwargs)
        else:
            VectorIntrinsicRewardWrapper(gym.vector.SyncVectorEnv([grid_env, grid_env]), reward, **kwargs)
    assert "Fix:" in str(info.value)
    assert reward.num_observed == 0


def test_sb3_wrapper_rejects_bad_mixing_arguments():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from semi_reward.sb3 import VecIntrinsicReward

    venv = DummyVecEnv([grid_env])
    with pytest.raises(ValueError, match="intrinsic_coef must be a finite"):
        VecIntrinsicReward(venv, RND(venv.observation_space, venv.action_space, **SMALL), intrinsic_coef=math.nan)


def test_valid_mixing_still_works():
    env = IntrinsicRewardWrapper(grid_env(), RND(grid_env().observation_space, grid_env().action_space, **SMALL),
                                 intrinsic_coef=0.5, extrinsic_coef=1.0, clip=3.0)
    env.reset(seed=0)
    _, r, *_ = env.step(0)
    assert np.isfinite(r)


# ----------------------------------------------------------------------------- malformed batches
@pytest.mark.parametrize("name", ["semi", "rnd", "icm", "disagreement", "she", "noisy-agents", "e3b", "re3", "ride",
                                  "ngu", "pseudo-counts"])
def test_score_checks_every_field_passed(name):
    env = grid_env()
    reward = make_reward(name, env.observation_space, env.action_space, **SMALL)
    rng = np.random.default_rng(1)
    with pytest.raises(ValueError, match="rows|batch size") as info:
        reward.score(batch(4, rng), np.zeros(4, int), batch(3, rng))
    assert "Fix:" in str(info.value)
    with pytest.raises(ValueError, match="rows"):
        reward.score(batch(3, rng), np.zeros(4, int), batch(3, rng))
    with pytest.raises(ValueError, match=r"Discrete actions must lie in \[0, 5\)"):
        reward.score(batch(3, rng), np.array([0, 1, 7]), batch(3, rng))
    with pytest.raises(ValueError, match="0 transitions"):
        reward.score(batch(0, rng), np.zeros(0, int), batch(0, rng))
    with pytest.raises(ValueError, match="0 transitions"):
        reward.observe(batch(0, rng), np.zeros(0, int), batch(0, rng))
    assert reward.num_observed == 0
    scores = reward.score(batch(3, rng), np.zeros(3, int), batch(3, rng))
    assert all(v.shape == (3,) for v in scores.values())


def test_buffer_smaller_than_batch_is_refused():
    env = grid_env()
    with pytest.raises(ValueError, match="buffer_size=4 is smaller than batch_size=8.*Fix:"):
        RND(env.observation_space, env.action_space, **{**SMALL, "buffer_size": 4})
    RND(env.observation_space, env.action_space, **{**SMALL, "buffer_size": 8})


# ----------------------------------------------------------------------------- wrapper orders
def test_dict_info_to_list_over_the_vector_wrapper():
    envs = gym.vector.SyncVectorEnv([grid_env, grid_env])
    reward = RND(envs.single_observation_space, envs.single_action_space, **{**SMALL, "train_freq": 4})
    envs = gym.wrappers.vector.DictInfoToList(VectorIntrinsicRewardWrapper(envs, reward))
    envs.reset(seed=0)
    trained = False
    for _ in range(12):
        _, _, _, _, infos = envs.step(envs.action_space.sample())
        assert isinstance(infos, list) and len(infos) == 2
        if "reward_metrics" in infos[0]:
            trained = True
            assert infos[0]["reward_metrics"]["rnd/updates"] == infos[1]["reward_metrics"]["rnd/updates"] >= 1
    assert trained


def test_vector_reward_metrics_are_per_env_arrays():
    envs = gym.vector.SyncVectorEnv([grid_env, grid_env])
    reward = RND(envs.single_observation_space, envs.single_action_space, **{**SMALL, "train_freq": 4})
    envs = VectorIntrinsicRewardWrapper(envs, reward)
    envs.reset(seed=0)
    for _ in range(8):
        _, _, _, _, infos = envs.step(envs.action_space.sample())
        if "reward_metrics" in infos:
            break
    m = infos["reward_metrics"]
    assert all(isinstance(v, np.ndarray) and v.shape == (2,) for v in m.values())
    assert infos["_reward_metrics"].tolist() == [True, True]
    assert float(m["rnd/updates"][0]) == envs.metrics["rnd/updates"]


def test_autoreset_below_the_single_wrapper():
    env = grid_env()
    reward = RND(env.observation_space, env.action_space, **SMALL)
    wrapped = IntrinsicRewardWrapper(gym.wrappers.Autoreset(env), reward)
    wrapped.reset(seed=0)
    ends = 0
    for _ in range(20):
        obs, r, term, trunc, info = wrapped.step(wrapped.action_space.sample())
        if term or trunc:
            ends += 1
            obs, r, term, trunc, info = wrapped.step(0)  # the autoreset step
            assert info["intrinsic_reward"] == 0.0 and r == 0.0
    assert ends >= 2
    assert reward.num_observed == 20  # the autoreset steps are not transitions


def test_step_after_episode_end_without_reset_names_the_fix():
    env = IntrinsicRewardWrapper(grid_env(), RND(grid_env().observation_space, grid_env().action_space, **SMALL))
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(0)
        done = term or trunc
    with pytest.raises(RuntimeError, match="after the episode ended.*Fix: call env.reset"):
        env.step(0)


def test_training_under_no_grad_and_inference_mode():
    env = grid_env()
    for ctx in (torch.no_grad, torch.inference_mode):
        for name in ("semi", "rnd", "icm", "disagreement"):
            reward = make_reward(name, env.observation_space, env.action_space, **SMALL)
            rng = np.random.default_rng(0)
            with ctx():
                m = reward.observe(batch(8, rng), rng.integers(0, 5, 8), batch(8, rng))
            assert m is not None and reward.num_updates >= 1, (ctx, name)


# ----------------------------------------------------------------------------- files
def trained(name="rnd", space=None, **kw):
    env = grid_env()
    space = env.observation_space if space is None else space
    reward = make_reward(name, space, env.action_space, **{**SMALL, **kw})
    rng = np.random.default_rng(0)
    reward.observe(batch(8, rng, space), rng.integers(0, 5, 8), batch(8, rng, space))
    return reward


def wrapper_for(reward):
    return IntrinsicRewardWrapper(grid_env(), reward)


def test_load_across_file_kinds_says_what_to_call(tmp_path):
    reward = trained()
    reward_file, wrapper_file = tmp_path / "r.pt", tmp_path / "w.pt"
    reward.save(reward_file)
    wrapper_for(reward).save(wrapper_file)
    other = wrapper_for(trained(seed=1))
    before = {k: v.clone() for k, v in other.reward.nets.state_dict().items()}
    with pytest.raises(ValueError, match=r"holds an intrinsic reward.*Fix: read it with .*IntrinsicReward.load"):
        other.load(reward_file)
    with pytest.raises(ValueError, match=r"holds an env wrapper.*Fix: read it with wrapper.load"):
        IntrinsicReward.load(wrapper_file)
    combined = make_reward("rnd+0.5*icm", grid_env().observation_space, grid_env().action_space, **SMALL)
    with pytest.raises(ValueError, match="combination.*Fix:"):
        combined.load_file(reward_file)
    with pytest.raises(ValueError, match="holds an intrinsic reward"):
        wrapper_for(combined).load(reward_file)
    assert all(torch.equal(before[k], v) for k, v in other.reward.nets.state_dict().items())
    # the right calls work
    assert isinstance(IntrinsicReward.load(reward_file), RND)
    other.load(wrapper_file)
    assert all(torch.equal(reward.nets.state_dict()[k], v) for k, v in other.reward.nets.state_dict().items())


def test_combined_reward_files_round_trip(tmp_path):
    space, acts = grid_env().observation_space, grid_env().action_space
    combined = make_reward("rnd+0.5*icm", space, acts, **SMALL)
    combined.save(tmp_path / "c.pt")
    back = IntrinsicReward.load(tmp_path / "c.pt")
    assert [n for n, _, _ in back.terms()] == [n for n, _, _ in combined.terms()]
    with pytest.raises(ValueError, match="single .*RND.*combination"):
        combined.load_file(_save(trained(), tmp_path))
    with pytest.raises(ValueError, match="holds a semi_reward.rewards.combined:CombinedReward"):
        trained().load_file(tmp_path / "c.pt")


def _save(reward, tmp_path):
    path = tmp_path / "single.pt"
    reward.save(path)
    return path


def test_damaged_files_are_refused(tmp_path):
    reward = trained()
    path = tmp_path / "r.pt"
    reward.save(path)
    data = path.read_bytes()
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    target = wrapper_for(trained(seed=1))
    wpath = tmp_path / "w.pt"
    wrapper_for(reward).save(wpath)
    before = {k: v.clone() for k, v in target.reward.nets.state_dict().items()}
    for bad in ("empty.pt", "cut.pt"):
        with pytest.raises(DamagedFileError, match="Fix:"):
            IntrinsicReward.load(tmp_path / bad)
        with pytest.raises(DamagedFileError):
            target.load(tmp_path / bad)
    # flip one byte inside the stored weights: the checksum catches it
    wdata = bytearray(wpath.read_bytes())
    w = reward.nets.state_dict()
    key = max(w, key=lambda k: w[k].numel())
    needle = w[key].contiguous().view(-1).view(torch.uint8).numpy().tobytes()[:64]
    at = bytes(wdata).find(needle)
    assert at > 0
    wdata[at + 3] ^= 0xFF
    (tmp_path / "flipped.pt").write_bytes(bytes(wdata))
    with pytest.raises(DamagedFileError, match="checksum"):
        target.load(tmp_path / "flipped.pt")
    assert all(torch.equal(before[k], v) for k, v in target.reward.nets.state_dict().items())
    with pytest.raises(DamagedFileError, match="not a file written by semi_reward"):
        torch.save({"weights": torch.ones(3)}, tmp_path / "other.pt")
        IntrinsicReward.load(tmp_path / "other.pt")


def test_file_for_another_observation_space_is_refused(tmp_path):
    small = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
                         "audio": spaces.Box(-1.0, 1.0, (256,), np.float32),
                         "state": spaces.Box(0.0, 1.0, (2,), np.float32)})
    big = spaces.Dict({**small.spaces, "image": spaces.Box(0, 255, (32, 32, 3), np.uint8)})
    trained("rnd", big).save(tmp_path / "big.pt")
    target = trained("rnd", small, seed=3)
    before = {k: v.clone() for k, v in target.nets.state_dict().items()}
    with pytest.raises(ValueError, match=r"saved for other observations \('image'.*Fix:"):
        target.load_file(tmp_path / "big.pt")
    with pytest.raises(ValueError, match="saved for other observations"):
        IntrinsicReward.load(tmp_path / "big.pt", observation_space=small)
    assert all(torch.equal(before[k], v) for k, v in target.nets.state_dict().items())


def test_other_options_are_refused_before_anything_changes(tmp_path):
    trained("rnd", feature_dim=16).save(tmp_path / "r16.pt")
    target = trained("rnd", seed=2)
    before = {k: v.clone() for k, v in target.nets.state_dict().items()}
    observed = target.num_observed
    with pytest.raises(ValueError, match="trained with feature_dim=16 \\(here 8\\).*Fix:"):
        target.load_file(tmp_path / "r16.pt")
    assert target.num_observed == observed
    assert all(torch.equal(before[k], v) for k, v in target.nets.state_dict().items())


def test_semi_file_round_trip(tmp_path):
    reward = trained("semi")
    reward.save(tmp_path / "s.pt")
    back = IntrinsicReward.load(tmp_path / "s.pt")
    assert isinstance(back, SEMI) and back.num_observed == reward.num_observed


@pytest.mark.parametrize("value", [math.nan, math.inf, -1.0])
def test_semi_action_weight_must_be_finite_and_non_negative(value):
    env = grid_env()
    with pytest.raises(ValueError, match="action_weight .* finite number >= 0"):
        SEMI(env.observation_space, env.action_space, action_weight=value, **SMALL)


@pytest.mark.parametrize("clip", [0, -1.0, math.nan, math.inf])
def test_normalizer_clip_must_be_finite_and_positive(clip):
    from semi_reward import RewardNormalizer

    with pytest.raises(ValueError, match="clip must be a finite number > 0"):
        RewardNormalizer(1, clip=clip)


def test_a_save_that_fails_halfway_keeps_the_previous_file(tmp_path, monkeypatch):
    """A full disk in the middle of a save: the previous checkpoint stays loadable, no temporary is left."""
    import errno
    import os

    reward = trained()
    path = tmp_path / "r.pt"
    reward.save(path)
    good = path.read_bytes()
    real_save = torch.save

    def disk_full(obj, f, *args, **kwargs):
        real_save(obj, f, *args, **kwargs)
        if isinstance(f, (str, os.PathLike)):  # how a save straight to the target path failed
            with open(f, "r+b") as opened:
                opened.truncate(100)
        else:
            f.truncate(100)  # what was written before the disk filled up
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_full)
    with pytest.raises(OSError, match="No space left"):
        trained(seed=1).save(path)
    with pytest.raises(OSError, match="No space left"):
        wrapper_for(trained(seed=1)).save(path)
    monkeypatch.setattr(torch, "save", real_save)
    assert path.read_bytes() == good and sorted(p.name for p in tmp_path.iterdir()) == ["r.pt"]
    IntrinsicReward.load(path)


def test_save_to_a_folder_or_a_missing_folder_names_the_fix(tmp_path):
    reward = trained()
    with pytest.raises(IsADirectoryError, match="it is a folder. Fix"):
        reward.save(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist. Fix"):
        reward.save(tmp_path / "nope" / "r.pt")


def test_step_after_close_is_refused_and_trains_nothing(tmp_path):
    """Every wrapper: after close() a step raises, and the reward has not learned from it."""
    space = GridAV()
    single = IntrinsicRewardWrapper(GridAV(), make_reward("icm", space.observation_space, space.action_space, seed=0))
    vector = VectorIntrinsicRewardWrapper(gym.vector.SyncVectorEnv([GridAV, GridAV]),
                                          make_reward("icm", space.observation_space, space.action_space, seed=0))
    for wrapper, act in ((single, lambda w: w.action_space.sample()), (vector, lambda w: w.action_space.sample())):
        wrapper.reset(seed=0)
        wrapper.step(act(wrapper))
        wrapper.close()
        seen = wrapper.reward.num_observed
        with pytest.raises(RuntimeError, match=r"after close\(\).*Fix: build a new"):
            wrapper.step(act(wrapper))
        assert wrapper.reward.num_observed == seen
        wrapper.save(tmp_path / "after_close.pt")  # what it learned is still there


def test_save_into_a_folder_that_cannot_be_written_names_the_fix(tmp_path, monkeypatch):
    import os

    import semi_reward.persistence as persistence

    monkeypatch.setattr(persistence.os, "access", lambda path, mode: mode != os.W_OK)  # root writes anywhere
    with pytest.raises(PermissionError, match="is not writable. Fix"):
        trained().save(tmp_path / "r.pt")
    assert list(tmp_path.iterdir()) == []
