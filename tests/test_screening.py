"""Frames a real sensor got wrong: every reader's room passes the same screening as it opens
(named in a warning, dealt with, never a crash later), and bad files are named (the readers'
SceneFormatError, through Hydra's instantiation)."""

from __future__ import annotations

import dataclasses
import logging
import shutil

import cv2
import numpy as np
import pytest
from hydra.errors import InstantiationException
from omegaconf import OmegaConf

from data_modules.frame_store import open_scene
from data_modules.readers.nerfstudio import write_nerfstudio
from data_modules.readers.screening import pose_outliers

SCREENING = OmegaConf.create({"max_pose_jump_m": 1.5})


def builtin(path) -> OmegaConf:
    return OmegaConf.create({"_target_": "data_modules.readers.builtin.read_scene", "path": str(path)})


def nerfstudio(path) -> OmegaConf:
    return OmegaConf.create(
        {
            "_target_": "data_modules.readers.nerfstudio.read_nerfstudio",
            "path": str(path),
            "depth_unit_scale_factor": 0.001,
            "metres_per_unit": None,
            "frame_stride": 1,
            "image_size": None,
            "test_every": 4,
        }
    )


@pytest.fixture
def scene_copy(small_scene_dir, tmp_path):
    target = tmp_path / "scene"
    shutil.copytree(small_scene_dir, target)
    return target


def _edit_depth(folder, fid: str, edit) -> None:
    path = folder / "depth" / f"{fid}.npy"
    np.save(path, edit(np.load(path)).astype(np.float32))


def _move_pose(folder, fid: str, by: np.ndarray) -> None:
    path = folder / "pose" / f"{fid}.txt"
    pose = np.loadtxt(path)
    pose[:3, 3] += by
    np.savetxt(path, pose)


def test_nan_and_negative_depth_read_as_missing_with_the_frames_named(scene_copy, caplog):
    _edit_depth(scene_copy, "000003", lambda d: np.full_like(d, np.nan))  # all NaN
    _edit_depth(scene_copy, "000005", lambda d: np.where(np.arange(d.size).reshape(d.shape) % 7 == 0, -1.0, d))
    with caplog.at_level(logging.WARNING):
        scene = open_scene(builtin(scene_copy), None, SCREENING)
    assert "000003, 000005" in caplog.text and "read as missing" in caplog.text
    assert "frames 000003 have no valid depth" in caplog.text
    assert np.isfinite(scene.depth).all() and (scene.depth >= 0).all()
    assert (scene.depth[3] == 0).all() and (scene.depth[5] > 0).mean() > 0.8
    untouched = open_scene(builtin(scene_copy), None, None)  # unscreened: as the files hold it
    assert np.isnan(untouched.depth[3]).all()


def spiking_frame(scene) -> int:
    """The frame whose neighbours lie closest together: moved by metres, it is a spike."""
    centres = scene.poses[:, :3, 3]
    return 1 + int(np.argmin(np.linalg.norm(centres[2:] - centres[:-2], axis=-1)))


def test_a_camera_off_by_metres_leaves_training_and_scoring(scene_copy, small_scene, caplog):
    k = spiking_frame(small_scene)
    _move_pose(scene_copy, f"{k:06d}", np.array([0.0, 0.0, 3.0]))
    with caplog.at_level(logging.WARNING):
        scene = open_scene(builtin(scene_copy), None, SCREENING)
    assert f"frames {k:06d} lie more than 1.50 m" in caplog.text
    assert k not in scene.split["train"] and k not in scene.split["test"]
    assert len(scene.split["train"]) + len(scene.split["test"]) == scene.num_frames - 1
    assert scene.num_frames == small_scene.num_frames  # the frame stays in the room, out of its splits


def test_a_capture_that_moves_on_is_no_outlier():
    line = np.stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)], 1)  # 1 m steps
    assert len(pose_outliers(line, 1.5)) == 0
    jumps = np.concatenate([line[:5], line[5:] + [0, 4, 0]])  # a capture that moves on 4 m once
    assert len(pose_outliers(jumps, 1.5)) == 0
    spike = line.copy()
    spike[4] += [0, 0, 3.0]
    assert pose_outliers(spike, 1.5).tolist() == [4]


def test_the_nerfstudio_reader_takes_the_same_screening(small_scene, tmp_path, caplog):
    k = spiking_frame(small_scene)
    moved = small_scene.poses.copy()
    moved[k, :3, 3] += [0.0, 3.0, 0.0]
    write_nerfstudio(dataclasses.replace(small_scene, poses=moved), tmp_path / "ns")
    with caplog.at_level(logging.WARNING):
        scene = open_scene(nerfstudio(tmp_path / "ns"), None, SCREENING)
    assert f"frames {k:06d} lie more than" in caplog.text
    assert k not in scene.split["train"] and k not in scene.split["test"]


def test_a_depth_map_of_another_size_is_named(scene_copy, small_scene, tmp_path):
    _edit_depth(scene_copy, "000002", lambda d: d[:10, :10])
    with pytest.raises(InstantiationException, match=r"depth/000002\.npy: expected .*\(36, 48\)"):
        open_scene(builtin(scene_copy), None, SCREENING)
    write_nerfstudio(small_scene, tmp_path / "ns")
    cv2.imwrite(str(tmp_path / "ns" / "depth" / "000002.png"), np.zeros((10, 10), np.uint16))
    with pytest.raises(InstantiationException, match=r"frame 2 .*000002.*depth"):
        open_scene(nerfstudio(tmp_path / "ns"), None, SCREENING)


def test_a_room_screened_before_it_is_stored(scene_copy, tmp_path, caplog):
    _edit_depth(scene_copy, "000004", lambda d: np.full_like(d, np.inf))
    store = OmegaConf.create({"store_dir": str(tmp_path / "store"), "min_mb": 0})
    with caplog.at_level(logging.WARNING):
        first = open_scene(builtin(scene_copy), store, SCREENING)
    assert "000004" in caplog.text and (first.depth[4] == 0).all()
    again = open_scene(builtin(scene_copy), store, SCREENING)  # memory-mapped from the store
    assert isinstance(again.depth, np.memmap) and (again.depth[4] == 0).all()
    unscreened = open_scene(builtin(scene_copy), store, None)  # other screening, another store
    assert np.isinf(unscreened.depth[4]).all() and len(list((tmp_path / "store").glob("scene-*"))) == 2
