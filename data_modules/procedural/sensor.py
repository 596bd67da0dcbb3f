"""What a sensor hands over of a rendered room (conf/sensor/): ScanNet-like structured-light depth
(axial and lateral noise, holes, disparity steps), poses that jitter and drift, and exposure and
white balance that change from frame to frame. The renders stay the ground truth: labels and
labelled points come from the exact depth and poses, which the scene keeps beside for scoring.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_dilation
from scipy.spatial.transform import Rotation

from data_modules.camera import backproject, surface_normals


def sensor_rng(seed: int) -> np.random.Generator:
    """The sensor's own stream: the room and its trajectory (data_modules.procedural.generator)
    draw from the first two children of the seed, so a sensor setting never moves them."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])


def projector_shadow(depth: np.ndarray, focal: float, baseline: float, tolerance_px: float) -> np.ndarray:
    """[H, W] pixels the projector cannot light: a projector `baseline` metres to the camera's
    right sees a point at column u at u - focal * baseline / z, so a pixel is in shadow where a
    pixel to its right reaches a projector column left of its own (a nearer surface in front)."""
    h, w = depth.shape
    valid = depth > 0
    u = np.arange(w) + 0.5
    projector = np.where(valid, u - focal * baseline / np.where(valid, depth, 1.0), np.inf)  # [H, W]
    to_the_right = np.minimum.accumulate(projector[:, ::-1], axis=1)[:, ::-1]  # min over u' >= u
    beyond = np.concatenate([to_the_right[:, 1:], np.full((h, 1), np.inf)], axis=1)  # min over u' > u
    return valid & (beyond < projector - tolerance_px)


def structured_light_depth(
    depth: np.ndarray, rgb: np.ndarray, K: np.ndarray, ray_transform: np.ndarray, cfg, rng: np.random.Generator
) -> np.ndarray:
    """[H, W] float32 depth as a Kinect-class sensor measures the exact planar depth [H, W] of a
    view with colour rgb [H, W, 3] (uint8, gamma encoded): 0 where it measures nothing."""
    h, w = depth.shape
    z = depth.astype(np.float64)
    valid = z > 0
    # incidence angle from the exact surface (the camera sits at the origin of its own frame)
    normals = surface_normals(backproject(depth, K, ray_transform, np.eye(4)), valid, np.zeros(3))
    rays = backproject(np.ones_like(depth), K, ray_transform, np.eye(4))
    cos = np.abs((normals * rays).sum(-1)) / np.linalg.norm(rays, axis=-1)
    theta = np.arccos(np.clip(np.where((normals != 0).any(-1), cos, 1.0), 0.0, 1.0))  # [H, W] radians

    # lateral noise at edges: next to a depth jump a pixel may read its neighbour's depth
    jump = np.zeros((h, w), bool)
    step = cfg.edge_jump_relative
    jump[:, 1:] |= np.abs(np.diff(z, axis=1)) > step * z[:, 1:]
    jump[1:] |= np.abs(np.diff(z, axis=0)) > step * z[1:]
    near_edge = binary_dilation(jump, iterations=1)
    sigma_px = cfg.lateral_px * w / cfg.sensor_width_px  # the sensor's pixels in this image's
    shift = np.rint(rng.normal(0.0, sigma_px, (2, h, w))).astype(np.int64) * near_edge
    rows = np.clip(np.arange(h)[:, None] + shift[0], 0, h - 1)
    cols = np.clip(np.arange(w)[None, :] + shift[1], 0, w - 1)
    z = z[rows, cols]
    theta = theta[rows, cols]
    valid = z > 0

    # axial noise (Nguyen, Izadi and Lovell 2012), growing towards grazing incidence
    a = cfg.axial
    grazing = a.angle_m * theta**2 / np.maximum(np.pi / 2 - theta, 1e-3) ** 2 / np.sqrt(np.maximum(z, 1e-3))
    sigma = a.base_m + a.quadratic_m * (z - a.reference_m) ** 2 + grazing
    z = np.where(valid, z + rng.normal(0.0, 1.0, z.shape) * sigma, 0.0)

    # disparity steps of the matcher, then the integer millimetres a ScanNet depth PNG holds
    q = cfg.quantisation
    fb = q.focal_px * q.baseline_m
    disparity = np.round(fb / np.maximum(z, 1e-6) / q.disparity_step_px) * q.disparity_step_px
    z = np.where(valid & (disparity > 0), fb / np.maximum(disparity, 1e-9), 0.0)
    z = np.round(z / q.stored_step_m) * q.stored_step_m

    holes = ~valid | (z < cfg.range_m[0]) | (z > cfg.range_m[1]) | (theta > np.radians(cfg.max_incidence_deg))
    focal = K[0, 0]  # the shadow's width in this image's pixels is its disparity difference there
    holes |= projector_shadow(depth, focal, q.baseline_m, cfg.shadow_tolerance_px)  # of the exact surfaces
    linear = (rgb.astype(np.float64) / 255.0) ** cfg.gamma
    luminance = linear @ np.array([0.2126, 0.7152, 0.0722])
    holes |= (luminance < cfg.dark.luminance) & (rng.random((h, w)) < cfg.dark.dropout)
    holes |= rng.random((h, w)) < cfg.dropout
    return np.where(holes, 0.0, z).astype(np.float32)


