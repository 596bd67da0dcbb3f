"""Shared fixtures: the real Hydra configs, shrunk, and a small generated scene."""

from __future__ import annotations

from pathlib import Path

import pytest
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


def compose_config(name: str, overrides: list[str]) -> DictConfig:
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return compose(config_name=name, overrides=overrides)


@pytest.fixture(scope="session")
def small_scene_dir(tmp_path_factory) -> Path:
    from pvlff.generate import generate

    out = tmp_path_factory.mktemp("outputs")
    return generate(compose_config("generate", [f"paths.output_root={out}", *SMALL_SCENE]))


@pytest.fixture(scope="session")
def small_scene(small_scene_dir):
    from data_modules.readers.builtin import read_scene

    return read_scene(small_scene_dir)
