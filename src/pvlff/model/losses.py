"""The training losses of PVLFF (weights and temperature live in conf/)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torchmetrics.functional.image import peak_signal_noise_ratio


def rgb_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared error of colours [R, 3]."""
    return F.mse_loss(pred, target)


def psnr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Peak signal-to-noise ratio (dB) of colours in [0, 1], any matching shapes (rays or a view)."""
    return peak_signal_noise_ratio(pred, target, data_range=1.0)


def depth_loss(pred: torch.Tensor, target: torch.Tensor, min_depth: float) -> torch.Tensor:
    """L1 of planar depths [R] over rays whose ground-truth depth exceeds `min_depth` (0 = invalid
    and NaN are skipped); 0 when no ray is valid."""
    valid = target > min_depth  # False for NaN too
    if not valid.any():
        return pred.sum() * 0.0
    return (pred[valid] - target[valid]).abs().mean()


def semantic_loss(pred: torch.Tensor, teacher: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """L1 between rendered semantic features and the raw teacher features [R, C], divided by C;
    `weights` [R] (mean 1) weigh the rays, None weighs them equally (published)."""
    per_ray = (pred - teacher).abs().sum(-1)
    return (per_ray if weights is None else per_ray * weights).mean() / pred.shape[-1]


def depth_weights(depth: torch.Tensor, min_depth: float, power: float) -> torch.Tensor | None:
    """[R] weights of the rays by their GT depth [R], depth^-power normalised to mean 1: a teacher
    sees a surface sharper from nearby (its cells cover less of it, its objects look larger), so
    the near views say more. Rays without a valid depth take the median valid depth; None for
    power 0 or when no ray has a depth."""
    valid = depth > min_depth  # False for NaN too
    if power == 0 or not valid.any():
        return None
    filled = torch.where(valid, depth, depth[valid].median())
    weights = filled.pow(-power)
    return weights / weights.mean()


def contrastive_loss(groups: torch.Tensor, temperature: float, anchors_only: bool) -> torch.Tensor:
    """InfoNCE over groups [G, 2 + K, D] of (anchor, positive, K negatives) instance features:
    cross-entropy of [cos(a, p), cos(a, n_1..K)] / temperature with the positive as target.
    anchors_only: positives and negatives are detached, only the anchors are pulled and pushed
    (published); else every ray of a group learns: the positive is pulled, the negatives pushed."""
    groups = F.normalize(groups, dim=-1)
    anchor, others = groups[:, 0], groups[:, 1:]
    if anchors_only:
        others = others.detach()
    logits = torch.einsum("gd,gkd->gk", anchor, others) / temperature
    return F.cross_entropy(logits, torch.zeros(len(groups), dtype=torch.long, device=groups.device))


def slow_center_loss(anchor: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
    """L1(anchor, centre) + (1 - cos(anchor, centre)) for normalised anchors [G, D] and their
    masks' slow centres [G, D] (detached)."""
    anchor, centre = F.normalize(anchor, dim=-1), F.normalize(centre, dim=-1).detach()
    return (anchor - centre).abs().sum(-1).mean() + (1.0 - (anchor * centre).sum(-1)).mean()