def _random_walk(rng: np.random.Generator, n: int, rms: float) -> np.ndarray:
    """[n, 3] a Gaussian random walk from 0, scaled so its vectors' RMS length over the n steps is `rms`."""
    walk = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    walk -= walk[0]
    size = np.sqrt((walk**2).sum(-1).mean())
    return walk * (rms / size if size > 0 else 0.0)


def _jitter(rng: np.random.Generator, n: int, rms: float) -> np.ndarray:
    """[n, 3] isotropic Gaussian vectors whose RMS length is `rms`."""
    return rng.normal(size=(n, 3)) * rms / np.sqrt(3)


def noisy_poses(poses: np.ndarray, cfg, rng: np.random.Generator) -> np.ndarray:
    """[N, 4, 4] camera-to-world poses as a tracker hands them over: per-frame jitter plus a random
    walk along the trajectory (frame order), in position (cm) and orientation (degrees, about the
    camera centre)."""
    n = len(poses)
    offset = (_jitter(rng, n, cfg.jitter_cm) + _random_walk(rng, n, cfg.drift_cm)) / 100.0
    angles = np.radians(_jitter(rng, n, cfg.jitter_deg) + _random_walk(rng, n, cfg.drift_deg))
    out = poses.copy()
    out[:, :3, :3] = Rotation.from_rotvec(angles).as_matrix() @ poses[:, :3, :3]
    out[:, :3, 3] += offset
    return out


def exposure_drift(rgb: np.ndarray, cfg, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The frames rgb [N, H, W, 3] (uint8, gamma encoded) as a camera with auto exposure and
    auto white balance takes them, and the per-frame linear gains applied [N, 3]: each frame's
    exposure moves towards the sequence's median brightness (`auto_strength`: 1 fully, 0 not at
    all) plus a random walk in EV, and each of red and blue drifts against green."""
    n = len(rgb)
    linear = (rgb.astype(np.float32) / 255.0) ** cfg.gamma
    brightness = linear.reshape(n, -1).mean(1)
    target = np.median(brightness)
    ev = cfg.auto_strength * np.log2(target / np.maximum(brightness, 1e-6))
    ev += _random_walk(rng, n, cfg.drift_ev * np.sqrt(3))[:, 0]  # one axis of a walk of RMS drift_ev
    balance = _random_walk(rng, n, cfg.white_balance_drift * np.sqrt(3))[:, :2]  # log gains of red, blue
    gains = np.exp2(ev)[:, None] * np.exp(np.stack([balance[:, 0], np.zeros(n), balance[:, 1]], 1))  # [N, 3]
    exposed = np.clip(linear * gains[:, None, None, :].astype(np.float32), 0.0, 1.0) ** (1.0 / cfg.gamma)
    return np.round(exposed * 255).astype(np.uint8), gains
