"""The statistics of a campaign's table, with the field's own tools: rliable (Agarwal et al., NeurIPS
2021: interquartile mean with stratified bootstrap confidence intervals, probability of
improvement, performance profiles) and ``scipy.stats`` (Welch's t-test, binomial intervals, the
noncentral t for power).

For each row (a reward) of a group and env, over its seeds, on two scores per run: the metric over
all iterations and over the last quarter (weighted by the episodes that ended in each iteration
where a run gives them: the interaction rate is a share of episodes, a score a mean over episodes):

* mean, IQM and std over seeds, with a 95 % stratified-bootstrap CI of the IQM over seeds, and a
  95 % interval over episodes (all seeds' episodes pooled): Wilson's for the interaction rate, and
  Student's t for a per-episode score whose runs give each iteration's spread (``sd``);
* against the reference row (SEMI(PA) by default): the difference of the means with Welch's 95 % CI
  and two-sided p-value, rliable's probability of improvement P(reference > row) with its CI, and the
  seeds per row that a two-sided Welch test at alpha 0.05 would need for 80 % power at the gap and
  spreads seen (``-`` where the gap is 0 or a spread unknown);
* the rank order's settling window: the first window of 8 iterations after which the order of the
  rows' means over seeds (per window) never changes again;
* each row's performance profile (rliable): the share of its runs whose score is above a threshold
  tau, over a grid of taus spanning every run's score, with a 95 % bootstrap CI per tau.

Example:
    >>> import numpy as np
    >>> runs = {"a": [{"rate": np.full(16, 0.30), "episodes": np.full(16, 10.0)},
    ...               {"rate": np.full(16, 0.34), "episodes": np.full(16, 10.0)}],
    ...         "b": [{"rate": np.full(16, 0.10), "episodes": np.full(16, 10.0)},
    ...               {"rate": np.full(16, 0.14), "episodes": np.full(16, 10.0)}]}
    >>> stats = campaign_stats(runs, reference="a", reps=200, seed=0)
    >>> round(stats["rows"]["b"]["all"]["mean"], 3), round(stats["versus"]["b"]["all"]["difference"], 3)
    (0.12, 0.2)
    >>> stats["versus"]["b"]["all"]["probability_of_improvement"]
    1.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["PROFILE_POINTS", "WINDOW", "campaign_stats", "performance_profiles", "run_scores", "seeds_for_power",
           "settling_window", "stats_lines"]

#: iterations per window of the rank order's settling point
WINDOW = 8
#: thresholds on a performance profile's grid
PROFILE_POINTS = 101


def run_scores(rate: np.ndarray, episodes: np.ndarray | None) -> dict[str, float]:
    """A run's metric over all iterations and over the last quarter (episode-weighted with ``episodes``)."""
    rate = np.asarray(rate, float)
    weights = np.ones_like(rate) if episodes is None else np.asarray(episodes, float)
    ok = np.isfinite(rate) & (weights > 0)

    def mean(sl: slice) -> float:
        r, w = rate[sl][ok[sl]], weights[sl][ok[sl]]
        return float(np.sum(r * w) / np.sum(w)) if w.sum() > 0 else math.nan

    n = len(rate)
    return {"all": mean(slice(0, n)), "last_quarter": mean(slice(n - max(1, n // 4), n))}


def seeds_for_power(diff: float, sd_a: float, sd_b: float, alpha: float = 0.05, power: float = 0.8,
                    most: int = 10_000) -> int | None:
    """Seeds per row for a two-sided Welch test at ``alpha`` to find ``diff`` with ``power``, given
    the two rows' seed stds (noncentral t; ``None`` without a gap or a spread)."""
    from scipy import stats

    var = sd_a**2 + sd_b**2
    if not (math.isfinite(diff) and math.isfinite(var)) or diff == 0 or var == 0:
        return None
    # the normal approximation is a lower bound: start just below it, then step up on the exact test
    approx = (stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)) ** 2 * var / diff**2
    for n in range(max(2, int(approx) - 2), most + 1):
        se = math.sqrt(var / n)
        df = (var / n) ** 2 / ((sd_a**2 / n) ** 2 / (n - 1) + (sd_b**2 / n) ** 2 / (n - 1))
        crit = stats.t.ppf(1 - alpha / 2, df)
        nc = abs(diff) / se
        far_tail = stats.nct.cdf(-crit, df, nc)  # the wrong-sign rejections: ~0, and nan where scipy underflows
        if stats.nct.sf(crit, df, nc) + (far_tail if math.isfinite(far_tail) else 0.0) >= power:
            return n
    return None


def settling_window(runs: Mapping[str, Sequence[Mapping[str, np.ndarray]]]) -> tuple[int, int] | None:
    """``(first, windows)``: the first 8-iteration window (1-based) from which the rows' rank order
    stays the same, of ``windows`` whole windows (``None`` with fewer than 2 rows or 8 iterations)."""
    n = min(len(r["rate"]) for seeds in runs.values() for r in seeds)
    windows = n // WINDOW
    if windows == 0 or len(runs) < 2:
        return None
    orders = []
    for w in range(windows):
        sl = slice(w * WINDOW, (w + 1) * WINDOW)
        means = {name: np.nanmean([run_scores(r["rate"][sl], r.get("episodes")[sl] if r.get("episodes") is not None
                                              else None)["all"] for r in seeds]) for name, seeds in runs.items()}
        orders.append(tuple(sorted(means, key=lambda k: (-np.nan_to_num(means[k], nan=-np.inf), k))))
    first = windows - 1
    while first > 0 and orders[first - 1] == orders[-1]:
        first -= 1
    return first + 1, windows


def campaign_stats(runs: Mapping[str, Sequence[Mapping[str, np.ndarray]]], reference: str = "semi-pa",
                   reps: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Statistics of one group and env: ``runs`` maps each row (reward) to its seeds' runs, each
    ``{"rate": per-iteration metric, "episodes": per-iteration episode counts or None}``, and for a
    per-episode score (not a share) ``"sd"``: the std of each iteration's episodes (ddof 0).

    Returns ``{"rows": {row: {"all"|"last_quarter": {...}}}, "versus": {row: {...}}, "settling_window": k,
    "profiles": {"all"|"last_quarter": ...}}`` (profiles: :func:`performance_profiles`).
    """
    from rliable import library as rly
    from rliable import metrics
    from scipy import stats

    np.random.seed(seed)  # rliable's bootstrap draws from numpy's global generator
    out: dict[str, Any] = {"rows": {}, "versus": {}, "settling_window": settling_window(runs),
                           "reference": reference, "bootstrap_reps": reps}
    scores = {name: {part: np.array([run_scores(r["rate"], r.get("episodes"))[part] for r in seeds])
                     for part in ("all", "last_quarter")} for name, seeds in runs.items() if seeds}
    for name, parts in scores.items():
        out["rows"][name] = {}
        for part, values in parts.items():
            values = values[np.isfinite(values)]
            row: dict[str, Any] = {"seeds": int(len(values)), "mean": float(np.mean(values)) if len(values) else math.nan,
                                   "std": float(np.std(values, ddof=1)) if len(values) > 1 else math.nan}
            if len(values):
                point, interval = rly.get_interval_estimates({name: values[:, None]}, metrics.aggregate_iqm, reps=reps)
                row["iqm"] = float(np.ravel(point[name])[0])
                row["iqm_ci"] = [float(v) for v in np.ravel(interval[name])]
            episodes, interval = _episode_interval(runs[name], part)
            if episodes:
                row["episodes"], row["episode_ci"] = episodes, interval
            out["rows"][name][part] = row
    for name in (scores if reference in scores else ()):
        if name == reference:
            continue
        out["versus"][name] = {}
        for part in ("all", "last_quarter"):
            a, b = (scores[k][part][np.isfinite(scores[k][part])] for k in (reference, name))
            entry: dict[str, Any] = {"difference": float(np.mean(a) - np.mean(b)) if len(a) and len(b) else math.nan}
            if len(a) > 1 and len(b) > 1:
                test = stats.ttest_ind(a, b, equal_var=False)
                ci = test.confidence_interval(0.95)
                entry.update(welch_p=float(test.pvalue), difference_ci=[float(ci.low), float(ci.high)],
                             seeds_for_80_power=seeds_for_power(entry["difference"], float(np.std(a, ddof=1)),
                                                                float(np.std(b, ddof=1))))
            if len(a) and len(b):
                pair = {"poi": (a[:, None], b[:, None])}
                point, interval = rly.get_interval_estimates(pair, metrics.probability_of_improvement, reps=reps)
                entry["probability_of_improvement"] = float(np.ravel(point["poi"])[0])
                entry["probability_of_improvement_ci"] = [float(v) for v in np.ravel(interval["poi"])]
            out["versus"][name][part] = entry
    # last: the profiles draw from the same global generator, and must not shift the bootstraps above
    out["profiles"] = {part: performance_profiles({name: parts[part] for name, parts in scores.items()}, reps=reps)
                       for part in ("all", "last_quarter")}
    return out


def performance_profiles(scores: Mapping[str, Sequence[float]], reps: int = 2000,
                         points: int = PROFILE_POINTS) -> dict[str, Any]:
    """rliable's run-score distributions: per row, the share of its runs scoring above each tau.

    The taus span every row's runs (lowest to highest score), so each profile falls from 1 to 0
    across the grid; the CI is rliable's percentile bootstrap over the row's runs (non-finite
    scores are left out; a row without one is left out).

    Example:
        >>> prof = performance_profiles({"a": [0.1, 0.3, 0.5], "b": [0.2, 0.2, 0.25]}, reps=100, points=7)
        >>> [round(t, 2) for t in prof["tau"]]
        [0.1, 0.17, 0.23, 0.3, 0.37, 0.43, 0.5]
        >>> [round(v, 2) for v in prof["rows"]["a"]["fraction"]]
        [0.67, 0.67, 0.67, 0.33, 0.33, 0.33, 0.0]
    """
    from rliable import library as rly

    finite = {name: np.asarray(v, float)[np.isfinite(np.asarray(v, float))] for name, v in scores.items()}
    finite = {name: v for name, v in finite.items() if len(v)}
    if not finite:
        return {"tau": [], "rows": {}}
    every = np.concatenate(list(finite.values()))
    taus = np.linspace(every.min(), every.max(), points if every.max() > every.min() else 1)
    fraction, ci = rly.create_performance_profile({n: v[:, None] for n, v in finite.items()}, taus, reps=reps)
    return {"tau": [float(t) for t in taus],
            "rows": {n: {"fraction": [float(f) for f in fraction[n]],
                         "ci": [[float(c) for c in bound] for bound in ci[n]]} for n in finite}}


def _episode_interval(seeds: Sequence[Mapping[str, np.ndarray]], part: str) -> tuple[int, list[float] | None]:
    """All seeds' episodes of the part pooled: their number and the 95 % interval of their mean
    (Wilson's for a share, Student's t from the iterations' means and spreads for a score)."""
    from scipy import stats

    counts, means, sds = [], [], []
    for r in seeds:
        if r.get("episodes") is None:
            return 0, None
        rate = np.asarray(r["rate"], float)
        sl = slice(len(rate) - max(1, len(rate) // 4), len(rate)) if part == "last_quarter" else slice(None)
        eps = np.asarray(r["episodes"], float)[sl]
        sd = np.asarray(r["sd"], float)[sl] if r.get("sd") is not None else np.zeros_like(eps)
        ok = np.isfinite(rate[sl]) & (eps > 0)
        if r.get("sd") is not None:
            ok &= np.isfinite(sd)
        counts.append(eps[ok]), means.append(rate[sl][ok]), sds.append(sd[ok])
    n, m, sd = (np.concatenate(v) for v in (counts, means, sds))
    total = int(round(float(n.sum())))
    if total == 0:
        return 0, None
    if all(r.get("sd") is None for r in seeds):  # a share of episodes
        ci = stats.binomtest(int(round(float(np.sum(m * n)))), total).proportion_ci(0.95, method="wilson")
        return total, [float(ci.low), float(ci.high)]
    if any(r.get("sd") is None for r in seeds) or total < 2:
        return total, None
    mean = float(np.sum(m * n) / total)
    var = float(np.sum(n * (sd**2 + (m - mean) ** 2)) / (total - 1))  # the pooled episodes' sample variance
    half = float(stats.t.ppf(0.975, total - 1) * math.sqrt(var / total))
    return total, [mean - half, mean + half]


def _ci(values: Sequence[float] | None) -> str:
    return f"[{values[0]:.3f}, {values[1]:.3f}]" if values else "-"


def stats_lines(stats: Mapping[str, Any], metric: str) -> list[str]:
    """The statistics as Markdown tables (the campaign report's section)."""
    ref = stats["reference"]
    lines = [f"Per row, over seeds: mean, IQM with its 95 % stratified-bootstrap CI (rliable, "
             f"{stats['bootstrap_reps']} resamples), std; over episodes: the 95 % interval of all seeds' "
             f"episodes pooled (Wilson for a share, t for a score). `{metric}` over all iterations / over the last quarter.", "",
             "| reward | seeds | mean | IQM [95 % CI] | std | over episodes [95 % CI] |", "|---|---:|---|---|---|---|"]
    for name, parts in stats["rows"].items():
        cells = []
        for key in ("mean", "iqm", "std"):
            cells.append(" / ".join(f"{parts[p].get(key, math.nan):.3f}" + (f" {_ci(parts[p].get('iqm_ci'))}"
                                    if key == "iqm" else "") for p in ("all", "last_quarter")))
        eps = " / ".join(_ci(parts[p].get("episode_ci")) + f" (n {parts[p].get('episodes', 0)})" for p in ("all", "last_quarter"))
        lines.append(f"| {name} | {parts['all']['seeds']} | {cells[0]} | {cells[1]} | {cells[2]} | {eps} |")
    if stats["versus"]:
        lines += ["", f"`{ref}` against each row (all iterations / last quarter): the difference of the means with "
                  "Welch's 95 % CI and p-value, the probability of improvement P(" + ref + " > row) with its "
                  "bootstrap CI, and the seeds per row a Welch test (alpha 0.05) needs for 80 % power at that gap.", "",
                  "| row | difference [95 % CI] | Welch p | P(improvement) [95 % CI] | seeds for 80 % power |",
                  "|---|---|---|---|---|"]
        for name, parts in stats["versus"].items():
            def cell(fmt: str, key: str, parts: Mapping[str, Any] = parts) -> str:
                return " / ".join(fmt.format(parts[p][key]) if parts[p].get(key) is not None else "-"
                                  for p in ("all", "last_quarter"))
            diff = " / ".join(f"{parts[p]['difference']:+.3f} {_ci(parts[p].get('difference_ci'))}" for p in ("all", "last_quarter"))
            poi = " / ".join(f"{parts[p]['probability_of_improvement']:.2f} {_ci(parts[p].get('probability_of_improvement_ci'))}"
                             if "probability_of_improvement" in parts[p] else "-" for p in ("all", "last_quarter"))
            lines.append(f"| {name} | {diff} | {cell('{:.3g}', 'welch_p')} | {poi} | {cell('{}', 'seeds_for_80_power')} |")
    settled = stats["settling_window"]
    if not settled:
        order = "too few iterations or rows to tell."
    elif settled[0] == settled[1]:
        order = f"it changed up to the last of the {settled[1]} windows: not settled."
    else:
        order = (f"the same from window {settled[0]} of {settled[1]} (iterations {(settled[0] - 1) * WINDOW + 1}-"
                 f"{settled[1] * WINDOW}) on.")
    lines += ["", f"Rank order of the rows' means per window of {WINDOW} iterations: {order}", ""]
    return lines
