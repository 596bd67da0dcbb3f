"""nerfstudio's transforms.json: a built-in scene written and read back, rays as nerfstudio's
documentation builds them, distorted and differently calibrated frames, and bad captures."""

from __future__ import annotations

import json
import logging
import shutil

import cv2
import numpy as np
import pytest
from hydra.errors import InstantiationException
from hydra.utils import instantiate

from conftest import SMALL_SCENE, compose_config, trained_run
from data_modules.camera import PINHOLE, backproject, pixel_rays, project
from data_modules.ply import write_ply
from data_modules.readers.nerfstudio import write_nerfstudio
from data_modules.scene import SceneFormatError
from data_modules.teacher_cache import scene_fingerprint
from pvlff.inference.phrase_query import scene_points
from pvlff.model.bounds import SceneCube


def read(root, *overrides: str):
    try:
        return instantiate(compose_config("train", ["data=nerfstudio", f"data.root={root}", *overrides]).data.reader)
    except InstantiationException as e:
        raise e.__cause__ from None


@pytest.fixture(scope="module")
def capture(small_scene, tmp_path_factory):
    return write_nerfstudio(small_scene, tmp_path_factory.mktemp("nerfstudio") / "capture").parent


def edit(capture, tmp_path, change) -> object:
    """A copy of the capture with its transforms.json changed by `change(meta)`."""
    copy = tmp_path / "capture"
    shutil.copytree(capture, copy)
    meta = json.loads((copy / "transforms.json").read_text())
    change(meta)
    (copy / "transforms.json").write_text(json.dumps(meta))
    return copy


def test_a_built_in_scene_makes_the_round_trip(small_scene, capture):
    scene = read(capture)
    assert scene.name == small_scene.name and scene.frame_ids == small_scene.frame_ids
    np.testing.assert_allclose(scene.poses, small_scene.poses, atol=1e-6)
    np.testing.assert_array_equal(scene.intrinsics, small_scene.intrinsics)
    np.testing.assert_array_equal(scene.rgb, small_scene.rgb)
    np.testing.assert_allclose(scene.depth, small_scene.depth, atol=5e-4)  # millimetre PNGs
    np.testing.assert_array_equal(scene.semantic, small_scene.semantic)
    np.testing.assert_array_equal(scene.instance, small_scene.instance)
    for key in ("train", "test"):
        np.testing.assert_array_equal(scene.split[key], small_scene.split[key])
    np.testing.assert_array_equal(scene.points.xyz, small_scene.points.xyz)
    assert scene.classes.names == small_scene.classes.names
    assert scene.metadata["has_depth"] and scene.metadata["metres_per_unit"] == 1.0
    # what the room says of itself travels too, so teachers see the same scene (one cache entry)
    np.testing.assert_array_equal(scene.part, small_scene.part)
    np.testing.assert_array_equal(scene.points.part, small_scene.points.part)
    assert scene.metadata["objects"] == small_scene.metadata["objects"]
    assert scene_fingerprint(scene) == scene_fingerprint(small_scene)


def test_rays_are_the_ones_nerfstudio_casts(capture):
    # docs.nerf.studio, "Data conventions": OpenGL camera axes, a pixel's ray through its centre
    meta = json.loads((capture / "transforms.json").read_text())
    scene = read(capture)
    h, w = meta["h"], meta["w"]
    rows, cols = np.mgrid[0:h, 0:w]

    def nerfstudio_rays(offset: float) -> np.ndarray:
        x = (cols + offset - meta["cx"]) / meta["fl_x"]
        y = (rows + offset - meta["cy"]) / meta["fl_y"]
        dirs = np.stack([x, -y, -np.ones_like(x)], -1) @ np.asarray(meta["frames"][3]["transform_matrix"])[:3, :3].T
        return dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)

    _, ours = pixel_rays(scene.intrinsics, scene.ray_transform, scene.poses[3], h, w)
    ours = ours / np.linalg.norm(ours, axis=-1, keepdims=True)
    angle = lambda a, b: np.arccos(np.clip((a * b).sum(-1), -1, 1)).max()  # noqa: E731
    assert angle(ours, nerfstudio_rays(0.5)) < 1e-6
    assert angle(ours, nerfstudio_rays(0.0)) > 0.2 / meta["fl_x"]  # a half-pixel slip would show


