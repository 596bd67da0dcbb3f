"""Every root config composes; bad overrides are refused with the key named."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from conftest import compose_config
from data_modules.classes import ClassSet
from pvlff.config import compose_stage, config_dir

ROOTS = ["generate", "precompute", "train", "eval", "table"]


@pytest.mark.parametrize("name", ROOTS)
def test_root_config_composes(name, tmp_path):
    cfg = compose_config(name, [f"paths.output_root={tmp_path}"])
    assert cfg.task_name == name
    assert cfg.paths.scenes_dir == f"{tmp_path}/scenes"
    # every value that needs no run-time input resolves
    missing = {"table": "multirun_dir"}.get(name)
    for key in cfg:
        if key not in (missing, "logger", "trainer", "callbacks", "output_dir"):  # these resolve inside a Hydra run
            OmegaConf.to_container(cfg[key], resolve=True) if OmegaConf.is_config(cfg[key]) else cfg[key]
    if missing:
        assert OmegaConf.is_missing(cfg, missing)


def test_unknown_key_is_refused_with_its_name():
    with pytest.raises(ConfigCompositionException, match="no_such_key"):
        compose_config("generate", ["scene.no_such_key=1"])


def test_unknown_group_option_is_refused():
    with pytest.raises(ConfigCompositionException, match="logger"):
        compose_config("train", ["logger=no_such_logger"])


def test_several_loggers_compose_together():
    cfg = compose_config("train", ["logger=[csv,tensorboard,wandb]"])
    assert set(cfg.logger) == {"csv", "tensorboard", "wandb"}
    assert cfg.logger.wandb.offline is True


def test_data_config_points_at_the_generated_scene_name():
    gen = compose_config("generate", [])
    train = compose_config("train", [])
    assert train.data.reader.path.endswith(f"/scenes/{gen.scene.name}-s{gen.seed}")


def test_class_set_matches_the_benchmark_list():
    classes = ClassSet.from_config(compose_config("generate", []).classes)
    assert len(classes) == 22 and classes.void_id == 0
    assert [classes.names[i] for i in classes.thing_ids] == [
        "bed",
        "chair",
        "sofa",
        "refrigerator",
        "television",
        "person",
        "toilet",
        "sink",
        "bag",
    ]
    assert classes.id_of("otherprop") == 21 and classes.id_of("lamp") == 19
    assert ClassSet.from_config(classes.to_config()) == classes
    with pytest.raises(KeyError, match="laptop"):
        classes.id_of("laptop")


@pytest.mark.parametrize(
    ("dataset", "size", "test_every"),
    [("replica", [240, 320], 4), ("scannet", [240, 320], 5), ("hypersim", [384, 512], 6)],
)
def test_paper_setting_of_each_dataset_composes(dataset, size, test_every, tmp_path):
    cfg = compose_config("train", [f"experiment=paper_{dataset}", f"data.root={tmp_path}"])
    assert cfg.data.reader._target_ == f"data_modules.readers.{dataset}.read_{dataset}"
    assert list(cfg.data.reader.image_size) == size and cfg.data.reader.test_every == test_every
    assert cfg.teacher.vl.name == "lseg" and cfg.teacher.instance.name == "sam"
    assert cfg.trainer.max_steps == 20000 and cfg.trainer.precision == "bf16-mixed"
    assert cfg.data.rays.images_per_step * cfg.data.rays.groups_per_image * cfg.data.rays.group_size == 2048
    assert cfg.data.reader.class_map.startswith(str(config_dir()))


def test_one_switch_sets_the_hash_backend_of_both_encodings():
    cfg = compose_config("train", ["model.hash_backend=tcnn"])
    assert cfg.model.hhe_1.grid.backend == "tcnn" and cfg.model.hhe_2.grid.backend == "tcnn"
    assert compose_config("train", []).model.hhe_2.grid.backend == "auto"  # the fastest that works here


def test_paper_settings_decode_semantics_per_sample_and_the_cpu_default_defers():
    assert (
        compose_config("train", ["experiment=paper_replica", "data.root=/data"]).model.semantic_rendering
        == "per_sample"
    )
    assert compose_config("train", ["experiment=builtin_cpu"]).model.semantic_rendering == "deferred"


def _instance_training(cfg) -> tuple:
    m, rays = cfg.model, cfg.data.rays
    return m.instance_density_gradient, m.losses.contrastive_anchors_only, rays.mask_choice, rays.negatives


@pytest.mark.parametrize("row", sorted(p.stem for p in (config_dir() / "ablation").glob("*.yaml")))
def test_table_iii_rows_and_paper_experiments_train_instances_as_published(row, tmp_path):
    published = _instance_training(compose_config("train", ["instance_training=published"]))
    assert published == (True, True, "area", "outside")
    assert _instance_training(compose_config("train", ["experiment=builtin_cpu", f"ablation={row}"])) == published
    paper = compose_config("train", ["experiment=paper_replica", f"data.root={tmp_path}"])
    assert _instance_training(paper) == published
    # the built-in demo goes beyond the paper
    assert _instance_training(compose_config("train", ["experiment=builtin_cpu"])) != published


@pytest.mark.parametrize(
    ("override", "new"),
    [
        ("denoise_scope=things", "denoise.scope=things"),
        ("denoise_stuff_margin=0.3", "denoise.stuff_margin=0.3"),
        ("denoise=similarity", "denoise.method=similarity"),
        ("instances.level=1", "instance_level=1"),
        ("train_runs=/tmp/x", "train_dir=/tmp/x"),
    ],
)
def test_a_renamed_setting_is_refused_with_its_new_name(override, new):
    with pytest.raises(ValueError, match=f"write {re.escape(new)}"):
        compose_stage("eval", [override])
    assert compose_stage("eval", [new]) is not None


def test_a_console_script_refuses_a_renamed_setting_before_hydra():
    cli = Path(sys.executable).parent / "pvlff-eval"
    done = subprocess.run([str(cli), "denoise_min_share=0.2"], capture_output=True, text=True)
    assert done.returncode != 0 and "denoise_min_share is now denoise.min_share" in done.stderr


def test_eval_query_and_view_share_the_trained_run_settings_and_view_holds_only_what_it_reads():
    shared = ("run_dir", "train_dir", "checkpoint", "views", "chunk", "seed")
    eval_cfg, query_cfg, view_cfg = (compose_config(n, []) for n in ("eval", "query", "view"))
    for key in shared:
        assert eval_cfg[key] == query_cfg[key] == view_cfg[key], key
    assert query_cfg.relevancy == view_cfg.relevancy and query_cfg.instances == view_cfg.instances
    assert not {"phrases", "pictures", "match", "max_phrases"} & set(view_cfg)
    assert "level" not in eval_cfg.instances and eval_cfg.instance_level == 0


def _leaves(node, prefix=""):
    """(dotted key, value) of every leaf of a plain mapping."""
    for key, value in node.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


@pytest.mark.parametrize("experiment", ["builtin_cpu", "paper_replica", "paper_scannet", "paper_hypersim"])
def test_an_experiment_sets_only_what_differs_from_the_defaults(experiment, tmp_path):
    base = compose_config("train", [f"paths.output_root={tmp_path}"])
    files = [config_dir() / "experiment" / f"{experiment}.yaml"]
    files += [config_dir() / "experiment" / "paper" / "published.yaml"] if experiment.startswith("paper") else []
    for path in files:
        own = {k: v for k, v in OmegaConf.to_container(OmegaConf.load(path)).items() if k != "defaults"}
        same = [k for k, v in _leaves(own) if OmegaConf.select(base, k) == v]
        assert not same, f"{path.name} restates defaults: {same}"
