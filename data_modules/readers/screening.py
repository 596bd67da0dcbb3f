"""Frames a real sensor got wrong, named and dealt with as a room is opened (every reader's Scene
passes through here: data_modules.frame_store.open_scene), before anything trains on them:

- depth that is NaN, infinite or negative reads as missing (0), as ScanNet's reader gives it;
- a frame without any valid depth in a room with depth still teaches colour and features;
- a camera that jumps off its trajectory and back (a tracking failure: a pose off by metres)
  leaves the splits.

Each is a warning that names the frames; nothing else of the room changes.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from data_modules.scene import Scene

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Screening:
    # a camera this far from both its neighbours in frame order, which lie closer to each other
    # than to it, jumped off its trajectory and back (a tracking failure)
    max_pose_jump_m: float


def _named(scene: Scene, frames: np.ndarray, limit: int = 8) -> str:
    names = [scene.frame_ids[i] for i in frames[:limit]]
    return ", ".join(names) + (f" and {len(frames) - limit} more" if len(frames) > limit else "")


def pose_outliers(centres: np.ndarray, max_jump: float) -> np.ndarray:
    """Indices of camera centres [N, 3] (in frame order) that lie farther than `max_jump` from
    both neighbours while the neighbours lie closer to each other than to it: a spike off the
    trajectory and back, not a capture that moves on (the built-in rooms step up to 1.1 m)."""
    if len(centres) < 3:
        return np.zeros(0, np.int64)
    before = np.linalg.norm(centres[1:-1] - centres[:-2], axis=-1)
    after = np.linalg.norm(centres[1:-1] - centres[2:], axis=-1)
    across = np.linalg.norm(centres[2:] - centres[:-2], axis=-1)
    spike = (before > max_jump) & (after > max_jump) & (across < np.minimum(before, after))
    return np.flatnonzero(spike) + 1


def screen_frames(scene: Scene, s: Screening) -> Scene:
    """The scene with its faulty frames dealt with (see the module's docstring)."""
    depth = scene.depth
    broken = ~np.isfinite(depth) | (depth < 0)
    if broken.any():
        frames = np.flatnonzero(broken.any((1, 2)))
        log.warning(
            "%s: depth of frames %s is NaN, infinite or negative at %d pixels: read as missing (0)",
            scene.name,
            _named(scene, frames),
            int(broken.sum()),
        )
        depth = np.where(broken, np.float32(0), depth).astype(np.float32)
    empty = np.flatnonzero(~(depth > 0).any((1, 2)))
    if len(empty) and len(empty) < scene.num_frames:  # a room without depth at all is a capture without it
        log.warning(
            "%s: frames %s have no valid depth: they teach colour and features, not depth",
            scene.name,
            _named(scene, empty),
        )
    off = pose_outliers(scene.poses[:, :3, 3], s.max_pose_jump_m)
    split = scene.split
    if len(off):
        log.warning(
            "%s: the cameras of frames %s lie more than %.2f m from their trajectory neighbours (a tracking "
            "failure?): left out of training and scoring",
            scene.name,
            _named(scene, off),
            s.max_pose_jump_m,
        )
        split = {k: np.setdiff1d(v, off) for k, v in split.items()}
    if depth is scene.depth and split is scene.split:
        return scene
    return dataclasses.replace(scene, depth=depth, split=split)
