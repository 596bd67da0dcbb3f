"""The instance field holds two objects that touch apart: two chairs side by side, trained on the
SAM stand-in's masks, end in two instances that each cover their chair."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from conftest import TINY, compose_config
from data_modules.readers.builtin import read_scene
from pvlff.stages.evaluate import evaluate
from pvlff.stages.generate import generate
from pvlff.stages.precompute import precompute
from pvlff.stages.train import train

NO_FURNITURE = "door:0,window:0,bed:0,sofa:0,counter:0,cabinet:0,shelves:0,refrigerator:0,toilet:0,sink:0"
TWO_CHAIRS = [
    f"scene.counts={{{NO_FURNITURE},television:0,table:0,chair:2,lamp:0,bag:0,void:0}}",
    "scene.placement.mode.chair=beside",
    "scene.placement.gap=0",  # the two chairs touch
    "scene.room.size=[3.5,3.0,2.5]",
    "scene.num_views=24",
    "scene.image.width=80",
    "scene.image.height=60",
    "scene.trajectory.min_visible_objects=2",
    "scene.trajectory.check_downscale=1",
    "scene.trajectory.views_per_segment=4",
    "scene.trajectory.view_distance=[0.8,1.4]",
    "progress=false",
    "contact_sheet_views=1",
]
TEACHERS = ["teacher/vl=simulated_lseg", "teacher/instance=simulated_sam"]


@pytest.fixture(scope="module")
def two_chairs(tmp_path_factory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("two_chairs")
    scene_dir = generate(compose_config("generate", [f"paths.output_root={out}", *TWO_CHAIRS]))
    cache = out / "cache"
    teachers = [f"data.reader.path={scene_dir}", f"cache_root={cache}", *TEACHERS, "progress=false"]
    precompute(compose_config("precompute", teachers))
    return scene_dir, cache


def test_the_scene_has_two_touching_chairs(two_chairs):
    scene = read_scene(two_chairs[0])
    chair = scene.classes.names.index("chair")
    ids = np.unique(scene.instance[scene.semantic == chair])
    assert len(ids) == 2
    # somewhere a pixel of one chair lies next to a pixel of the other
    a, b = (scene.instance == ids[0]), (scene.instance == ids[1])
    assert (a[:, :, :-1] & b[:, :, 1:]).any() or (b[:, :, :-1] & a[:, :, 1:]).any()


@pytest.mark.slow
def test_the_instance_field_keeps_two_touching_chairs_apart(two_chairs, tmp_path):
    scene_dir, cache = two_chairs
    run = tmp_path / "run"
    cfg = compose_config(
        "train",
        [
            f"data.reader.path={scene_dir}",
            f"cache_root={cache}",
            f"trainer.default_root_dir={run}",
            f"logger.csv.save_dir={run}",
            f"callbacks.checkpoint.dirpath={run}/checkpoints",
            f"callbacks.panel.dirpath={run}/panels",
            *TEACHERS,
            *TINY,
            "instance_training=pvlff",
            # F_I needs a finer grid and more anchors than TINY's to tell two chairs apart
            "model.hhe_2.grid.levels=8",
            "model.hhe_2.grid.log2_table_size=14",
            "model.hhe_2.grid.base_resolution=16",
            "data.rays.groups_per_image=16",
            "trainer.max_steps=600",
        ],
    )
    train(cfg)
    (run / ".hydra").mkdir()
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    metrics = evaluate(
        compose_config(
            "eval",
            [
                f"run_dir={run}",
                f"output_dir={tmp_path / 'eval'}",
                "instances.min_cluster_size=50",
                "points=false",
                "panels=false",
            ],
        )
    )
    chair = metrics["per_class"]["chair"]
    # one segment over both chairs covers them at mCov 50 at best (|A| / |A u B| and |B| / |A u B|
    # average to 1/2), so above it the instances tell the touching chairs apart (65 when written)
    assert chair["mcov"] >= 55.0, chair
    assert metrics["thing_instances"]["predicted"] >= 2, metrics["thing_instances"]
