"""pvlff-table on multirun folders laid out as Hydra writes them, and the SLURM preset."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from conftest import compose_config
from pvlff.config import config_dir
from pvlff.stages.table import table


def fake_job(root: Path, num: int, overrides: list[str], metrics: dict | None, failure: str | None = None) -> None:
    """A job folder as a pvlff-train multirun leaves it: .hydra/, eval/metrics.json or FAILED.txt."""
    job = root / str(num)
    (job / ".hydra").mkdir(parents=True)
    cfg = compose_config("train", overrides)
    OmegaConf.save(cfg, job / ".hydra" / "config.yaml")
    OmegaConf.save(OmegaConf.create(overrides), job / ".hydra" / "overrides.yaml")
    if metrics is not None:
        (job / "eval").mkdir()
        (job / "eval" / "metrics.json").write_text(json.dumps(metrics))
    if failure:
        (job / "FAILED.txt").write_text(f"Traceback (most recent call last):\n{failure}\n")


def scores(value: float) -> dict:
    keys = ("mcov", "mwcov", "miou", "miou_denoised", "macc", "macc_denoised")
    return {k: value for k in keys}


def test_rows_show_the_switches_the_scores_over_seeds_and_the_failures(tmp_path):
    multirun = tmp_path / "multirun"
    fake_job(multirun, 0, ["experiment=builtin_cpu", "ablation=7_full", "seed=0"], scores(60.0))
    fake_job(multirun, 1, ["experiment=builtin_cpu", "ablation=7_full", "seed=1"], scores(70.0))
    fake_job(
        multirun,
        2,
        ["experiment=builtin_cpu", "ablation=1_semantic_on_reconstruction", "seed=0"],
        {**scores(40.0), "mcov": None, "mwcov": None},
    )
    fake_job(
        multirun, 3, ["experiment=builtin_cpu", "ablation=4_no_semantic_teacher", "seed=0"], None, "ValueError: boom"
    )
    out = table(OmegaConf.create({"multirun_dir": str(multirun), "output_dir": str(tmp_path / "out")}))
    lines = out["markdown"].splitlines()
    assert len(lines) == 2 + 3  # header, rule, one row per configuration (seeds pooled)
    full, baseline, failed = lines[2], lines[3], lines[4]
    assert full.startswith("| ablation=7_full | ✓ | ✓ | ✓ | ✓ | simulated_lseg | 65.0 ± 5.0 |")
    assert "65.0 ± 5.0 (65.0 ± 5.0)" in full and "| 2 |" in full
    assert baseline.startswith(
        "| ablation=1_semantic_on_reconstruction |  |  |  |  | simulated_lseg | – | – | 40.0 (40.0) |"
    )
    assert "| none |" in failed and "3: ValueError: boom" in failed
    assert (
        "\\checkmark" in out["latex"] and "65.0 $\\pm$ 5.0" in out["latex"] and out["latex"].endswith("\\end{tabular}")
    )
    assert (tmp_path / "out" / "table.md").read_text().strip() == out["markdown"]
    assert json.loads((tmp_path / "out" / "jobs.json").read_text())[3]["metrics"] is None


def test_a_folder_that_is_not_a_multirun_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a pvlff-train multirun"):
        table(OmegaConf.create({"multirun_dir": str(tmp_path), "output_dir": str(tmp_path / "out")}))


def test_the_slurm_preset_is_submitit_with_its_cluster_settings():
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", ["hydra/launcher=slurm_gpu"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert launcher.partition == "gpu" and launcher.gpus_per_node == 1 and launcher.array_parallelism == 16
    assert launcher.timeout_min == 240 and launcher.mem_gb == 64 and launcher.cpus_per_task == 8
