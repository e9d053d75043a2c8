"""The examples run end to end on a few hundred steps (small sizes)."""

from __future__ import annotations

import json
import math

import pytest
from _examples import load_example


def test_cleanrl_ppo_semi_handles_next_step_autoreset():
    """40-step episodes, 2 envs, 2 iterations of 64 steps: the autoreset steps are left out.

    Per env, episodes end (truncated) at global steps 40, 81 and 122 (1-based; each is followed by
    one NEXT_STEP reset step that consumes no action), so the second iteration (steps 65-128)
    ends two episodes per env and holds two invalid reset steps per env.
    """
    example = load_example("cleanrl_ppo_semi")
    stats = example.main([
        "--env-id", "SEMI/Paddle-AV-v0", "--env-kwargs", json.dumps({"max_episode_steps": 40}),
        "--total-timesteps", "256", "--num-envs", "2", "--num-steps", "64", "--num-minibatches", "2",
        "--update-epochs", "1", "--feature-dim", "16", "--sync-every", "64",
        "--reward-kwargs", json.dumps({"batch_size": 32, "learning_starts": 32, "train_freq": 32}),
    ])
    assert stats["iteration"] == 2 and stats["global_step"] == 256
    assert stats["episodes"] == 4
    assert stats["valid_fraction"] == pytest.approx(1 - 4 / 128)
    assert math.isfinite(stats["extrinsic_return"])
    assert math.isfinite(stats["value_loss"]) and math.isfinite(stats["policy_loss"])
    for name in ("reward/perceptual", "reward/action"):
        assert math.isfinite(stats[name]) and stats[name] >= 0, name
    assert 0.0 <= stats["semi/alignment_accuracy"] <= 1.0


def test_cleanrl_agent_pi_r_matches_semi_contract():
    import gymnasium as gym
    import torch

    import semi_envs  # noqa: F401

    example = load_example("cleanrl_ppo_semi")
    env = gym.make("SEMI/Paddle-AV-v0")
    modalities = env.metadata["modalities"]
    agent = example.Agent(env.observation_space, env.action_space, modalities, 16, 0.25).eval()
    obs, _ = env.reset(seed=0)
    batch = {k: torch.as_tensor(obs[k])[None].repeat(3, *[1] * obs[k].ndim) for k in agent.keys}
    for mask in ([True, False], [False, True], [True, True]):
        probs = agent.pi_r(batch, torch.tensor(mask))
        assert probs.shape == (3, env.action_space.n)
        assert torch.allclose(probs.sum(-1), torch.ones(3), atol=1e-5)
    # SEMI's mask order -> the agent's order.
    assert example._reorder(torch.tensor([True, False]), [1, 0], 2).tolist() == [False, True]


def test_sb3_fetch_push_example(tmp_path):
    pytest.importorskip("stable_baselines3")
    example = load_example("sb3_fetch_push")
    out = example.main(["--steps", "100", "--n-envs", "1", "--n-steps", "50", "--image-size", "32",
                        "--sync-every", "50", "--save", str(tmp_path)])
    assert out["iterations"] == 2.0
    assert out["interaction_rate"] in (0.0, 1.0)  # one 50-step episode per iteration
    assert (tmp_path / "agent.zip").exists() and (tmp_path / "reward.pt").exists()
