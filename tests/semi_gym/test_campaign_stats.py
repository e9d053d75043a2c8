"""The campaign report's statistics: values on runs whose answer is known, and the report section."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rliable")

from semi_gym.campaign_stats import (  # noqa: E402
    campaign_stats,
    performance_profiles,
    run_scores,
    seeds_for_power,
    settling_window,
    stats_lines,
)


def _runs(rates: list[list[float]], episodes: float = 10.0) -> list[dict[str, np.ndarray]]:
    return [{"rate": np.asarray(r, float), "episodes": np.full(len(r), episodes)} for r in rates]


def test_run_scores_weigh_iterations_by_their_episodes_and_skip_empty_ones():
    rate = np.array([0.0, 1.0, math.nan, 0.5])
    scores = run_scores(rate, np.array([3.0, 1.0, 0.0, 4.0]))
    assert scores["all"] == pytest.approx((0 * 3 + 1 * 1 + 0.5 * 4) / 8)
    assert scores["last_quarter"] == pytest.approx(0.5)
    assert run_scores(rate, None)["all"] == pytest.approx(0.5)


def test_a_clear_gap_is_found_and_equal_rows_are_not():
    runs = {"semi-pa": _runs([[0.40] * 16, [0.42] * 16, [0.44] * 16]),
            "random": _runs([[0.10] * 16, [0.12] * 16, [0.14] * 16]),
            "twin": _runs([[0.40] * 16, [0.42] * 16, [0.44] * 16])}
    stats = campaign_stats(runs, reps=300)
    gap = stats["versus"]["random"]["all"]
    assert gap["difference"] == pytest.approx(0.30)
    assert gap["welch_p"] < 1e-3 and gap["difference_ci"][0] > 0.2
    assert gap["probability_of_improvement"] == 1.0 and gap["seeds_for_80_power"] == 2
    same = stats["versus"]["twin"]["all"]
    assert same["difference"] == pytest.approx(0.0) and same["probability_of_improvement"] == pytest.approx(0.5)
    assert same["seeds_for_80_power"] is None
    row = stats["rows"]["random"]["all"]
    assert row["mean"] == pytest.approx(0.12) and row["iqm_ci"][0] <= 0.12 <= row["iqm_ci"][1]
    assert row["episodes"] == 480 and row["episode_ci"][0] < 0.12 < row["episode_ci"][1]
    text = "\n".join(stats_lines(stats, "interaction_rate"))
    assert "| random | 3 | 0.120 / 0.120 |" in text and "P(semi-pa > row)" in text


def test_power_agrees_with_the_textbook_figure():
    # a gap of one std per row: about 17 seeds per row at alpha 0.05 and 80 % power
    assert seeds_for_power(1.0, 1.0, 1.0) in (17, 18)
    assert seeds_for_power(0.5, 1.0, 1.0) > seeds_for_power(1.0, 1.0, 1.0)


@settings(max_examples=20, deadline=None)
@given(st.floats(0.2, 2.0), st.floats(0.1, 1.0), st.floats(0.1, 1.0))
def test_power_falls_with_the_gap_and_rises_with_the_spread(diff, sd_a, sd_b):
    n = seeds_for_power(diff, sd_a, sd_b)
    assert n is not None and n >= 2
    assert seeds_for_power(diff * 2, sd_a, sd_b) <= n <= seeds_for_power(diff, sd_a * 2, sd_b * 2)


def test_the_rank_order_settles_where_the_rows_stop_crossing():
    a = [0.1] * 8 + [0.5] * 24  # below b in window 1, above from window 2 on
    b = [0.3] * 32
    assert settling_window({"a": _runs([a]), "b": _runs([b])}) == (2, 4)
    assert settling_window({"a": _runs([[0.5] * 32]), "b": _runs([b])}) == (1, 4)
    assert settling_window({"a": _runs([[0.5] * 7])}) is None


def test_a_report_without_rliable_says_so_instead_of_failing(monkeypatch, tmp_path):
    import sys

    from semi_gym.campaign import _stats_section

    monkeypatch.setitem(sys.modules, "rliable.library", None)  # an import that fails
    rows = [{"interaction_rate": 0.2, "episodes": 4.0}] * 8
    lines = _stats_section("g", "env", {"a": [(0, rows, {})], "b": [(0, rows, {})]}, "interaction_rate", {},
                           tmp_path / "profile.png")
    assert len(lines) == 2 and "need rliable, which could not be imported" in lines[0] and "semi-gym[stats]" in lines[0]
    assert not (tmp_path / "profile.png").exists()


@settings(max_examples=30, deadline=None)
@given(st.lists(st.lists(st.lists(st.floats(0, 5000, allow_subnormal=False), max_size=4), min_size=4, max_size=12),
                min_size=1, max_size=3))
def test_a_scores_interval_over_episodes_is_the_t_interval_of_the_pooled_episodes(seeds):
    # each seed's iterations hold the scores of the episodes that ended in them; the runs give only
    # each iteration's mean, count and spread, as progress.csv does
    from scipy import stats as sps

    def run(iterations: list[list[float]]) -> dict[str, np.ndarray]:
        return {"rate": np.array([np.mean(it) if it else math.nan for it in iterations]),
                "episodes": np.array([float(len(it)) for it in iterations]),
                "sd": np.array([np.std(it) if it else math.nan for it in iterations])}

    stats = campaign_stats({"a": [run(s) for s in seeds], "b": [run(s) for s in seeds]}, reference="a", reps=50)
    for part in ("all", "last_quarter"):
        pooled = [x for s in seeds for it in (s if part == "all" else s[len(s) - max(1, len(s) // 4):]) for x in it]
        row = stats["rows"]["b"][part]
        if len(pooled) < 2:
            assert row.get("episode_ci") is None
            continue
        assert row["episodes"] == len(pooled)
        sem = np.std(pooled, ddof=1) / math.sqrt(len(pooled))
        low, high = sps.t.interval(0.95, len(pooled) - 1, loc=np.mean(pooled), scale=sem) if sem > 0 else (np.mean(pooled),) * 2
        assert row["episode_ci"] == pytest.approx([low, high], rel=1e-6, abs=1e-6)


@settings(max_examples=30, deadline=None)
@given(st.dictionaries(st.sampled_from(["a", "b", "c"]),
                       st.lists(st.floats(-100, 100, allow_subnormal=False), min_size=1, max_size=6), min_size=1))
def test_a_performance_profile_is_each_rows_share_of_runs_above_tau(scores):
    prof = performance_profiles(scores, reps=50, points=11)
    every = [x for v in scores.values() for x in v]
    assert prof["tau"][0] == min(every) and prof["tau"][-1] == pytest.approx(max(every))
    for name, values in scores.items():
        row = prof["rows"][name]
        expected = [np.mean(np.asarray(values) > tau) for tau in prof["tau"]]
        assert row["fraction"] == pytest.approx(expected)
        assert row["fraction"][-1] == 0.0  # nothing is above the highest run
        assert all(lo <= f + 1e-9 and f <= hi + 1e-9 for lo, f, hi in zip(row["ci"][0], row["fraction"], row["ci"][1], strict=True))


def test_the_campaign_stats_carry_both_windows_profiles_and_skip_rows_without_a_score():
    stats = campaign_stats({"a": _runs([[0.3] * 8, [0.5] * 8]), "b": _runs([[math.nan] * 8])}, reference="a", reps=50)
    for part in ("all", "last_quarter"):
        assert set(stats["profiles"][part]["rows"]) == {"a"}
        assert stats["profiles"][part]["rows"]["a"]["fraction"][0] == 0.5  # one of two seeds above the lowest
