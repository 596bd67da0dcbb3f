"""The described stand-ins hold their calibration bands on a drawn dev room at full size (slow:
about four minutes): the LSeg stand-in's 2D mIoU 50-60 over the class prompts, right-prompt
cosine 0.2-0.35, leads of a few hundredths, errors repeated from views within 30 degrees (>= 0.5);
the SAM stand-in's per-frame thing coverage 0.55-0.70."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from conftest import compose_config
from data_modules.readers.builtin import read_scene
from pvlff.config import config_dir
from pvlff.generation import generate


@pytest.fixture(scope="module")
def drawn_room(tmp_path_factory):
    rooms = OmegaConf.to_container(OmegaConf.load(config_dir() / "suite" / "dev_drawn.yaml"))["rooms"]
    room = next(r for r in rooms if r["seed"] == 202)
    with pytest.MonkeyPatch.context() as patch:  # the benchmarks import each other as top-level modules
        patch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
        overrides = importlib.import_module("suite").scene_overrides(room, "exact")
    out = tmp_path_factory.mktemp("outputs")
    return read_scene(generate(compose_config("generate", [f"paths.output_root={out}", "progress=false", *overrides])))


@pytest.mark.slow
def test_the_described_lseg_stand_in_holds_its_bands_on_a_drawn_room(drawn_room, benchmark_module):
    bench = benchmark_module("stand_in_teachers")
    row = bench.vl_row(drawn_room, bench.teacher("vl", "described_lseg", []))
    assert 50 <= row["miou_2d_test_views"] <= 60, row
    assert 0.2 <= row["right_cosine_mean"] <= 0.35, row
    assert 0.01 <= row["lead_median_when_right"] <= 0.08, row  # a few hundredths
    assert row["wrong_again_within_30deg"] >= 0.5, row


@pytest.mark.slow
def test_the_image_sam_stand_in_holds_its_band_on_a_drawn_room(drawn_room, benchmark_module):
    bench = benchmark_module("stand_in_teachers")
    row = bench.mask_row(drawn_room, bench.teacher("instance", "image_sam", []))
    assert 0.55 <= row["thing_coverage_per_frame"] <= 0.70, row
