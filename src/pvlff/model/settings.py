"""Typed settings of the groups the training code reads field by field (`model.sampling`,
`model.losses`, `model.slow_center` in conf/model/pvlff.yaml, where the defaults and their
reasons live). Building one from a config mapping fails on a missing or unknown key."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any


def from_mapping(cls, values: dict[str, Any], where: str):
    """`cls(**values)`, with an error naming the config group and the keys that do not fit."""
    names = {f.name for f in fields(cls)}
    unknown, missing = sorted(set(values) - names), sorted(names - set(values))
    if unknown or missing:
        raise ValueError(f"{where}: unknown keys {unknown}, missing keys {missing} (expected {sorted(names)})")
    return cls(**values)


@dataclass(frozen=True)
class SamplingSettings:
    min_near: float  # metres in front of the camera before the first sample
    warmup_steps: int  # dense stratified sampling until the occupancy grid has seen the scene
    occupancy_every: int  # steps between occupancy-grid refreshes
    dense_samples: int
    probes: int  # grid lookups per ray to place the importance samples
    importance_depth_cells: float  # occupied cells that dim a ray to e^-1 (caps the grid's density)
    importance_samples: int
    uniform_samples: int
    render_importance_samples: int  # rendering whole views
    render_uniform_samples: int
    render_colour_min_weight: float | None  # whole views: the colour head only at samples weighing this much
    feature_samples: int | None  # the feature heads' samples per ray (highest weight); None: all

    def importance(self, training: bool) -> tuple[int, int]:
        """Importance and uniform samples per ray, for a training step or for whole views."""
        if training:
            return self.importance_samples, self.uniform_samples
        return self.render_importance_samples, self.render_uniform_samples


@dataclass(frozen=True)
class LossSettings:
    weights: dict[str, float]  # rgb, depth, semantic, contrastive
    min_depth: float  # GT depth at or below this is invalid
    temperature: float  # of the contrastive cross-entropy
    group_size: int  # rays per contrastive group: anchor, positive, negatives
    contrastive_anchors_only: bool  # only the anchors learn (published); false: every ray of a group
    semantic_depth_power: float  # each ray's semantic term weighs (depth)^-power, mean 1 a batch (0: equal, published)


@dataclass(frozen=True)
class SlowCenterSettings:
    enabled: bool
    weight: float  # inside the contrastive term
    ema_decay: float
    centre_momentum: float  # running mean of each mask's EMA anchor features


@dataclass(frozen=True)
class CameraOptSettings:
    mode: str | bool  # off (YAML: false), so3xr3 or se3 (pvlff.model.camera_refinement)
    lr: float  # the corrections' learning rate
    prior_weight: float  # of the corrections' Gaussian prior in the loss
    prior_cm: float  # its scale in position
    prior_deg: float  # and in orientation


@dataclass(frozen=True)
class AppearanceSettings:
    mode: str | bool  # off (YAML: false) or affine: a per-frame gain and offset of each channel
    lr: float
