"""``semi-explore --backend rllib`` on a local Ray instance: env runners for every ``SEMI/`` id, short
runs on an AV game and on Fetch RGB-D, the output files, and checkpoint -> restore -> the same rewards."""

from __future__ import annotations

import copy
import csv
import importlib.util
import json
import math
import os

import numpy as np
import pytest
import torch

pytest.importorskip("ray.rllib")
pytestmark = pytest.mark.rllib

import gymnasium as gym  # noqa: E402
import ray  # noqa: E402
from ray.rllib.algorithms.algorithm import Algorithm  # noqa: E402
from ray.rllib.core import DEFAULT_MODULE_ID  # noqa: E402
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner  # noqa: E402
from ray.tune.registry import register_env  # noqa: E402

import semi_envs  # noqa: E402
from semi_gym.explore import ExploreConfig, main, run_explore  # noqa: E402
from semi_gym.ray_cluster import LOOPBACK_ADDRESS, init_local_ray  # noqa: E402
from semi_gym.rllib_backend import (  # noqa: E402
    ENV_NAME,
    PerEnvSeed,
    build_algorithm_config,
    local_reward_module,
    make_env,
    probe_env,
)

SMALL_REWARD = {"batch_size": 32, "learning_starts": 32, "train_freq": 32}
HAS = {"ALE": importlib.util.find_spec("ale_py") is not None,
       "VizDoom": importlib.util.find_spec("vizdoom") is not None}


def _small(env: str, **kw) -> ExploreConfig:
    base = dict(env=env, reward="semi-pa", steps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=1,
                feature_dim=16, reward_kwargs=SMALL_REWARD, backend="rllib", num_env_runners=1,
                progress=False, verbose=0)
    base.update(kw)
    return ExploreConfig(**base)


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    init_local_ray(1, num_cpus=2)
    register_env(ENV_NAME, make_env)
    yield
    ray.shutdown()


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_local_ray_instance_advertises_loopback_only():
    import ipaddress

    @ray.remote(num_cpus=1)
    def where() -> str:
        return ray.util.get_node_ip_address()

    gcs_host = ray.get_runtime_context().gcs_address.rsplit(":", 1)[0]
    addresses = {n["NodeManagerAddress"] for n in ray.nodes()} | {gcs_host, ray.get(where.remote())}
    assert addresses == {LOOPBACK_ADDRESS}
    assert ipaddress.ip_address(LOOPBACK_ADDRESS).is_loopback


def _ids():
    for env_id in semi_envs.registered_ids():
        family = next((f for f in HAS if f"-{f}-" in env_id), None)
        marks = [pytest.mark.skip(reason=f"{family} not installed")] if family and not HAS[family] else []
        yield pytest.param(env_id, id=env_id, marks=marks)


@pytest.mark.parametrize("env_id", list(_ids()))
def test_every_semi_id_samples_on_an_env_runner(env_id):
    config = _small(env_id, num_env_runners=0)
    obs_space, act_space, meta = probe_env(config)
    algo_config = build_algorithm_config(config, obs_space, act_space, meta).env_runners(num_envs_per_env_runner=2)
    runner = SingleAgentEnvRunner(config=algo_config, worker_index=1)
    try:
        episodes = runner.sample(num_timesteps=6, random_actions=False)
        assert sum(len(e) for e in episodes) >= 6
        first = episodes[0].get_observations(0)
        assert obs_space.contains(first)
    finally:
        runner.stop()


def test_each_runner_and_env_gets_its_own_seed():
    env = gym.make("CartPole-v1")
    seeds = {PerEnvSeed(env, 7, w).derived_seed(7 + w + i) for w in range(4) for i in range(4)}
    assert len(seeds) == 16
    assert PerEnvSeed(env, 7, 1).derived_seed(9) == PerEnvSeed(env, 7, 1).derived_seed(9)
    assert PerEnvSeed(env, 8, 1).derived_seed(10) != PerEnvSeed(env, 7, 1).derived_seed(9)


def test_av_game_run_writes_the_sb3_backends_files(tmp_path):
    result = run_explore(_small("SEMI/Paddle-AV-v0", out=str(tmp_path)))
    for name in ("progress.csv", "curve.png", "config.json", "reward.pt", "checkpoint"):
        assert (tmp_path / name).exists(), name
    rows = _rows(tmp_path / "progress.csv")
    assert len(rows) == 2 and result.metric == "extrinsic_return"
    for col in ("iteration", "timesteps", "time_s", "episodes", "interaction_rate", "extrinsic_return",
                "reward/perceptual", "reward/action", "reward/total", "reward/intrinsic_reward",
                "reward/extrinsic_reward", "semi/alignment_accuracy", "semi/alignment_chance", "train/policy_loss"):
        assert col in rows[-1], col
    assert int(float(rows[-1]["timesteps"])) >= 256
    assert float(rows[-1]["reward/perceptual"]) > 0
    assert 0.0 <= float(rows[-1]["semi/alignment_accuracy"]) <= 1.0
    assert json.loads((tmp_path / "config.json").read_text())["backend"] == "rllib"
    from semi_reward import IntrinsicReward

    assert IntrinsicReward.load(tmp_path / "reward.pt").num_observed == result.reward.num_observed


