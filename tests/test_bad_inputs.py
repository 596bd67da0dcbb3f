"""Bad input across pvlff: every malformed scene file, teacher cache, checkpoint and setting
below gets an error that names the file or key and what was expected, and leaves nothing that
looks complete; a full disk leaves the previous state valid and says so. (The real datasets'
readers have their own cases in test_dataset_readers.py and test_nerfstudio.py.)"""

from __future__ import annotations

import errno
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException

from conftest import training_config
from data_modules.ray_batches import RayBatchSampler, RaySettings
from data_modules.readers.builtin import read_scene
from data_modules.scene import SceneFormatError
from data_modules.teacher_cache import CacheError, CacheWriter, FeatureCache, MaskCache, scene_fingerprint
from pvlff.inference.trained_run import CheckpointError, load_field
from pvlff.model.build import open_teachers
from pvlff.training.fit import train


def _manifest(scene: Path, change) -> None:
    manifest = json.loads((scene / "scene.json").read_text())
    change(manifest)
    (scene / "scene.json").write_text(json.dumps(manifest))


def _depth(scene: Path, fid: str, change) -> None:
    path = scene / "depth" / f"{fid}.npy"
    np.save(path, change(np.load(path)))


def _pose(scene: Path, fid: str, change) -> None:
    path = scene / "pose" / f"{fid}.txt"
    np.savetxt(path, change(np.loadtxt(path)))


def _bytes(path: Path, change) -> None:
    path.write_bytes(change(path.read_bytes()))


def _label(scene: Path, fid: str, value: int) -> None:
    path = scene / "semantic" / f"{fid}.png"
    sem = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    sem[0, 0] = value
    cv2.imwrite(str(path), sem)


def _nan_at(a: np.ndarray) -> np.ndarray:
    a = a.astype(np.float64)
    a[1, 2] = np.nan
    return a


