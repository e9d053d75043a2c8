"""The ``semi-explore`` command (``semi_gym.explore``, ``python -m semi_gym``) on a few hundred steps."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import pytest

pytest.importorskip("stable_baselines3")

from semi_gym.explore import DEFAULT_ENV, DEFAULT_REWARD, main, parse_args, run_explore  # noqa: E402

# Small sizes: a few hundred steps, tiny networks, a reward that trains within the run.
SMALL = ["--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1", "--feature-dim", "16",
         "--no-progress", "--quiet",
         "--reward-kwargs", json.dumps({"batch_size": 32, "learning_starts": 32, "train_freq": 32})]


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_defaults_are_the_documented_small_job():
    cfg = parse_args([])
    assert (cfg.env, cfg.reward) == (DEFAULT_ENV, DEFAULT_REWARD)
    import gymnasium as gym

    import semi_envs  # noqa: F401

    assert DEFAULT_ENV in gym.registry
    cfg.validate()
    assert cfg.steps % (cfg.n_envs * cfg.n_steps) == 0
    assert str(cfg.out_dir()).startswith("runs")


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--steps", "10"], "less than one PPO iteration"),
        (["--extrinsic-coef", "-1"], ">= 0"),
        (["--modality-dropout", "2"], r"\[0, 1\]"),
        (["--sync-every", "0"], "positive"),
        (["--n-envs", "0"], "positive"),
    ],
)
def test_bad_options_are_clear_errors(argv, match):
    with pytest.raises(ValueError, match=match):
        parse_args(argv).validate()


def test_bad_json_and_modalities_are_rejected_by_the_parser(capsys):
    with pytest.raises(SystemExit):
        parse_args(["--env-kwargs", "{not json"])
    assert "JSON" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--modalities", "rgb"])
    assert "key=kind" in capsys.readouterr().err


def test_unknown_env_and_reward_exit_2_with_a_message(tmp_path, capsys):
    assert main(["--env", "SEMI/NoSuchGame-v0", "--out", str(tmp_path / "a"), *SMALL, "--steps", "128"]) == 2
    assert "Unknown env id" in capsys.readouterr().err
    assert main(["--reward", "semi-pa+nosuch", "--out", str(tmp_path / "b"), *SMALL, "--steps", "128"]) == 2
    err = capsys.readouterr().err
    assert "nosuch" in err


def test_module_form_prints_help():
    out = subprocess.run([sys.executable, "-m", "semi_gym", "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    assert "--reward" in out.stdout and "semi-explore" in out.stdout


def test_console_script_dispatches_one_run_or_a_campaign(tmp_path, capsys):
    from importlib.metadata import entry_points

    from semi_gym import commands

    eps = [ep for ep in entry_points(group="console_scripts") if ep.name == "semi-explore"]
    if not eps:
        pytest.skip("semi-gym is not installed (pip install -e .)")
    assert eps[0].load() is commands.main
    assert commands.main(["campaign", str(tmp_path / "missing.toml")]) == 2  # the campaign's own error
    assert "missing.toml" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # the single run's parser
        commands.main(["--no-such-option"])


def test_game_run_writes_every_output_and_hands_pi_r(tmp_path):
    out = tmp_path / "paddle"
    res = run_explore(parse_args(["--env", "SEMI/Paddle-AV-v0", "--out", str(out), "--steps", "256", *SMALL]))
    assert res.metric == "extrinsic_return"
    for name in ("progress.csv", "curve.png", "agent.zip", "reward.pt", "config.json"):
        assert (out / name).stat().st_size > 0, name
    rows = _rows(out / "progress.csv")
    assert [int(float(r["timesteps"])) for r in rows] == [128, 256]
    last = rows[-1]
    for col in ("reward/perceptual", "reward/action", "reward/intrinsic_reward", "semi/alignment_accuracy"):
        assert col in last and math.isfinite(float(last[col])), col
    assert float(last["reward/perceptual"]) > 0
    assert 0.0 <= float(last["semi/alignment_accuracy"]) <= 1.0
    assert "train/value_loss" in last  # PPO's losses of the previous update
    # pi_r is the agent's lagged policy (PolicySyncCallback), not SEMI's own head.
    assert res.reward.policy is not None
    # The agent and the reward model load back.
    from stable_baselines3 import PPO

    agent = PPO.load(out / "agent.zip", device="cpu")
    assert agent.observation_space.spaces.keys() == res.model.observation_space.spaces.keys()
    state = __import__("torch").load(out / "reward.pt", weights_only=False)
    assert state  # written by the wrapper (reward + normalizer)
    assert json.loads((out / "config.json").read_text())["steps"] == 256


def test_fetch_run_reports_interaction_rate_with_a_combined_reward(tmp_path):
    out = tmp_path / "fetch"
    argv = ["--env", "SEMI/FetchPush-RGBD-v0", "--env-kwargs", json.dumps({"image_size": 32}),
            "--reward", "semi-pa+disagreement", "--out", str(out), "--steps", "200",
            "--n-envs", "2", "--n-steps", "50", "--batch-size", "50", "--n-epochs", "1", "--feature-dim", "16",
            "--no-progress", "--quiet",
            "--reward-kwargs", json.dumps({"batch_size": 32, "learning_starts": 32, "train_freq": 50})]
    res = run_explore(parse_args(argv))
    assert res.metric == "interaction_rate"
    from semi_gym.policies import BoundedMeanPolicy

    assert isinstance(res.model.policy, BoundedMeanPolicy)  # the default: the mean cannot pass the bounds
    rows = _rows(out / "progress.csv")
    assert len(rows) == 2
    for row in rows:
        assert float(row["episodes"]) == 2.0  # 50-step episodes, 2 envs, 50 steps each per iteration
        assert float(row["interaction_rate"]) in (0.0, 0.5, 1.0)
    comps = [k for k in rows[-1] if k.startswith("reward/")]
    assert any("semi" in k and "perceptual" in k for k in comps), comps
    assert any("disagreement" in k for k in comps), comps


class _CountingEnv:
    """Factory for a tiny image + audio env: 8-step episodes, env reward 1 per step, and
    ``info["interaction"]`` True at step 3 of every second episode of each env copy."""

    @staticmethod
    def make():
        import gymnasium as gym
        import numpy as np
        from gymnasium import spaces

        class CountingEnv(gym.Env):
            metadata = {"modalities": {"image": "image", "audio": "audio"}, "render_modes": []}
            observation_space = spaces.Dict({"image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
                                             "audio": spaces.Box(-1.0, 1.0, (256,), np.float32)})
            action_space = spaces.Discrete(2)

            def __init__(self):
                self.episode = -1

            def _obs(self):
                return {"image": np.full((16, 16, 3), 10 * self.t, np.uint8),
                        "audio": np.full(256, 0.1 * self.t, np.float32)}

            def reset(self, *, seed=None, options=None):
                super().reset(seed=seed)
                self.episode += 1
                self.t = 0
                return self._obs(), {}

            def step(self, action):
                self.t += 1
                touch = self.episode % 2 == 1 and self.t == 3
                return self._obs(), 1.0, self.t >= 8, False, {"interaction": touch}

        return CountingEnv()


def test_metric_accounting_interaction_rate_and_env_return(tmp_path):
    import gymnasium as gym

    if "Test/Counting-v0" not in gym.registry:
        gym.register("Test/Counting-v0", entry_point=_CountingEnv.make)
    argv = ["--env", "Test/Counting-v0", "--out", str(tmp_path / "count"), "--steps", "128", "--n-envs", "2",
            "--n-steps", "32", "--batch-size", "64", "--n-epochs", "1", "--feature-dim", "8", "--no-progress",
            "--quiet", "--intrinsic-coef", "0.5",
            "--reward-kwargs", json.dumps({"batch_size": 16, "learning_starts": 16, "train_freq": 16})]
    res = run_explore(parse_args(argv))
    assert res.metric == "interaction_rate"
    from semi_gym.policies import BoundedMeanPolicy

    assert isinstance(res.model.policy, BoundedMeanPolicy)  # the default: the mean cannot pass the bounds
    for row in res.rows:
        assert row["episodes"] == 8  # 2 envs x 32 steps / 8-step episodes
        assert row["interaction_rate"] == 0.5  # every second episode touched
        assert row["extrinsic_return"] == 8.0  # the env's own return, not the intrinsic reward
        assert row["reward/extrinsic_reward"] == 1.0
