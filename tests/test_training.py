"""Training: losses go down, resuming continues the same schedule, every Table III row trains."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.pyplot as plt
import pytest
import torch

from conftest import compose_config
from pvlff.precompute import precompute
from pvlff.train import train

TINY = [
    "model.hhe.grid.levels=4",
    "model.hhe.grid.log2_table_size=12",
    "model.hhe.grid.base_resolution=8",
    "model.density_mlp.width=32",
    "model.color_mlp.width=32",
    "model.semantic_mlp.width=32",
    "model.instance_mlp.width=32",
    "data.rays.images_per_step=2",
    "data.rays.groups_per_image=8",
    "model.sampling.warmup_steps=5",
    "model.sampling.occupancy_every=5",
    "model.sampling.dense_samples=24",
    "model.sampling.probes=64",
    "model.sampling.importance_samples=12",
    "model.sampling.uniform_samples=4",
    "model.occupancy.resolution=16",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "trainer.log_every_n_steps=1",
]
ROWS = sorted(p.stem for p in (Path(__file__).parents[1] / "conf" / "experiment" / "ablation").glob("*.yaml"))


@pytest.fixture(scope="module")
def cache_root(small_scene_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("cache")
    for vl in ("simulated_lseg", "random_conv"):
        precompute(
            compose_config(
                "precompute",
                [f"data.reader.path={small_scene_dir}", f"cache_root={root}", f"teacher/vl={vl}", "progress=false"],
            )
        )
    return root


def _cfg(small_scene_dir, cache_root, out: Path, extra: list[str]):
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


def _logged(out: Path) -> dict[str, list[float]]:
    rows = list(csv.DictReader(open(out / "csv" / "metrics.csv")))
    keys = [k for k in rows[0] if k.startswith("train/loss_")]
    return {k: [float(r[k]) for r in rows if r[k]] for k in keys}


def test_a_short_training_lowers_every_loss(small_scene_dir, cache_root, tmp_path):
    scores = train(_cfg(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=80"]))
    logged = _logged(tmp_path)
    assert set(logged) == {"train/loss_rgb", "train/loss_depth", "train/loss_semantic", "train/loss_contrastive"}
    for name, values in logged.items():
        first, last = sum(values[:10]) / 10, sum(values[-10:]) / 10
        assert last < first, f"{name}: {first:.4f} -> {last:.4f}"
    assert scores["steps"] == 80 and scores["psnr"] > 10 and (tmp_path / "metrics.json").is_file()
    panel = plt.imread(tmp_path / "panels" / "step-000080.png")
    assert panel.shape[1] > 3 * panel.shape[0] and panel.std() > 0.05  # five pictures side by side
    rows = list(csv.DictReader(open(tmp_path / "csv" / "metrics.csv")))
    assert [float(r["val/psnr"]) for r in rows if r.get("val/psnr")]


def test_resume_continues_the_same_schedule(small_scene_dir, cache_root, tmp_path):
    common = ["trainer.max_steps=12", "model.scheduler.step_size=5", "callbacks.checkpoint.every_n_train_steps=6"]
    train(_cfg(small_scene_dir, cache_root, tmp_path / "whole", common))
    whole = torch.load(tmp_path / "whole" / "checkpoints" / "last.ckpt", weights_only=False)
    half = tmp_path / "whole" / "checkpoints" / "step-6.ckpt"
    assert half.is_file()
    train(_cfg(small_scene_dir, cache_root, tmp_path / "resumed", [*common, f"ckpt_path={half}"]))
    resumed = torch.load(tmp_path / "resumed" / "checkpoints" / "last.ckpt", weights_only=False)
    assert resumed["global_step"] == whole["global_step"] == 12
    lr = [c["optimizer_states"][0]["param_groups"][0]["lr"] for c in (whole, resumed)]
    assert lr[0] == lr[1] == pytest.approx(5e-3 * 0.5**2)  # halved at steps 5 and 10
    assert resumed["lr_schedulers"][0]["last_epoch"] == whole["lr_schedulers"][0]["last_epoch"]


@pytest.mark.parametrize("row", ROWS)
def test_every_table_iii_row_trains(small_scene_dir, cache_root, tmp_path, row):
    scores = train(_cfg(small_scene_dir, cache_root, tmp_path, ["trainer.max_steps=8", f"experiment=ablation/{row}"]))
    assert scores["steps"] == 8
    logged = _logged(tmp_path)
    assert ("train/loss_semantic" in logged) == (row not in ("4_no_semantic_teacher",))
    assert ("train/loss_contrastive" in logged) == (row != "1_semantic_on_reconstruction")


def test_console_script_trains_into_its_hydra_run_folder(small_scene_dir, cache_root, tmp_path):
    import os
    import subprocess
    import sys

    cli = Path(sys.executable).parent / "pvlff-train"
    args = [f"data.reader.path={small_scene_dir}", f"cache_root={cache_root}", "trainer.max_steps=4", *TINY]
    env = {**os.environ, "PVLFF_OUTPUTS": str(tmp_path / "outputs")}
    result = subprocess.run([str(cli), *args], env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    (run,) = (tmp_path / "outputs" / "train" / "runs").iterdir()
    assert (run / "checkpoints" / "last.ckpt").is_file() and (run / "csv" / "metrics.csv").is_file()
    assert json.loads((run / "metrics.json").read_text())["steps"] == 4