SCENE_FILES = {  # case: (how the scene folder is broken, what the error says)
    "no scene.json": (lambda s: (s / "scene.json").unlink(), r"scene\.json: file missing"),
    "scene.json not JSON": (lambda s: (s / "scene.json").write_text("{"), r"scene\.json: not valid JSON"),
    "another format version": (lambda s: _manifest(s, lambda m: m.update(version=99)), "version 99"),
    "no frames": (lambda s: _manifest(s, lambda m: m.update(frames=[])), r"scene\.json: lists no frames"),
    "a frame listed twice": (
        lambda s: _manifest(s, lambda m: m["frames"].append(m["frames"][3])),
        r"scene\.json: lists frame '000003' more than once",
    ),
    "zero focal length": (
        lambda s: _manifest(s, lambda m: m["intrinsics"][0].__setitem__(0, 0.0)),
        r"scene\.json: .*focal lengths must be positive",
    ),
    "splits that share frames": (
        lambda s: _manifest(s, lambda m: m["split"]["train"].append(m["split"]["test"][0])),
        "train and test splits share frames",
    ),
    "a missing pose": (lambda s: (s / "pose" / "000003.txt").unlink(), r"pose/000003\.txt: file missing"),
    "a pose with NaN": (lambda s: _pose(s, "000004", _nan_at), r"pose/000004\.txt: expected a finite 4x4"),
    "a pose that is not rigid": (lambda s: _pose(s, "000005", lambda p: 2 * p), r"000005\.txt: not a rigid"),
    "a pose that is not 4x4 numbers": (
        lambda s: (s / "pose" / "000001.txt").write_text("1 2 three\n"),
        r"pose/000001\.txt: not a 4x4 matrix of numbers",
    ),
    "an image of another size": (
        lambda s: cv2.imwrite(str(s / "rgb" / "000002.png"), np.zeros((10, 12, 3), np.uint8)),
        r"rgb/000002\.png: expected shape \(36, 48, 3\).*got \(10, 12, 3\)",
    ),
    "an image that is not one": (
        lambda s: (s / "rgb" / "000006.png").write_bytes(b"not a png at all"),
        r"rgb/000006\.png: cannot be decoded",
    ),
    "an empty image file": (lambda s: (s / "rgb" / "000007.png").write_bytes(b""), r"rgb/000007\.png: cannot be"),
    "a truncated image": (
        lambda s: _bytes(s / "rgb" / "000008.png", lambda b: b[: len(b) // 2]),
        r"rgb/000008\.png: cannot be decoded",
    ),
    "a grey image for colour": (
        lambda s: cv2.imwrite(str(s / "rgb" / "000009.png"), np.zeros((36, 48), np.uint8)),
        r"rgb/000009\.png: expected 3 channel\(s\) of uint8, got 1",
    ),
    "depth in millimetres": (
        lambda s: _depth(s, "000001", lambda d: (d * 1000).astype(np.uint16)),
        r"depth/000001\.npy: expected float32 metres.*got uint16",
    ),
    "depth of another size": (
        lambda s: _depth(s, "000002", lambda d: d[:10, :10]),
        r"depth/000002\.npy: expected .*\(36, 48\)",
    ),
    "a truncated depth file": (
        lambda s: _bytes(s / "depth" / "000005.npy", lambda b: b[:100]),
        r"depth/000005\.npy: ",
    ),
    "a frame without its label": (
        lambda s: (s / "semantic" / "000010.png").unlink(),
        r"semantic/000010\.png: file missing",
    ),
    "a class id the class set lacks": (lambda s: _label(s, "000000", 200), r"semantic/000000\.png: class id 200"),
    "a truncated point cloud": (
        lambda s: _bytes(s / "points.ply", lambda b: b[:-100]),
        r"points\.ply: not a readable PLY file \(element .vertex.: row \d+: early end-of-file\)",
    ),
}


@pytest.mark.parametrize("case", SCENE_FILES)
def test_a_broken_scene_folder_names_the_file(small_scene_dir, tmp_path, case):
    scene = tmp_path / "scene"
    shutil.copytree(small_scene_dir, scene)
    breaks, message = SCENE_FILES[case]
    breaks(scene)
    with pytest.raises(SceneFormatError, match=message):
        read_scene(scene)


def test_a_scene_folder_that_is_not_there(tmp_path):
    with pytest.raises(SceneFormatError, match="scene folder does not exist"):
        read_scene(tmp_path / "nowhere")


@pytest.fixture
def cache_copy(cache_root, tmp_path) -> Path:
    copy = tmp_path / "cache"
    shutil.copytree(cache_root, copy)
    return copy


def _entry(cache: Path, teacher: str) -> Path:
    (entry,) = [p for p in (cache / "room-s0").glob(f"{teacher}-*") if p.is_dir() and not p.name.endswith(".partial")]
    return entry


def test_a_truncated_cache_frame_is_named(cache_copy):
    entry = _entry(cache_copy, "described_lseg")
    frame = sorted((entry / "frames").glob("*.npy"))[2]
    _bytes(frame, lambda b: b[: len(b) // 2])
    with pytest.raises(CacheError, match=rf"{frame.name}: cannot be read"):
        FeatureCache(entry).frame(2)


def test_features_with_nan_are_refused(cache_copy):
    entry = _entry(cache_copy, "described_lseg")
    frame = sorted((entry / "frames").glob("*.npy"))[1]
    features = np.load(frame)
    features[0, 0, 0] = np.nan
    np.save(frame, features)
    with pytest.raises(CacheError, match=rf"frame {frame.stem} has NaN or inf features; recompute"):
        FeatureCache(entry).frame(1)


def test_masks_of_another_scene_are_refused_before_training(small_scene_dir, cache_copy, tmp_path):
    entry = _entry(cache_copy, "image_sam")
    meta = json.loads((entry / "meta.json").read_text())
    (entry / "meta.json").write_text(json.dumps({**meta, "scene_fingerprint": "another scene"}))
    with pytest.raises(CacheError, match="computed for another scene"):
        train(training_config(small_scene_dir, cache_copy, tmp_path / "run", ["trainer.max_steps=2"]))
    assert not (tmp_path / "run" / "metrics.json").exists() and not (tmp_path / "run" / "checkpoints").exists()


def test_an_entry_left_half_written_does_not_look_complete(cache_copy):
    entry = _entry(cache_copy, "image_sam")
    entry.rename(entry.with_name(entry.name + ".partial"))
    with pytest.raises(CacheError, match=r"unfinished \(only .*\.partial exists\); rerun pvlff-precompute"):
        MaskCache(entry)


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_while_caching_keeps_the_frames_written_and_says_so(tmp_path, monkeypatch):
    writer = CacheWriter(tmp_path / "t-1", {"kind": "features", "teacher": "t", "frames": ["a", "b"]})
    writer.write(0, np.ones((2, 2, 3), np.float16))
    monkeypatch.setattr(np, "save", _disk_full)
    with pytest.raises(OSError, match=r"b\.npy: the disk is full \(not written; free space and run again\)"):
        writer.write(1, np.ones((2, 2, 3), np.float16))
    monkeypatch.undo()
    assert writer.missing() == [1] and np.array_equal(writer.read(0), np.ones((2, 2, 3), np.float16))
    assert sorted(p.name for p in (writer.partial / "frames").iterdir()) == ["a.npy"]  # no temporary left


def test_a_truncated_checkpoint_is_named(run, tmp_path):
    bad = tmp_path / "run"
    shutil.copytree(run, bad)
    _bytes(bad / "checkpoints" / "last.ckpt", lambda b: b[: len(b) // 3])
    with pytest.raises(CheckpointError, match=r"last\.ckpt: not a checkpoint of this version of pvlff-train"):
        load_field(bad, "last.ckpt")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda c: c["hyper_parameters"].update(scene_fingerprint="another"), "trained on another scene"),
        (
            lambda c: c["hyper_parameters"]["model"]["instance_mlp"].update(width=64),
            "not a checkpoint of this version of pvlff-train",
        ),
    ],
    ids=["another scene", "another model's settings"],
)
def test_a_checkpoint_of_something_else_is_refused(run, tmp_path, change, message):
    bad = tmp_path / "run"
    shutil.copytree(run, bad)
    ckpt = torch.load(bad / "checkpoints" / "last.ckpt", weights_only=False)
    change(ckpt)
    torch.save(ckpt, bad / "checkpoints" / "other.ckpt")
    with pytest.raises(CheckpointError, match=rf"other\.ckpt: .*{message}"):
        load_field(bad, "other.ckpt")


def test_a_full_disk_while_checkpointing_keeps_the_last_checkpoint(small_scene_dir, cache_root, tmp_path, monkeypatch):
    settings = ["trainer.max_steps=4", "callbacks.checkpoint.every_n_train_steps=2"]
    cfg = training_config(small_scene_dir, cache_root, tmp_path, settings)
    real_save = torch.save
    saves = {"n": 0}

    def save_until_full(obj, f, *args, **kwargs):
        saves["n"] += 1
        if saves["n"] > 2:  # the checkpoints of step 2 (step-2 and last) fit, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(obj, f, *args, **kwargs)

    monkeypatch.setattr(torch, "save", save_until_full)
    with pytest.raises(OSError, match=r"\.ckpt: the disk is full \((left as it was|not written); free space"):
        train(cfg)
    monkeypatch.undo()
    last = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    assert last["global_step"] == 2  # whole, and the one before the disk filled
    assert not list((tmp_path / "checkpoints").glob(".*tmp*")) and not (tmp_path / "metrics.json").exists()


@pytest.mark.parametrize(
    ("overrides", "error", "message"),
    [
        (["trainer.max_stepz=5"], ConfigCompositionException, "max_stepz"),
        (["trainer.max_steps=-5"], Exception, "max_steps"),
        (["data.rays.images_per_step=0"], ValueError, r"data\.rays\.images_per_step must be at least 1, got 0"),
        (["data.rays.group_size=2"], ValueError, r"data\.rays\.group_size must be at least 3, got 2"),
    ],
    ids=["unknown key", "negative steps", "no images a step", "groups without a negative"],
)
def test_bad_settings_name_the_key(small_scene_dir, cache_root, tmp_path, overrides, error, message):
    with pytest.raises(error, match=message):
        train(training_config(small_scene_dir, cache_root, tmp_path, overrides))
    assert not (tmp_path / "metrics.json").exists()


def test_images_a_step_that_do_not_split_over_the_processes_are_refused(
    small_scene, small_scene_dir, cache_root, tmp_path
):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["data.rays.images_per_step=4"])
    fingerprint = scene_fingerprint(small_scene)
    features, masks = open_teachers(cfg, small_scene, fingerprint)
    settings = RaySettings(**cfg.data.rays)
    sampler = RayBatchSampler(small_scene, features, masks, settings, small_scene.split["train"], fingerprint)
    assert sampler.share(2).settings.images_per_step == 2
    with pytest.raises(ValueError, match=r"data\.rays\.images_per_step=4 does not split over 3 ranks"):
        sampler.share(3)
