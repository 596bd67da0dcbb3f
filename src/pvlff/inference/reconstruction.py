"""How well rendered views reproduce a scene's frames: colour PSNR and depth error."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch

from data_modules.scene import Scene
from pvlff.model.losses import psnr


def reconstruction_scores(scene: Scene, frames: Iterable[int], renders: Iterable[dict]) -> dict:
    """Mean PSNR (dB) and depth error (m, valid pixels; None without depth) of `renders` of the
    scene's `frames`, each with rgb [H, W, 3] in [0, 1] and depth [H, W] (tensors or arrays); the
    depth against the exact one where a simulated sensor kept it."""
    depth = scene.true_depth if scene.true_depth is not None else scene.depth
    psnrs, depth_err = [], []
    for frame, out in zip(frames, renders, strict=True):
        rgb = torch.as_tensor(out["rgb"])
        psnrs.append(float(psnr(rgb, torch.from_numpy(scene.rgb[frame] / 255.0).float())))
        valid = depth[frame] > 0
        if valid.any():
            depth_err.append(float(np.abs(np.asarray(out["depth"])[valid] - depth[frame][valid]).mean()))
    depth_l1 = float(np.mean(depth_err)) if depth_err else None
    return {"psnr": float(np.mean(psnrs)), "depth_l1": depth_l1, "views": len(psnrs)}
