"""Generate a built-in scene: lay out a room, fly a camera through it, render every view."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from data_modules.camera import PINHOLE, intrinsics_from_fov
from data_modules.classes import ClassSet
from data_modules.point_fusion import fuse_labelled_frames
from data_modules.procedural.descriptions import describe_room
from data_modules.procedural.layout import build_room
from data_modules.procedural.renderer import render_view
from data_modules.procedural.sensor import exposure_drift, noisy_poses, sensor_rng, structured_light_depth
from data_modules.procedural.trajectory import sample_trajectory
from data_modules.readers.frames import every_kth_split
from data_modules.scene import Scene


def scene_rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Separate streams for the layout and the trajectory, so a change of trajectory settings
    keeps the same room."""
    layout, trajectory = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(layout), np.random.default_rng(trajectory)


def generate_scene(cfg, classes: ClassSet, seed: int, progress: bool, sensor) -> Scene:
    """Render the procedural scene described by `cfg` (the `scene` config group) for `seed`, as
    `sensor` (the `sensor` group) hands it over; the labels come from the exact renders."""
    layout_rng, trajectory_rng = scene_rngs(seed)
    room = build_room(cfg, classes, layout_rng)
    width, height = cfg.image.width, cfg.image.height
    K = intrinsics_from_fov(width, height, cfg.image.hfov_deg)
    poses = sample_trajectory(room, K, (height, width), cfg.num_views, classes.void_id, cfg.trajectory, trajectory_rng)
    views = [
        render_view(room, K, PINHOLE, pose, height, width, classes.void_id, cfg.render)
        for pose in tqdm(poses, desc=f"render {cfg.name}", unit="view", disable=not progress)
    ]
    stacked = {key: np.stack([v[key] for v in views]) for key in views[0]}
    semantic = stacked["semantic"].astype(np.uint8)
    instance = stacked["instance"].astype(np.uint16)
    part = stacked["part"].astype(np.int32)
    points = fuse_labelled_frames(
        stacked["depth"], stacked["rgb"], semantic, instance, K, PINHOLE, poses, cfg.points.voxel_size, part
    )
    rng = sensor_rng(seed)
    rgb, depth, handed = stacked["rgb"], stacked["depth"], poses
    if sensor.depth is not None:
        measure = lambda d, c: structured_light_depth(d, c, K, PINHOLE, sensor.depth, rng)  # noqa: E731
        depth = np.stack([measure(d, c) for d, c in zip(depth, rgb, strict=True)])
    if sensor.exposure is not None:
        rgb, _ = exposure_drift(rgb, sensor.exposure, rng)
    if sensor.pose is not None:
        handed = noisy_poses(poses, sensor.pose, rng)
    return Scene(
        name=f"{cfg.name}-s{seed}{sensor.suffix}",
        frame_ids=tuple(f"{i:06d}" for i in range(len(poses))),
        rgb=rgb,
        depth=depth,
        intrinsics=K,
        poses=handed,
        split=every_kth_split(len(poses), cfg.test_every),
        classes=classes,
        semantic=semantic,
        instance=instance,
        part=part,
        points=points,
        metadata={
            "instance_classes": {str(k): v for k, v in room.instance_classes.items()},
            "room_size": room.size.tolist(),
            **describe_room(room),
        },
        true_poses=poses if sensor.pose is not None else None,
        true_depth=stacked["depth"] if sensor.depth is not None else None,
    )
