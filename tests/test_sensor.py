"""The sensor group of pvlff-generate: structured-light depth, drifting poses and exposure, what
each hands over and that the ground truth stays exact."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from conftest import SMALL_SCENE, compose_config
from data_modules.camera import intrinsics_from_fov
from data_modules.classes import ClassSet
from data_modules.procedural.generator import generate_scene
from data_modules.procedural.sensor import exposure_drift, noisy_poses, projector_shadow, structured_light_depth
from data_modules.readers.builtin import read_scene


def sensor(name: str):
    return compose_config("generate", [f"sensor={name}"]).sensor


def flat_view(z: float, size=(60, 80)) -> tuple[np.ndarray, np.ndarray]:
    """A wall facing the camera at depth z, mid-grey."""
    return np.full(size, z, np.float32), np.full((*size, 3), 128, np.uint8)


@pytest.mark.parametrize("z", [1.0, 3.0])
def test_axial_noise_follows_the_quadratic_model_and_depth_steps_follow_disparity(z):
    cfg = sensor("structured_light").depth
    cfg = OmegaConf.merge(cfg, {"dropout": 0.0})
    K = intrinsics_from_fov(80, 60, 60.0)
    depth, rgb = flat_view(z)
    measured = structured_light_depth(depth, rgb, K, np.eye(3), cfg, np.random.default_rng(0))
    valid = measured > 0
    assert valid.mean() > 0.99  # a frontal mid-grey wall in range is seen whole
    a = cfg.axial
    expected = a.base_m + a.quadratic_m * (z - a.reference_m) ** 2
    # the disparity steps add a uniform error of their own (step z^2 / (f b) / 8 wide)
    q = cfg.quantisation
    step = z**2 * q.disparity_step_px / (q.focal_px * q.baseline_m)
    total = np.sqrt(expected**2 + step**2 / 12)
    assert measured[valid].std() == pytest.approx(total, rel=0.25)
    assert abs(measured[valid].mean() - z) < 3 * total / np.sqrt(valid.sum()) + step / 2
    # every depth is a step of the matcher's disparity grid, stored in millimetres
    fb = q.focal_px * q.baseline_m
    level = np.round(fb / measured[valid] / q.disparity_step_px)
    on_grid = np.round(fb / (level * q.disparity_step_px) / q.stored_step_m) * q.stored_step_m
    np.testing.assert_allclose(measured[valid], on_grid, atol=1e-5)


def test_holes_beyond_range_at_grazing_incidence_on_dark_surfaces_and_in_the_projectors_shadow():
    cfg = OmegaConf.merge(sensor("structured_light").depth, {"dropout": 0.0})
    K = intrinsics_from_fov(80, 60, 60.0)
    rng = np.random.default_rng(1)
    far, rgb = flat_view(5.0)
    assert (structured_light_depth(far, rgb, K, np.eye(3), cfg, rng) == 0).all()  # past 4 m
    depth, rgb = flat_view(2.0)
    rgb[:, :40] = 8  # a black left half
    measured = structured_light_depth(depth, rgb, K, np.eye(3), cfg, rng)
    lost = (measured[:, :38] == 0).mean()
    assert lost == pytest.approx(cfg.dark.dropout, abs=0.1) and (measured[:, 42:] > 0).mean() > 0.99
    # a floor 0.2 m under the camera: the rows just under the horizon see it past 80 degrees
    ray_y = (np.arange(60) + 0.5 - K[1, 2]) / K[1, 1]
    floor = np.where(ray_y > 0.01, 0.2 / np.maximum(ray_y, 1e-3), 0.0)
    floor = np.broadcast_to(floor[:, None], (60, 80)).astype(np.float32)
    seen = structured_light_depth(floor, np.full((60, 80, 3), 128, np.uint8), K, np.eye(3), cfg, rng)
    incidence = np.degrees(np.arctan2(1.0, ray_y))  # of the floor's normal (0, -1, 0) and a ray (x, y, 1), x = 0
    steep, mild = (incidence > 81) & (floor[:, 40] < 3.9), incidence < 75
    assert (seen[steep, 5:-5] == 0).mean() > 0.95 and (seen[mild & (floor[:, 40] > 0.4), 5:-5] > 0).mean() > 0.95
    # a near box in front of a far wall: the projector (to the right) leaves a band to its left unlit
    scene = np.full((60, 80), 3.0, np.float32)
    scene[20:40, 40:60] = 1.0
    shadow = projector_shadow(scene, K[0, 0], cfg.quantisation.baseline_m, cfg.shadow_tolerance_px)
    width = K[0, 0] * cfg.quantisation.baseline_m * (1 / 1.0 - 1 / 3.0)  # the disparity difference
    band = shadow[30]
    assert band[40:60].sum() == 0 and band[60:].sum() == 0  # neither the box nor right of it
    assert band[:40].sum() == pytest.approx(width, abs=1.5)
    assert band[40 - int(width) + 1 : 40].all()


def test_poses_jitter_and_drift_by_the_configured_sizes_and_the_walk_is_smooth():
    cfg = sensor("pose_noise").pose
    n = 4000
    truth = np.tile(np.eye(4), (n, 1, 1))
    handed = noisy_poses(truth, cfg, np.random.default_rng(0))
    cm = np.linalg.norm(handed[:, :3, 3], axis=-1) * 100
    deg = np.degrees(np.linalg.norm(Rotation.from_matrix(handed[:, :3, :3]).as_rotvec(), axis=-1))
    assert np.sqrt((cm**2).mean()) == pytest.approx(np.hypot(cfg.jitter_cm, cfg.drift_cm), rel=0.1)
    assert np.sqrt((deg**2).mean()) == pytest.approx(np.hypot(cfg.jitter_deg, cfg.drift_deg), rel=0.1)
    # consecutive frames share the walk: they differ by about the jitter alone
    step = np.linalg.norm(np.diff(handed[:, :3, 3], axis=0), axis=-1) * 100
    assert np.sqrt((step**2).mean()) < 1.6 * cfg.jitter_cm
    np.testing.assert_allclose(handed[:, 3], truth[:, 3])  # still rigid transforms
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", handed[:, :3, :3], handed[:, :3, :3]), truth[:, :3, :3], atol=1e-9
    )


def test_auto_exposure_brightens_dark_frames_and_white_balance_drifts():
    cfg = sensor("exposure_drift").exposure
    frames = np.stack([np.full((8, 8, 3), v, np.uint8) for v in (40, 80, 120, 160, 200)] * 20)
    exposed, gains = exposure_drift(frames, cfg, np.random.default_rng(0))
    means = exposed.reshape(len(frames), -1).mean(1)
    before = frames.reshape(len(frames), -1).mean(1)
    assert np.std(means) < np.std(before)  # auto exposure pulls the frames towards one brightness
    ratio = gains[:, 0] / gains[:, 2]
    assert ratio.std() > 0.02
    tinted = exposed[:, 0, 0].astype(int)  # grey frames come out tinted: red and blue part from green
    assert (np.abs(tinted[:, 0] - tinted[:, 2]) >= 2).mean() > 0.3
    assert exposed.dtype == np.uint8


def test_a_room_seen_by_a_scannet_like_sensor_keeps_its_exact_labels_and_truth(tmp_path):
    from pvlff.generation import generate

    exact_cfg = compose_config("generate", [*SMALL_SCENE, f"paths.output_root={tmp_path}"])
    noisy_cfg = compose_config("generate", [*SMALL_SCENE, f"paths.output_root={tmp_path}", "sensor=scannet_like"])
    classes = ClassSet.from_config(exact_cfg.classes)
    exact = generate_scene(exact_cfg.scene, classes, 0, False, exact_cfg.sensor)
    folder = generate(noisy_cfg)
    assert folder.name == "room-s0-scannet_like"
    noisy = read_scene(folder)
    assert noisy.name == "room-s0-scannet_like" and exact.true_poses is None and exact.true_depth is None
    for key in ("semantic", "instance", "part"):
        np.testing.assert_array_equal(getattr(noisy, key), getattr(exact, key))
    np.testing.assert_array_equal(noisy.points.xyz, exact.points.xyz)
    np.testing.assert_array_equal(noisy.true_depth, exact.depth)
    np.testing.assert_allclose(noisy.true_poses, exact.poses, atol=1e-9)
    assert not np.allclose(noisy.poses, exact.poses) and not np.array_equal(noisy.rgb, exact.rgb)
    holes = (noisy.depth == 0) & (exact.depth > 0)
    assert 0.01 < holes.mean() < 0.4
    # the same room and sensor again: up to date, not written again
    written = (folder / "scene.json").stat().st_mtime_ns
    assert generate(noisy_cfg) == folder and (folder / "scene.json").stat().st_mtime_ns == written


@pytest.mark.parametrize("teacher", ["rgbd", "image_sam", "described_lseg"])
def test_the_teachers_compute_from_a_holed_and_exposed_capture(small_scene, teacher):
    """What a structured-light sensor hands over: every teacher computes from it (the RGB-D one
    leaves the holes out of its masks), and the stand-ins read the exposed colour."""
    from hydra.utils import instantiate

    cfg = OmegaConf.merge(sensor("structured_light").depth, {"dropout": 0.05})
    rng = np.random.default_rng(0)
    depth = np.stack([structured_light_depth(d, c, small_scene.intrinsics, np.eye(3), cfg, rng)
                      for d, c in zip(small_scene.depth, small_scene.rgb, strict=True)])  # fmt: skip
    rgb, _ = exposure_drift(small_scene.rgb, sensor("exposure_drift").exposure, rng)
    holed = dataclasses.replace(small_scene, depth=depth, rgb=rgb)
    group = "vl" if teacher == "described_lseg" else "instance"
    model = instantiate(compose_config("precompute", [f"teacher/{group}={teacher}"]).teacher[group])
    model.prepare(holed)
    out = model(holed.frame(1))
    assert np.isfinite(np.asarray(out, dtype=np.float64)).all()
    if group == "instance":
        assert len(out) > 0 and out.shape[1:] == small_scene.image_size
        if teacher == "rgbd":
            assert not out[:, depth[1] == 0].any()  # a hole belongs to no mask


def test_the_sensor_table_reads_runs_and_their_aligned_evaluations(benchmark_module, monkeypatch, tmp_path, capsys):
    costs = benchmark_module("sensor_costs")
    out = tmp_path / "result.json"
    for run, evaluation, psnr, cams in (("a/room", "eval", 28.0, {}), ("b/room-x", "eval_aligned", 25.0,
                                        {"refined_train_cm": 0.7, "refined_train_deg": 0.5,
                                         "handed_train_cm": 1.1, "handed_train_deg": 1.0})):  # fmt: skip
        folder = tmp_path / "suite" / run / "seed0" / evaluation
        folder.mkdir(parents=True)
        metrics = {"reconstruction": {"psnr": psnr, "depth_l1": 0.02}, "points": {"pq_scene": 50.0}, "cameras": cams}
        folder.joinpath("metrics.json").write_text(json.dumps({**metrics, **dict.fromkeys(costs.KEYS, 60.0)}))
    write = costs.write_result  # into tmp_path, not benchmarks/results
    monkeypatch.setattr(costs, "write_result", lambda name, figures: write(name, figures, out))
    figures = costs.main(tmp_path, ["exact:a/room", "noisy, aligned:b/room-x:eval_aligned"], "t")
    table = capsys.readouterr().out
    assert "| exact | 28.00 | 2.0 | 60.0" in table and "| 0.70 cm, 0.50 deg (1.10 cm, 1.00 deg) |" in table
    assert json.loads(out.read_text())["rows"]["noisy, aligned"]["evaluation"] == "eval_aligned"
    assert figures["rows"]["exact"]["cameras"] == {}