def distort(small_scene, capture, tmp_path, model: str, coefficients: dict, zoom: float):
    """The capture re-imaged through a lens of `zoom` x the focal length (so that it sees no
    more than the scene's camera did): every distorted pixel takes the value at its undistorted
    position (colour bilinear, depth and labels nearest)."""
    fl = {
        k: zoom * v for k, v in json.loads((capture / "transforms.json").read_text()).items() if k in ("fl_x", "fl_y")
    }
    out = edit(capture, tmp_path, lambda meta: meta.update(camera_model=model, **fl, **coefficients))
    h, w = small_scene.image_size
    K = small_scene.intrinsics.copy()
    K[:2, 2] -= 0.5  # OpenCV's pixel centres
    lens = K.copy()
    lens[[0, 1], [0, 1]] *= zoom
    grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1).reshape(-1, 1, 2).astype(np.float64)
    if model == "OPENCV_FISHEYE":
        D = np.array([coefficients[k] for k in ("k1", "k2", "k3", "k4")])
        undistorted = cv2.fisheye.undistortPoints(grid, lens, D, P=K)
    else:
        D = np.array([coefficients.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")])
        undistorted = cv2.undistortPoints(grid, lens, D, P=K)
    maps = undistorted.reshape(h, w, 2).astype(np.float32)
    for i, fid in enumerate(small_scene.frame_ids):
        for folder, img, nearest in (
            ("images", cv2.cvtColor(small_scene.rgb[i], cv2.COLOR_RGB2BGR), False),
            ("depth", np.round(small_scene.depth[i] * 1000).astype(np.uint16), True),
            ("semantic", small_scene.semantic[i].astype(np.uint16), True),
            ("instance", small_scene.instance[i].astype(np.uint16), True),
        ):
            flag = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
            cv2.imwrite(str(out / folder / f"{fid}.png"), cv2.remap(img, maps[..., 0], maps[..., 1], flag))
    return out


@pytest.mark.parametrize(
    ("model", "coefficients"),
    [
        ("OPENCV", {"k1": -0.25, "k2": 0.08, "p1": 0.002, "p2": -0.001}),
        ("OPENCV_FISHEYE", {"k1": 0.05, "k2": -0.02, "k3": 0.01, "k4": 0.0}),
    ],
)
def test_distorted_frames_are_undistorted_once(small_scene, capture, tmp_path, model, coefficients):
    scene = read(distort(small_scene, capture, tmp_path, model, coefficients, zoom=1.5))
    assert not np.array_equal(scene.intrinsics, small_scene.intrinsics)  # cropped to valid pixels
    moved, agree = [], []
    for i in range(scene.num_frames):
        valid = scene.depth[i] > 0
        assert valid.mean() > 0.9  # no black border
        pts = backproject(scene.depth[i], scene.intrinsics, PINHOLE, scene.poses[i])[valid]
        uv, z = project(pts, small_scene.intrinsics, PINHOLE, small_scene.poses[i])
        h, w = small_scene.image_size
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        col, row = uv[inside].astype(int).T
        moved.append(np.abs(small_scene.depth[i][row, col] - z[inside]))
        agree.append(small_scene.semantic[i][row, col] == scene.semantic[i][valid][inside])
    # the undistorted frames' points land where the pinhole scene saw them (read without the
    # distortion, the OPENCV capture's points are 2.6 cm off at the median and 91% agree)
    assert np.median(np.concatenate(moved)) < 0.003 and np.concatenate(agree).mean() > 0.95


def test_frames_of_other_sizes_are_read_into_one_camera(small_scene, capture, tmp_path):
    h, w = small_scene.image_size

    def bigger_first_frame(meta):
        meta["frames"][1].update({k: 2 * meta[k] for k in ("fl_x", "fl_y", "cx", "cy")}, w=2 * w, h=2 * h)

    out = edit(capture, tmp_path, bigger_first_frame)
    name = f"{small_scene.frame_ids[1]}.png"
    for folder in ("images", "depth", "semantic", "instance", "part"):
        img = cv2.imread(str(out / folder / name), cv2.IMREAD_UNCHANGED)
        cv2.imwrite(str(out / folder / name), img.repeat(2, 0).repeat(2, 1))
    scene = read(out)
    assert scene.image_size == (h, w)
    np.testing.assert_allclose(scene.depth[1], small_scene.depth[1], atol=5e-4)
    np.testing.assert_array_equal(scene.semantic[1], small_scene.semantic[1])

    meta = json.loads((out / "transforms.json").read_text())
    for key in ("fl_x", "fl_y", "cx", "cy", "w", "h"):
        del meta["frames"][1][key]
    (out / "transforms.json").write_text(json.dumps(meta))
    with pytest.raises(SceneFormatError, match=rf"frame 1 .images/{name}.: .*is 96x72, its intrinsics say 48x36"):
        read(out)


def test_a_capture_without_depth_or_labels(capture, tmp_path, caplog):
    def strip(meta):
        del meta["pvlff"]
        for frame in meta["frames"]:
            for key in ("depth_file_path", "pvlff_semantic_path", "pvlff_instance_path"):
                del frame[key]

    out = edit(capture, tmp_path, strip)
    with caplog.at_level(logging.WARNING):
        scene = read(out, "data.reader.test_every=4")
    assert "no depth, so the poses' unit is unknown" in caplog.text and "metres_per_unit" in caplog.text
    assert scene.classes is None and scene.semantic is None and not scene.depth.any()
    assert scene.name == "capture" and scene.metadata["metres_per_unit"] is None
    np.testing.assert_array_equal(scene.split["test"], np.arange(0, scene.num_frames, 4))
    scaled = read(out, "data.reader.metres_per_unit=0.5")
    np.testing.assert_allclose(scaled.poses[:, :3, 3], 0.5 * scene.poses[:, :3, 3])
    # nothing says how far the scene reaches, until the capture brings its point cloud
    with pytest.raises(ValueError, match="no depth and no point cloud, so nothing says how far the scene reaches"):
        SceneCube.of_scene(scene, scene.split["train"], 1.25, 4)
    xyz = np.random.default_rng(0).uniform(-3, 3, (200, 3)).astype(np.float32)
    write_ply(out / "sparse_pc.ply", {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
    meta = json.loads((out / "transforms.json").read_text())
    (out / "transforms.json").write_text(json.dumps({**meta, "ply_file_path": "sparse_pc.ply"}))
    scaled = read(out, "data.reader.metres_per_unit=0.5")
    np.testing.assert_allclose(scaled.sparse_points, 0.5 * xyz, rtol=1e-6)
    cube = SceneCube.of_scene(scaled, scaled.split["train"], 1.25, 4)
    assert cube.half >= 1.25 * 1.5 * 0.99  # the points reach 1.5 m from the centre at most
    points, colours = scene_points(scaled, 0.05)  # what pvlff-query scores
    np.testing.assert_array_equal(points, scaled.sparse_points)
    assert colours.shape == points.shape


def test_generate_writes_the_scene_in_nerfstudios_format_too(tmp_path, small_scene):
    from pvlff.generation import generate

    out = tmp_path / "ns"
    generate(compose_config("generate", [f"paths.output_root={tmp_path}", *SMALL_SCENE, f"nerfstudio_dir={out}"]))
    scene = read(out)
    np.testing.assert_allclose(scene.poses, small_scene.poses, atol=1e-6)
    assert scene.frame_ids == small_scene.frame_ids


def _frame(meta, key, value, index=2):
    meta["frames"][index][key] = value


BAD = {
    "invalid JSON": (None, "not valid JSON"),
    "no frames": (lambda m: m.update(frames=[]), "expected a non-empty 'frames' list"),
    "missing image": (lambda m: _frame(m, "file_path", "images/nowhere.png"), r"images/nowhere.png: file missing"),
    "NaN transform": (
        lambda m: _frame(m, "transform_matrix", [[float("nan")] * 4] * 4),
        r"frame 2 .images/000002.png.: transform_matrix: expected a finite 4x4",
    ),
    "non-rigid transform": (
        lambda m: _frame(m, "transform_matrix", (2 * np.eye(4)).tolist()),
        r"frame 2 .*transform_matrix: not a rigid camera-to-world transform",
    ),
    "unknown camera model": (
        lambda m: m.update(camera_model="EQUIRECTANGULAR"),
        r"camera_model 'EQUIRECTANGULAR' cannot be undistorted by pvlff \(supported: OPENCV",
    ),
    "no focal length": (lambda m: m.pop("fl_x"), r"frame 0 .*: no fl_x \(neither in the frame nor at the top"),
    "zero focal length": (lambda m: m.update(fl_y=0), "focal lengths must be finite and positive"),
    "depth for some frames": (lambda m: m["frames"][4].pop("depth_file_path"), "depth_file_path is given for some"),
    "a frame without its labels": (
        lambda m: m["frames"][5].pop("pvlff_semantic_path"),
        r"frame 5 .images/000005.png.: no pvlff_semantic_path .every frame of a labelled capture",
    ),
    "duplicate frame": (lambda m: m["frames"].append(m["frames"][0]), r"two frames share a file name \(000000\)"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_captures_name_the_frame_and_field(capture, tmp_path, case):
    change, message = BAD[case]
    if change is None:
        out = tmp_path / "capture"
        shutil.copytree(capture, out)
        (out / "transforms.json").write_text("{not json")
    else:
        out = edit(capture, tmp_path, change)
    with pytest.raises(SceneFormatError, match=message):
        read(out)


def test_depth_of_another_size_is_refused(small_scene, capture, tmp_path):
    out = edit(capture, tmp_path, lambda meta: None)
    name = f"{small_scene.frame_ids[2]}.png"
    cv2.imwrite(str(out / "depth" / name), np.zeros((10, 10), np.uint16))
    message = rf"frame 2 .images/{name}.: its depth depth/{name} is 10x10, the image 48x36"
    with pytest.raises(SceneFormatError, match=message):
        read(out)


@pytest.mark.slow
def test_training_on_the_written_capture_scores_as_on_the_built_in_layout(
    run, small_scene_dir, cache_root, capture, tmp_path
):
    # the same scene (same fingerprint, so the same teacher caches), only its depth rounded to
    # millimetres: the field trains and scores the same within noise
    from pvlff.inference.evaluation import evaluate

    reader = ["data=nerfstudio", f"data.root={capture}", f"data.reader.path={capture}"]
    ns_run = trained_run(small_scene_dir, cache_root, tmp_path / "run", reader)
    scores = {}
    for name, folder in (("builtin", run), ("nerfstudio", ns_run)):
        out = tmp_path / f"eval_{name}"
        scores[name] = evaluate(compose_config("eval", [f"run_dir={folder}", f"output_dir={out}", "panels=false"]))
        scores[name]["psnr"] = json.loads((folder / "metrics.json").read_text())["psnr"]  # held out, by pvlff-train
    print({name: {k: round(s[k], 2) for k in ("psnr", "pq_scene", "miou", "mcov")} for name, s in scores.items()})
    # measured: PSNR 16.81 / 16.80, mCov 9.38 / 9.35, mIoU 4.03 / 4.03 after the 60 steps
    for key, tolerance in (("psnr", 0.2), ("pq_scene", 3.0), ("miou", 3.0), ("mcov", 3.0)):
        assert abs(scores["nerfstudio"][key] - scores["builtin"][key]) < tolerance, (key, scores)


@pytest.mark.slow
@pytest.mark.parametrize(("depth", "mask_teacher"), [(False, "multiscale"), (True, "rgbd")])
def test_a_capture_without_labels_trains_and_is_not_scored_but_viewed(
    small_scene, small_scene_dir, cache_root, tmp_path, depth, mask_teacher
):
    from pvlff.inference.evaluation import evaluate
    from pvlff.viz.viewer import point_map

    # COLMAP's way: a sparse point cloud, poses in their own units (here metres / 2), and no depth;
    # or an RGB-D capture (metric depth) without labels, for the RGB-D segmenter
    units = 1.0 if depth else 0.5
    capture = write_nerfstudio(small_scene, tmp_path / "capture").parent
    meta = json.loads((capture / "transforms.json").read_text())
    del meta["pvlff"]
    for frame in meta["frames"]:
        for key in ("pvlff_semantic_path", "pvlff_instance_path", *(() if depth else ("depth_file_path",))):
            del frame[key]
        pose = np.asarray(frame["transform_matrix"])
        pose[:3, 3] /= units
        frame["transform_matrix"] = pose.tolist()
    xyz = small_scene.points.xyz[::20] / units
    write_ply(capture / "sparse_pc.ply", {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
    meta["ply_file_path"] = "sparse_pc.ply"
    (capture / "transforms.json").write_text(json.dumps(meta))

    reader = [
        "data=nerfstudio",
        f"data.root={capture}",
        f"data.reader.path={capture}",
        f"data.reader.metres_per_unit={units}",
    ]
    teachers = ["teacher/vl=random_conv", f"teacher/instance={mask_teacher}"]  # offline, and they need no labels
    folder = trained_run(small_scene_dir, cache_root, tmp_path / "run", [*reader, *teachers])
    held_out = json.loads((folder / "metrics.json").read_text())
    assert (held_out["depth_l1"] is not None) == depth and held_out["psnr"] > 12
    with pytest.raises(ValueError, match="has no ground-truth labels to evaluate against .pvlff-query and pvlff-view"):
        evaluate(compose_config("eval", [f"run_dir={folder}", f"output_dir={tmp_path / 'eval'}"]))
    # its instances show in pvlff-view, without phrases (the DINO-like teacher has no text side)
    points, phrase_relevancy, _ = point_map(compose_config("view", [f"run_dir={folder}", "max_points=5000"]))
    assert phrase_relevancy is None and points.modes == ("rgb", "instance") and len(points.xyz) > 500
    assert len(np.unique(points.segments[0])) > 2
    assert points.colours("instance", 0, None, 0.5, None).std() > 10