def test_fetch_rgbd_run_reports_the_interaction_rate(tmp_path):
    result = run_explore(_small("SEMI/FetchPush-RGBD-v0", steps=128, out=str(tmp_path)))
    assert result.metric == "interaction_rate"
    last = result.rows[-1]
    assert last["episodes"] >= 2 and 0.0 <= last["interaction_rate"] <= 1.0
    assert math.isfinite(last["semi/alignment_accuracy"])


def test_cli_flags_reach_the_backend(tmp_path):
    code = main(["--backend", "rllib", "--env", "SEMI/Paddle-AV-v0", "--steps", "128", "--n-steps", "32",
                 "--num-env-runners", "0", "--num-envs-per-runner", "4", "--batch-size", "64", "--n-epochs", "1",
                 "--feature-dim", "16", "--reward", "rnd", "--reward-kwargs", json.dumps(SMALL_REWARD),
                 "--no-progress", "--quiet", "--out", str(tmp_path)])
    assert code == 0
    rows = _rows(tmp_path / "progress.csv")
    assert len(rows) == 1 and int(float(rows[0]["timesteps"])) >= 128  # 1 iteration = 4 envs x 32 steps
    assert "rnd/loss" in rows[0]


def test_checkpoint_restores_the_reward_model(tmp_path):
    config = _small("SEMI/Paddle-AV-v0", num_env_runners=0, n_steps=32)
    algo = build_algorithm_config(config, *probe_env(config)).build_algo()
    try:
        algo.train()
        algo.save_to_path(str(tmp_path / "ckpt"))
        restored = Algorithm.from_checkpoint(str(tmp_path / "ckpt"))
        try:
            episodes = algo.env_runner.sample(num_timesteps=48, force_reset=True)
            a, b = local_reward_module(algo), local_reward_module(restored)
            assert a.num_transitions == b.num_transitions > 0
            pa, pb = (x.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped() for x in (algo, restored))
            for _ in range(2):
                np.testing.assert_array_equal(a.relabel(copy.deepcopy(episodes), pa),
                                              b.relabel(copy.deepcopy(episodes), pb))
        finally:
            restored.stop()
    finally:
        algo.stop()


def test_a_stopped_run_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    """SIGINT after iteration 1: the run checkpoints and stops; ``resume`` restores the learner and the
    reward model exactly (their states equal the saved ones) and goes on to the run's end."""
    import signal

    import semi_gym.rllib_backend as backend
    from semi_gym.run_config import Interrupted

    def small(out):
        return _small("SEMI/Paddle-AV-v0", num_env_runners=0, n_steps=32, steps=3 * 2 * 32, checkpoint_every=2,
                      resume=True, out=str(out))

    calls = []
    reward_values = backend._reward_values

    def stop_after_first(algo):
        calls.append(1)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return reward_values(algo)

    monkeypatch.setattr(backend, "_reward_values", stop_after_first)
    with pytest.raises(Interrupted, match="iteration 1: checkpoint"):
        run_explore(small(tmp_path))
    monkeypatch.setattr(backend, "_reward_values", reward_values)
    saved = torch.load(tmp_path / "checkpoint" / "state.pt", weights_only=False)
    assert len(saved["rows"]) == 1 and not (tmp_path / "curve.png").exists()

    config = small(tmp_path)
    algo = build_algorithm_config(config, *probe_env(config)).build_algo()
    try:
        algo.restore_from_path(str(tmp_path / "checkpoint" / "algorithm"))
        restored = local_reward_module(algo)
        reference = Algorithm.from_checkpoint(str(tmp_path / "checkpoint" / "algorithm"))
        try:
            a, b = restored.state(), local_reward_module(reference).state()
            assert a["counters"] == b["counters"] and a["counters"]["num_transitions"] == 64
            pa, pb = (x.learner_group._learner.module[DEFAULT_MODULE_ID].unwrapped().state_dict()
                      for x in (algo, reference))
            assert all(torch.equal(pa[k], pb[k]) for k in pa)
        finally:
            reference.stop()
    finally:
        algo.stop()

    result = run_explore(small(tmp_path))
    rows = _rows(tmp_path / "progress.csv")
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    assert float(rows[0]["reward/total"]) == pytest.approx(saved["rows"][0]["reward/total"])
    assert int(float(rows[-1]["timesteps"])) >= 192 and (tmp_path / "curve.png").exists()
    assert result.reward.num_observed > 64
