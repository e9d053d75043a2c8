"""The reward wrappers under RL libraries beyond SB3: TorchRL and skrl train PPO on an AV game and on Fetch,
tianshou trains DQN on an AV game.

TorchRL and skrl step the env under ``torch.no_grad()``, so these also check that the reward trains
whatever grad mode its caller is in; tianshou stores every info value in fixed-shape buffers, so
its test checks that the envs' infos keep their shapes. Each test is skipped when its library is
not installed (``pip install -e .[torchrl]`` / ``.[skrl]`` / ``.[tianshou]``).
"""

from __future__ import annotations

import pytest
from _examples import load_example


@pytest.mark.torchrl
@pytest.mark.parametrize("reward", ["semi", "rnd"])
def test_torchrl_ppo_trains_through_the_reward_wrapper(reward):
    pytest.importorskip("torchrl")
    stats = load_example("torchrl_ppo_semi").main([
        "--env-id", "SEMI/Paddle-AV-v0", "--reward", reward, "--total-frames", "256",
        "--frames-per-batch", "128", "--epochs", "1", "--minibatch", "64", "--reward-batch", "32",
    ])
    assert stats["frames"] == 256 and stats["ppo_updates"] == 4
    assert stats["reward_updates"] >= 256 // 32 - 1
    assert stats["policy_changed"]


@pytest.mark.skrl
@pytest.mark.parametrize("reward", ["semi", "icm"])
def test_skrl_ppo_trains_through_the_reward_wrapper(reward):
    pytest.importorskip("skrl")
    stats = load_example("skrl_ppo_semi").main([
        "--env-id", "SEMI/Paddle-AV-v0", "--reward", reward, "--timesteps", "256", "--rollouts", "64",
        "--epochs", "1", "--mini-batches", "2", "--reward-batch", "32",
    ])
    assert stats["timesteps"] == 256
    assert stats["reward_updates"] >= 256 // 32 - 1
    assert stats["policy_changed"]


FETCH = ["--env-id", "SEMI/FetchPush-RGBD-v0", "--reward", "semi-pa", "--env-kwargs", '{"image_size": 32}']


@pytest.mark.torchrl
def test_torchrl_ppo_on_fetch_box_actions():
    pytest.importorskip("torchrl")
    stats = load_example("torchrl_ppo_semi").main([
        *FETCH, "--total-frames", "256", "--frames-per-batch", "128", "--epochs", "1", "--minibatch", "64",
        "--reward-batch", "32",
    ])
    assert stats["frames"] == 256 and stats["reward_updates"] >= 256 // 32 - 1
    assert stats["policy_changed"]


@pytest.mark.skrl
def test_skrl_ppo_on_fetch_box_actions():
    pytest.importorskip("skrl")
    stats = load_example("skrl_ppo_semi").main([
        *FETCH, "--timesteps", "256", "--rollouts", "64", "--epochs", "1", "--mini-batches", "2",
        "--reward-batch", "32",
    ])
    assert stats["reward_updates"] >= 256 // 32 - 1
    assert stats["policy_changed"]


@pytest.mark.tianshou
def test_tianshou_dqn_trains_through_the_reward_wrapper_on_mazechase():
    """500 steps of MazeChase (its info holds the step's events) into tianshou's replay buffer."""
    pytest.importorskip("tianshou")
    stats = load_example("tianshou_dqn_semi").main([
        "--env-id", "SEMI/MazeChase-AV-v0", "--reward", "semi-pa", "--steps", "500", "--num-envs", "1",
        "--step-per-collect", "100", "--batch-size", "64",
    ])
    assert stats["steps"] == 500 and stats["dqn_updates"] == 5
    assert stats["reward_updates"] >= 1 and stats["policy_changed"]
    assert "pellet" in stats["events_stored"]  # the events went through the buffer
