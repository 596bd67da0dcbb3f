"""The semantic code: principal axes fitted to a features entry and kept beside it, and a field
whose semantic head renders codes that decode to the teacher's width."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conftest import compose_config, trained_run, training_config
from data_modules.semantic_code import CODE_FILE, SemanticCodeError, fit_code
from data_modules.teacher_cache import CacheError, CacheWriter, FeatureCache
from pvlff.inference.evaluation import evaluate
from pvlff.inference.phrase_query import query
from pvlff.model.module import PanopticFieldModule
from pvlff.teachers.precompute import precompute
from pvlff.training.fit import train
from pvlff.viz.viewer import point_map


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
    entry = features_entry(tmp_path / "t-1", frames)
    code = fit_code((entry.frame(i) for i in range(len(entry))), 16)
    assert code.axes.shape == (16, 16) and np.all(np.diff(code.variance) <= 1e-9)
    np.testing.assert_allclose(code.axes @ code.axes.T, np.eye(16), atol=1e-5)
    assert code.explained(3) > 0.9999 and code.explained(2) < 0.99
    stored = np.asarray(frames[1], np.float16).astype(np.float32)
    np.testing.assert_allclose(code.decode(code.encode(stored, 3)), stored, atol=2e-2)


def test_the_code_is_fitted_once_kept_beside_the_entry_and_a_broken_file_is_named(tmp_path):
    entry = features_entry(tmp_path / "t-1", low_rank_frames(2, 8, np.random.default_rng(1)))
    first = entry.code()
    written = (entry.path / CODE_FILE).stat().st_mtime_ns
    np.testing.assert_array_equal(FeatureCache(entry.path).code().axes, first.axes)
    assert (entry.path / CODE_FILE).stat().st_mtime_ns == written  # read, not fitted again
    (entry.path / CODE_FILE).write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(SemanticCodeError, match=f"{CODE_FILE}: not a semantic code file"):
        FeatureCache(entry.path).code()


def test_a_coded_field_renders_the_teachers_width_from_its_saved_axes(small_scene_dir, cache_root, tmp_path):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=30", "model.semantic_code_dim=6"])
    train(cfg)
    module = PanopticFieldModule.load_from_checkpoint(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu")
    teacher = FeatureCache(next(p for p in cache_root.glob("*/described_lseg-*") if p.is_dir()))
    code = teacher.code()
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


def test_a_code_not_narrower_than_the_teacher_renders_its_features_and_an_empty_one_is_refused(
    small_scene_dir, cache_root, tmp_path
):
    # a teacher of 384 (or fewer) features under the default code of 32 or a wider one: no code
    cfg = training_config(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=1", "model.semantic_code_dim=384"])
    train(cfg)
    module = PanopticFieldModule.load_from_checkpoint(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)
    assert not module.coded and module.field.semantic_out_dim == 384
    assert module.hparams.model["semantic_code_dim"] is None
    with pytest.raises(ValueError, match="semantic_code_dim=0: must lie in 1..384"):
        train(training_config(small_scene_dir, cache_root, tmp_path / "zero", ["model.semantic_code_dim=0"]))


def test_an_entry_stored_as_codes_holds_the_codes_of_the_full_entry_at_a_share_of_the_disk(
    small_scene_dir, cache_root, tmp_path, small_scene
):
    def cfg(root, extra=()):
        args = [f"data.reader.path={small_scene_dir}", f"cache_root={root}", "progress=false", "~teacher/instance"]
        return compose_config("precompute", [*args, *extra])

    full = FeatureCache(precompute(cfg(cache_root))["vl"])
    coded = FeatureCache(precompute(cfg(tmp_path, ["vl_cache_code_dim=16"]))["vl"])
    assert coded.path.name != full.path.name and coded.stored_code_dim == 16 and coded.shape == full.shape
    assert not (coded.path / "frames").exists() and (coded.path / CODE_FILE).is_file()
    size = lambda entry, folder: sum(p.stat().st_size for p in (entry.path / folder).glob("*.npy"))  # noqa: E731
    assert size(coded, "codes") < 16 / 384 * size(full, "frames") * 1.5  # the .npy headers aside
    code = full.code()  # fitted to the same frames: the same axes
    np.testing.assert_allclose(coded.code().axes[:16], code.axes[:16], atol=1e-5)
    for i in (0, small_scene.num_frames - 1):
        expected = code.decode(code.encode(full.frame(i), 16))
        np.testing.assert_allclose(coded.frame(i), expected, atol=2e-2)
        rows, cols = np.array([0, 3]), np.array([1, 2])
        np.testing.assert_allclose(coded.cells(i, rows, cols), coded.frame(i)[rows, cols], atol=1e-6)


def test_encoding_an_entry_resumes_after_a_kill_without_running_the_teacher_again(
    small_scene_dir, tmp_path, monkeypatch
):
    import data_modules.teacher_cache as teacher_cache

    cfg = compose_config(
        "precompute",
        [f"data.reader.path={small_scene_dir}", f"cache_root={tmp_path}", "progress=false", "~teacher/instance",
         "vl_cache_code_dim=8"],
    )  # fmt: skip
    real_write, written = teacher_cache.CacheWriter.write, []

    def dies_in_the_codes(self, index, array, folder=None):
        if (folder or self.folder) == "codes" and len(written) == 2:
            raise KeyboardInterrupt
        written.append(folder or self.folder) if (folder or self.folder) == "codes" else None
        real_write(self, index, array, folder)

    monkeypatch.setattr(teacher_cache.CacheWriter, "write", dies_in_the_codes)
    with pytest.raises(KeyboardInterrupt):
        precompute(cfg)
    partial = next(tmp_path.glob("*/*.partial"))
    assert len(list((partial / "codes").glob("*.npy"))) == 2 and (partial / CODE_FILE).is_file()
    with pytest.raises(CacheError, match="unfinished"):
        FeatureCache(partial.with_name(partial.name.removesuffix(".partial")))
    monkeypatch.setattr(teacher_cache.CacheWriter, "write", real_write)
    from pvlff.teachers.described_lseg import DescribedLSeg

    monkeypatch.setattr(DescribedLSeg, "__call__", lambda *a: pytest.fail("the teacher ran again"))
    entry = FeatureCache(precompute(cfg)["vl"])
    assert entry.stored_code_dim == 8 and entry.frame(0).shape == entry.shape


def test_training_reads_an_entry_stored_as_codes(small_scene_dir, tmp_path):
    extra = [f"cache_root={tmp_path / 'cache'}", "vl_cache_code_dim=12", "trainer.max_steps=5"]
    cfg = training_config(small_scene_dir, tmp_path / "cache", tmp_path / "run", extra)
    assert train(cfg)["steps"] == 5  # the entry computed on demand, as codes
    assert list((tmp_path / "cache").glob("*/described_lseg-*/codes"))


def test_a_stored_code_wider_than_the_teacher_is_refused_before_the_teacher_runs(small_scene_dir, tmp_path):
    cfg = compose_config(
        "precompute",
        [f"data.reader.path={small_scene_dir}", f"cache_root={tmp_path}", "progress=false", "~teacher/instance",
         "vl_cache_code_dim=9999"],
    )  # fmt: skip
    with pytest.raises(ValueError, match="vl_cache_code_dim=9999: must lie in 1..384"):
        precompute(cfg)
    assert not list(tmp_path.glob("*/*.partial/frames/*.npy"))  # no frame computed for nothing
