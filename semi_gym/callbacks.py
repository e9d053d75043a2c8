"""SB3 callbacks of ``semi-explore``: the per-iteration exploration row and a progress bar.

:class:`ExplorationCallback` turns each PPO rollout into one row of ``progress.csv``: the
exploration metric (``interaction_rate`` where the env reports ``info["interaction"]``, else the
mean extrinsic return of the episodes finished in the rollout), every reward component and the
reward model's metrics (via :class:`semi_reward.sb3.RewardLoggerCallback`), PPO's losses of
the previous update, and, on an env that reports ``info["incongruent"]`` (the arcade games'
incongruity knob), SEMI's raw r^p on the swapped-sound steps against the other steps with a sound
event. Its :meth:`~ExplorationCallback.state` / :meth:`~ExplorationCallback.restore`
carry the rows and the episodes in progress across a checkpoint.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["EpisodeTally", "ExplorationCallback", "ProgressBarCallback", "exploration_line"]


class ProgressBarCallback(BaseCallback):
    """tqdm progress bar over environment steps (no ``rich`` needed)."""

    def __init__(self, total: int, initial: int = 0) -> None:
        super().__init__()
        self.total = total
        self.initial = initial
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=self.total, initial=self.initial, unit="step", desc="semi-explore",
                        dynamic_ncols=True, mininterval=1.0)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def exploration_line(row: Mapping[str, float], metric: str) -> str:
    """One progress line: iteration, steps, episodes, the metric and every ``reward/`` mean."""
    parts = [f"iter {int(row['iteration']):3d}", f"steps {int(row['timesteps']):7d}", f"eps {int(row['episodes']):3d}",
             f"{metric} {row.get(metric, math.nan):.3f}"]
    parts += [f"{k.split('/', 1)[1]} {v:.3g}" for k, v in row.items() if k.startswith("reward/")]
    return "  ".join(parts)


class EpisodeTally:
    """Counts, per iteration, the episodes that ended, their returns, and whether they touched the object.

    Shared by :class:`ExplorationCallback` (PPO) and the uniform random policy, so both report the
    exploration metric in one way.
    """

    def __init__(self, num_envs: int) -> None:
        self.metric = "extrinsic_return"
        self.touched = np.zeros(num_envs, dtype=bool)  # episode in progress has touched the object
        self._ep_touched: list[float] = []
        self._ep_returns: list[float] = []
        self._ep_scores: list[float] = []

    def update(self, infos: Any, dones: np.ndarray) -> None:
        """Account one vector step (SB3 convention: ``infos[i]["episode"]`` where env ``i`` is done)."""
        for i, info in enumerate(infos):
            if "interaction" in info:
                self.metric = "interaction_rate"
                self.touched[i] |= bool(np.any(info["interaction"]))
            if dones[i]:
                episode = info.get("episode")
                if episode is not None:
                    self._ep_returns.append(float(episode["r"]))
                if "score" in info:
                    self._ep_scores.append(float(info["score"]))
                self._ep_touched.append(float(self.touched[i]))
                self.touched[i] = False

    def pop_row(self, iteration: int, timesteps: int, time_s: float) -> dict[str, float]:
        """The iteration's row (``nan`` where no episode ended), then start the next iteration."""
        n_eps = len(self._ep_returns) or len(self._ep_touched)
        touched = self._ep_touched and self.metric == "interaction_rate"
        row: dict[str, float] = {
            "iteration": int(iteration),
            "timesteps": int(timesteps),
            "time_s": round(time_s, 3),
            "episodes": int(n_eps),
            "interaction_rate": float(np.mean(self._ep_touched)) if touched else math.nan,
            "extrinsic_return": float(np.mean(self._ep_returns)) if self._ep_returns else math.nan,
            # the spread of the iteration's episodes: with the mean and the count, the report's
            # interval over all episodes is exact without keeping every episode
            "extrinsic_return_sd": float(np.std(self._ep_returns)) if self._ep_returns else math.nan,
        }
        if self._ep_scores:
            row["score"] = float(np.mean(self._ep_scores))
            row["score_sd"] = float(np.std(self._ep_scores))
        self._ep_touched.clear()
        self._ep_returns.clear()
        self._ep_scores.clear()
        return row


