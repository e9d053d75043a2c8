"""SEMI's incongruity measures as functions of features (the paper's Eq. 1-4; :mod:`semi_reward.rewards.semi`).

* :func:`perceptual_losses`: Eq. 2, the contrastive loss of every ordered pair of modalities of
  every observation against a reference batch; :func:`perceptual_reward` sums a pair's losses
  into ``r^p`` (Eq. 1);
* :func:`false_negative_mask`: the streams left out of Eq. 2's denominator because they duplicate
  the anchor or the positive (``negatives="distinct"``);
* :func:`action_incongruity`: Eq. 4, the spread of ``pi_r``'s outputs over modality subsets;
* :func:`retrieval_accuracy`: cross-modal retrieval among the true negatives, and its chance level;
* :func:`pair_mask`: the ordered pairs ``i != j`` of ``M`` modalities.

Example:
    >>> import torch
    >>> u = torch.nn.functional.normalize(torch.randn(4, 2, 8, generator=torch.Generator().manual_seed(0)), dim=-1)
    >>> tuple(perceptual_losses(u, 0.1, normalized=True).shape)
    (4, 2, 2)
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = [
    "perceptual_losses",
    "perceptual_reward",
    "action_incongruity",
    "false_negative_mask",
    "retrieval_accuracy",
    "pair_mask",
]


_EYE_CACHE: dict[tuple[int, str], torch.Tensor] = {}


def _eye(m: int, device) -> torch.Tensor:
    """Cached boolean identity (scoring runs every env step: avoid rebuilding small constants)."""
    key = (m, str(device))
    eye = _EYE_CACHE.get(key)
    if eye is None:
        eye = _EYE_CACHE[key] = torch.eye(m, dtype=torch.bool, device=device)
    return eye


def pair_mask(m: int, device) -> torch.Tensor:
    return ~_eye(m, device)


def false_negative_mask(digests: torch.Tensor, reference: torch.Tensor | None = None) -> torch.Tensor:
    """Reference streams that are **not** negatives of an anchor: ``(B, M, N, M)`` bool.

    Entry ``[k, i, n, m]`` is True when stream ``o^m_n`` must leave the denominator of Eq. 2 for
    anchor ``o^i_k``: it is a duplicate of ``o^m_k`` (a copy of the positive, of the anchor, or of
    the anchor's other streams), or observation ``n``'s anchor-modality stream ``o^i_n`` is a
    duplicate of the anchor (then all of ``n``'s streams are as good positives as ``k``'s own).
    Without a ``reference`` the N observations are the batch itself (``n = k`` is then masked
    too: it is handled by the own-observation terms).

    Args:
        digests: ``(B, M)`` stream digests of the anchors' observations
            (:class:`semi_reward.digest.StreamDigest`).
        reference: ``(R, M)`` digests of the reference observations (``None``: in-batch).

    Example:
        >>> d = torch.tensor([[1, 7], [1, 8], [2, 7]])   # rows 0, 1 share audio; rows 0, 2 share images
        >>> false_negative_mask(d)[0, 0].tolist()          # anchor: row 0's stream 0
        [[True, True], [True, True], [False, True]]
    """
    ref = digests if reference is None else reference
    same = digests[:, None, :] == ref[None, :, :]  # (B, N, M): o^m_n duplicates o^m_k
    # [k, i, n, m] = same[k, n, i] | same[k, n, m]: the first term laid out once, then or-ed in place
    # (3.5x faster than one broadcast | of the two strided views at B = N = 256)
    out = same.transpose(1, 2).unsqueeze(-1).expand(-1, -1, -1, same.shape[2]).contiguous()
    return out.logical_or_(same.unsqueeze(1))


def perceptual_losses(
    features: torch.Tensor,
    temperature: float,
    reference: torch.Tensor | None = None,
    include_self: bool = False,
    normalized: bool = False,
    exclude: torch.Tensor | None = None,
) -> torch.Tensor:
    """Eq. 2 for every ordered modality pair: ``L[k, i, j] = L(o^i_k, o^j_k)``, shape ``(B, M, M)``.

    Args:
        features: ``(B, M, F)`` features of the observations to score (any norm; cosine is used).
        temperature: tau.
        reference: ``None``: in-batch (the B observations are the N of Eq. 2, as in training).
            ``(R, M, F)``: each observation ``k`` is scored on its own against the reference set,
            i.e. its N = R + 1 observations are itself and the R reference observations.
        include_self: keep the anchor-with-itself term ``exp(1/tau)`` in the denominator.
        normalized: ``features`` and ``reference`` are already L2-normalised (skips that step).
        exclude: optional ``(B, M, N, M)`` bool, True for the streams of the other observations
            that leave the denominator (:func:`false_negative_mask`); N = B in-batch, else R.

    The diagonal ``L[k, i, i]`` is 0 (not a pair).

    Example:
        >>> f = torch.tensor([[[1.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [0.0, 1.0]]])
        >>> round(perceptual_losses(f, 1.0)[0, 0, 1].item(), 4)  # log(1 + 2/e)
        0.5514
    """
    u = features if normalized else F.normalize(features, dim=-1)
    b, m, f = u.shape
    own = torch.bmm(u, u.transpose(1, 2)) / temperature  # (B, M, M): sim(o^i_k, o^m_k)
    if not include_self:
        own_den = own.masked_fill(_eye(m, u.device), float("-inf"))
    else:
        own_den = own
    if reference is None:
        s = torch.einsum("kif,nmf->kinm", u, u) / temperature  # (B, M, B, M)
        s = s.masked_fill(_eye(b, u.device)[:, None, :, None], float("-inf"))  # keep n != k only
    else:
        r = reference if normalized else F.normalize(reference, dim=-1)
        s = (u.reshape(b * m, f) @ r.reshape(-1, f).T).reshape(b, m, -1, m) / temperature  # (B, M, R, M)
    if exclude is not None:
        s = s.masked_fill(exclude, float("-inf"))
    cands = torch.cat([own_den, s.reshape(b, m, -1)], dim=-1)
    lse = torch.logsumexp(cands, dim=-1)  # (B, M)
    losses = lse[:, :, None] - own
    return losses.masked_fill(_eye(m, u.device), 0.0)


def perceptual_reward(losses: torch.Tensor) -> torch.Tensor:
    """``r^p = sum_{i<j} L(o^i, o^j)`` from :func:`perceptual_losses` output ``(B, M, M)`` -> ``(B,)``."""
    return torch.triu(losses, diagonal=1).sum(dim=(-2, -1))


def action_incongruity(actions: torch.Tensor) -> torch.Tensor:
    """Eq. 4: ``actions`` ``(S, B, A)`` of ``pi_r`` on the S = 2^M - 1 subsets -> ``(B,)``."""
    mean = actions.mean(dim=0, keepdim=True)
    return (actions - mean).pow(2).sum(-1).mean(0)


def retrieval_accuracy(u: torch.Tensor, digests: torch.Tensor | None = None) -> tuple[float, float]:
    """Cross-modal retrieval in a batch, and its chance level: ``(accuracy, chance)``.

    For every anchor ``o^i_k`` and other modality ``j``, a hit is ``o^j_k`` being more similar to
    the anchor than every **true negative** ``o^j_n`` (the streams :func:`false_negative_mask`
    keeps; all ``n != k`` without ``digests``). Chance is the mean of ``1 / (1 + negatives)``
    over the anchors: ``1/N`` when no stream has a duplicate.

    Args:
        u: ``(N, M, F)`` L2-normalised features.
        digests: optional ``(N, M)`` stream digests.
    """
    n, m, _ = u.shape
    sim = torch.einsum("kif,njf->kijn", u, u)  # anchor (k,i) vs modality j of every n
    own = torch.diagonal(sim, dim1=0, dim2=3).permute(2, 0, 1)  # (N, M, M): sim(o^i_k, o^j_k)
    if digests is None:
        negative = ~_eye(n, u.device)[:, None, None, :].expand(n, m, m, n)
    else:
        negative = ~false_negative_mask(digests).permute(0, 1, 3, 2)  # (k, i, j, n)
    best = sim.masked_fill(~negative, float("-inf")).amax(-1)
    pairs = pair_mask(m, u.device)
    hit = (own > best)[:, pairs]
    chance = 1.0 / (1.0 + negative.sum(-1)[:, pairs].float())
    return hit.float().mean().item(), chance.mean().item()
