"""A smooth camera trajectory inside a procedural room that keeps several objects in view."""

from __future__ import annotations

import numpy as np

from data_modules.camera import look_at
from data_modules.procedural.layout import LayoutError, Room
from data_modules.procedural.renderer import cast, labels

_UP = np.array([0.0, 0.0, 1.0])


class _Checker:
    """Free-space and visibility tests for candidate views."""

    def __init__(self, room: Room, K: np.ndarray, image_size: tuple[int, int], void_id: int, cfg):
        self.room, self.cfg, self.void_id = room, cfg, void_id
        s = cfg.check_downscale
        self.size = (image_size[0] // s, image_size[1] // s)
        self.K = K.copy()
        self.K[:2] /= s
        self.structural = {o.instance_id for o in room.objects if o.structural}

    def eye_ok(self, eye: np.ndarray) -> bool:
        lo, hi = self.cfg.eye_height
        return lo <= eye[2] <= hi and self.room.boxes.parts.distance(eye[None])[0].min() >= self.cfg.clearance

    def view_ok(self, eye: np.ndarray, target: np.ndarray) -> bool:
        direction = target - eye
        pitch = np.degrees(np.arcsin(direction[2] / np.linalg.norm(direction)))
        if not self.cfg.pitch_deg[0] <= pitch <= self.cfg.pitch_deg[1]:
            return False
        _, _, _, part = cast(self.room, self.K, look_at(eye, target, _UP), *self.size)
        _, instance = labels(self.room, part, self.void_id)
        ids, counts = np.unique(instance, return_counts=True)
        keep = [
            c / instance.size >= self.cfg.min_object_fraction
            for i, c in zip(ids, counts, strict=True)
            if i > 0 and i not in self.structural
        ]
        return sum(keep) >= self.cfg.min_visible_objects


def sample_trajectory(
    room: Room, K: np.ndarray, image_size: tuple[int, int], num_views: int, void_id: int, cfg, rng: np.random.Generator
) -> np.ndarray:
    """[num_views, 4, 4] camera-to-world poses: keyframes (eye, look-at target) joined by
    `cfg.views_per_segment` interpolated views each, every view in free space and seeing at
    least `cfg.min_visible_objects` objects."""
    check = _Checker(room, K, image_size, void_id, cfg)
    targets = [o.centre for o in room.objects if not o.structural]
    lo = np.array([0.0, 0.0, cfg.eye_height[0]])
    hi = np.array([room.size[0], room.size[1], cfg.eye_height[1]])

    def keyframe(previous: np.ndarray | None):
        eye = rng.uniform(lo, hi)
        if previous is not None:  # stay within reach of the last keyframe for a smooth path
            step = eye - previous
            norm = np.linalg.norm(step)
            if norm > cfg.max_key_distance:
                eye = previous + step * cfg.max_key_distance / norm
        target = targets[int(rng.integers(len(targets)))] + rng.normal(0.0, cfg.target_jitter, 3)
        return eye, target

    def turn_ok(eye_a, target_a, eye_b, target_b) -> bool:
        a, b = target_a - eye_a, target_b - eye_b
        cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
        return np.degrees(np.arccos(np.clip(cos, -1, 1))) <= cfg.max_turn_deg

    for _ in range(cfg.max_tries):
        eye, target = keyframe(None)
        if check.eye_ok(eye) and check.view_ok(eye, target):
            break
    else:
        raise LayoutError(
            f"no free camera position seeing {cfg.min_visible_objects} objects after {cfg.max_tries} tries"
        )
    poses = [look_at(eye, target, _UP)]
    n = cfg.views_per_segment
    while len(poses) < num_views:
        for _ in range(cfg.max_tries):
            eye2, target2 = keyframe(eye)
            if not turn_ok(eye, target, eye2, target2):
                continue
            ts = (np.arange(1, n + 1) / n)[:, None]
            ease = ts * ts * (3 - 2 * ts)  # smoothstep: slow in and out at keyframes
            eyes, aims = eye + ease * (eye2 - eye), target + ease * (target2 - target)
            if all(check.eye_ok(e) for e in eyes) and all(check.view_ok(e, a) for e, a in zip(eyes, aims, strict=True)):
                break
        else:
            raise LayoutError(
                f"trajectory stuck after {len(poses)} views: no reachable keyframe in {cfg.max_tries} tries"
            )
        poses += [look_at(e, a, _UP) for e, a in zip(eyes, aims, strict=True)]
        eye, target = eye2, target2
    return np.stack(poses[:num_views])
