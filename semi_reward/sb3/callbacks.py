"""SB3 callbacks: hand the agent's lagged policy to SEMI as pi_r, and log every reward signal.

* :class:`PolicySyncCallback` implements the paper's pi_r exactly: "pi_r, with parameters theta
  being the same as pi except that its parameters are copied every tau steps from the pi"
  (Sec. 3.3). Every ``sync_every`` environment steps it copies the agent's policy parameters into a
  frozen copy and gives SEMI a function that evaluates that copy on any subset of the modalities
  (through :class:`~semi_reward.sb3.extractor.MultiModalExtractor`'s modality mask).
* :class:`RewardLoggerCallback` averages ``info["intrinsic_reward"]``, ``info["extrinsic_reward"]``
  and every entry of ``info["reward_components"]`` over each rollout and records them, with the
  reward model's training metrics (losses, alignment accuracy), in SB3's logger, so they reach
  every configured output (stdout, CSV, TensorBoard with ``tensorboard_log=``).

Both find the intrinsic-reward wrapper by walking the training env's ``.venv`` chain, so the usual
stack ``VecIntrinsicReward(VecMonitor(DummyVecEnv(...)))`` (plus SB3's own ``VecTransposeImage``)
works without passing anything.
"""

from __future__ import annotations

import copy
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.vec_env import VecEnv

from semi_reward.nets.fusion import fuse, subset_masks
from semi_reward.sb3.extractor import MultiModalExtractor

__all__ = ["PolicySyncCallback", "RewardLoggerCallback", "find_intrinsic_wrapper", "lagged_policy_fn"]


def find_intrinsic_wrapper(venv: VecEnv) -> Any:
    """Return the first wrapper in ``venv``'s chain that carries an intrinsic ``reward``.

    Raises:
        ValueError: If no wrapper in the chain has a ``reward`` with ``terms()`` (an
            ``IntrinsicReward``).
    """
    env: Any = venv
    seen = []
    while env is not None:
        reward = getattr(env, "reward", None)
        if reward is not None and callable(getattr(reward, "terms", None)):
            return env
        seen.append(type(env).__name__)
        env = getattr(env, "venv", None)
    raise ValueError(
        f"No intrinsic-reward wrapper in the env chain {seen}; wrap the VecEnv with "
        "semi_reward.sb3.VecIntrinsicReward(venv, reward) before giving it to the algorithm, "
        "or pass reward= to the callback."
    )


def _deferred(wrapper: Any) -> bool:
    """Whether ``wrapper`` scores its rollouts at their end (:class:`~semi_reward.sb3.RolloutIntrinsicReward`)."""
    return bool(getattr(wrapper, "deferred", False))


def _check_scored(wrapper: Any, who: str) -> None:
    if wrapper.pending:
        raise RuntimeError(f"{who} ran at the end of a rollout that is not scored yet. Fix: put "
                           "semi_reward.sb3.ScoreRolloutCallback before it in the callback list.")


def _action_output(distribution: Any, action_space: spaces.Space) -> torch.Tensor:
    """Mean action (continuous: clipped, scaled to [-1, 1] by finite bounds) or probabilities."""
    dist = distribution.distribution
    if isinstance(dist, list):  # MultiCategorical
        return torch.cat([d.probs for d in dist], dim=-1)
    if hasattr(dist, "probs") and not isinstance(dist, torch.distributions.Normal):
        return dist.probs
    mean = dist.mean
    if isinstance(action_space, spaces.Box):
        low = torch.as_tensor(action_space.low, dtype=mean.dtype, device=mean.device).reshape(-1)
        high = torch.as_tensor(action_space.high, dtype=mean.dtype, device=mean.device).reshape(-1)
        mean = torch.maximum(torch.minimum(mean, high), low)
        finite = torch.isfinite(low) & torch.isfinite(high) & (high > low)
        scaled = 2.0 * (mean - low) / torch.where(finite, high - low, torch.ones_like(high)) - 1.0
        mean = torch.where(finite, scaled, mean)
    return mean


