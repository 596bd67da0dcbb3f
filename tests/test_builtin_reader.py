"""The built-in scene layout: round trip and atomic writes (bad folders: test_bad_inputs.py)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from data_modules.readers.builtin import read_scene, write_scene


@pytest.fixture
def scene_copy(small_scene_dir, tmp_path):
    target = tmp_path / "scene"
    shutil.copytree(small_scene_dir, target)
    return target


def test_reader_round_trips_what_the_generator_wrote(small_scene, tmp_path):
    write_scene(small_scene, tmp_path / "again", {"any": "settings"})
    again = read_scene(tmp_path / "again")
    for key in ("rgb", "depth", "semantic", "instance", "intrinsics"):
        np.testing.assert_array_equal(getattr(again, key), getattr(small_scene, key))
    np.testing.assert_allclose(again.poses, small_scene.poses, atol=1e-9)
    assert again.frame_ids == small_scene.frame_ids and again.classes == small_scene.classes
    for key in ("train", "test"):
        np.testing.assert_array_equal(again.split[key], small_scene.split[key])
    for key in ("xyz", "rgb", "semantic", "instance"):
        np.testing.assert_array_equal(getattr(again.points, key), getattr(small_scene.points, key))
    assert again.metadata == small_scene.metadata


def test_generated_scene_matches_the_in_memory_render(small_scene_dir, small_scene):
    from conftest import SMALL_SCENE, compose_config
    from data_modules.classes import ClassSet
    from data_modules.procedural.generator import generate_scene

    cfg = compose_config("generate", SMALL_SCENE)
    fresh = generate_scene(cfg.scene, ClassSet.from_config(cfg.classes), 0, False, cfg.sensor)
    np.testing.assert_array_equal(fresh.depth, small_scene.depth)  # exact float32 depth on disk
    np.testing.assert_array_equal(fresh.rgb, small_scene.rgb)
    np.testing.assert_array_equal(fresh.instance, small_scene.instance)


def test_a_failed_write_leaves_the_old_scene_intact(small_scene, scene_copy, monkeypatch):
    before = sorted(p.relative_to(scene_copy) for p in scene_copy.rglob("*"))
    calls = {"n": 0}
    real_save = np.save

    def failing_save(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError("disk full")
        return real_save(*args, **kwargs)

    monkeypatch.setattr(np, "save", failing_save)
    with pytest.raises(OSError, match="disk full"):
        write_scene(small_scene, scene_copy, {"other": "settings"})
    monkeypatch.undo()
    assert sorted(p.relative_to(scene_copy) for p in scene_copy.rglob("*")) == before
    assert [p.name for p in scene_copy.parent.iterdir()] == ["scene"]  # no temporary left behind
    read_scene(scene_copy)


def test_a_failed_first_write_leaves_nothing(small_scene, tmp_path, monkeypatch):
    monkeypatch.setattr(np, "savetxt", lambda *a, **k: (_ for _ in ()).throw(OSError("interrupted")))
    with pytest.raises(OSError, match="interrupted"):
        write_scene(small_scene, tmp_path / "new", {})
    assert list(tmp_path.iterdir()) == []
