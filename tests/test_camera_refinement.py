"""Per-frame camera and colour corrections: their exponentials, the hash grid's gradient at its
points (through which a pose learns), training that refines them, held-out cameras aligned to
their images, and the evaluation of a capture whose sensor kept the truth."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from conftest import SMALL_SCENE, compose_config, trained_run
from pvlff.inference.camera_alignment import pose_errors, rigid_fit
from pvlff.inference.evaluation import evaluate
from pvlff.model.camera_refinement import CameraCorrections, correction_matrices
from pvlff.model.encoding import HashGridEncoding, _compiled_kernels_available
from pvlff.model.module import PanopticFieldModule
from pvlff.model.view_alignment import AlignmentSettings, align_cameras


def test_the_corrections_are_rigid_and_identity_at_zero():
    assert torch.equal(correction_matrices(torch.zeros(2, 6), "so3xr3"), torch.eye(4).expand(2, 4, 4))
    delta = torch.tensor(
        [[0.02, -0.01, 0.03, 0.01, -0.02, 0.015], [0.0, 0.0, 0.0, 1e-5, 0.0, 0.0]], dtype=torch.float64
    )
    split, twist = correction_matrices(delta, "so3xr3"), correction_matrices(delta, "se3")
    for m in (split, twist):
        np.testing.assert_allclose(
            m[:, :3, :3].numpy(), Rotation.from_rotvec(delta[:, 3:].numpy()).as_matrix(), atol=1e-12
        )
        np.testing.assert_allclose(m[:, 3].numpy(), [[0, 0, 0, 1]] * 2)
    np.testing.assert_allclose(split[:, :3, 3].numpy(), delta[:, :3].numpy())  # SO3xR3: the translation as is
    assert not torch.allclose(twist[0, :3, 3], split[0, :3, 3])  # SE3: bent along the rotation
    d = torch.zeros(1, 6, requires_grad=True)
    correction_matrices(d, "se3")[0, 0, 1].backward()  # d R[0, 1] / d w_z = -1 at the identity
    assert torch.isfinite(d.grad).all() and d.grad[0, 5] == pytest.approx(-1.0)


@pytest.mark.parametrize("backend", ["torch", "cpp"])
def test_the_hash_grid_passes_a_gradient_to_its_points(backend):
    if backend == "cpp" and not _compiled_kernels_available(False):
        pytest.skip("the compiled hash grid does not build here")
    torch.manual_seed(0)
    grid = HashGridEncoding(6, 2, 12, 4, 64, 0.5, "torch").double()
    x = torch.rand(300, 3, dtype=torch.float64, requires_grad=True)
    w = torch.randn(300, grid.out_dim, dtype=torch.float64)
    (grid(x) * w).sum().backward()
    reference = x.grad.clone()
    eps = 1e-6  # the grid is linear inside a cell: central differences agree away from cell faces
    with torch.no_grad():
        fd = torch.stack(
            [((grid(x + e) - grid(x - e)) * w).sum(-1) / (2 * eps) for e in torch.eye(3, dtype=x.dtype) * eps], -1
        )
    assert (torch.abs(fd - reference).max(-1).values < 1e-4).float().mean() > 0.9
    if backend == "cpp":
        fast = HashGridEncoding(6, 2, 12, 4, 64, 0.5, "cpp")
        fast.table.data = grid.table.data.float()
        xf = x.detach().float().requires_grad_()
        (fast(xf) * w.float()).sum().backward()
        np.testing.assert_allclose(
            xf.grad.numpy(), reference.numpy(), rtol=1e-3, atol=1e-2 * reference.abs().max().item()
        )


def test_a_frames_correction_moves_its_rays_and_no_other():
    cams = CameraCorrections(3, "so3xr3")
    poses = torch.eye(4).expand(3, 4, 4)
    frames = torch.tensor([0, 1, 2])
    assert torch.equal(cams.apply(poses, frames), poses)
    with torch.no_grad():
        cams.delta[1, :3] = torch.tensor([0.0, 0.0, 0.05])
    moved = cams.apply(poses, frames).detach()
    assert torch.equal(moved[[0, 2]], poses[[0, 2]]) and moved[1, 2, 3] == pytest.approx(0.05)
    assert not CameraCorrections(3, False).delta.requires_grad  # off (YAML's false): never trained
    with pytest.raises(ValueError, match="model.camera_opt.mode must be one of"):
        CameraCorrections(3, "se2")


def test_trained_corrections_are_saved_and_older_checkpoints_load_without_them(
    small_scene_dir, small_scene, cache_root, tmp_path
):
    run = trained_run(
        small_scene_dir,
        cache_root,
        tmp_path / "run",
        [
            "trainer.max_steps=20",
            "model.camera_opt.mode=se3",
            "model.camera_opt.lr=0.01",
            "model.appearance.mode=affine",
        ],
    )
    ckpt = run / "checkpoints" / "last.ckpt"
    module = PanopticFieldModule.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True)
    trained = module.camera.delta.detach()
    assert module.camera.mode == "se3" and (trained.abs().sum(-1) > 0).sum() > 0
    assert (module.appearance.log_gain.detach() != 0).any()
    assert (trained[small_scene.split["test"]] == 0).all()  # held-out frames are never trained
    old = torch.load(ckpt, weights_only=True)
    for key in ("camera.delta", "appearance.log_gain", "appearance.offset"):
        del old["state_dict"][key]
    for key in ("camera_opt", "appearance"):
        del old["hyper_parameters"]["model"][key]
    torch.save(old, tmp_path / "old.ckpt")
    older = PanopticFieldModule.load_from_checkpoint(tmp_path / "old.ckpt", map_location="cpu", weights_only=True)
    assert older.camera.mode == "off" and (older.camera.delta == 0).all()


@pytest.mark.slow
def test_a_held_out_camera_aligns_to_its_image_with_the_field_frozen(run, small_scene):
    """The view's image rendered by the field itself from its true pose: started 1.5 cm and 0.8
    degrees off, the alignment brings the camera most of the way back, and the field is unchanged."""
    module = PanopticFieldModule.load_from_checkpoint(
        run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True
    )
    module.eval()
    frame = int(small_scene.split["test"][1])
    image = module.render_image(frame, small_scene.image_size, 4096, features=False)["rgb"]
    rgb = small_scene.rgb.copy()
    rgb[frame] = np.round(image.clamp(0, 1).numpy() * 255).astype(np.uint8)
    scene = dataclasses.replace(small_scene, rgb=rgb)
    truth = module.poses[frame].double().numpy().copy()
    with torch.no_grad():
        module.camera.delta[frame] = torch.tensor([0.012, -0.009, 0.0, 0.008, -0.01, 0.006])
    before = pose_errors(module.corrected_poses().double().numpy()[[frame]], truth[None], np.eye(4))
    weights = {k: v.clone() for k, v in module.field.state_dict().items()}
    align_cameras(module, scene, np.array([frame]), AlignmentSettings("auto", 150, 1024, 2e-3, 0.1), 0, False)
    after = pose_errors(module.corrected_poses().double().numpy()[[frame]], truth[None], np.eye(4))
    assert after["cm"][0] < 0.5 * before["cm"][0] and after["deg"][0] < 0.5 * before["deg"][0]
    assert all(torch.equal(v, module.field.state_dict()[k]) for k, v in weights.items())
    assert not module.training and all(p.requires_grad for p in module.field.parameters())


def test_trajectories_are_compared_in_the_truths_gauge():
    rng = np.random.default_rng(0)
    truth = np.tile(np.eye(4), (20, 1, 1))
    truth[:, :3, 3] = rng.uniform(0, 5, (20, 3))
    gauge = np.eye(4)
    gauge[:3, :3] = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    gauge[:3, 3] = [1.0, 2.0, -1.0]
    moved = np.linalg.inv(gauge) @ truth  # the same trajectory in another frame
    fitted = rigid_fit(moved[:, :3, 3], truth[:, :3, 3])
    np.testing.assert_allclose(fitted, gauge, atol=1e-9)
    err = pose_errors(moved, truth, fitted)
    assert err["cm"].max() < 1e-6 and err["deg"].max() < 1e-5


@pytest.mark.slow
def test_a_refined_capture_is_scored_from_aligned_cameras_against_its_sensors_truth(tmp_path):
    from pvlff.generation import generate
    from pvlff.teachers.precompute import precompute

    scene_dir = generate(
        compose_config("generate", [*SMALL_SCENE, f"paths.output_root={tmp_path}", "sensor=scannet_like"])
    )
    cache = tmp_path / "cache"
    precompute(compose_config("precompute", [f"data.reader.path={scene_dir}", f"cache_root={cache}", "progress=false"]))
    extra = ["trainer.max_steps=30", "model.camera_opt.mode=so3xr3", "model.appearance.mode=affine"]
    run = trained_run(scene_dir, cache, tmp_path / "run", extra)
    out = tmp_path / "eval"
    metrics = evaluate(
        compose_config("eval", [f"run_dir={run}", f"output_dir={out}", "align_cameras.steps=5", "panels=false"])
    )
    cams = metrics["cameras"]
    assert cams["scored_poses"] == "aligned" and cams["refined_training_cameras"] == "so3xr3"
    for key in (
        "handed_train_cm",
        "handed_test_deg",
        "refined_train_cm",
        "refined_test_deg",
        "mse_before",
        "mse_after",
    ):
        assert np.isfinite(cams[key]), key
    assert 0.3 < cams["handed_train_cm"] < 5 and 0.2 < cams["handed_train_deg"] < 3  # the sensor's 2 cm and 1 degree
    record = json.loads((out / "cameras.json").read_text())
    assert sum(r["scored"] for r in record.values()) == metrics["settings"]["num_views"]
    test_id = sorted(k for k, r in record.items() if r["scored"])[0]
    assert record[test_id]["used"] != record[test_id]["handed"]  # aligned before it was scored
    exported = np.loadtxt(out / "poses" / f"{test_id}.txt")
    np.testing.assert_allclose(exported, record[test_id]["used"], atol=1e-9)


@pytest.mark.slow
def test_training_aligns_its_cameras_between_the_joint_steps(small_scene_dir, small_scene, cache_root, tmp_path):
    joint = ["trainer.max_steps=12", "model.camera_opt.mode=so3xr3", "model.camera_opt.lr=1e-9"]
    runs = {}
    for name, extra in (("joint", joint), ("aligned", [*joint, "callbacks.camera_alignment.every_n_steps=10"])):
        ckpt = trained_run(small_scene_dir, cache_root, tmp_path / name, extra) / "checkpoints" / "last.ckpt"
        runs[name] = PanopticFieldModule.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True).camera.delta
    train = small_scene.split["train"]
    assert runs["joint"].abs().max() < 1e-6  # the joint steps at a rate of 1e-9 barely move a camera
    assert (runs["aligned"][train].abs().sum(-1) > 1e-4).all()  # every training camera was aligned
    assert (runs["aligned"][small_scene.split["test"]] == 0).all()