def _extractor_and_head(policy: torch.nn.Module) -> tuple[Any, Callable[[torch.Tensor], torch.Tensor]]:
    """The policy's (actor) features extractor and its action head on fused features, per SB3 policy kind.

    * ``ActorCriticPolicy`` (PPO, A2C): the actor's distribution, as :func:`_action_output`;
    * ``DQNPolicy``: a softmax of the Q-values over the actions (the greedy policy's smooth twin:
      where the Q-values disagree across modality subsets, so does the action);
    * ``SACPolicy``: the squashed mean action ``tanh(mu)``; ``TD3Policy`` / DDPG: the actor's
      deterministic action. Both are in [-1, 1], the space SB3's off-policy actors act in.
    """
    if hasattr(policy, "mlp_extractor"):
        action_space = policy.action_space

        def actor_critic(z: torch.Tensor) -> torch.Tensor:
            latent = policy.mlp_extractor.forward_actor(z)  # type: ignore[operator]
            return _action_output(policy._get_action_dist_from_latent(latent), action_space)  # type: ignore[operator]

        return getattr(policy, "pi_features_extractor", None), actor_critic
    q_net = getattr(policy, "q_net", None)
    if q_net is not None and hasattr(q_net, "q_net"):
        return q_net.features_extractor, lambda z: torch.softmax(q_net.q_net(z), dim=-1)
    actor = getattr(policy, "actor", None)
    if actor is not None and hasattr(actor, "mu"):
        if hasattr(actor, "latent_pi"):  # SAC
            return actor.features_extractor, lambda z: torch.tanh(actor.mu(actor.latent_pi(z)))
        return actor.features_extractor, lambda z: actor.mu(z)  # TD3 / DDPG: mu ends in tanh
    raise TypeError(
        f"{type(policy).__name__} is not a policy pi_r can be built from: use an SB3 ActorCriticPolicy (PPO, A2C), "
        "DQNPolicy, SACPolicy or TD3Policy whose features extractor is a MultiModalExtractor "
        "(policy_kwargs=semi_reward.sb3.multimodal_policy_kwargs(...))."
    )


def lagged_policy_fn(
    policy: torch.nn.Module, modality_keys: Sequence[str]
) -> Callable[[Mapping[str, torch.Tensor], torch.Tensor], torch.Tensor]:
    """Wrap a (frozen) SB3 policy as SEMI's ``fn(obs, mask) -> actions``.

    SEMI calls the function once per non-empty subset of modalities on the same batch; on the
    first call for a batch the per-modality features are computed once, fused for all ``2**M - 1``
    subsets (Eq. 3) and run through the actor heads as one batch; the other subsets' outputs come
    from that cache while the same, unmodified tensors come back.

    Args:
        policy: An SB3 policy (``ActorCriticPolicy`` of PPO/A2C, ``DQNPolicy``, ``SACPolicy``,
            ``TD3Policy``) whose (actor's) features extractor is a
            :class:`~semi_reward.sb3.extractor.MultiModalExtractor`.
        modality_keys: The reward's mask order (``SEMI.modality_keys``); must be the same set of
            keys the extractor encodes.

    Returns:
        A function taking observations as the env emits them (batched tensors, images HWC) and a
        bool mask ``(M,)`` in ``modality_keys`` order, returning ``(B, A)``: for ``Box`` actions the
        mean action clipped to the bounds and scaled to [-1, 1] (as SEMI's own head does, so the
        action incongruity does not depend on action units), else the action probabilities
        (``Discrete``; concatenated for ``MultiDiscrete``; ``MultiBinary``); for DQN the softmax
        of the Q-values (see :func:`_extractor_and_head`).
    """
    extractor, head = _extractor_and_head(policy)
    if not isinstance(extractor, MultiModalExtractor):
        raise TypeError(
            "The policy's features extractor is not a MultiModalExtractor, so pi_r cannot drop "
            "modalities (action incongruity would always be 0). Build the agent with "
            "policy_kwargs=semi_reward.sb3.multimodal_policy_kwargs(env.metadata['modalities'])."
        )
    ext_keys = extractor.modality_keys
    modality_keys = tuple(modality_keys)
    if set(ext_keys) != set(modality_keys):
        raise ValueError(
            f"The reward's modalities {list(modality_keys)} differ from the policy extractor's "
            f"{list(ext_keys)}; pass the same modalities= to the reward and to "
            "multimodal_policy_kwargs()."
        )
    order = [modality_keys.index(k) for k in ext_keys]  # reward order -> extractor order
    obs_space: spaces.Dict = policy.observation_space  # type: ignore[assignment]
    device = next(policy.parameters()).device
    subsets = subset_masks(len(modality_keys))  # every mask SEMI will ask for, in reward order
    cache: dict[str, Any] = {"inputs": None, "versions": None, "outputs": None}

    def outputs(obs: Mapping[str, torch.Tensor]) -> dict[tuple[bool, ...], torch.Tensor]:
        inputs = [obs[k] for k in ext_keys]
        versions = [getattr(x, "_version", None) for x in inputs]
        hit = cache["inputs"] is not None and all(
            a is b for a, b in zip(inputs, cache["inputs"], strict=True)
        ) and versions == cache["versions"]
        if not hit:
            batch: dict[str, torch.Tensor] = {}
            for key, x in zip(ext_keys, inputs, strict=True):
                x = torch.as_tensor(x)
                target = tuple(obs_space[key].shape)
                if tuple(x.shape[1:]) != target and x.dim() == 4 and tuple(x.shape[1:]) == (target[1], target[2], target[0]):
                    x = x.permute(0, 3, 1, 2)  # env layout HWC -> SB3's transposed CHW
                batch[key] = x.to(device)
            pre = preprocess_obs(batch, obs_space, normalize_images=policy.normalize_images)  # type: ignore[arg-type]
            stacked = extractor.modality_features(pre)  # type: ignore[arg-type]
            b = stacked.shape[0]
            # Eq. 3 for every subset at once, then the actor heads on one (S*B, F) batch.
            z = torch.cat([fuse(stacked, m.to(stacked.device)[order]) for m in subsets], dim=0)
            out = head(z).reshape(len(subsets), b, -1)
            cache.update(inputs=inputs, versions=versions,
                         outputs={tuple(m.tolist()): out[i] for i, m in enumerate(subsets)})
        return cache["outputs"]

    def fn(obs: Mapping[str, torch.Tensor], mask: torch.Tensor) -> torch.Tensor:
        mask = torch.as_tensor(mask, dtype=torch.bool).reshape(-1).cpu()
        if mask.shape != (len(modality_keys),) or not bool(mask.any()):
            raise ValueError(f"mask must be a non-empty bool (M={len(modality_keys)},) subset, got {mask.tolist()}")
        out_device = torch.as_tensor(obs[ext_keys[0]]).device
        with torch.no_grad():
            return outputs(obs)[tuple(mask.tolist())].to(out_device)

    return fn


