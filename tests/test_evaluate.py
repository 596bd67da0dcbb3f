"""The eval stage end to end on a briefly trained field, its bad-input errors, and open prompts."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from hydra.utils import instantiate

from conftest import compose_config, trained_run, training_config
from data_modules.ply import read_ply_vertices
from data_modules.teacher_cache import FeatureCache, scene_fingerprint
from pvlff.inference.evaluation import evaluate
from pvlff.inference.prompts import prompt_set
from pvlff.inference.trained_run import CheckpointError, check_views_in_bounds, load_field
from pvlff.model.build import open_teachers
from pvlff.teachers.base import NoTextEncoderError

KEYS = {
    "pq_scene",
    "pq_scene_filtered",
    "pq_things",
    "pq_stuff",
    "sq",
    "rq",
    "miou",
    "macc",
    "miou_denoised",
    "macc_denoised",
    "mcov",
    "mwcov",
}


def eval_config(run: Path, out: Path, extra: list[str] = ()):
    return compose_config("eval", [f"run_dir={run}", f"output_dir={out}", *extra])


@pytest.fixture(scope="module")
def evaluated(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "not" / "yet"  # as <run>/eval of evaluate_after: created here
    return evaluate(eval_config(run, out)), out


def test_metrics_json_has_every_key_for_views_points_and_the_baseline(evaluated, small_scene):
    metrics, out = evaluated
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["settings"]["num_views"] == len(small_scene.split["test"])
    for scores in (saved, saved["points"], saved["baseline_2d"]):
        assert KEYS <= set(scores)
        for key in KEYS:
            assert 0 <= scores[key] <= 100, (key, scores[key])
    assert saved["miou"] > 0 and saved["mcov"] > 0 and saved["points"]["miou"] > 0
    # per-frame PQ: each view alone, for views (the field's and the teachers'), not for points
    assert 0 <= saved["pq_frame"] <= 100 and 0 <= saved["baseline_2d"]["pq_frame"] <= 100
    assert saved["points"]["pq_frame"] is None
    table, per_class = (out / "metrics.md").read_text().split("\n\nPer class")
    assert table.count("\n") == 4 and "2D teachers alone" in table and "scene points" in table
    # where the error is: every class of the PQ, and the instance counts
    names = small_scene.classes.names
    evaluated = {names[c] for c in np.unique(small_scene.semantic[small_scene.split["test"]]) if c}
    assert evaluated <= set(saved["per_class"])
    for name in evaluated:
        assert f"| {name} |" in per_class
    things = {names[c] for c in small_scene.classes.thing_ids} & evaluated
    assert things and all("mcov" in saved["per_class"][t] for t in things)
    assert all({"iou", "iou_denoised"} <= set(saved["per_class"][c]) for c in evaluated)
    assert "| IoU | IoU* |" in per_class
    assert saved["thing_instances"]["gt"] == len(
        {(s, i) for s, i in zip(small_scene.semantic[small_scene.split["test"]].ravel(),
                                small_scene.instance[small_scene.split["test"]].ravel(), strict=True)
         if names[s] in things}
    )  # fmt: skip
    # the tiny field predicts no thing class yet; the teachers do, with ids per frame: many segments
    assert saved["baseline_2d"]["thing_instances"]["predicted"] > saved["thing_instances"]["gt"]
    assert "Thing instances:" in per_class


def test_the_paper_protocol_rescores_semantics_and_coverage_and_keeps_the_benchmarks_pq(run, evaluated, tmp_path):
    benchmark, _ = evaluated
    paper = evaluate(eval_config(run, tmp_path, ["protocol=pvlff", "panels=false", "points=false"]))
    assert paper["settings"]["protocol"] == "pvlff"
    for key in ("pq_scene", "pq_scene_filtered", "pq_frame", "pq_things", "pq_stuff"):
        assert paper[key] == benchmark[key], key
    assert paper["miou"] != benchmark["miou"] and paper["baseline_2d"]["miou"] != benchmark["baseline_2d"]["miou"]
    # the per-class statistics it totals scenes by give back its own means
    from pvlff.inference.paper_protocol import semantic_totals

    for key in ("miou", "miou_denoised"):
        t = paper["semantic_totals"][key]
        sums = {k: np.asarray(t[k]) for k in ("iou", "acc")}
        assert semantic_totals(sums, np.asarray(t["counts"]))["miou"] == pytest.approx(paper[key])
    assert "semantic_totals" not in benchmark
    # (coverage's rules differ where an id spans classes or a mask's best IoU is not its largest
    # intersection: tests/test_metrics.py works those cases by hand)


def test_the_rendered_views_score_as_the_train_stage_scored_them(run, evaluated):
    # what lets pvlff-train with evaluate_after take its held-out PSNR from pvlff-eval's renders
    metrics, out = evaluated
    held_out = json.loads((run / "metrics.json").read_text())
    assert metrics["reconstruction"] == {k: held_out[k] for k in ("psnr", "depth_l1", "views")}
    assert f"test views: PSNR {held_out['psnr']:.2f} dB, depth L1" in (out / "metrics.md").read_text()


def test_panels_hierarchy_and_point_clouds_are_written(evaluated, small_scene):
    _, out = evaluated
    panels = sorted((out / "panels").glob("*.png"))
    assert len(panels) == len(small_scene.split["test"])
    picture = plt.imread(panels[0])
    assert picture.shape[1] > 4 * picture.shape[0] and picture.std() > 0.05
    assert plt.imread(out / "hierarchy.png").std() > 0.05
    for name in ("class", "instance"):
        points = read_ply_vertices(out / f"panoptic_points_by_{name}.ply")
        assert len(points["x"]) == len(small_scene.points.xyz)
        np.testing.assert_allclose(points["x"], small_scene.points.xyz[:, 0])
        assert {"red", "green", "blue", "semantic", "instance"} <= set(points)
        assert set(np.unique(points["semantic"])) <= set(range(len(small_scene.classes)))


def test_evaluation_is_deterministic_and_reuses_the_saved_clusters(run, evaluated, tmp_path):
    metrics, _ = evaluated
    saved = run / "checkpoints" / "last.clusters.npz"
    assert saved.is_file()
    checkpoint = run / "checkpoints" / "last.ckpt"  # a checkpoint file names its run
    again = evaluate(eval_config(checkpoint, tmp_path / "reused", ["panels=false", "points=false"]))
    for key in KEYS:
        assert again[key] == metrics[key]
    # reused, not refitted: clusters saved in their place (one centre, the same settings) are what
    # the next evaluation segments with, until refit=true fits them again
    with np.load(saved) as data:
        planted_arrays = {k: data[k] for k in data.files}
    planted_arrays["centres"], planted_arrays["leaf_node"] = (
        planted_arrays["centres"][:1],
        planted_arrays["leaf_node"][:1],
    )
    np.savez(saved, **planted_arrays)
    planted = evaluate(eval_config(run, tmp_path / "planted", ["panels=false", "points=false"]))
    assert planted["settings"]["instance_clusters"] == planted["settings"]["instance_segments"] == 1
    assert metrics["settings"]["instance_clusters"] > 1
    refit = evaluate(eval_config(run, tmp_path / "refit", ["panels=false", "points=false", "instances.refit=true"]))
    for key in KEYS:
        assert refit[key] == metrics[key]
    with np.load(saved) as data:
        assert len(data["centres"]) == metrics["settings"]["instance_clusters"]


def test_a_coarser_level_gives_fewer_instances(run, evaluated, tmp_path):
    metrics, _ = evaluated
    coarse = evaluate(eval_config(run, tmp_path, ["panels=false", "points=false", "instance_level=1"]))
    assert coarse["settings"]["instance_level"] == 1
    assert 0 < coarse["settings"]["instance_segments"] < metrics["settings"]["instance_segments"]
    assert coarse["miou"] == metrics["miou"]  # raw semantics do not depend on the instances


def test_arbitrary_prompts_find_their_class(small_scene, small_scene_dir, cache_root, tmp_path):
    cfg = training_config(small_scene_dir, cache_root, tmp_path, [])
    words = prompt_set("list", small_scene.classes, None, ["couch", "toilet", "floor"], None, 8)
    prompts = words.encode(instantiate(cfg.teacher.vl))
    assert prompts.class_ids.tolist() == [-1, small_scene.classes.id_of("toilet"), small_scene.classes.id_of("floor")]
    fp = scene_fingerprint(small_scene)
    features: FeatureCache = open_teachers(cfg, small_scene, fp)[0]
    sofa = small_scene.classes.id_of("sofa")
    hits = []
    for f in range(small_scene.num_frames):
        feats = np.asarray(features.frame(f), np.float32)
        h, w = feats.shape[:2]
        labels = small_scene.semantic[f][:: small_scene.image_size[0] // h, :: small_scene.image_size[1] // w][:h, :w]
        if (labels == sofa).any():
            hits.append(prompts.classify(feats[labels == sofa])[0])
    assert hits and np.mean(np.concatenate(hits) == 0) > 0.5  # sofa pixels read as "couch"


def test_empty_prompts_and_prompts_on_a_teacher_without_text_are_refused(run, small_scene_dir, cache_root, tmp_path):
    with pytest.raises(ValueError, match="no prompts"):
        evaluate(eval_config(run, tmp_path, ["prompts.source=list", "prompts.words=[]"]))
    dino = trained_run(
        small_scene_dir, cache_root, tmp_path / "dino", ["teacher/vl=random_conv", "trainer.max_steps=8"]
    )
    with pytest.raises(NoTextEncoderError, match="no text side"):
        evaluate(eval_config(dino, tmp_path / "e1", ["semantics=true"]))
    instances_only = evaluate(eval_config(dino, tmp_path / "e2", ["panels=false", "points=false"]))
    assert instances_only["miou"] is None and instances_only["mcov"] is not None


def test_a_checkpoint_of_another_scene_or_config_is_refused(run, tmp_path):
    import shutil

    import torch

    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    ckpt = torch.load(bad / "checkpoints" / "last.ckpt", weights_only=False)
    ckpt["hyper_parameters"]["scene_fingerprint"] = "another scene"
    torch.save(ckpt, bad / "checkpoints" / "other_scene.ckpt")
    with pytest.raises(CheckpointError, match="another scene"):
        load_field(bad, "other_scene.ckpt")
    # the checkpoint rebuilds its own field: weights that do not fit its settings are refused
    ckpt = torch.load(bad / "checkpoints" / "last.ckpt", weights_only=False)
    ckpt["hyper_parameters"]["model"]["instance_mlp"]["width"] = 64
    torch.save(ckpt, bad / "checkpoints" / "other_model.ckpt")
    with pytest.raises(CheckpointError, match="not a checkpoint of this version of pvlff-train"):
        load_field(bad, "other_model.ckpt")
    with pytest.raises(FileNotFoundError, match="not a pvlff-train run folder"):
        evaluate(eval_config(tmp_path / "nowhere", tmp_path))


def test_a_checkpoint_whose_instance_features_are_nan_is_refused_before_anything_is_written(run, tmp_path):
    import shutil

    import torch

    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    ckpt = torch.load(bad / "checkpoints" / "last.ckpt", weights_only=False)
    last = max(k for k in ckpt["state_dict"] if k.startswith("field.instance.") and k.endswith("bias"))
    ckpt["state_dict"][last] = torch.full_like(ckpt["state_dict"][last], float("nan"))
    torch.save(ckpt, bad / "checkpoints" / "nan.ckpt")
    out = tmp_path / "eval"
    with pytest.raises(ValueError, match=r"nan.ckpt: the rendered instance features F_I are NaN or inf at \d+ of"):
        evaluate(eval_config(bad, out, ["checkpoint=nan.ckpt"]))
    assert not (bad / "checkpoints" / "nan.clusters.npz").exists() and not list(out.glob("*"))


def test_a_loaded_field_renders_through_its_occupancy_grid(run):
    import torch

    _, scene, module, _ = load_field(run, "last.ckpt")
    assert int(module.steps_trained) == 60 and not module.training
    uv = torch.full((4, 2), 10.5)
    out = module.render_rays(*module.rays_of({"frame": torch.zeros(4, dtype=torch.long), "uv": uv}))
    assert out["samples_per_ray"] == 12 + 4  # render_importance_samples + render_uniform_samples, not dense


def test_views_outside_the_scene_bounds_are_refused(run):
    import dataclasses

    _, scene, module, _ = load_field(run, "last.ckpt")
    poses = scene.poses.copy()
    poses[0, :3, 3] += 1000.0
    with pytest.raises(ValueError, match="outside the scene bounds"):
        check_views_in_bounds(module, dataclasses.replace(scene, poses=poses), np.array([0, 1]))


def test_the_training_views_can_be_scored_as_the_published_code_did(run, small_scene, tmp_path):
    metrics = evaluate(eval_config(run, tmp_path, ["views=train", "panels=false", "points=false"]))
    assert metrics["settings"]["views"] == "train"
    assert metrics["settings"]["num_views"] == len(small_scene.split["train"])
    assert 0 < metrics["miou"] <= 100


def test_a_checkpoint_that_would_run_code_when_loaded_is_refused(run, tmp_path):
    import shutil

    import torch

    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    ckpt = torch.load(bad / "checkpoints" / "last.ckpt", weights_only=False)
    ckpt["hyper_parameters"]["payload"] = _Payload(tmp_path / "ran")  # unpickling it would run code
    torch.save(ckpt, bad / "checkpoints" / "pickled.ckpt")
    with pytest.raises(CheckpointError, match="pickled.ckpt: not a checkpoint of this version"):
        load_field(bad, "pickled.ckpt")
    assert not (tmp_path / "ran").exists()


class _Payload:
    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_synonym_scores_as_its_class_and_a_label_map_scores_only_its_classes(run, evaluated, small_scene, tmp_path):
    metrics, _ = evaluated
    names = [n for i, n in enumerate(small_scene.classes.names) if i != small_scene.classes.void_id]
    words = [n for n in names if n != "sofa"] + ["sofa: couch, settee"]
    quick = ["panels=false", "points=false"]
    synonyms = evaluate(eval_config(run, tmp_path / "syn", [*quick, "prompts.source=list", f"prompts.words={words}"]))
    # the 2D teachers find the sofa by its synonyms too, if less well than by its name (the
    # described stand-in's features, made of the room's descriptions as "a small red fabric sofa",
    # sit closest to the class's own name, as a CLIP model's do; on this small scene the sofa's IoU
    # by its name is near the teacher's mIoU, 47)
    by_name, by_synonym = (m["baseline_2d"]["per_class"]["sofa"]["iou"] for m in (metrics, synonyms))
    assert by_name > 35 and by_synonym > 0.6 * by_name
    assert synonyms["settings"]["scored_classes"] is None
    label_map = tmp_path / "map.csv"
    label_map.write_text("id,prompt,evaluated,type\n1,wall,1,0\n2,floor,1,0\n3,sofa,1,1\n4,cushion,0,-1\n")
    mapped = evaluate(eval_config(run, tmp_path / "map", [*quick, "prompts.source=file", f"prompts.file={label_map}"]))
    assert mapped["settings"]["scored_classes"] == ["wall", "floor", "sofa"]
    assert set(mapped["per_class"]) == {"wall", "floor", "sofa"}  # the others' ground truth is left out
    assert set(mapped["baseline_2d"]["per_class"]) == {"wall", "floor", "sofa"}