class ExplorationCallback(BaseCallback):
    """Per-iteration exploration metric, reward components and losses; rows for the CSV.

    Args:
        reward_logger: the :class:`semi_reward.sb3.RewardLoggerCallback` whose ``last_values``
            (means of the reward components over the rollout) go into each row; ``None`` for a run
            without an intrinsic reward.
        write_rows: called with all rows after every iteration (rewrites ``progress.csv``).
        echo: prints the iteration's progress line.
    """

    def __init__(self, reward_logger: Any, write_rows: Callable[[list[dict[str, float]]], None],
                 echo: Callable[[str], None]) -> None:
        super().__init__()
        self.reward_logger = reward_logger
        self.write_rows = write_rows
        self.echo = echo
        self.rows: list[dict[str, float]] = []
        self.tally: EpisodeTally | None = None
        self._restored: Mapping[str, Any] | None = None
        # SEMI's raw r^p on steps whose sound the env swapped (info["incongruent"]) and on the other
        # steps with a sound event: where the games' incongruity knob shows during training
        self._swapped: list[float] = []
        self._matched: list[float] = []
        self._t0 = 0.0
        self._elapsed_before = 0.0  # wall time of the run before a resume

    @property
    def metric(self) -> str:
        """``interaction_rate`` once the env has reported ``info["interaction"]``, else ``extrinsic_return``."""
        return self.tally.metric if self.tally is not None else "extrinsic_return"

    def state(self) -> dict[str, Any]:
        """What a resumed run needs: the rows, the metric, the episodes in progress, the elapsed time."""
        assert self.tally is not None
        return {"rows": [dict(r) for r in self.rows], "metric": self.tally.metric, "touched": self.tally.touched.copy(),
                "elapsed": self._elapsed_before + time.perf_counter() - self._t0}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state` (call before training starts)."""
        self.rows = [dict(r) for r in state["rows"]]
        self._restored = state
        self._elapsed_before = float(state["elapsed"])

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self.tally = EpisodeTally(self.training_env.num_envs)
        if self._restored is not None:
            self.tally.metric = str(self._restored["metric"])
            self.tally.touched[:] = self._restored["touched"]

    def _on_step(self) -> bool:
        assert self.tally is not None
        infos = self.locals["infos"]
        self.tally.update(infos, self.locals["dones"])
        if not self._deferred():
            self._account_components(infos)
        return True

    def _deferred(self) -> Any:
        """The reward wrapper when it scores rollouts at their end (their components come then)."""
        source = getattr(self.reward_logger, "_source", None)
        return source if getattr(source, "deferred", False) else None

    def _account_components(self, infos: Any) -> None:
        for info in infos:
            comps = info.get("reward_components")
            if "incongruent" not in info or not comps:
                continue
            key = next((k for k in comps if k.endswith("perceptual")), None)
            if key is not None and info["incongruent"]:
                self._swapped.append(float(comps[key]))
            elif key is not None and info.get("events"):
                self._matched.append(float(comps[key]))

    def _on_rollout_end(self) -> None:
        assert self.tally is not None
        deferred = self._deferred()
        if deferred is not None:
            for infos in deferred.rollout_infos:
                self._account_components(infos)
        row = self.tally.pop_row(len(self.rows) + 1, self.num_timesteps,
                                 self._elapsed_before + time.perf_counter() - self._t0)
        if self._swapped or self._matched:
            row["incongruent_steps"] = float(len(self._swapped))
            row["perceptual_incongruent"] = float(np.mean(self._swapped)) if self._swapped else math.nan
            row["perceptual_congruent_event"] = float(np.mean(self._matched)) if self._matched else math.nan
            self._swapped.clear()
            self._matched.clear()
        if self.reward_logger is not None:
            row.update(self.reward_logger.last_values)
        # PPO's losses of the previous update (SB3 records them in train(), after this hook).
        for key, value in self.model.logger.name_to_value.items():
            if key.startswith("train/"):
                row[key] = float(value)
        self.rows.append(row)
        self.write_rows(self.rows)
        self.echo(exploration_line(row, self.metric))
