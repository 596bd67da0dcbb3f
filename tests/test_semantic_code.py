"""The semantic code: principal axes fitted to a features entry and kept beside it, and a field
whose semantic head renders codes that decode to the teacher's width."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conftest import compose_config, trained_run, training_config
from data_modules.semantic_code import CODE_FILE, code_of, fit_code
from data_modules.teacher_cache import CacheError, CacheWriter, FeatureCache
from pvlff.model.module import PanopticFieldModule
from pvlff.stages.evaluate import evaluate
from pvlff.stages.query import query
from pvlff.stages.train import train
from pvlff.stages.view import point_map


def features_entry(path, frames: list[np.ndarray]) -> FeatureCache:
    ids = [f"f{i}" for i in range(len(frames))]
    writer = CacheWriter(path, {"kind": "features", "teacher": "t", "frames": ids})
    for i, f in enumerate(frames):
        writer.write(i, f.astype(np.float16))
    writer.finish({"shape": list(frames[0].shape), "dtype": "float16"})
    return FeatureCache(path)


def low_rank_frames(rank: int, width: int, rng) -> list[np.ndarray]:
    """Frames [6, 5, width] of features on a `rank`-dimensional affine subspace."""
    mean, axes = rng.normal(size=width), np.linalg.qr(rng.normal(size=(width, rank)))[0].T
    return [(mean + rng.normal(size=(6, 5, rank)) @ axes) for _ in range(4)]


def test_the_axes_of_low_rank_features_hold_all_their_variance_and_decode_them(tmp_path):
    frames = low_rank_frames(3, 16, np.random.default_rng(0))
    code = fit_code(features_entry(tmp_path / "t-1", frames))
    assert code.axes.shape == (16, 16) and np.all(np.diff(code.variance) <= 1e-9)
    np.testing.assert_allclose(code.axes @ code.axes.T, np.eye(16), atol=1e-5)
    assert code.explained(3) > 0.9999 and code.explained(2) < 0.99
    stored = np.asarray(frames[1], np.float16).astype(np.float32)
    np.testing.assert_allclose(code.decode(code.encode(stored, 3)), stored, atol=2e-2)


def test_the_code_is_fitted_once_kept_beside_the_entry_and_a_broken_file_is_named(tmp_path):
    entry = features_entry(tmp_path / "t-1", low_rank_frames(2, 8, np.random.default_rng(1)))
    first = code_of(entry)
    written = (entry.path / CODE_FILE).stat().st_mtime_ns
    np.testing.assert_array_equal(code_of(entry).axes, first.axes)
    assert (entry.path / CODE_FILE).stat().st_mtime_ns == written  # read, not fitted again
    (entry.path / CODE_FILE).write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(CacheError, match=f"{CODE_FILE}: not a semantic code file"):
        code_of(entry)


def test_a_coded_field_renders_the_teachers_width_from_its_saved_axes(small_scene_dir, cache_root, tmp_path):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=30", "model.semantic_code_dim=6"])
    train(cfg)
    module = PanopticFieldModule.load_from_checkpoint(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu")
    teacher = FeatureCache(next(p for p in cache_root.glob("*/realistic_lseg-*") if p.is_dir()))
    code = code_of(teacher)
    assert module.field.semantic[-1].out_features == 6
    torch.testing.assert_close(module.code_axes, torch.from_numpy(code.axes[:6]), rtol=0, atol=0)
    torch.testing.assert_close(module.code_mean, torch.from_numpy(code.mean), rtol=0, atol=0)
    points = torch.from_numpy(module.cube.centre).float() + 0.1 * torch.randn(50, 3)
    semantic = module.query_points(points, chunk=64)["semantic"]
    assert semantic.shape == (50, teacher.shape[2])
    # F_S lies on the code's affine subspace: its first 6 coordinates give it back
    back = code.decode(code.encode(semantic.numpy(), 6))
    np.testing.assert_allclose(back, semantic.numpy(), atol=1e-4)


def test_evaluation_queries_and_the_viewer_read_a_coded_field_at_the_teachers_width(
    small_scene_dir, cache_root, tmp_path
):
    run = trained_run(small_scene_dir, cache_root, tmp_path / "run", ["model.semantic_code_dim=8"])
    metrics = evaluate(compose_config("eval", [f"run_dir={run}", f"output_dir={tmp_path / 'eval'}"]))
    assert all(np.isfinite(metrics[k]) for k in ("miou", "miou_denoised", "pq_scene", "mcov"))
    phrases = ["sofa", "the floor"]
    cfg = compose_config(
        "query", [f"run_dir={run}", f"output_dir={tmp_path / 'query'}", f"phrases=[{','.join(phrases)}]"]
    )
    assert set(query(cfg)["phrases"]) == set(phrases)
    points, relevancy, _ = point_map(compose_config("view", [f"run_dir={run}", "max_points=2000"]))
    assert points.semantic.shape == (2000, 384) and points.classes is not None and relevancy is not None


def test_a_code_wider_than_the_teacher_is_refused(small_scene_dir, cache_root, tmp_path):
    with pytest.raises(ValueError, match="semantic_code_dim=9999: must lie in 1..384"):
        train(
            training_config(
                small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=1", "model.semantic_code_dim=9999"]
            )
        )
