"""The reward probe (semi_gym.probe): statistics, collection, the command line and its outputs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from semi_gym.probe import auc, collect, comparisons, main


@given(scores=st.lists(st.integers(0, 5), min_size=2, max_size=30), data=st.data())
def test_auc_is_the_pairwise_win_rate(scores, data):
    flags = data.draw(st.lists(st.booleans(), min_size=len(scores), max_size=len(scores)))
    s, f = np.array(scores, float), np.array(flags)
    pos, neg = s[f], s[~f]
    if pos.size == 0 or neg.size == 0:
        assert np.isnan(auc(s, f))
        return
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    assert auc(s, f) == pytest.approx(wins / (pos.size * neg.size))


def test_collect_marks_autoreset_steps_and_reads_event_flags():
    roll = collect("SEMI/MazeChase-AV-v0", 400, 4, seed=0, env_kwargs={"max_episode_steps": 30, "incongruity": 0.5})
    assert roll.actions.shape[:2] == (100, 4) and roll.obs["image"].shape[:2] == (101, 4)
    # episodes of 30 steps: NEXT_STEP autoreset inserts one fake step after each, never a real transition
    assert (~roll.valid).sum(0).tolist() == [3, 3, 3, 3]
    assert not roll.valid[30].any() and roll.valid[29].all()
    obs, actions, nxt, flags = roll.transitions()
    assert len(actions) == roll.valid.sum() and set(flags) >= {"audible", "event", "incongruent"}
    silent = np.abs(nxt["audio"]).max(1) == 0
    np.testing.assert_array_equal(flags["audible"], ~silent)
    assert not (flags["incongruent"] & ~flags["event"]).any()  # only event steps can be incongruent
    comps = comparisons(flags, min_count=1)
    assert "audible vs silent" in comps
    flagged, pool = comps["incongruent vs congruent"]
    np.testing.assert_array_equal(pool, flags["event"] & (flags["audible"] | flags["incongruent"]))
    assert flagged.sum() > 10 and (pool & ~flagged).sum() > 10


def test_fetch_flags_from_the_vector_infos():
    from semi_gym.probe import GRIPPER_AWAY, record_flags

    flags: dict = {}
    info = {"object_moved": [True, False, False], "gripper_in_view": [True, False, True],
            "gripper_travel": [0.0, GRIPPER_AWAY, GRIPPER_AWAY - 1e-6], "episode_interaction": [False, True, False]}
    record_flags(flags, info, 1, 2, 3)
    assert flags["object moved"][1].tolist() == [True, False, False]
    assert flags["gripper out of view"][1].tolist() == [False, True, False]
    assert flags["gripper away"][1].tolist() == [False, True, False]
    assert flags["after touch"][1].tolist() == [False, True, False]
    assert not flags["gripper away"][0].any()  # other steps untouched


def test_probe_quick_writes_tables_and_resumes(tmp_path, capsys):
    args = ["--env", "SEMI/MazeChase-AV-v0", "--rewards", "semi-pa,rnd", "--quick", "--out", str(tmp_path),
            "--env-kwargs", '{"incongruity": 0.3}']
    assert main(args) == 0
    rows = list(csv.DictReader((tmp_path / "probe.csv").open()))
    runs = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert {r["reward"] for r in runs} == {"semi-pa", "rnd"}
    semi = next(r for r in runs if r["reward"] == "semi-pa")
    assert int(semi["gradient_steps"]) >= 1 and 0 <= float(semi["alignment_accuracy"]) <= 1
    assert {r["component"] for r in rows if r["reward"] == "semi-pa"} == {"perceptual", "action", "total"}
    assert all(0.0 <= float(r["auc"]) <= 1.0 for r in rows)
    assert (tmp_path / "probe.png").stat().st_size > 10_000
    capsys.readouterr()
    assert main(args) == 0  # finished parts are kept, not recomputed
    assert capsys.readouterr().out.count("done before, kept") == 2
    saved = json.loads((tmp_path / "probe.json").read_text())
    assert saved["config"]["env_kwargs"] == {"incongruity": 0.3} and len(saved["runs"]) == 2


@pytest.mark.parametrize("bad", [["--num-envs", "0"], ["--scripted", "2"], ["--rewards", ","]])
def test_probe_bad_options_exit_2(bad, capsys):
    assert main(["--quick", *bad]) == 2
    assert "error" in capsys.readouterr().err  # on stderr, as every command


def test_stacked_rollout_matches_frame_stack_observation():
    import gymnasium as gym

    import semi_envs  # noqa: F401

    roll = collect("SEMI/Paddle-AV-v0", 80, 1, seed=3, env_kwargs={"max_episode_steps": 12}).stacked(3)
    env = gym.wrappers.FrameStackObservation(gym.make("SEMI/Paddle-AV-v0", max_episode_steps=12), 3)
    env.action_space.seed(3)
    obs, _ = env.reset(seed=3)
    t = 0
    while t < roll.actions.shape[0]:
        np.testing.assert_array_equal(roll.obs["image"][t, 0], obs["image"])
        np.testing.assert_array_equal(roll.obs["audio"][t, 0], obs["audio"])
        obs, _, term, trunc, _ = env.step(roll.actions[t, 0])
        t += 1
        if term or trunc:  # the vector env's fake reset step
            np.testing.assert_array_equal(roll.obs["image"][t, 0], obs["image"])  # the final observation
            obs, _ = env.reset()
            t += 1


@pytest.mark.slow
def test_fetch_default_view_ranks_the_moved_block_as_the_view_study_did(tmp_path):
    """The view study's ordering at the default view, seed 0, at its budget (10,000 + 2,000 steps,
    30 % scripted reaches): SEMI(P)'s r^p ranks the steps with the block moved above the rest,
    Disagreement's ranks them below. At 4,000 training steps the order is reversed (SEMI(P) 0.36,
    Disagreement 0.52 on seed 0): SEMI's cross-modal model needs the study's budget. About 2.5 min
    on one core; ``.ci/run`` runs it."""
    from semi_gym.probe import ProbeConfig, run_probe

    res = run_probe(ProbeConfig(env="SEMI/FetchPush-RGBD-v0", rewards=["semi-p", "disagreement"], seeds=[0],
                                train_steps=10_000, heldout_steps=2_000, scripted=0.3, out=str(tmp_path)),
                    echo=lambda *_: None)
    auc = {(r["reward"], r["component"]): r["auc"] for r in res["rows"] if r["comparison"] == "object moved"}
    assert auc[("semi-p", "perceptual")] > 0.52
    assert auc[("semi-p", "perceptual")] > auc[("disagreement", "total")] + 0.1
