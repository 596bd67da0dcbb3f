"""Held-out cameras aligned to their own images before they are scored (pvlff.model.view_alignment),
and cameras scored against the truth where a simulated sensor kept it.

Held-out poses come from the same tracker as the training ones, so they are as far off; a field
whose training cameras were refined lives in their corrected frame, and its held-out views would
render shifted against their images (what nerfstudio's users see with pose-optimised runs), so the
metrics would drop for the wrong reason. Each held-out camera is refined on its RGB alone (no
labels, the field frozen), as its training cameras were, and the views are scored from there.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from data_modules.scene import Scene
from pvlff.model.module import PanopticFieldModule
from pvlff.model.settings import from_mapping
from pvlff.model.view_alignment import AlignmentSettings, align_cameras


def align_if_due(cfg, module: PanopticFieldModule, scene: Scene, frames: np.ndarray) -> dict | None:
    """`align_cameras` of the frames a stage renders where its settings (`cfg.align_cameras`, of
    conf/trained_run/default.yaml) say so; None where they do not."""
    settings = from_mapping(AlignmentSettings, cfg.align_cameras, "align_cameras")
    return align_cameras(module, scene, frames, settings, cfg.seed, True) if settings.applies(module) else None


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
