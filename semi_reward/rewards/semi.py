r"""SEMI: Self-supervised Exploration via Multisensory Incongruity (the paper's Sec. 3).

The reward of a transition ``(O_t, a_t, O_{t+1})`` looks at the **new** observation ``O_{t+1}``
(paper Fig. 2: "the multisensory fusion model takes a new observation O_{t+1} as input"):

.. math::

    r_t = r^p(O_{t+1}) + \gamma \, r^a(O_{t+1})

**Perceptual incongruity** (Eq. 1-2). Encoders ``f_1..f_M`` (:mod:`semi_reward.nets.encoders`) map the
M modality streams to features; ``sim`` is their cosine; for the positive pair
``(o^i_k, o^j_k)`` of observation ``k`` in a set of N observations,

.. math::

    L(o^i_k, o^j_k) = -\log \frac{\exp(\mathrm{sim}(o^i_k, o^j_k)/\tau)}
                              {\sum_{n=1}^{N}\sum_{m=1}^{M} \exp(\mathrm{sim}(o^i_k, o^m_n)/\tau)}

where the denominator runs over the streams of the N observations: the other modalities of the
same observation (the positives, ``n = k, m != i``), the same modality of the other observations
(``m = i, n != k``) and all other modalities of the other observations. ``o^i_k`` is the
**anchor** (the first argument), ``o^j_k`` the positive.

*False negatives* (``negatives="distinct"``, the default; the paper is silent). Read literally,
Eq. 2 counts streams that are **copies** of the positive or of the anchor as negatives. In games
most steps are silent and every silent window is the same vector, so a silent step's positive
had dozens of identical copies among the 255 reference observations and its loss, the reward,
was the largest: the literal formula rewarded common, silent states (measured with random play:
event-vs-silent AUC 0.19-0.37 on four games). As in contrastive learning with false-negative
elimination, a stream ``o^m_n`` of another observation leaves the denominator of anchor
``o^i_k`` when it duplicates ``o^m_k`` (a copy of the positive, of the anchor, or of the
observation's other streams), or when ``o^i_n`` duplicates the anchor (observation ``n`` is then
the same situation seen through modality ``i``, so all its streams are as good positives as
``k``'s): :func:`~semi_reward.nets.incongruity.false_negative_mask`. Duplicates are equal after quantising to the modality's
resolution (:mod:`semi_reward.digest`: exact for ``uint8`` pixels, 1/4096 of the range for
float streams). Masking only the positive's copies is not enough: silent steps then still scored
highest. ``negatives="literal"`` keeps the formula as printed. A step's reward thus measures how
badly its pairing fits among the **distinct** alternatives; a rare event, which has more distinct
alternatives than a common situation, starts with a larger denominator.

*Anchor with itself* (``n = k, m = i``): **dropped by default** (``include_self=False``), as in
SimCLR-style losses. It would add the constant ``exp(1/tau)`` (about 22,000 at ``tau = 0.1``, 4.9e8 at the default 0.05), the
largest term of the denominator, which flattens both the gradient and the reward's contrast
between aligned and misaligned observations. ``include_self=True`` keeps it (the formula read
literally).

``r^p(O_k) = sum_{i<j} L(o^i_k, o^j_k)`` (anchor = the modality earlier in the observation-space
key order). Training minimises the mean of ``L`` over observations and over **both** directions of
every pair (``i != j``), so every encoder is trained as an anchor.

*Scoring at step time* (left open by the paper). There is no minibatch when an env steps, and the
size of the denominator sets the reward's scale, so every scored observation is compared with a
**fixed-size reference batch** of ``reference_size`` observations drawn from the replay buffer
(default ``batch_size - 1``, so N = ``batch_size`` as in training): N = ``reference_size + 1`` in
Eq. 2, and each observation's reward is independent of the other observations scored with it,
hence of the number of parallel envs. The reference features are cached. After every training
round the reference becomes (the first ``reference_size`` rows of) that round's last minibatch, a
fresh random draw from the buffer whose features were just computed for the loss, so refreshing
costs nothing (they are one optimizer step old). While the buffer holds fewer than
``reference_size`` observations, the reference is all of them, extended as the buffer grows.
Before the buffer holds anything, the scored batch is its own reference (Eq. 2 over that batch,
an observation's own other streams excluded from the negatives as usual).

*Training data.* The alignment predictor trains on stored observations: on ``O_t`` when SEMI
trains its own policy head (which needs the pairs ``(O_t, a_t)`` anyway, so one encoder pass
serves both losses and the buffer holds one observation per transition), else on ``O_{t+1}``. Both
are the observations the agent visits; they differ only by the first and last observation of
each episode.

**Alignment accuracy** (metric ``semi/alignment_accuracy``, and :meth:`SEMI.alignment_accuracy`
on held-out observations): cross-modal retrieval, :func:`~semi_reward.nets.incongruity.retrieval_accuracy`. For every anchor
``o^i_k`` and other modality ``j``, a hit is ``o^j_k`` being more similar to the anchor than every
true negative (the streams the false-negative rule keeps); chance (``semi/alignment_chance``) is
the mean of ``1 / (1 + negatives)``, which is ``1/N`` when no stream has a copy.

*Input whitening* (``whiten_inputs=True``, not in the paper). Frames of one environment differ
in a few pixels and game audio is quiet and sparse, so freshly initialised encoders map all
observations to nearly the same feature and Eq. 2 collapses to a constant (loss ``log(2N - 1)``,
alignment accuracy at chance: measured with random actions on FetchPush-RGBD and MazeChase-AV).
So the networks of ``image``, ``depth`` and ``audio`` keys see their preprocessed input (scaled
pixels or depth; the log-magnitude STFT) whitened element-wise by a running mean and variance
(:class:`~semi_reward.nets.running_stats.RunningWhitening`, clipped to +-5, like RND's observation normalization). The statistics
are updated from every training minibatch (never while scoring) and saved with the model.
Measured on 3,000 random-action transitions, 41 minibatches of 256: FetchPush-RGBD's alignment
accuracy went from 1.4% to 19% (chance 0.4%). Sparse game audio stays hard: on MazeChase-AV, where
86% of the steps are silent (and silent windows are identical), accuracy was 1.8% after 211
minibatches, against exact chance without whitening.

**Action incongruity** (Eq. 3-4). The L2-normalised features of the present modalities are
averaged (Eq. 3; normalised because the cosine of Eq. 1 leaves feature norms unconstrained, so raw
norms would let one modality dominate the mean); ``pi_r`` is evaluated on all ``2^M - 1``
non-empty subsets and ``r^a`` is the mean squared distance of its outputs to their mean (Eq. 4).
The outputs are: for ``Discrete`` actions the action **probabilities** (softmax; the variance of
probabilities is bounded and invariant to logit shifts); for ``Box`` the mean action scaled to
[-1, 1] by the bounds; ``MultiDiscrete`` concatenated probabilities; ``MultiBinary`` sigmoid
probabilities (see :class:`semi_reward.validation.ActionCodec`).

``pi_r`` is, by default, the **lagged copy** of a policy network SEMI trains itself: a 4-layer MLP
(256 units, as the paper's policy) on the fused features of ``O_t`` with random modality dropout
(a uniformly drawn non-empty subset per sample), imitating the actions the agent took (behaviour
cloning: cross-entropy for discrete, MSE for continuous), so it needs nothing from the RL library.
Its features are detached: imitation does not shape the alignment encoders. Every ``sync_every``
observed transitions the head is copied into ``pi_r`` (the paper's "copied every tau steps";
``temperature`` and ``sync_every`` are two names for the paper's two taus). By default ``pi_r``
evaluates that lagged head on the **current** encoders' features, the ones already computed for
``r^p``, which halves the cost of scoring; ``lag_encoder=True`` lags the encoders too (a frozen
copy of encoders + head, one more encoder pass per scored batch). A library
integration can supply the agent's own policy instead with ``policy=`` / :meth:`SEMI.set_policy`:
``fn(obs: dict[str, Tensor], mask: BoolTensor (M,)) -> Tensor (B, A)`` (continuous: mean action;
discrete: probabilities), mask in :attr:`modality_keys` order; lagging it is then the caller's
choice.

*Weighing the two terms* (``balance_terms=True``, SEMI(PA) only; the paper gives no gamma).
``r^p`` is of order ``log(N * M)`` (about 6 for N = 256, M = 2) and varies by a few units, while
``r^a`` is a variance of probabilities or of [-1, 1] actions, typically 1e-4-1e-2: in
``r^p + gamma * r^a`` at ``gamma = 1`` the action term vanished and SEMI(PA) equalled SEMI(P). So
each term is divided by its own running scale first, ``r = r^p / s_p + gamma * r^a / s_a``: the
standard deviations of the per-observation ``r^p`` and ``r^a`` over the training minibatches
(:class:`~semi_reward.nets.running_stats.RunningScale`, an exponential moving estimate that follows the model as it trains; 1
before the first round). ``gamma = action_weight`` then weighs the two spreads alike at 1; the
components in ``score`` stay raw. ``balance_terms=False`` gives the paper's sum of raw terms.

**Defaults** (the paper gives none): ``temperature=0.05``, ``feature_dim=128``, Adam
``learning_rate=1e-3``, ``buffer_size=10_000``, ``batch_size=256``, ``train_freq=256`` transitions
with ``gradient_steps=4`` minibatches a round (a replay ratio of 4: the paper trains its predictor
inside the PPO loop, several epochs a rollout), ``learning_starts=256``, ``sync_every=1024``,
``action_weight=1.0`` (the paper's gamma; not the discount). Why these, with the probe's figures:
docs/rewards.md.

Example:
    >>> import numpy as np
    >>> from gymnasium import spaces
    >>> space = spaces.Dict({"pixels": spaces.Box(0, 255, (16, 16, 3), np.uint8),
    ...                      "sound": spaces.Box(-1.0, 1.0, (256,), np.float32)})
    >>> semi = SEMI(space, spaces.Discrete(4), feature_dim=16, batch_size=8, learning_starts=8,
    ...             train_freq=8, seed=0)
    >>> rng = np.random.default_rng(0)
    >>> obs = {"pixels": rng.integers(0, 256, (8, 16, 16, 3), dtype=np.uint8),
    ...        "sound": rng.uniform(-1, 1, (8, 256)).astype(np.float32)}
    >>> out = semi.score(obs, np.zeros(8, int), obs)
    >>> sorted(out), out["total"].shape
    (['action', 'perceptual', 'total'], (8,))
    >>> metrics = semi.observe(obs, np.zeros(8, int), obs)
    >>> 0.0 <= metrics["semi/alignment_accuracy"] <= 1.0
    True
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from semi_reward.base import IntrinsicReward
from semi_reward.digest import StreamDigest
from semi_reward.nets.encoders import MultiModalEncoder, WhitenedEncoder
from semi_reward.nets.fusion import fuse, random_masks, subset_masks
from semi_reward.nets.incongruity import (
    action_incongruity,
    false_negative_mask,
    pair_mask,
    perceptual_losses,
    perceptual_reward,
    retrieval_accuracy,
)
from semi_reward.nets.layers import mlp
from semi_reward.nets.running_stats import RunningScale
from semi_reward.validation import batch_size_of, require_int, validate_observations

__all__ = ["SEMI", "NEGATIVES"]

PolicyFn = Callable[[dict, torch.Tensor], torch.Tensor]
_WHITENED_KINDS = ("image", "depth", "audio")
#: SEMI's minibatches per training round (the base class's default is 1; see "Training schedule")
DEFAULT_GRADIENT_STEPS = 4
#: values of SEMI's ``negatives`` option
NEGATIVES = ("distinct", "literal")


class SEMI(IntrinsicReward):
    """SEMI intrinsic reward: perceptual (+ optional action) incongruity; see the module docstring.

    Args:
        observation_space: ``Dict`` space with at least two sensory keys.
        action_space: the agent's action space (needed for the action incongruity).
        use_action: add the action incongruity (SEMI(PA)); ``False`` gives SEMI(P).
        temperature: tau of Eq. 2.
        action_weight: gamma of ``r = r^p + gamma * r^a``.
        sync_every: transitions between copies of the trained policy into ``pi_r``.
        policy: optional ``fn(obs, mask) -> (B, A)`` used as ``pi_r`` instead of SEMI's own head.
        reference_size: observations in the step-time reference batch (default ``batch_size - 1``).
        include_self: keep the anchor-with-itself term in Eq. 2's denominator.
        imitation_weight: weight of the policy head's imitation loss in the training loss.
        policy_hidden: width of the policy head's 4-layer MLP.
        lag_encoder: ``pi_r`` also uses a lagged copy of the encoders (default: current encoders).
        whiten_inputs: whiten the inputs of the image, depth and audio networks element-wise with
            running statistics (see "Input whitening" in the module docstring).
        **kwargs: :class:`semi_reward.base.IntrinsicReward` arguments (``modalities``,
            ``metadata``, ``feature_dim``, ``buffer_size``, ``batch_size``, ``learning_starts``,
            ``train_freq``, ``gradient_steps``, ``learning_rate``, ``device``, ``seed``, ...).
    """

    name = "semi"
    component_names: tuple[str, ...] = ("perceptual", "action")
    score_fields = ("next_obs",)
    unsaved_kwargs = ("policy",)

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        *,
        use_action: bool = True,
        temperature: float = 0.05,
        action_weight: float = 1.0,
        sync_every: int = 1024,
        policy: PolicyFn | None = None,
        reference_size: int | None = None,
        include_self: bool = False,
        imitation_weight: float = 1.0,
        policy_hidden: int = 256,
        lag_encoder: bool = False,
        whiten_inputs: bool = True,
        negatives: str = "distinct",
        balance_terms: bool = True,
        **kwargs,
    ):
        if not temperature > 0:
            raise ValueError(f"temperature must be > 0, got {temperature!r}")
        if negatives not in NEGATIVES:
            raise ValueError(
                f"negatives must be one of {NEGATIVES} ('distinct': duplicates of the positive or of the "
                f"anchor leave Eq. 2's denominator; 'literal': the formula as printed), got {negatives!r}"
            )
        if isinstance(action_weight, bool) or not (isinstance(action_weight, (int, float, np.integer, np.floating))
                                                    and np.isfinite(action_weight) and action_weight >= 0):
            raise ValueError(f"action_weight (the paper's gamma) must be a finite number >= 0, got {action_weight!r}")
        require_int("sync_every", sync_every, 1)
        self.use_action = bool(use_action)
        self._policy_fn = policy
        # The alignment predictor trains on the stored observations: O_t when the own policy head
        # needs (O_t, a_t) anyway, else O_{t+1} (see "Training data" in the module docstring).
        self.buffer_fields = ("obs", "actions") if self.use_action and policy is None else ("next_obs",)
        self._field = self.buffer_fields[0]
        self.lag_encoder = bool(lag_encoder)
        self.component_names = ("perceptual", "action") if self.use_action else ("perceptual",)
        kwargs.setdefault("gradient_steps", DEFAULT_GRADIENT_STEPS)  # see "Training schedule"
        super().__init__(observation_space, action_space, **kwargs)
        self.temperature = float(temperature)
        self.action_weight = float(action_weight)
        self.sync_every = int(sync_every)
        self.reference_size = self.batch_size - 1 if reference_size is None else int(reference_size)
        if self.reference_size < 1:
            raise ValueError(f"reference_size must be >= 1, got {self.reference_size}")
        self.reference_size = min(self.reference_size, self.buffer_size)
        self.include_self = bool(include_self)
        self.negatives = negatives
        self.balance_terms = bool(balance_terms) and self.use_action
        self.digest = StreamDigest(observation_space, self.modality_keys)
        self.imitation_weight = float(imitation_weight)
        self.whiten_keys = [k for k, kind in self.modalities.items() if kind in _WHITENED_KINDS] \
            if whiten_inputs else []
        with self.seeded():
            self.nets["encoder"] = MultiModalEncoder(observation_space, self.modalities, self.feature_dim)
            for k in self.whiten_keys:
                encoders = self.nets["encoder"].encoders
                encoders[k] = WhitenedEncoder(encoders[k], observation_space.spaces[k])
            if self.use_action:
                self.nets["policy"] = mlp([self.feature_dim, policy_hidden, policy_hidden, policy_hidden, self.action_codec.dim])
                if self.lag_encoder:
                    self.nets["lagged_encoder"] = copy.deepcopy(self.nets["encoder"]).requires_grad_(False)
                self.nets["lagged_policy"] = copy.deepcopy(self.nets["policy"]).requires_grad_(False)
                self.nets["term_scale"] = RunningScale(2)
        trained = list(self.nets["encoder"].parameters())
        if self.use_action:
            trained += list(self.nets["policy"].parameters())
        self.setup_optimizer(trained)
        self.nets.eval()
        self.register_masks = subset_masks(len(self.modality_keys), self.device)
        w = self.register_masks.float()
        self._subset_weights = w / w.sum(1, keepdim=True)  # (S, M): Eq. 3 as a weighted mean
        self._since_sync = 0
        self._ref_feats: torch.Tensor | None = None
        self._ref_digests: torch.Tensor | None = None
        self._ref_stale = True
        self._pending_ref: tuple[torch.Tensor, torch.Tensor] | None = None

    # ------------------------------------------------------------------ policy hook
    def set_policy(self, fn: PolicyFn | None) -> None:
        """Use ``fn(obs, mask) -> (B, A)`` as ``pi_r`` (``None``: back to SEMI's own lagged head)."""
        if fn is None and self.use_action and "obs" not in self.buffer_fields:
            raise ValueError(
                "this SEMI was built with policy= and does not store O_t, so its own head cannot "
                "be trained; build a new SEMI without policy= to use the built-in head"
            )
        self._policy_fn = fn

    @property
    def policy(self) -> PolicyFn | None:
        """The external ``pi_r`` hook, or ``None`` when SEMI's own lagged head is used."""
        return self._policy_fn

    def sync_policy(self) -> None:
        """Copy the trained encoders and policy head into ``pi_r`` now."""
        if self.use_action:
            if self.lag_encoder:
                self.nets["lagged_encoder"].load_state_dict(self.nets["encoder"].state_dict())
            self.nets["lagged_policy"].load_state_dict(self.nets["policy"].state_dict())
        self._since_sync = 0

    @torch.no_grad()
    def alignment_accuracy(self, obs: Mapping[str, np.ndarray], batch_size: int | None = None) -> tuple[float, float]:
        """Cross-modal retrieval accuracy on observations ``obs`` (e.g. held out), and its chance level.

        The observations are taken in consecutive batches of ``batch_size`` (default the training
        batch size; a shorter last batch is dropped unless it is the only one) and scored by
        :func:`~semi_reward.nets.incongruity.retrieval_accuracy` (the metric ``semi/alignment_accuracy`` of training).

        Returns:
            ``(accuracy, chance)``, both averaged over the batches.
        """
        o = validate_observations(obs, self.observation_space, self.modality_keys, "obs", None)
        n = batch_size_of(o)
        size = min(int(batch_size or self.batch_size), n)
        accs, chances = [], []
        for s in range(0, n - size + 1, size):
            rows = {k: v[s:s + size] for k, v in o.items()}
            u = F.normalize(self._features(self._tensors(rows)), dim=-1)
            acc, chance = retrieval_accuracy(u, self._digests(rows))
            accs.append(acc)
            chances.append(chance)
        return float(np.mean(accs)), float(np.mean(chances))

    # ------------------------------------------------------------------ reference batch
    def _tensors(self, rows: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
        return {key: torch.as_tensor(v, device=self.device) for key, v in rows.items()}

    def _digests(self, obs: Mapping[str, np.ndarray | torch.Tensor]) -> torch.Tensor:
        """``(B, M)`` stream digests (for the false-negative rule and the alignment metric)."""
        cpu = {k: (v.cpu().numpy() if isinstance(v, torch.Tensor) else v) for k, v in obs.items()}
        return torch.from_numpy(self.digest(cpu)).to(self.device)

    def _features(self, obs: Mapping[str, torch.Tensor], encoder: str = "encoder") -> torch.Tensor:
        """``(B, M, F)`` features of raw observations."""
        return self.nets[encoder].stacked(obs)

    def _encode_rows(self, idx) -> tuple[torch.Tensor, torch.Tensor]:
        rows = self.buffer.get(np.asarray(idx))[self._field]
        with torch.no_grad():
            return F.normalize(self._features(self._tensors(rows)), dim=-1), self._digests(rows)

    def _reference(self) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """The cached reference features ``(R, M, F)`` and digests ``(R, M)``, drawn / extended /
        refreshed as documented."""
        n = len(self.buffer)
        have = 0 if self._ref_feats is None else self._ref_feats.shape[0]
        fresh = self._ref_feats is not None and not self._ref_stale
        if n == 0 or (fresh and have >= min(self.reference_size, n)):
            # nothing to draw from (e.g. loaded without the buffer): keep the cached batch if any
            return self._ref_feats, self._ref_digests
        if fresh and not self.buffer.full:
            # a short cache holds all rows [0, have) of the (append-only) buffer: add the new rows
            feats, digests = self._encode_rows(np.arange(have, min(n, self.reference_size)))
            self._ref_feats = torch.cat([self._ref_feats, feats], dim=0)
            self._ref_digests = torch.cat([self._ref_digests, digests], dim=0)
        else:
            k = min(self.reference_size, n)
            self._ref_feats, self._ref_digests = self._encode_rows(
                torch.randperm(n, generator=self.generator)[:k].numpy())
        self._ref_stale = False
        return self._ref_feats, self._ref_digests

    # ------------------------------------------------------------------ IntrinsicReward hooks
    def _pi_r(self, next_obs: Mapping[str, torch.Tensor], u: torch.Tensor) -> torch.Tensor:
        """``pi_r`` on all subsets: ``(S, B, A)``; ``u`` = normalised current features ``(B, M, F)``."""
        masks = self.register_masks
        if self._policy_fn is not None:
            return torch.stack([self._policy_fn(dict(next_obs), mk) for mk in masks], dim=0).float()
        if self.lag_encoder:
            u = F.normalize(self._features(next_obs, "lagged_encoder"), dim=-1)
        z = torch.matmul(self._subset_weights, u).transpose(0, 1)  # (S, B, F): Eq. 3 for every subset
        s, b, f = z.shape
        logits = self.nets["lagged_policy"](z.reshape(s * b, f))
        return self.action_codec.head_activation(logits).reshape(s, b, -1)

    def _score(self, obs, actions, next_obs):
        u = F.normalize(self._features(next_obs), dim=-1)
        ref, ref_digests = self._reference()
        exclude = None
        if self.negatives != "literal":
            digests = self._digests(next_obs)
            exclude = false_negative_mask(digests, digests if ref is None else ref_digests)
        losses = perceptual_losses(u, self.temperature, ref, self.include_self, normalized=True, exclude=exclude)
        out = {"perceptual": perceptual_reward(losses)}
        if self.use_action:
            out["action"] = action_incongruity(self._pi_r(next_obs, u))
        return out

    def _combine(self, components):
        total = components["perceptual"]
        if self.use_action:
            if self.balance_terms:
                scale = self.nets["term_scale"].scale
                return total / scale[0] + self.action_weight * components["action"] / scale[1]
            total = total + self.action_weight * components["action"]
        return total

    def _loss(self, batch):
        obs = batch[self._field]
        digests = self._digests(obs)
        exclude = None if self.negatives == "literal" else false_negative_mask(digests)
        feats = self._features(obs)  # (N, M, F)
        losses = perceptual_losses(feats, self.temperature, None, self.include_self, exclude=exclude)
        n, m, _ = feats.shape
        pairs = pair_mask(m, feats.device)
        perceptual = losses[:, pairs].mean()
        with torch.no_grad():
            u = F.normalize(feats.detach(), dim=-1)
            acc, chance = retrieval_accuracy(u, digests)
            if self.balance_terms:  # the scales of r^p and r^a on this minibatch (see "Weighing")
                r_a = action_incongruity(self._pi_r(obs, u))
                self.nets["term_scale"].update(torch.stack([perceptual_reward(losses.detach()), r_a], dim=1))
        # this minibatch becomes the next reference batch when it is big enough (see docstring)
        self._pending_ref = (u[: self.reference_size], digests[: self.reference_size])
        metrics = {"perceptual_loss": perceptual.item(), "alignment_accuracy": acc, "alignment_chance": chance}
        loss = perceptual
        if self.use_action and self._policy_fn is None and "actions" in batch:
            masks = random_masks(n, m, self.generator, u.device)
            logits = self.nets["policy"](fuse(u, masks))  # detached features of O_t
            imitation = self.action_codec.imitation_loss(logits, batch["actions"])
            loss = loss + self.imitation_weight * imitation
            metrics["imitation_loss"] = imitation.item()
        if self.balance_terms:
            metrics["perceptual_scale"], metrics["action_scale"] = self.nets["term_scale"].scale.tolist()
        metrics["loss"] = loss.item()
        return loss, metrics

    def _on_observe(self, num_new: int) -> None:
        self._since_sync += num_new
        if self._since_sync >= self.sync_every:
            self.sync_policy()

    def _scoring_state(self) -> Any:
        have = None if self._ref_feats is None or self._ref_stale else int(self._ref_feats.shape[0])
        return have, len(self.buffer), self._since_sync

    def _observe_changes_scores(self, state, observed, since, b, rounds):
        # the reference batch is extended or drawn anew at the next score while it holds fewer
        # than min(reference_size, stored) rows; a round makes its last minibatch the reference;
        # SEMI's own pi_r head is copied every sync_every rows
        have, stored, since_sync = state
        stored = min(stored + b, self.buffer.capacity)
        want = min(self.reference_size, stored)
        changed = have is None or have < want
        have = want if changed else have
        if rounds:
            have = min(self.batch_size, stored, self.reference_size)
        since_sync += b
        if since_sync >= self.sync_every:
            changed, since_sync = changed or (self.use_action and self._policy_fn is None), 0
        return changed, (have, stored, since_sync)

    def _after_update(self) -> None:
        pending, self._pending_ref = self._pending_ref, None
        n = len(self.buffer)
        if pending is not None and pending[0].shape[0] >= min(self.reference_size, n) and (
                pending[0].shape[0] >= self.reference_size or pending[0].shape[0] == n):
            (self._ref_feats, self._ref_digests), self._ref_stale = pending, False
        else:
            self._ref_stale = True

    def _extra_state(self) -> dict:
        return {"since_sync": self._since_sync,
                "ref_feats": None if self._ref_feats is None else self._ref_feats.detach().cpu(),
                "ref_digests": None if self._ref_digests is None else self._ref_digests.cpu(),
                "ref_stale": self._ref_stale}

    def _load_extra_state(self, state) -> None:
        self._since_sync = int(state.get("since_sync", 0))
        ref, digests = state.get("ref_feats"), state.get("ref_digests")
        self._ref_feats = None if ref is None else ref.to(self.device)
        self._ref_digests = None if digests is None else digests.to(self.device)
        self._ref_stale = bool(state.get("ref_stale", True)) or (self._ref_feats is not None and self._ref_digests is None)
