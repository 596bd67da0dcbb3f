"""Shared fixtures: the real Hydra configs, shrunk, and a small generated scene; shared checks."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from pvlff.config import config_dir

# A scene small enough to generate in about a second, with the default room and furniture.
SMALL_SCENE = [
    "scene.num_views=12",
    "scene.image.width=48",
    "scene.image.height=36",
    "scene.trajectory.check_downscale=1",
    "scene.trajectory.views_per_segment=4",
    "progress=false",
    "contact_sheet_views=2",
]


# A field small enough to train a few dozen steps in seconds.
TINY = [
    "model.hhe_1.grid.levels=4",
    "model.hhe_1.grid.log2_table_size=12",
    "model.hhe_1.grid.base_resolution=8",
    "model.hhe_2.grid.levels=4",
    "model.hhe_2.grid.log2_table_size=12",
    "model.hhe_2.grid.base_resolution=8",
    "model.density_mlp.width=32",
    "model.color_mlp.width=32",
    "model.semantic_mlp.width=32",
    # the teacher's features themselves: a coded head starts every point at the teacher's mean
    # feature, and a few dozen steps leave its classes too close for the query tests' thresholds
    # (the code runs through every stage in test_semantic_code.py)
    "model.semantic_code_dim=null",
    "model.instance_mlp.width=32",
    "data.rays.images_per_step=2",
    "data.rays.groups_per_image=8",
    "model.sampling.warmup_steps=5",
    "model.sampling.occupancy_every=5",
    "model.sampling.dense_samples=24",
    "model.sampling.probes=64",
    "model.sampling.importance_samples=12",
    "model.sampling.uniform_samples=4",
    "model.sampling.render_importance_samples=12",
    "model.sampling.render_uniform_samples=4",
    "model.occupancy.resolution=16",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "trainer.log_every_n_steps=1",
]


@pytest.fixture
def benchmark_module(monkeypatch):
    """Imports a script of benchmarks/ by its module name (they import each other as top-level modules)."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    return importlib.import_module


def compose_config(name: str, overrides: list[str]) -> DictConfig:
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return compose(config_name=name, overrides=overrides)


@pytest.fixture(scope="session")
def small_scene_dir(tmp_path_factory) -> Path:
    from pvlff.generation import generate

    out = tmp_path_factory.mktemp("outputs")
    return generate(compose_config("generate", [f"paths.output_root={out}", *SMALL_SCENE]))


@pytest.fixture(scope="session")
def small_scene(small_scene_dir):
    from data_modules.readers.builtin import read_scene

    return read_scene(small_scene_dir)


@pytest.fixture(scope="session")
def cache_root(small_scene_dir, tmp_path_factory) -> Path:
    """Teacher caches of the small scene: the default LSeg and SAM stand-ins, and the DINO stand-in."""
    from pvlff.teachers.precompute import precompute

    root = tmp_path_factory.mktemp("cache")
    for vl in ("described_lseg", "random_conv"):
        precompute(
            compose_config(
                "precompute",
                [f"data.reader.path={small_scene_dir}", f"cache_root={root}", f"teacher/vl={vl}", "progress=false"],
            )
        )
    return root


def training_config(small_scene_dir: Path, cache_root: Path, out: Path, extra: list[str]) -> DictConfig:
    """The train config of a TINY field on the small scene, writing everything under `out`."""
    return compose_config(
        "train",
        [
            f"data.reader.path={small_scene_dir}",
            f"cache_root={cache_root}",
            f"trainer.default_root_dir={out}",
            f"logger.csv.save_dir={out}",
            f"callbacks.checkpoint.dirpath={out}/checkpoints",
            f"callbacks.panel.dirpath={out}/panels",
            *TINY,
            *extra,
        ],
    )


def trained_run(small_scene_dir, cache_root, run: Path, extra: list[str]) -> Path:
    """A pvlff-train run folder (checkpoints and the saved config, as the console script leaves it)."""
    from omegaconf import OmegaConf

    from pvlff.training.fit import train

    cfg = training_config(small_scene_dir, cache_root, run, ["trainer.max_steps=60", *extra])
    train(cfg)
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    return run


@pytest.fixture(scope="session")
def run(small_scene_dir, cache_root, tmp_path_factory) -> Path:
    """A briefly trained field of the small scene (pvlff-eval and pvlff-query read it)."""
    return trained_run(small_scene_dir, cache_root, tmp_path_factory.mktemp("train") / "run", [])


def assert_same_weights(first: Path, second: Path) -> None:
    """The same batches and random samples after a break: the same weights and buffers, to the
    bit (CPU training is deterministic)."""
    ours, theirs = (torch.load(p, weights_only=True)["state_dict"] for p in (first, second))
    assert ours.keys() == theirs.keys()
    for key, value in ours.items():
        assert torch.equal(theirs[key], value), key