class PolicySyncCallback(BaseCallback):
    """Give SEMI a lagged copy of the agent's policy as pi_r, refreshed every ``sync_every`` steps.

    At the start of training and then every ``sync_every`` environment steps (counted over all
    envs, like SB3's ``num_timesteps``), the agent's policy parameters are copied into a frozen
    copy; every reward term that has ``set_policy`` (SEMI with action incongruity, also inside a
    combination) receives a function evaluating that copy under a modality mask. With a
    :class:`~semi_reward.sb3.RolloutIntrinsicReward` the check runs at the end of each rollout,
    after :class:`~semi_reward.sb3.ScoreRolloutCallback` has scored it with the copy its steps
    were taken under (the same copies as step by step when ``sync_every`` is a multiple of the
    rollout).

    Args:
        sync_every: Steps between copies. ``None``: the reward's own ``sync_every`` when it has
            one, else 2048.
        reward: The reward to feed; ``None`` finds it in the training env's wrapper chain.
        verbose: SB3 verbosity.

    Example:
        >>> cb = PolicySyncCallback(sync_every=512)
        >>> cb.sync_every
        512
    """

    def __init__(self, sync_every: int | None = None, reward: Any = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        if sync_every is not None and int(sync_every) < 1:
            raise ValueError(f"sync_every must be a positive number of steps, got {sync_every}.")
        self.sync_every = None if sync_every is None else int(sync_every)
        self.reward = reward
        self.n_syncs = 0
        self._targets: list[Any] = []
        self._copy: torch.nn.Module | None = None
        self._last_sync = 0
        self._wrapper: Any = None

    def _init_callback(self) -> None:
        if self.reward is None:
            self.reward = find_intrinsic_wrapper(self.training_env).reward
        self._targets = [term for _, _, term in self.reward.terms() if callable(getattr(term, "set_policy", None))]
        if not self._targets:
            raise ValueError(
                f"No term of the reward {getattr(self.reward, 'name', self.reward)!r} accepts a policy "
                "(set_policy); PolicySyncCallback is for SEMI with action incongruity (e.g. 'semi-pa')."
            )
        if self.sync_every is None:
            own = [getattr(t, "sync_every", None) for t in self._targets]
            self.sync_every = int(next((s for s in own if s), 2048))

    def sync(self) -> None:
        """Copy the current policy parameters into pi_r now."""
        policy = self.model.policy
        if self._copy is None:
            # do not deep-copy Adam's state: the policy's optimizer, and SAC's / TD3's actor and critic ones
            # nor the action distribution's last draws (gSDE keeps non-leaf noise tensors there,
            # which cannot be deep-copied; pi_r builds its own distributions)
            holders = [m for m in (policy, *policy.children()) if getattr(m, "optimizer", None) is not None]
            dists = [d for d in (getattr(m, "action_dist", None) for m in (policy, *policy.children())) if d is not None]
            saved = [m.optimizer for m in holders]
            drawn = [dict(vars(d)) for d in dists]
            for m in holders:
                m.optimizer = None
            for d in dists:
                for key, value in vars(d).items():
                    if isinstance(value, torch.Tensor | torch.distributions.Distribution):
                        setattr(d, key, None)
            try:
                self._copy = copy.deepcopy(policy)
            finally:
                for m, optimizer in zip(holders, saved, strict=True):
                    m.optimizer = optimizer
                for d, state in zip(dists, drawn, strict=True):
                    vars(d).update(state)
            self._copy.requires_grad_(False)
            self._copy.set_training_mode(False)  # type: ignore[operator]
            for target in self._targets:
                target.set_policy(lagged_policy_fn(self._copy, tuple(target.modality_keys)))
        else:
            self._copy.load_state_dict(policy.state_dict())
        self._last_sync = self.num_timesteps
        self.n_syncs += 1
        if self.verbose:
            print(f"PolicySyncCallback: pi_r <- pi at {self.num_timesteps} steps")

    def _on_training_start(self) -> None:
        self.sync()
        try:
            self._wrapper = find_intrinsic_wrapper(self.training_env)
        except ValueError:
            self._wrapper = None

    def _on_step(self) -> bool:
        # a rollout scored at its end is scored by the pi_r of its steps: sync after the scoring
        if not _deferred(self._wrapper) and self.num_timesteps - self._last_sync >= self.sync_every:  # type: ignore[operator]
            self.sync()
        return True

    def _on_rollout_end(self) -> None:
        if _deferred(self._wrapper):
            _check_scored(self._wrapper, type(self).__name__)
            if self.num_timesteps - self._last_sync >= self.sync_every:  # type: ignore[operator]
                self.sync()


class RewardLoggerCallback(BaseCallback):
    """Record every reward component and the reward model's metrics in SB3's logger.

    Per rollout, the mean over all envs and steps of ``info["intrinsic_reward"]``,
    ``info["extrinsic_reward"]`` and each ``info["reward_components"][name]`` is recorded as
    ``<prefix>/<name>``; the wrapper's (or reward's) ``metrics`` (losses, alignment accuracy) are
    recorded under their own names. :attr:`last_values` keeps the latest recorded values.

    Args:
        prefix: Logger namespace for the per-step reward signals.
        verbose: SB3 verbosity.

    Example:
        >>> RewardLoggerCallback().prefix
        'reward'
    """

    def __init__(self, prefix: str = "reward", verbose: int = 0) -> None:
        super().__init__(verbose)
        self.prefix = prefix
        self.last_values: dict[str, float] = {}
        self._sums: dict[str, float] = defaultdict(float)
        self._counts: dict[str, int] = defaultdict(int)
        self._source: Any = None

    def _init_callback(self) -> None:
        try:
            self._source = find_intrinsic_wrapper(self.training_env)
        except ValueError:
            self._source = None

    def _add(self, name: str, value: Any) -> None:
        v = float(np.mean(value))
        if np.isfinite(v):
            self._sums[name] += v
            self._counts[name] += 1

    def _add_infos(self, infos: Any) -> None:
        for info in infos:
            for key in ("intrinsic_reward", "extrinsic_reward"):
                if key in info:
                    self._add(key, info[key])
            for name, value in info.get("reward_components", {}).items():
                self._add(name, value)

    def _on_step(self) -> bool:
        if not _deferred(self._source):
            self._add_infos(self.locals.get("infos", ()))
        return True

    def _on_rollout_end(self) -> None:
        if _deferred(self._source):  # the rollout's rewards exist from its end on
            _check_scored(self._source, type(self).__name__)
            for infos in self._source.rollout_infos:
                self._add_infos(infos)
        values = {f"{self.prefix}/{k}": self._sums[k] / self._counts[k] for k in self._sums if self._counts[k]}
        if self._source is not None:
            metrics = getattr(self._source, "metrics", None)
            if metrics is None:
                metrics = getattr(self._source.reward, "metrics", {})
            values.update({str(k): float(v) for k, v in dict(metrics).items()})
        for key, value in values.items():
            self.logger.record(key, value)
        self.last_values = values
        self._sums.clear()
        self._counts.clear()
