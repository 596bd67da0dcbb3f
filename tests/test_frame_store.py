"""A large room's decoded frames: stored once, read memory-mapped, renewed when a frame changes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from data_modules import frame_store
from data_modules.frame_store import MANIFEST, open_scene
from data_modules.readers.builtin import read_scene
from data_modules.scene import SceneFormatError
from data_modules.teacher_cache import scene_fingerprint


def _reader(path):
    return OmegaConf.create({"_target_": "data_modules.readers.builtin.read_scene", "path": str(path)})


def _store(tmp_path, min_mb):
    return OmegaConf.create({"store_dir": str(tmp_path / "frames"), "min_mb": min_mb})


@pytest.fixture
def scene_copy(small_scene_dir, tmp_path):
    """A copy of the small scene that a test may edit."""
    import shutil

    return shutil.copytree(small_scene_dir, tmp_path / "room")


def _stores(tmp_path):
    return sorted(p for p in (tmp_path / "frames").glob("*") if (p / MANIFEST).is_file())


def test_a_large_room_is_stored_once_and_read_memory_mapped(scene_copy, tmp_path, monkeypatch):
    direct = read_scene(scene_copy)
    first = open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    assert len(_stores(tmp_path)) == 1
    for name in ("rgb", "depth", "poses", "semantic", "instance"):
        assert isinstance(getattr(first, name), np.memmap) == (name != "poses"), name  # poses: small, in memory
        np.testing.assert_array_equal(getattr(first, name), getattr(direct, name))
    for name in ("xyz", "rgb", "semantic", "instance"):
        np.testing.assert_array_equal(getattr(first.points, name), getattr(direct.points, name))
    assert (first.name, first.frame_ids, first.classes, first.metadata) == (
        direct.name,
        direct.frame_ids,
        direct.classes,
        direct.metadata,
    )
    assert {k: v.tolist() for k, v in first.split.items()} == {k: v.tolist() for k, v in direct.split.items()}
    np.testing.assert_array_equal(first.intrinsics, direct.intrinsics)
    assert scene_fingerprint(first) == scene_fingerprint(direct)  # the teacher caches stay valid

    monkeypatch.setattr(frame_store, "instantiate", lambda cfg: pytest.fail("the stored room was decoded again"))
    again = open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    np.testing.assert_array_equal(again.rgb, direct.rgb)


def test_a_small_room_is_read_into_memory_and_stores_nothing(scene_copy, tmp_path):
    scene = open_scene(_reader(scene_copy), _store(tmp_path, 1024), None)
    assert not isinstance(scene.rgb, np.memmap)
    assert not (tmp_path / "frames").exists()
    assert not isinstance(open_scene(_reader(scene_copy), None, None).rgb, np.memmap)


def test_an_edited_frame_gets_a_new_store(scene_copy, tmp_path):
    open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    frame = next((scene_copy / "rgb").glob("*.png"))
    img = cv2.imread(str(frame))
    img[:4, :4] = 255 - img[:4, :4]
    cv2.imwrite(str(frame), img)
    edited = open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    assert len(_stores(tmp_path)) == 2
    index = edited.frame_ids.index(frame.stem)
    np.testing.assert_array_equal(edited.rgb[index], read_scene(scene_copy).rgb[index])


def test_a_write_that_fails_leaves_no_store_and_the_next_read_makes_it(scene_copy, tmp_path, monkeypatch):
    saved = []

    def save_then_die(path, array):
        if saved:
            raise KeyboardInterrupt  # killed after the first array
        saved.append(path)
        with open(path, "wb") as file:
            np.lib.format.write_array(file, np.asanyarray(array))

    monkeypatch.setattr(frame_store.np, "save", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    assert _stores(tmp_path) == [] and saved
    monkeypatch.undo()
    scene = open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    assert isinstance(scene.rgb, np.memmap) and len(_stores(tmp_path)) == 1


def test_a_broken_store_array_is_named(scene_copy, tmp_path):
    open_scene(_reader(scene_copy), _store(tmp_path, 0), None)
    (broken,) = _stores(tmp_path)
    (broken / "depth.npy").write_bytes(b"not an array")
    with pytest.raises(SceneFormatError, match=r"depth\.npy: not a \.npy array"):
        open_scene(_reader(scene_copy), _store(tmp_path, 0), None)


def test_training_on_a_memory_mapped_room_gives_the_same_weights(small_scene_dir, cache_root, tmp_path):
    from conftest import assert_same_weights, training_config
    from pvlff.training.fit import train

    for name, min_mb in (("in_memory", 1024), ("mapped", 0)):
        store = [f"data.frames.store_dir={tmp_path / 'frames'}", f"data.frames.min_mb={min_mb}"]
        train(training_config(small_scene_dir, cache_root, tmp_path / name, ["trainer.max_steps=8", *store]))
    assert len(_stores(tmp_path)) == 1
    assert_same_weights(*(tmp_path / run / "checkpoints" / "last.ckpt" for run in ("in_memory", "mapped")))
