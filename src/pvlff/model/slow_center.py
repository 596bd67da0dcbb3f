"""Slow centres of the instance masks: an EMA copy of the instance branch, and per-mask centres
kept up to date from the anchors each step already renders.

The published code re-rendered 128 pixels of every (image, mask) through the EMA branch every
1000 steps (about +50% training time). Here the EMA branch is evaluated only on the step's
anchor rays, and each mask's centre is a running mean of those features: the cost is one small
forward pass per step, and every centre stays fresh.
"""

from __future__ import annotations

import copy

import torch
from torch import nn


class EmaCopy(nn.Module):
    """A frozen copy of `module` whose submodules named in `follow` track it:
    p_ema <- d p_ema + (1 - d) p. Only what the EMA branch evaluates needs to follow (the instance
    branch, a third of the field's parameters in `builtin_cpu`: a cheaper step); the rest of the
    copy keeps its first values, so that checkpoints keep their layout."""

    def __init__(self, module: nn.Module, decay: float, follow: tuple[str, ...]):
        super().__init__()
        self.decay, self.follow = decay, follow
        self.module = copy.deepcopy(module).requires_grad_(False)

    def _followed(self, module: nn.Module) -> list[torch.Tensor]:
        return [p for name in self.follow for p in module.get_submodule(name).parameters()]

    @torch.no_grad()
    def update(self, source: nn.Module) -> None:
        for ema, live in zip(self._followed(self.module), self._followed(source), strict=True):
            ema.lerp_(live.detach(), 1.0 - self.decay)

    def forward(self, *args, **kwargs):
        return self.module(*args, **kwargs)


class MaskCentres(nn.Module):
    """Running means [M, D] of normalised instance features, one per mask of the scene."""

    def __init__(self, num_masks: int, dim: int, momentum: float):
        super().__init__()
        self.momentum = momentum
        self.register_buffer("centres", torch.zeros(num_masks, dim))
        self.register_buffer("seen", torch.zeros(num_masks, dtype=torch.bool))

    @torch.no_grad()
    def update(self, mask_ids: torch.Tensor, features: torch.Tensor) -> None:
        """Fold features [G, D] of anchors in masks mask_ids [G] into the centres (a mask seen for
        the first time takes the mean of its anchors)."""
        features = nn.functional.normalize(features, dim=-1)
        ids, inverse = torch.unique(mask_ids, return_inverse=True)
        sums = torch.zeros(len(ids), features.shape[1], dtype=features.dtype, device=features.device)
        sums.index_add_(0, inverse, features)
        counts = torch.bincount(inverse, minlength=len(ids)).to(features.dtype)[:, None]
        means = sums / counts
        old = self.centres[ids]
        keep = self.seen[ids][:, None]
        self.centres[ids] = torch.where(keep, self.momentum * old + (1 - self.momentum) * means, means)
        self.seen[ids] = True

    def lookup(self, mask_ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Centres [G, D] of masks [G] and whether each has been seen before [G]."""
        return self.centres[mask_ids], self.seen[mask_ids]
