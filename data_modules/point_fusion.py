"""Fuse labelled RGB-D frames into one surface point cloud (one point per occupied voxel)."""

from __future__ import annotations

import numpy as np

from data_modules.camera import backproject
from data_modules.scene import LabelledPoints


def fuse_labelled_frames(
    depth: np.ndarray,
    rgb: np.ndarray,
    semantic: np.ndarray,
    instance: np.ndarray,
    K: np.ndarray,
    ray_transform: np.ndarray,
    poses: np.ndarray,
    voxel_size: float,
    part: np.ndarray | None = None,
) -> LabelledPoints:
    """Back-project every valid depth pixel of frames [N, H, W] and keep the first point that
    falls in each voxel of `voxel_size` metres, with its colour and labels (and its part, where
    `part` [N, H, W] says which part each pixel shows)."""
    xyz, cols, sem, ins, parts = [], [], [], [], []
    for i in range(len(depth)):
        valid = depth[i] > 0
        xyz.append(backproject(depth[i], K, ray_transform, poses[i])[valid])
        cols.append(rgb[i][valid])
        sem.append(semantic[i][valid])
        ins.append(instance[i][valid])
        if part is not None:
            parts.append(part[i][valid])
    xyz_all = np.concatenate(xyz)
    keys = np.floor(xyz_all / voxel_size).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    first.sort()
    return LabelledPoints(
        xyz=xyz_all[first].astype(np.float32),
        rgb=np.concatenate(cols)[first],
        semantic=np.concatenate(sem)[first],
        instance=np.concatenate(ins)[first],
        part=np.concatenate(parts)[first].astype(np.int32) if part is not None else None,
    )
