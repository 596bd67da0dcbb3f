"""A camera aligned to its own image with the field frozen: a few steps of pose (and, where the
run trained per-frame colour, colour) refinement on RGB alone, no labels. Evaluation aligns its
held-out cameras so (pvlff.inference.camera_alignment); training may align its own cameras so
between its joint steps (pvlff.training.callbacks.CameraAlignment)."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from data_modules.scene import Scene
from pvlff.model.camera_refinement import FrameColour
from pvlff.model.module import PanopticFieldModule
from pvlff.model.rendering import camera_rays

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AlignmentSettings:
    enabled: bool | str  # auto: where the run refined its training cameras (model.camera_opt); true; false
    steps: int  # per camera
    rays: int  # per step, drawn at random from the camera's image
    lr: float  # Adam's, decayed to final_lr_share of it over the steps
    final_lr_share: float

    def applies(self, module: PanopticFieldModule) -> bool:
        if self.enabled == "auto":
            return module.camera.mode != "off"
        if not isinstance(self.enabled, bool):
            raise ValueError(f"align_cameras.enabled must be auto, true or false, got {self.enabled!r}")
        return self.enabled


def align_cameras(
    module: PanopticFieldModule, scene: Scene, frames: np.ndarray, s: AlignmentSettings, seed: int, progress: bool
) -> dict:
    """Refine the pose (and, where the run trained per-frame colour, the colour) of each of
    `frames` to its image with the field frozen, from its current correction; the corrections are
    written into the module (its renders use them from then on). Returns the photometric error
    (MSE) before and after, per frame."""
    colour = module.appearance.mode != "off"
    h, w = scene.image_size
    flags = [p.requires_grad for p in module.parameters()]
    was_training = module.training
    module.requires_grad_(False)
    module.train(True)  # the training step's samples a ray (fewer than a whole view's)
    before, after = [], []
    try:
        for frame in tqdm(frames, desc="align cameras", unit="view", disable=not progress):
            f = int(frame)
            delta = module.camera.delta[f].detach().clone().requires_grad_(True)
            gain = torch.cat([module.appearance.log_gain[f], module.appearance.offset[f]]).detach().clone()
            gain.requires_grad_(colour)
            optimiser = torch.optim.Adam([delta, gain] if colour else [delta], lr=s.lr)
            decay = s.final_lr_share ** (1 / max(s.steps - 1, 1))
            schedule = torch.optim.lr_scheduler.ExponentialLR(optimiser, decay)
            target = torch.from_numpy(scene.rgb[f].reshape(-1, 3) / 255.0).float()
            generator = torch.Generator().manual_seed(seed * 100003 + f)
            losses = []
            for _ in range(s.steps):
                pix = torch.randint(0, h * w, (s.rays,), generator=generator)
                uv = torch.stack([pix % w + 0.5, pix // w + 0.5], -1).float()
                pose = module.camera.corrected(module.poses[f][None], delta[None])[0]
                origins, dirs = camera_rays(module.intrinsics, module.ray_transform, pose.expand(s.rays, 4, 4), uv)
                rgb = FrameColour.coloured(module.render_rays(origins, dirs, features=False)["rgb"], gain[:3], gain[3:])
                loss = F.mse_loss(rgb, target[pix])
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                schedule.step()
                losses.append(float(loss.detach()))
            with torch.no_grad():
                module.camera.delta[f] = delta
                module.appearance.log_gain[f], module.appearance.offset[f] = gain[:3], gain[3:]
            before.append(losses[0])
            after.append(float(np.mean(losses[-max(1, s.steps // 10) :])))
    finally:
        for p, flag in zip(module.parameters(), flags, strict=True):
            p.requires_grad_(flag)
        module.train(was_training)
    log.info(
        "aligned %d cameras: photometric MSE %.5f -> %.5f (median)",
        len(frames),
        np.median(before),
        np.median(after),
    )
    return {"mse_before": before, "mse_after": after}
