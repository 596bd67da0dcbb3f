"""The generate stage and its console script."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from conftest import SMALL_SCENE, compose_config
from pvlff.generation import generate

CLI = Path(sys.executable).parent / "pvlff-generate"


def test_rerun_with_the_same_settings_is_a_no_op(small_scene_dir):
    cfg = compose_config("generate", [f"paths.output_root={small_scene_dir.parents[1]}", *SMALL_SCENE])
    stamp = (small_scene_dir / "scene.json").stat().st_mtime_ns
    assert generate(cfg) == small_scene_dir
    assert (small_scene_dir / "scene.json").stat().st_mtime_ns == stamp


def test_other_settings_need_overwrite(tmp_path):
    base = [f"paths.output_root={tmp_path}", *SMALL_SCENE, "scene.num_views=4"]
    target = generate(compose_config("generate", base))
    with pytest.raises(FileExistsError, match="other settings; pass overwrite=true"):
        generate(compose_config("generate", [*base, "scene.num_views=8"]))
    generate(compose_config("generate", [*base, "scene.num_views=8", "overwrite=true"]))
    assert len(list((target / "rgb").iterdir())) == 8


def test_a_folder_that_is_not_a_scene_is_not_touched(tmp_path):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "thesis.tex").write_text("precious")
    with pytest.raises(FileExistsError, match="not a built-in scene folder"):
        generate(compose_config("generate", [f"scene_dir={target}", *SMALL_SCENE, "overwrite=true"]))
    assert (target / "thesis.tex").read_text() == "precious"


def test_contact_sheet_is_a_picture(small_scene_dir):
    sheet = cv2.imread(str(small_scene_dir / "contact_sheet.png"))
    assert sheet is not None and sheet.shape[0] > 200 and sheet.shape[1] > 400
    assert sheet.std() > 20  # not blank


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PVLFF_OUTPUTS": str(cwd / "outputs")}
    return subprocess.run([str(CLI), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_console_script_writes_the_scene_and_a_hydra_run_folder(tmp_path):
    result = _cli([*SMALL_SCENE, "seed=5"], tmp_path)
    assert result.returncode == 0, result.stderr
    scene = tmp_path / "outputs" / "scenes" / "room-s5"
    assert (scene / "scene.json").is_file() and (scene / "contact_sheet.png").is_file()
    runs = list((tmp_path / "outputs" / "generate" / "runs").iterdir())
    assert len(runs) == 1 and (runs[0] / ".hydra" / "config.yaml").is_file()
    assert "wrote" in (runs[0] / "generate.log").read_text()


def test_console_script_multirun_sweeps_seeds(tmp_path):
    result = _cli(["-m", *SMALL_SCENE, "scene.num_views=4", "seed=1,2"], tmp_path)
    assert result.returncode == 0, result.stderr
    assert {p.name for p in (tmp_path / "outputs" / "scenes").iterdir()} == {"room-s1", "room-s2"}
    (sweep,) = (tmp_path / "outputs" / "generate" / "multiruns").iterdir()
    assert {p.name for p in sweep.iterdir() if p.is_dir()} >= {"0", "1"}


def test_console_script_refuses_an_unknown_key(tmp_path):
    result = _cli(["scene.num_veiws=3"], tmp_path)
    assert result.returncode != 0
    assert "num_veiws" in result.stderr
    assert not (tmp_path / "outputs" / "scenes").exists()
