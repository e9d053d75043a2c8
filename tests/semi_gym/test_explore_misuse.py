"""``semi-explore`` misuse: exit 2 with a message naming the fix, before anything is written; help; curve."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("stable_baselines3")

from semi_gym.explore import build_parser, main  # noqa: E402
from semi_gym.outputs import curve_figure  # noqa: E402

FAST = ["--n-envs", "1", "--n-steps", "64", "--steps", "64", "--no-progress", "--quiet"]


@pytest.mark.parametrize("argv, words", [
    (["--env", "SEMI/Paddle-AV-v0", "--env-kwargs", json.dumps({"image_sise": 84})],
     ["image_sise", "did you mean 'image_size'", "Fix:"]),
    (["--env", "SEMI/FetchPush-RGBD-v0", "--env-kwargs", json.dumps({"image_sise": 84})],
     ["image_sise", "did you mean 'image_size'", "Fix:"]),
    (["--env", "SEMI/Paddle-AV-v0", "--reward", "semi-pa", "--reward-kwargs", json.dumps({"temprature": 1})],
     ["temprature", "did you mean 'temperature'", "Fix:"]),
    (["--env", "CartPole-v1"], ["Box observation space", "Dict", "Fix:"]),
    (["--env", "SEMI/Padle-AV-v0"], ["Unknown env id", "Did you mean 'SEMI/Paddle-AV-v0'", "Fix:"]),
    (["--env", "SEMI/Paddle-AV-v0", "--intrinsic-coef", "0", "--extrinsic-coef", "0"], ["reward of 0", "Fix:"]),
    (["--env", "SEMI/Paddle-AV-v0", "--intrinsic-coef", "nan"], ["finite"]),
    (["--env", "SEMI/Paddle-AV-v0", "--threads", "0"], ["--threads"]),
])
def test_bad_input_exits_2_with_the_fix_and_writes_nothing(tmp_path, capsys, argv, words):
    out = tmp_path / "run"
    assert main([*argv, "--out", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert "semi-explore: error:" in err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists()


def test_arcade_games_take_image_size_from_the_cli(tmp_path):
    from semi_gym.envs import make_vec_env

    venv = make_vec_env("SEMI/Paddle-AV-v0", 1, env_kwargs={"image_size": 80})
    assert venv.observation_space["image"].shape == (80, 80, 3)
    venv.close()


def test_help_has_a_text_for_every_option_and_no_misleading_defaults():
    parser = build_parser()
    text = parser.format_help()
    assert "(default: True)" not in text and "(default: False)" not in text and "(default: {})" not in text
    for action in parser._actions:
        assert action.help, action.option_strings
    assert "--threads" in text


def test_threads_default_is_one():
    from semi_gym.explore import parse_args

    assert parse_args([]).threads == 1
    assert parse_args(["--threads", "2"]).threads == 2


def _row(step, **values):
    return {"timesteps": float(step), "extrinsic_return": 1.0, **values}


def test_curve_single_iteration_and_signed_extrinsic():
    import matplotlib.pyplot as plt

    rows = [_row(256, **{"reward/perceptual": 0.5, "reward/total": 0.5, "reward/extrinsic_reward": -0.25,
                         "semi/alignment_accuracy": 0.3})]
    fig = curve_figure(rows, "extrinsic_return")
    try:
        lines = {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}
        assert all(ln.get_marker() not in (None, "", "None") for ln in lines.values())  # one point shows
        assert list(lines["extrinsic_reward"].get_ydata()) == [-0.25]  # signed, not |value|
        # the total is drawn beneath the component it equals, dashed
        assert lines["total"].get_zorder() < lines["perceptual"].get_zorder()
        assert lines["total"].get_linestyle() == "--" and lines["perceptual"].get_linestyle() == "-"
        x0, x1 = fig.axes[0].get_xlim()
        assert x0 < 256 < x1 and not math.isclose(x0, x1)
    finally:
        plt.close(fig)


def test_curve_colours_follow_the_names_and_small_values_get_a_log_axis():
    import matplotlib.pyplot as plt

    parts = {"reward/perceptual": 2.0, "reward/action": 1e-5, "reward/total": 1.5}
    figs = [curve_figure([_row(128, **parts)], "extrinsic_return"),
            curve_figure([_row(128, **dict(reversed(list(parts.items()))))], "extrinsic_return")]
    colours = [{line.get_label(): line.get_color() for line in fig.axes[1].get_lines()} for fig in figs]
    assert colours[0] == colours[1] and len(set(colours[0].values())) == 3
    assert figs[0].axes[1].get_yscale() == "log"  # all positive: no crowded symlog ticks around 0
    assert "total" in figs[0].axes[1].get_title()
    signed = curve_figure([_row(128, **{**parts, "reward/extrinsic_reward": -0.5})], "extrinsic_return")
    assert signed.axes[1].get_yscale() == "symlog"
    for fig in (*figs, signed):
        plt.close(fig)


def test_progress_counts_are_written_as_integers(tmp_path):
    import csv

    from semi_gym.explore import parse_args, run_explore

    out = tmp_path / "r"
    run_explore(parse_args(["--env", "SEMI/Paddle-AV-v0", "--reward", "random", "--steps", "256", "--n-envs", "2",
                            "--n-steps", "64", "--out", str(out), "--quiet", "--no-progress"]))
    with (out / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["iteration"], r["timesteps"]) for r in rows] == [("1", "128"), ("2", "256")]
    assert all(r["episodes"].isdigit() for r in rows)


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path):
    from semi_gym.outputs import write_csv, write_text

    text, table = tmp_path / "config.json", tmp_path / "progress.csv"
    write_text(text, "old")
    write_csv(table, [{"a": 1}])
    with pytest.raises(TypeError):
        write_text(text, None)  # fails inside the write
    with pytest.raises(ValueError):
        write_csv(table, [{"a": 1}, {"a": float("nan"), "b": object.__new__(_Unwritable)}])
    assert text.read_text() == "old" and table.read_text().splitlines() == ["a", "1"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "progress.csv"]


class _Unwritable:
    def __str__(self) -> str:
        raise ValueError("cannot be written")


@pytest.mark.parametrize("env", [["--env", "SEMI/Paddle-AV-v0"],
                                 ["--env", "SEMI/FetchPush-RGBD-v0", "--env-kwargs", '{"image_size": 32}']],
                         ids=["discrete", "continuous-bounded-mean"])
def test_ppo_on_no_reward_stays_the_policy_it_starts_as(tmp_path, env):
    """The control: on a reward of 0 every advantage is exactly 0, so no policy parameter moves
    (with a Box action space, through the default bounded-mean Gaussian too)."""
    import torch

    from semi_gym.explore import parse_args, run_explore

    args = [*env, "--reward", "none", "--n-envs", "2", "--n-steps", "64",
            "--batch-size", "64", "--quiet", "--no-progress"]
    start = run_explore(parse_args([*args, "--steps", "128", "--out", str(tmp_path / "a")])).model
    trained = run_explore(parse_args([*args, "--steps", "768", "--out", str(tmp_path / "b")])).model
    assert trained._n_updates > start._n_updates  # PPO did update, on advantages of exactly 0
    a, b = start.policy.state_dict(), trained.policy.state_dict()
    moved = [k for k in a if not torch.equal(a[k], b[k])]
    assert moved == [], moved
