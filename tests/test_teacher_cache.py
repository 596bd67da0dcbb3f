"""pvlff-precompute and the teacher cache: layout, reuse, resumption after a kill, lazy reads."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from hydra.utils import instantiate

from conftest import compose_config
from data_modules.teacher_cache import CacheError, CacheWriter, FeatureCache, MaskCache, open_writer
from pvlff.teachers.precompute import precompute

CLI = Path(sys.executable).parent / "pvlff-precompute"


def _cfg(scene_dir: Path, cache_root: Path, extra: list[str] = ()):
    return compose_config(
        "precompute",
        [f"data.reader.path={scene_dir}", f"cache_root={cache_root}", "progress=false", "preview_frames=2", *extra],
    )


@pytest.fixture(scope="module")
def entries(small_scene_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("cache")
    return root, precompute(_cfg(small_scene_dir, root))


def test_both_offline_teachers_are_cached_with_pictures(entries, small_scene):
    _, found = entries
    features, masks = FeatureCache(found["vl"]), MaskCache(found["instance"])
    assert len(features) == len(masks) == small_scene.num_frames
    assert features.shape == (18, 24, 384) and features.meta["has_text"]  # half of 36 x 48
    f = features.frame(0)
    assert isinstance(f, np.memmap) and f.dtype == np.float16 and not f.flags.writeable
    m = masks.frame(0)
    assert m.dtype == bool and m.shape[1:] == small_scene.image_size and len(m) == masks.meta["masks_per_frame"][0]
    for entry in found.values():
        picture = cv2.imread(str(entry / "preview.png"))
        assert picture is not None and picture.std() > 10


def test_cached_outputs_equal_the_teachers_own(entries, small_scene_dir, small_scene):
    root, found = entries
    cfg = _cfg(small_scene_dir, root)
    lseg, seg = instantiate(cfg.teacher.vl), instantiate(cfg.teacher.instance)
    for teacher in (lseg, seg):  # the default stand-ins read the ground truth
        teacher.prepare(small_scene)
    np.testing.assert_allclose(
        FeatureCache(found["vl"]).frame(4), lseg(small_scene.frame(4)).astype(np.float16), rtol=0, atol=0
    )
    np.testing.assert_array_equal(MaskCache(found["instance"]).frame(7), seg(small_scene.frame(7)))


def test_rerun_with_the_same_settings_does_nothing(entries, small_scene_dir):
    root, found = entries
    stamps = {k: (p / "meta.json").stat().st_mtime_ns for k, p in found.items()}
    again = precompute(_cfg(small_scene_dir, root))
    assert again == found
    assert {k: (p / "meta.json").stat().st_mtime_ns for k, p in again.items()} == stamps


def test_other_settings_make_a_new_entry_and_keep_the_old(entries, small_scene_dir):
    root, found = entries
    other = precompute(_cfg(small_scene_dir, root, ["teacher.vl.noise_std=0.05", "~teacher/instance"]))
    assert set(other) == {"vl"} and other["vl"] != found["vl"]
    default = _cfg(small_scene_dir, root).teacher.vl.noise_std  # the default teacher's, not 0.05
    assert default != 0.05 and FeatureCache(found["vl"]).meta["settings"]["noise_std"] == default
    assert FeatureCache(other["vl"]).meta["settings"]["noise_std"] == 0.05


def test_reading_one_frame_opens_only_that_frame(entries, monkeypatch):
    _, found = entries
    cache = FeatureCache(found["vl"])
    opened = []
    real_load = np.load
    monkeypatch.setattr(np, "load", lambda path, **kw: opened.append(Path(path).name) or real_load(path, **kw))
    cache.frame(5)
    cache.frame(5)  # kept open: a training step reads a frame's features and masks many times
    assert opened == [f"{cache.frames[5]}.npy"]


def test_mask_areas_and_chosen_masks_match_the_unpacked_frame(entries):
    _, found = entries
    masks = MaskCache(found["instance"])
    every = masks.frame(3)
    np.testing.assert_array_equal(masks.areas(3), every.reshape(len(every), -1).sum(1))
    which = np.array([len(every) - 1, 0, 2])
    np.testing.assert_array_equal(masks.some(3, which), every[which])


def test_an_entry_with_other_settings_at_the_same_place_is_not_overwritten(entries):
    _, found = entries
    meta = json.loads((found["vl"] / "meta.json").read_text())
    with pytest.raises(CacheError, match="written by other settings; not overwriting"):
        open_writer(found["vl"], {**{k: meta[k] for k in ("kind", "teacher", "scene")}, "settings": {"x": 1}})
    with pytest.raises(CacheError, match="a 'features' entry, expected 'masks'"):
        MaskCache(found["vl"])


def test_an_unfinished_entry_does_not_look_complete(tmp_path):
    writer = CacheWriter(tmp_path / "t-1", {"kind": "features", "teacher": "t", "frames": ["a", "b"]})
    writer.write(0, np.zeros((2, 2, 3), np.float16))
    with pytest.raises(CacheError, match="unfinished"):
        FeatureCache(tmp_path / "t-1")
    with pytest.raises(CacheError, match="1 frames still missing"):
        writer.finish({})
    assert writer.missing() == [1]
    with pytest.raises(CacheError, match="unfinished entry with other settings"):
        CacheWriter(tmp_path / "t-1", {"kind": "features", "teacher": "t", "frames": ["a", "c"]})


def test_a_teacher_returning_the_wrong_shape_is_named_and_leaves_no_entry(small_scene_dir, tmp_path):
    cfg = _cfg(
        small_scene_dir,
        tmp_path,
        ["teacher/vl=random_conv", "teacher.vl._target_=teacher_doubles.WrongWidthFeatures", "~teacher/instance"],
    )
    with pytest.raises(
        ValueError, match=r"teacher 'random_conv' on frame 000000 .* expected finite features \[h, w, 64\]"
    ):
        precompute(cfg)
    left = [p.name for p in (tmp_path / "room-s0").iterdir()]  # the partial and the entry's (empty) lock file
    assert [n.endswith(".partial") for n in left if not n.endswith(".lock")] == [True] and len(left) == 2


def test_features_of_differing_sizes_are_refused(small_scene_dir, tmp_path):
    overrides = ["teacher/vl=random_conv", "teacher.vl._target_=teacher_doubles.ShrinkingFeatures", "~teacher/instance"]
    with pytest.raises(ValueError, match=r"differing sizes .* frames \['000002'"):
        precompute(_cfg(small_scene_dir, tmp_path, overrides))


def test_precompute_survives_a_kill_and_resumes(small_scene_dir, small_scene, tmp_path):
    args = [
        f"data.reader.path={small_scene_dir}",
        f"cache_root={tmp_path}",
        "~teacher/vl",
        "teacher/instance=multiscale",  # the double is a slow multiscale segmenter
        "teacher.instance._target_=teacher_doubles.SlowSegmenter",
        "+teacher.instance.delay=0.25",
        "progress=false",
    ]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent), "PVLFF_OUTPUTS": str(tmp_path / "outputs")}
    proc = subprocess.Popen([str(CLI), *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    partial_frames = None
    deadline = time.time() + 120
    while time.time() < deadline:
        found = list(tmp_path.glob("room-s0/*.partial/frames/*.npy"))
        if len(found) >= 3:
            partial_frames = found[0].parent
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert partial_frames is not None, "precompute never started writing frames"
    done_before = len(list(partial_frames.glob("*.npy")))
    assert 3 <= done_before < small_scene.num_frames
    entry = partial_frames.parent.with_name(partial_frames.parent.name.removesuffix(".partial"))
    with pytest.raises(CacheError, match="unfinished"):
        MaskCache(entry)

    result = subprocess.run([str(CLI), *args], env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"resuming, {done_before} of {small_scene.num_frames} frames already done" in result.stdout
    masks = MaskCache(entry)
    seg = instantiate(compose_config("precompute", ["teacher/instance=multiscale"]).teacher.instance)
    for i in range(small_scene.num_frames):
        np.testing.assert_array_equal(masks.frame(i), seg(small_scene.frame(i)))


def test_a_second_job_that_needs_the_same_entry_waits_and_reuses_it(small_scene_dir, small_scene, tmp_path):
    release = tmp_path / "release"
    args = [
        f"data.reader.path={small_scene_dir}",
        f"cache_root={tmp_path}",
        "~teacher/vl",
        "teacher/instance=multiscale",
        "teacher.instance._target_=teacher_doubles.HeldSegmenter",  # computes once `release` exists
        f"+teacher.instance.release={release}",
        "progress=false",
    ]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent), "PVLFF_OUTPUTS": str(tmp_path / "outputs")}
    run = dict(env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first = subprocess.Popen([str(CLI), *args], **run)
    deadline = time.time() + 120
    while not list(tmp_path.glob("room-s0/*.partial")) and time.time() < deadline:
        time.sleep(0.05)
    second = subprocess.Popen([str(CLI), *args], **run)
    threading.Timer(90, release.touch).start()  # a job that never waits is not left blocked forever
    seen = []
    for line in second.stdout:  # the second job reaches the entry while the first holds it
        seen.append(line)
        if "waiting for it" in line:
            break
    release.touch()
    outputs = [first.communicate(timeout=300)[0], "".join(seen) + second.communicate(timeout=300)[0]]
    assert [p.returncode for p in (first, second)] == [0, 0], outputs
    assert "wrote" in outputs[0] and "waiting for it" in outputs[1], outputs
    assert "up to date" in outputs[1] and "wrote" not in outputs[1], outputs  # reused, not computed again
    (entry,) = [p for p in tmp_path.glob("room-s0/multiscale-*") if p.is_dir()]
    masks = MaskCache(entry)
    seg = instantiate(compose_config("precompute", ["teacher/instance=multiscale"]).teacher.instance)
    for i in (0, small_scene.num_frames - 1):
        np.testing.assert_array_equal(masks.frame(i), seg(small_scene.frame(i)))


def test_a_weight_file_keys_the_entry_by_its_content_remembered_by_size_and_time(small_scene, tmp_path, monkeypatch):
    from omegaconf import OmegaConf

    import data_modules.file_identity as file_identity
    from data_modules.teacher_cache import teacher_entry

    weights = tmp_path / "models" / "sam_vit_b.pth"
    weights.parent.mkdir()
    weights.write_bytes(b"weights one")

    def key(path: Path) -> str:
        cfg = OmegaConf.create({"name": "sam", "checkpoint": str(path), "encoder": {"depth": 12}})
        return teacher_entry(tmp_path / "cache", small_scene, cfg, "fp")[0].name

    first = key(weights)
    read = []
    digest = file_identity._digest
    monkeypatch.setattr(file_identity, "_digest", lambda p: read.append(p) or digest(p))
    assert key(weights) == first and not read  # remembered: the file is not read again
    moved = weights.rename(tmp_path / "elsewhere.pth")
    assert key(moved) == first and len(read) == 1  # moved: read once (a new path), the same entry
    other = tmp_path / "other.pth"
    other.write_bytes(b"weights two")
    assert key(other) != first
    moved.write_bytes(b"weights one, retrained")  # replaced in place: a new entry
    assert key(moved) != first
