"""Intrinsic reward normalization: divide by a running scale of discounted intrinsic returns.

As in RND (Burda et al. 2019) and the audio-curiosity peers: every env keeps a discounted return
of its intrinsic rewards, filtered **forward in time**, ``R_t = gamma * R_{t-1} + r_t``, that is
**non-episodic** (never reset at episode ends: the intrinsic return flows across episodes), and the
reward is divided by a running statistic of those returns pooled over all envs and all steps so
far. The mean is not subtracted (the sign and the zero of the reward are kept).

Which statistic (``statistic=``):

* ``"rms"`` (default): ``(1 - gamma) * sqrt(mean(R^2))``, the root mean square of the returns
  scaled to a per-step reward, where each return enters bias-corrected, ``R_t / (1 - gamma^n)``
  after ``n`` rewards (as Adam corrects its moments: a young return has not built up yet). A
  reward that stays constant normalizes to exactly 1 from its first step to its last; a reward
  scaled by ``c > 0`` normalizes to the same values.
* ``"std"``: the standard deviation of the returns (RND's choice). It shrinks toward zero once a
  reward stops varying, so the normalized reward of a stalled model grows without bound as the
  run goes on (benchmarks/RESULTS.md, "Reward normalisation does not drift"). Kept for comparison. Early
  on the spread of the returns says little (all envs start alike), so while fewer than
  ``warmup`` returns (default 64) have been seen its divisor is ``max(std, |mean|)``.

A calm start (``settle``, default 1,000 updates; ``restart_ratio``, default 10): a reward that is
near zero for its first steps (SEMI's on the silent, identical first frames of a game: ``r^p`` is
exactly 0 and ``r^a`` about 1e-6) builds a statistic near zero, and dividing the first real reward
by it would multiply it by hundreds (benchmarks/RESULTS.md, "The normalizer starts calm").
So while the statistic has taken in fewer than ``settle`` updates, a batch that would normalize to
more than ``restart_ratio`` discards what came before it: the statistic, the returns and their step
counts restart from that batch, whose rewards then normalize to at most ``sqrt(num_envs)``. After
``settle`` updates the statistic is trusted, and a reward far above it (a rare event) passes
unchanged. ``restart_ratio=None`` turns this off.

Statistics are exact running moments (Chan et al. parallel update, float64), starting empty;
the divisor is floored at ``epsilon``. ``clip`` (default ``None``) optionally clips the
normalized reward to ``[-clip, clip]``. Envs masked out of a step (the fake transition of a
``NEXT_STEP`` autoreset) neither update their return nor the statistics.

Example:
    >>> import numpy as np
    >>> norm = RewardNormalizer(num_envs=2, gamma=0.5)
    >>> out = norm(np.array([1.0, 2.0]))      # corrected returns [2, 4]: rms 3.16, times 1 - gamma
    >>> [round(float(x), 4) for x in out]
    [0.6325, 1.2649]
    >>> norm.returns.tolist()
    [1.0, 2.0]
    >>> out = norm(np.array([1.0, 1.0]), mask=np.array([True, False]))
    >>> norm.returns.tolist()                 # env 1 masked: its return is untouched
    [1.5, 2.0]
    >>> steady = RewardNormalizer(num_envs=1, gamma=0.9)
    >>> [round(float(steady(np.array([3.0]))[0]), 6) for _ in range(3)]   # a constant reward stays 1
    [1.0, 1.0, 1.0]
    >>> calm = RewardNormalizer(num_envs=1, gamma=0.9)
    >>> _ = [calm(np.array([1e-6])) for _ in range(30)]
    >>> round(float(calm(np.array([5.0]))[0]), 6)    # the first real reward: no burst
    1.0
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["RunningMeanStd", "RewardNormalizer", "STATISTICS"]

#: the values of :class:`RewardNormalizer`'s ``statistic``
STATISTICS = ("rms", "std")


class RunningMeanStd:
    """Running mean and (population) variance of a stream of scalars."""

    def __init__(self):
        self.mean = 0.0
        self.var = 0.0
        self.count = 0

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        n = x.size
        if n == 0:
            return
        b_mean, b_var = float(x.mean()), float(x.var())
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta**2 * self.count * n / total
        self.mean += delta * n / total
        self.var = m2 / total
        self.count = total

    @property
    def std(self) -> float:
        return float(np.sqrt(self.var))

    def state_dict(self) -> dict:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, state: Mapping) -> None:
        self.mean, self.var, self.count = float(state["mean"]), float(state["var"]), int(state["count"])


class RewardNormalizer:
    """Per-env forward-filtered, non-episodic discounted returns; reward / (1 - gamma) x their running RMS (or std).

    Args:
        num_envs: number of parallel envs (1 for a single env).
        gamma: discount of the return filter.
        epsilon: floor of the std.
        clip: optional clip of the normalized reward.
        warmup: ``statistic="std"``: returns seen before the divisor is the plain std.
        statistic: ``"rms"`` (default) or ``"std"`` (see the module docstring).
        restart_ratio: during the first ``settle`` updates, a batch whose normalized reward would
            exceed this restarts the statistic from that batch (``None``: never).
        settle: updates after which the statistic is trusted and never restarts.
    """

    def __init__(self, num_envs: int = 1, gamma: float = 0.99, epsilon: float = 1e-8, clip: float | None = None,
                 warmup: int = 64, statistic: str = "rms", restart_ratio: float | None = 10.0,
                 settle: int = 1000):
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"normalization gamma must lie in [0, 1), got {gamma!r}")
        if statistic not in STATISTICS:
            raise ValueError(f"statistic must be one of {STATISTICS}, got {statistic!r}")
        if clip is not None and not (np.isfinite(clip) and clip > 0):
            raise ValueError(f"clip must be a finite number > 0 (or None for no clipping), got {clip!r}")
        if restart_ratio is not None and not (np.isfinite(restart_ratio) and restart_ratio > 1):
            raise ValueError(f"restart_ratio must be a finite number > 1 (or None: never restart), got {restart_ratio!r}")
        self.statistic = statistic
        self.num_envs = int(num_envs)
        self.gamma = float(gamma)
        self.epsilon = float(epsilon)
        self.clip = clip
        self.warmup = int(warmup)
        self.restart_ratio = restart_ratio
        self.settle = int(settle)
        self.updates = 0  # updates since the statistic last (re)started
        self.returns = np.zeros(self.num_envs, dtype=np.float64)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)  # rewards each env's return has taken in
        self.rms = RunningMeanStd()

    @property
    def scale(self) -> float:
        """The current divisor."""
        if self.rms.count == 0:
            return 1.0
        if self.statistic == "rms":
            return max((1.0 - self.gamma) * float(np.sqrt(self.rms.var + self.rms.mean**2)), self.epsilon)
        s = self.rms.std
        if self.rms.count < self.warmup:
            s = max(s, abs(self.rms.mean))
        return max(s, self.epsilon)

    def __call__(self, rewards: np.ndarray, mask: np.ndarray | None = None, update: bool = True) -> np.ndarray:
        """Normalize ``rewards`` ``(num_envs,)``; rows where ``mask`` is False are returned as 0."""
        r = np.asarray(rewards, dtype=np.float64).reshape(self.num_envs)
        m = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(self.num_envs)
        if update and m.any():
            self._update(r, m)
            if (self.restart_ratio is not None and self.updates <= self.settle
                    and np.abs(r[m]).max() > self.restart_ratio * self.scale):
                # the statistic so far describes a stream near zero, not this reward: start it here
                self.rms = RunningMeanStd()
                self.returns[:] = 0.0
                self.steps[:] = 0
                self.updates = 0
                self._update(r, m)
        out = np.where(m, r / self.scale, 0.0)
        if self.clip is not None:
            out = np.clip(out, -self.clip, self.clip)
        return out.astype(np.float32)

    def _update(self, r: np.ndarray, m: np.ndarray) -> None:
        self.returns[m] = self.gamma * self.returns[m] + r[m]
        self.steps[m] += 1
        self.updates += 1
        if self.statistic == "rms":  # bias-corrected: a young return has not built up yet
            self.rms.update(self.returns[m] / (1.0 - self.gamma ** np.minimum(self.steps[m], 10**6)))
        else:
            self.rms.update(self.returns[m])

    def state_dict(self) -> dict:
        return {"returns": self.returns.copy(), "steps": self.steps.copy(), "rms": self.rms.state_dict(),
                "gamma": self.gamma, "statistic": self.statistic, "updates": self.updates}

    def load_state_dict(self, state: Mapping) -> None:
        """Restore; saved for a different number of envs, the std is kept and returns restart at 0."""
        returns = np.asarray(state["returns"], dtype=np.float64)
        self.rms.load_state_dict(state["rms"])
        same = returns.shape == self.returns.shape
        self.returns = returns.copy() if same else np.zeros(self.num_envs)
        # files from before the step count: their returns are taken as built up
        steps = np.asarray(state.get("steps", np.full(returns.shape, 10**6)), dtype=np.int64)
        self.steps = steps.copy() if same else np.zeros(self.num_envs, np.int64)
        self.updates = int(state.get("updates", self.settle + 1))  # files without it: a settled statistic
