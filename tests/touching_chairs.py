"""Two chairs that touch, side by side, trained on the SAM stand-in's masks: the small scene on
which the instance field must keep two objects apart (tests/test_touching_objects.py) and on which
benchmarks/backend_seeds.py compares the hash grid's backends over seeds."""

from __future__ import annotations

import multiprocessing
import os
from pathlib import Path

import torch
from omegaconf import OmegaConf

from conftest import TINY, compose_config
from pvlff.generation import generate
from pvlff.inference.evaluation import evaluate
from pvlff.teachers.precompute import precompute
from pvlff.training.fit import train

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
# F_I needs a finer grid, more anchors and more steps than TINY's to tell two chairs apart (at 600
# steps the chair mCov of five seeds spread over 41-65, benchmarks/RESULTS.md)
TRAINING = [
    *TINY,
    "instance_training=pvlff",
    "model.hhe_2.grid.levels=8",
    "model.hhe_2.grid.log2_table_size=14",
    "model.hhe_2.grid.base_resolution=16",
    "data.rays.groups_per_image=16",
    "trainer.max_steps=1200",
]


def make_scene(out: Path) -> tuple[Path, Path]:
    """Generate the scene under out and precompute its teachers: (scene folder, cache root)."""
    scene_dir = generate(compose_config("generate", [f"paths.output_root={out}", *TWO_CHAIRS]))
    cache = out / "cache"
    teachers = [f"data.reader.path={scene_dir}", f"cache_root={cache}", *TEACHERS, "progress=false"]
    precompute(compose_config("precompute", teachers))
    return scene_dir, cache


def train_and_score(scene_dir: Path, cache: Path, run: Path, overrides: list[str], clustering: list[str]) -> dict:
    """Train on the scene into run (TRAINING, then overrides) and return pvlff-eval's metrics (its
    defaults, then `clustering`)."""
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
            *TRAINING,
            *overrides,
        ],
    )
    train(cfg)
    (run / ".hydra").mkdir()
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    eval_overrides = ["instances.min_cluster_size=50", "points=false", "panels=false", *clustering]
    return evaluate(compose_config("eval", [f"run_dir={run}", f"output_dir={run / 'eval'}", *eval_overrides]))


def chair_scores_over_seeds(
    scene_dir: Path, cache: Path, out: Path, seeds: list[int], clustering: list[str]
) -> list[dict]:
    """The chair class's scores (pvlff-eval's per_class entry) of one training per seed, into
    out/seed<N>, run side by side in processes of their own that share the machine's cores."""
    threads = max(1, (os.cpu_count() or 1) // len(seeds))
    jobs = [(scene_dir, cache, out / f"seed{s}", s, clustering, threads) for s in seeds]
    with multiprocessing.get_context("spawn").Pool(len(seeds)) as pool:
        return pool.starmap(_chair_scores, jobs)


def _chair_scores(scene_dir: Path, cache: Path, run: Path, seed: int, clustering: list[str], threads: int) -> dict:
    torch.set_num_threads(threads)
    return train_and_score(scene_dir, cache, run, [f"seed={seed}"], clustering)["per_class"]["chair"]
