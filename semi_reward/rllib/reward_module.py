"""The intrinsic reward as a learner-only RLlib module: scored, trained and normalised on the Learner.

RLlib computes intrinsic rewards centrally (its curiosity example: a learner-only module in a
``MultiRLModuleSpec`` plus a learner connector that adds the bonus to the batch rewards before
GAE). :class:`IntrinsicRewardModule` holds any :mod:`semi_reward` reward (``"semi-pa"``,
``"semi-p"``, ``"icm"``, ``"rnd"``, ``"disagreement"``, combinations) and everything the
single-machine wrappers keep beside it; :class:`~semi_reward.rllib.connector.IntrinsicRewardConnector`
calls :meth:`IntrinsicRewardModule.relabel` on every train batch. Being an RLModule it is built
only on the Learner (``learner_only=True``: env runners never see it) and is saved and restored
with the algorithm's checkpoints (:meth:`get_state` / :meth:`set_state`).

Per train batch, :meth:`relabel` does what :class:`semi_reward.wrappers.common.RewardMixer` does
per env step, on the batch's episodes (chunks) in one go:

1. refresh ``pi_r`` when due: SEMI's lagged policy is a copy of the RLlib policy module's weights
   (:class:`~semi_reward.rllib.module.MultiModalPPOModule`), re-copied every ``sync_every``
   transitions (the paper's "copied every tau steps"; counted over all env runners);
2. score every transition ``(o_t, a_t, o_{t+1})`` of every episode with every term, with the
   model as it was before this batch;
3. ``reward.observe`` the batch: the reward's own schedule (``train_freq``, ``gradient_steps``,
   replay) trains it, as in the wrappers;
4. normalise each term's total with :class:`semi_reward.normalization.RewardNormalizer`: returns
   forward-filtered in time order, one return per episode (carried across the chunks of one
   episode), divided by a running statistic pooled over all episodes;
5. write ``intrinsic_coef * r_int + extrinsic_coef * r_ext`` into the episodes' rewards.

Episode boundaries: an RLlib episode holds only real transitions (a reset starts a new episode,
and the env runner drops Gymnasium's ``NEXT_STEP`` autoreset step), so every scored transition is
real. The connector runs before PPO's ``AddOneTsToEpisodesAndTruncate``: the bootstrap timestep
that piece appends afterwards gets reward 0 and is masked out of the loss.

An episodic reward (E3B, RIDE, NGU: :mod:`semi_reward.episodes`) gets the episodes' ids as its
streams; a chunk whose ``t_started`` is 0 begins its episode, a later chunk goes on with it.

One deviation from the wrappers: they keep one intrinsic return per env across episodes
(non-episodic); the Learner does not know which env an episode came from, so the return starts
at 0 with each episode (its bias correction makes a young return count fully, see
:mod:`semi_reward.normalization`).

``model_config`` keys: ``reward`` (spec string, required), ``reward_kwargs`` (passed to
:func:`semi_reward.make_reward`), ``intrinsic_coef`` (1.0), ``extrinsic_coef`` (0.0),
``normalize`` (True), ``gamma`` (0.99, the normalizer's discount), ``clip`` (None),
``policy_sync`` (True: the policy module is SEMI's pi_r), ``sync_every`` (None: the reward's
own, else 2048), ``score_chunk`` (1024, transitions scored per forward pass),
``checkpoint_buffer`` (True: checkpoints hold the reward's replay buffer, so a restored run
continues exactly; about 160 MB for SEMI's 10,000 64x64 RGB frames with 1,024-sample audio).
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from ray.rllib.core.rl_module.torch import TorchRLModule

from semi_reward.episodes import Episodes
from semi_reward.normalization import RewardNormalizer, RunningMeanStd
from semi_reward.registry import make_reward
from semi_reward.rewards.combined import score_part
from semi_reward.wrappers.common import check_mixing

__all__ = ["IntrinsicRewardModule", "REWARD_MODULE_ID", "stack_observations"]

#: the module id of the reward inside the MultiRLModule
REWARD_MODULE_ID = "intrinsic_reward"
_FORMAT = 1


def stack_observations(obs: Any) -> dict[str, np.ndarray]:
    """An episode's observations as ``{key: (T, ...)}``, from a numpy'd episode or a list of dicts."""
    if isinstance(obs, Mapping):
        return {k: np.asarray(v) for k, v in obs.items()}
    return {k: np.stack([np.asarray(o[k]) for o in obs]) for k in obs[0]}


class IntrinsicRewardModule(TorchRLModule):
    """Learner-only RLModule holding an intrinsic reward, its normalizers and SEMI's pi_r (see module doc)."""

    def setup(self) -> None:
        cfg: Mapping[str, Any] = self.model_config or {}
        if "reward" not in cfg:
            raise ValueError(
                "IntrinsicRewardModule needs model_config['reward'], a reward spec such as 'semi-pa', 'icm' "
                "or 'rnd'. Fix: build the spec with semi_reward.rllib.multisensory_module_spec(...)."
            )
        self.spec = str(cfg["reward"])
        self.reward = make_reward(self.spec, self.observation_space, self.action_space,
                                  **dict(cfg.get("reward_kwargs") or {}))
        self.intrinsic_coef, self.extrinsic_coef, self.clip = check_mixing(
            cfg.get("intrinsic_coef", 1.0), cfg.get("extrinsic_coef", 0.0), cfg.get("clip"))
        self.normalize = bool(cfg.get("normalize", True))
        self.gamma = float(cfg.get("gamma", 0.99))
        RewardNormalizer(1, self.gamma, clip=self.clip)  # validates gamma and clip now
        self.score_chunk = int(cfg.get("score_chunk", 1024))
        self.checkpoint_buffer = bool(cfg.get("checkpoint_buffer", True))
        self.terms = self.reward.terms()
        self.multi = len(self.terms) > 1
        self._targets = [t for _, _, t in self.terms if callable(getattr(t, "set_policy", None))]
        self.policy_sync = bool(cfg.get("policy_sync", True)) and bool(self._targets)
        own = [getattr(t, "sync_every", None) for t in self._targets]
        sync_every = cfg.get("sync_every")
        self.sync_every = int(sync_every if sync_every is not None else next((s for s in own if s), 2048))
        # pooled statistics per term, and the open episodes' returns: {term: {episode id: (R, n)}}
        self._stats = {name: RunningMeanStd() for name, _, _ in self.terms}
        self._updates = {name: 0 for name, _, _ in self.terms}  # the normalizers' calm-start counters
        self._returns: dict[str, dict[str, tuple[float, int]]] = {name: {} for name, _, _ in self.terms}
        self._lagged: Any = None
        self._pending_lagged: dict[str, torch.Tensor] | None = None
        self._since_sync = 0
        self.num_transitions = 0
        self.num_syncs = 0
        #: means over the latest batch: ``reward/<component>``, ``reward/intrinsic_reward``,
        #: ``reward/extrinsic_reward``, and the reward's metrics and normalizer scales
        self.last_values: dict[str, float] = {}

    # a learner-only module is never run forward by RLlib: the connector calls relabel()
    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        return {}

    # ------------------------------------------------------------------ pi_r
    def _pi_r_fn(self, keys: Sequence[str]) -> Any:
        """SEMI's ``fn(obs, mask) -> (B, A)`` on the lagged policy copy, all subsets in one pass."""
        lagged = self._lagged
        policy_keys = lagged.modality_keys
        if set(policy_keys) != set(keys):
            raise ValueError(
                f"the reward's modalities {list(keys)} differ from the policy module's {list(policy_keys)}; "
                "pass the same modalities to the reward (reward_kwargs['modalities']) and to the policy "
                "module (model_config['modalities'])."
            )
        order = [list(keys).index(k) for k in policy_keys]
        rows = {tuple(m.tolist()): i for i, m in enumerate(lagged._subsets.cpu())}
        cache: dict[str, Any] = {"inputs": None}

        def fn(obs: Mapping[str, torch.Tensor], mask: torch.Tensor) -> torch.Tensor:
            inputs = [obs[k] for k in policy_keys]
            versions = [getattr(x, "_version", None) for x in inputs]
            if cache["inputs"] is None or versions != cache["versions"] or any(
                    a is not b for a, b in zip(inputs, cache["inputs"], strict=True)):
                device = next(lagged.parameters()).device
                out = lagged.subset_action_outputs({k: x.to(device) for k, x in zip(policy_keys, inputs, strict=True)})
                cache.update(inputs=inputs, versions=versions, out=out.to(inputs[0].device))
            m = torch.as_tensor(mask, dtype=torch.bool).reshape(-1).cpu()
            return cache["out"][rows[tuple(m[order].tolist())]]

        return fn

    def _build_lagged(self, policy: torch.nn.Module) -> None:
        """pi_r: a frozen module of the policy's class and config, handed to every SEMI term."""
        self._lagged = type(policy)(observation_space=policy.observation_space, action_space=policy.action_space,
                                    model_config=dict(policy.model_config or {}))
        self._lagged.requires_grad_(False).eval()
        self._lagged.to(self.reward.device)
        for term in self._targets:
            term.set_policy(self._pi_r_fn(tuple(term.modality_keys)))

    def sync_policy(self, policy: torch.nn.Module) -> None:
        """Copy the policy module's weights into pi_r now."""
        if self._lagged is None:
            self._build_lagged(policy)
        self._lagged.load_state_dict(policy.state_dict())
        self._since_sync = 0
        self.num_syncs += 1

    def _update_pi_r(self, policy: torch.nn.Module) -> None:
        if self._lagged is None and self._pending_lagged is not None:  # restored from a checkpoint
            self._build_lagged(policy)
            self._lagged.load_state_dict(self._pending_lagged)
            self._pending_lagged = None
        if self._lagged is None or self._since_sync >= self.sync_every:
            self.sync_policy(policy)

    # ------------------------------------------------------------------ relabelling
    def relabel(self, episodes: Sequence[Any], policy: torch.nn.Module | None = None,
                train: bool = True) -> np.ndarray:
        """Score, train on and normalise the batch's transitions; write the rewards into ``episodes``.

        Args:
            episodes: RLlib ``SingleAgentEpisode`` chunks (each ``len(e)`` transitions).
            policy: the policy module (a :class:`~semi_reward.rllib.module.MultiModalPPOModule`),
                copied into pi_r when due; ``None`` leaves pi_r as it is.
            train: train the reward and update the normalizers (``False``: score only).

        Returns:
            The intrinsic rewards ``r_int`` of all transitions, episodes concatenated.
        """
        eps = [e for e in episodes if len(e) > 0]
        if not eps:
            return np.zeros(0, np.float32)
        if self.policy_sync and policy is not None:
            self._update_pi_r(policy)
        lengths = np.array([len(e) for e in eps])
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        obs_parts, next_parts = [], []
        for e in eps:
            o = stack_observations(e.get_observations())
            obs_parts.append({k: v[:-1] for k, v in o.items()})
            next_parts.append({k: v[1:] for k, v in o.items()})
        keys = list(obs_parts[0])
        obs = {k: np.concatenate([p[k] for p in obs_parts]) for k in keys}
        next_obs = {k: np.concatenate([p[k] for p in next_parts]) for k in keys}
        actions = np.concatenate([np.asarray(e.get_actions()) for e in eps])
        r_ext = np.concatenate([np.asarray(e.get_rewards(), np.float64) for e in eps])
        n = int(lengths.sum())

        # an episodic reward's streams are RLlib's episodes; a chunk with t_started 0 begins one
        episodes = Episodes(np.concatenate([np.full(len(e), e.id_, dtype=object) for e in eps]),
                            np.concatenate([np.arange(len(e)) == 0 if e.t_started == 0 else np.zeros(len(e), bool)
                                            for e in eps]))
        scores = [(name, w, self._score(term, obs, actions, next_obs, n, episodes)) for name, w, term in self.terms]
        metrics = self.reward.observe(obs, actions, next_obs) if train else None
        r_int = np.zeros(n, np.float64)
        values: dict[str, float] = {}
        for name, w, sc in scores:
            for c, v in sc.items():
                values[f"reward/{name}/{c}" if self.multi else f"reward/{c}"] = float(np.mean(v))
            total = sc["total"].astype(np.float64)
            if self.normalize:
                total = self._normalize(name, total, eps, starts, lengths, train)
            r_int += w * total
        mixed = self.intrinsic_coef * r_int + self.extrinsic_coef * r_ext
        for e, s, length in zip(eps, starts, lengths, strict=True):
            data = getattr(e.rewards, "data", None)
            if isinstance(data, np.ndarray) and not data.flags.writeable:  # a view into Ray's object store
                e.rewards.data = data.copy()
            with warnings.catch_warnings():  # RLlib checks a numpy scalar against the reward Box space
                warnings.filterwarnings("ignore", message=".*Casting input x to numpy array")
                e.set_rewards(new_data=mixed[s:s + length].astype(np.float32), at_indices=slice(0, int(length)))
        if train:
            self.num_transitions += n
            self._since_sync += n
        values["reward/intrinsic_reward"] = float(r_int.mean())
        values["reward/extrinsic_reward"] = float(r_ext.mean())
        values.update({k: float(v) for k, v in self.metrics.items()})
        if metrics is not None:
            values.update({k: float(v) for k, v in metrics.items()})
        self.last_values = values
        return r_int.astype(np.float32)

    def _score(self, term: Any, obs: dict, actions: np.ndarray, next_obs: dict, n: int,
               episodes: Episodes) -> dict[str, np.ndarray]:
        parts: list[dict[str, np.ndarray]] = []
        for s in range(0, n, self.score_chunk):
            sl = slice(s, s + self.score_chunk)
            parts.append(score_part(term, {k: v[sl] for k, v in obs.items()}, actions[sl],
                                    {k: v[sl] for k, v in next_obs.items()}, episodes.take(sl)))
        return {c: np.concatenate([np.asarray(p[c]) for p in parts]) for c in parts[0]}

    def _normalize(self, name: str, total: np.ndarray, eps: Sequence[Any], starts: np.ndarray,
                   lengths: np.ndarray, train: bool) -> np.ndarray:
        """Each episode's totals through RewardNormalizer in time order (one return per episode)."""
        k = len(eps)
        norm = RewardNormalizer(k, self.gamma, clip=self.clip)
        norm.rms = self._stats[name]  # pooled over every episode and batch
        norm.updates = self._updates[name]
        returns = self._returns[name]
        for j, e in enumerate(eps):
            norm.returns[j], norm.steps[j] = returns.get(e.id_, (0.0, 0))
        out = np.zeros_like(total)
        for t in range(int(lengths.max())):
            live = lengths > t
            rows = starts[live] + t
            r = np.zeros(k)
            r[live] = total[rows]
            out[rows] = norm(r, live, update=train)[live]
        if train:
            self._stats[name] = norm.rms  # a calm start may have restarted the statistic
            self._updates[name] = norm.updates
            for j, e in enumerate(eps):
                if e.is_done:
                    returns.pop(e.id_, None)
                else:
                    returns[e.id_] = (float(norm.returns[j]), int(norm.steps[j]))
            if len(returns) > 100_000:  # chunks of episodes that never came back (e.g. a lost runner)
                for key in list(returns)[: len(returns) - 100_000]:
                    del returns[key]
        return out

    @property
    def metrics(self) -> dict[str, float]:
        """The reward's metrics plus ``"normalizer/<term>_scale"`` (each term's current divisor)."""
        m = dict(self.reward.metrics)
        for name, stats in self._stats.items():
            norm = RewardNormalizer(1, self.gamma)
            norm.rms = stats
            m[f"normalizer/{name}_scale"] = float(norm.scale)
        m["rllib/pi_r_syncs"] = float(self.num_syncs)
        return m

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict[str, Any]:
        """Everything :meth:`relabel` depends on: reward, normalizers, open returns, pi_r, counters."""
        return {
            "format": _FORMAT, "spec": self.spec,
            "reward": self.reward.state_dict(include_buffer=self.checkpoint_buffer),
            "stats": {k: v.state_dict() for k, v in self._stats.items()},
            "updates": dict(self._updates),
            "returns": {k: dict(v) for k, v in self._returns.items()},
            "lagged": None if self._lagged is None else {k: v.cpu() for k, v in self._lagged.state_dict().items()},
            "counters": {"since_sync": self._since_sync, "num_transitions": self.num_transitions,
                         "num_syncs": self.num_syncs},
        }

    def load(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state` (checked first: another reward spec raises and changes nothing)."""
        if state.get("format") != _FORMAT or state.get("spec") != self.spec:
            raise ValueError(
                f"this state is of reward {state.get('spec')!r} (format {state.get('format')!r}); this module holds "
                f"{self.spec!r} (format {_FORMAT}). Fix: restore the checkpoint into an algorithm built with the "
                "same reward spec."
            )
        self.reward.load_state_dict(state["reward"])
        for k, v in state["stats"].items():
            self._stats[k].load_state_dict(v)
        self._updates = {k: int(state["updates"][k]) for k in self._updates}
        self._returns = {k: dict(state["returns"].get(k, {})) for k in self._returns}
        lagged = state.get("lagged")
        if lagged is not None and self._lagged is not None:
            self._lagged.load_state_dict(lagged)
        else:  # pi_r is rebuilt from the policy module on the next batch
            self._pending_lagged = lagged
        c = state["counters"]
        self._since_sync, self.num_transitions, self.num_syncs = (
            int(c["since_sync"]), int(c["num_transitions"]), int(c["num_syncs"]))

    def get_state(self, *args: Any, inference_only: bool = False, **kwargs: Any) -> dict[str, Any]:
        # env runners never hold this module: nothing to send them
        if inference_only:
            return {}
        buf = io.BytesIO()
        torch.save(self.state(), buf)
        return {"semi_reward_state": np.frombuffer(buf.getvalue(), dtype=np.uint8)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        if not state or "semi_reward_state" not in state:
            return
        raw = np.asarray(state["semi_reward_state"], dtype=np.uint8).tobytes()
        self.load(torch.load(io.BytesIO(raw), weights_only=False))
