"""``IntrinsicRewardWrapper``: a ``gymnasium.Wrapper`` that adds an online-learned intrinsic reward."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from semi_reward.base import IntrinsicReward
from semi_reward.wrappers.common import (
    MixerAPI,
    RewardMixer,
    as_reward,
    check_mixing,
    check_observation_space,
)

__all__ = ["IntrinsicRewardWrapper"]


def _autoresets_below(env: gym.Env) -> bool:
    """Whether a ``gymnasium.wrappers.Autoreset`` sits anywhere below (in ``env``'s wrapper chain)."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.Autoreset):
            return True
        env = env.env
    return False


def _batch_of_one(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """Copies of the array keys of one observation, each with a leading batch axis of 1."""
    return {k: np.array(v, copy=True)[None] for k, v in obs.items() if not isinstance(v, dict)}


class IntrinsicRewardWrapper(MixerAPI, gym.Wrapper):
    """Replace (or mix) an env's reward with an intrinsic reward that learns while the agent acts.

    Each ``step`` scores the transition ``(O_t, a_t, O_{t+1})`` (SEMI looks at ``O_{t+1}``), adds it
    to the reward's replay buffer and trains the reward when due (``train=True``). The returned
    reward is ``intrinsic_coef * r_int + extrinsic_coef * r_ext``; ``r_int`` is the sum over
    ``reward.terms()`` of ``weight * term_total / running_std`` (see
    :mod:`semi_reward.normalization`: per env, forward-filtered, non-episodic; ``normalize=False``
    turns it off). ``info`` gains ``"intrinsic_reward"``, ``"extrinsic_reward"`` and
    ``"reward_components"`` (a dict of the raw, unnormalized components, e.g. ``perceptual``,
    ``action``, ``total``; prefixed ``"<term>/"`` when the reward has several terms), and
    ``"reward_metrics"`` on steps where the reward trained.

    Over ``gymnasium.wrappers.Autoreset`` (anywhere below this wrapper), the step after an episode
    ended returns the reset observation with reward 0 and ignores the action: it is not a
    transition, so it is neither scored nor stored (intrinsic reward 0), and the next step pairs
    the reset observation with what follows, as :class:`VectorIntrinsicRewardWrapper` does.

    Args:
        env: an env with a ``Dict`` observation space.
        reward: an :class:`IntrinsicReward` built for this env's spaces, or a spec string (e.g.
            ``"semi"``) built with ``semi_reward.make_reward`` from the env's spaces and metadata.
        intrinsic_coef: weight of ``r_int``.
        extrinsic_coef: weight of the env's reward (0 = intrinsic only, the paper's main setting;
            1 = the paper's beta).
        normalize: normalize each term by a running scale of its discounted returns (RewardNormalizer).
        gamma: discount of that return filter.
        train: learn online; ``False`` freezes the reward and the normalizer (evaluation). Also a
            settable attribute.
        clip: optional clip of each normalized term.

    Example:
        >>> import gymnasium as gym
        >>> from semi_reward import SEMI
        >>> env = gym.wrappers.AddRenderObservation(gym.make("CartPole-v1", render_mode="rgb_array"),
        ...                                         render_only=False)
        >>> reward = SEMI(env.observation_space, env.action_space, feature_dim=16, batch_size=8,
        ...               learning_starts=8, train_freq=8, seed=0)
        >>> env = IntrinsicRewardWrapper(env, reward)
        >>> obs, info = env.reset(seed=0)
        >>> obs, r, terminated, truncated, info = env.step(env.action_space.sample())
        >>> sorted(info["reward_components"])
        ['action', 'perceptual', 'total']
        >>> r == info["intrinsic_reward"]
        True
    """

    def __init__(self, env: gym.Env, reward: IntrinsicReward | str, *, intrinsic_coef: float = 1.0,
                 extrinsic_coef: float = 0.0, normalize: bool = True, gamma: float = 0.99,
                 train: bool = True, clip: float | None = None):
        check_mixing(intrinsic_coef, extrinsic_coef, clip)  # before anything is built
        super().__init__(env)
        self.reward = as_reward(reward, env.observation_space, env.action_space, env.metadata)
        check_observation_space(self.reward, env.observation_space)
        self.mixer = RewardMixer(self.reward, 1, intrinsic_coef=intrinsic_coef, extrinsic_coef=extrinsic_coef,
                                 normalize=normalize, gamma=gamma, train=train, clip=clip)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._autoreset = _autoresets_below(env)
        self._episode_over = False
        self._starts = np.ones(1, dtype=bool)  # whether O_t is the episode's first observation

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = _batch_of_one(obs)
        self._episode_over = False
        self._starts = np.ones(1, dtype=bool)
        return obs, info

    def step(self, action) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self._check_open()
        if self._last_obs is None and self._episode_over and self._autoreset:
            return self._autoreset_step(action)
        if self._last_obs is None:
            if self._episode_over:
                raise RuntimeError(
                    "IntrinsicRewardWrapper.step() was called after the episode ended, without reset(): "
                    "the reward needs the new episode's first observation. Fix: call env.reset() after "
                    "terminated or truncated (or put gymnasium.wrappers.Autoreset below this wrapper)."
                )
            raise RuntimeError(
                "IntrinsicRewardWrapper.step() was called before reset(): the reward needs O_t. "
                "Fix: call env.reset() first (and again after an episode ends)."
            )
        obs, r_ext, terminated, truncated, info = self.env.step(action)
        self._episode_over = bool(terminated or truncated)
        next_obs = _batch_of_one(obs)
        last, starts = self._last_obs, self._starts
        # move on first: if scoring raises (e.g. a NaN observation), a caller that goes on stepping
        # must not pair the old O_t with a later observation
        self._last_obs = None if (terminated or truncated) else next_obs
        self._starts = np.zeros(1, dtype=bool)
        r_int, comps = self.mixer(last, np.asarray(action)[None], next_obs, starts=starts)
        info = dict(info)
        info["intrinsic_reward"] = float(r_int[0])
        info["extrinsic_reward"] = float(r_ext)
        info["reward_components"] = {k: float(v[0]) for k, v in comps.items()}
        if self.mixer.last_metrics is not None:
            info["reward_metrics"] = self.mixer.last_metrics
        reward = float(self.mixer.mix(r_int, np.asarray([r_ext], dtype=np.float64))[0])
        return obs, reward, terminated, truncated, info

    def _autoreset_step(self, action) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """The step an ``Autoreset`` below turns into a reset: not scored, its observation is the new O_t."""
        obs, r_ext, terminated, truncated, info = self.env.step(action)
        self._last_obs = None if (terminated or truncated) else _batch_of_one(obs)
        self._episode_over = bool(terminated or truncated)
        self._starts = np.ones(1, dtype=bool)
        info = dict(info)
        info["intrinsic_reward"] = 0.0
        info["extrinsic_reward"] = float(r_ext)
        info["reward_components"] = dict.fromkeys(self.mixer.component_keys(), 0.0)
        reward = float(self.mixer.mix(np.zeros(1, np.float32), np.asarray([r_ext], dtype=np.float64))[0])
        return obs, reward, terminated, truncated, info
