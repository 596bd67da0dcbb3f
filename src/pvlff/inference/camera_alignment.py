"""Held-out cameras aligned to their own images before they are scored, and cameras scored against
the truth where a simulated sensor kept it.

Held-out poses come from the same tracker as the training ones, so they are as far off; a field
whose training cameras were refined lives in their corrected frame, and its held-out views would
render shifted against their images (what nerfstudio's users see with pose-optimised runs), so the
metrics would drop for the wrong reason. Each held-out camera is refined on its RGB alone (no
labels, the field frozen), as its training cameras were, and the views are scored from there.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from data_modules.scene import Scene
from pvlff.model.camera_refinement import correction_matrices
from pvlff.model.module import PanopticFieldModule
from pvlff.model.rendering import camera_rays
from pvlff.model.settings import from_mapping

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AlignmentSettings:
    enabled: bool | str  # auto: where the run refined its training cameras (model.camera_opt); true; false
    steps: int  # per held-out view
    rays: int  # per step, drawn at random from the view
    lr: float  # Adam's, decayed to final_lr_share of it over the steps
    final_lr_share: float

    def applies(self, module: PanopticFieldModule) -> bool:
        if self.enabled == "auto":
            return module.camera.mode != "off"
        if not isinstance(self.enabled, bool):
            raise ValueError(f"align_cameras.enabled must be auto, true or false, got {self.enabled!r}")
        return self.enabled


def align_cameras(
    module: PanopticFieldModule, scene: Scene, frames: np.ndarray, s: AlignmentSettings, seed: int
) -> dict:
    """Refine the pose (and, where the run trained per-frame colour, the colour) of each of
    `frames` to its image with the field frozen; the corrections are written into the module (its
    renders use them from then on). Returns the photometric error (MSE) before and after, per frame."""
    mode = "se3" if module.camera.mode == "se3" else "so3xr3"  # how the module applies corrections
    colour = module.appearance.mode != "off"
    h, w = scene.image_size
    flags = [p.requires_grad for p in module.parameters()]
    was_training = module.training
    module.requires_grad_(False)
    module.train(True)  # the training step's samples a ray (fewer than a whole view's)
    before, after = [], []
    try:
        for frame in tqdm(frames, desc="align held-out cameras", unit="view"):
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
                pose = module.poses[f] @ correction_matrices(delta[None], mode)[0]
                origins, dirs = camera_rays(module.intrinsics, module.ray_transform, pose.expand(s.rays, 4, 4), uv)
                rgb = module.render_rays(origins, dirs, features=False)["rgb"] * gain[:3].exp() + gain[3:]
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
        "aligned %d held-out cameras: photometric MSE %.5f -> %.5f (median)",
        len(frames),
        np.median(before),
        np.median(after),
    )
    return {"mse_before": before, "mse_after": after}


def align_if_due(cfg, module: PanopticFieldModule, scene: Scene, frames: np.ndarray) -> dict | None:
    """`align_cameras` of the frames a stage renders where its settings (`cfg.align_cameras`, of
    conf/trained_run/default.yaml) say so; None where they do not."""
    settings = from_mapping(AlignmentSettings, cfg.align_cameras, "align_cameras")
    return align_cameras(module, scene, frames, settings, cfg.seed) if settings.applies(module) else None


def rigid_fit(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """[4, 4] the rigid transform (no scale) that best maps points source [N, 3] onto target
    [N, 3] in least squares (Umeyama 1991): the gauge in which trajectories are compared."""
    mu_s, mu_t = source.mean(0), target.mean(0)
    u, _, vt = np.linalg.svd((target - mu_t).T @ (source - mu_s))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rot = u @ flip @ vt
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, mu_t - rot @ mu_s
    return out


def pose_errors(poses: np.ndarray, truth: np.ndarray, gauge: np.ndarray) -> dict:
    """Position (cm) and orientation (degrees) errors [N] of camera-to-world poses [N, 4, 4]
    against the truth [N, 4, 4], after the rigid transform `gauge` [4, 4] (rigid_fit)."""
    moved = gauge @ poses
    cm = np.linalg.norm(moved[:, :3, 3] - truth[:, :3, 3], axis=-1) * 100
    relative = np.einsum("nji,njk->nik", truth[:, :3, :3], moved[:, :3, :3])
    deg = np.degrees(np.linalg.norm(Rotation.from_matrix(relative).as_rotvec(), axis=-1))
    return {"cm": cm, "deg": deg}


def camera_report(module: PanopticFieldModule, scene: Scene, scored: np.ndarray, aligned: bool) -> dict:
    """Which poses the held-out views were scored from and, where the scene kept the true poses,
    how far the poses handed over and the refined ones are from them (medians, in the training
    cameras' gauge: the rigid fit of their refined centres to the true ones)."""
    refined = module.corrected_poses().double().cpu().numpy()
    report = {
        "scored_poses": "aligned" if aligned else "as handed over",
        "refined_training_cameras": module.camera.mode,
    }
    if scene.true_poses is None:
        return report
    train = scene.split["train"]
    for name, poses in (("handed", scene.poses), ("refined", refined)):
        gauge = rigid_fit(poses[train, :3, 3], scene.true_poses[train, :3, 3])
        for split, frames in (("train", train), ("test", scored)):
            err = pose_errors(poses[frames], scene.true_poses[frames], gauge)
            report[f"{name}_{split}_cm"] = float(np.median(err["cm"]))
            report[f"{name}_{split}_deg"] = float(np.median(err["deg"]))
    return report
