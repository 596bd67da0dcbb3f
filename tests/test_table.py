"""pvlff-table on multirun folders laid out as Hydra writes them, and the SLURM preset."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from conftest import compose_config
from pvlff.config import config_dir
from pvlff.tables.grid import table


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
    out = table(table_config(multirun, tmp_path / "out"))
    lines = out["markdown"].split("\n\n")[0].splitlines()
    assert len(lines) == 2 + 3  # header, rule, one row per configuration (seeds pooled)
    full, baseline, failed = lines[2], lines[3], lines[4]
    assert full.startswith("| ablation=7_full | ✓ | ✓ | ✓ | ✓ | described_lseg | 65.0 ± 5.0 |")
    assert "65.0 ± 5.0 (65.0 ± 5.0)" in full and "| 2 |" in full
    assert baseline.startswith(
        "| ablation=1_semantic_on_reconstruction |  |  |  |  | described_lseg | – | – | 40.0 (40.0) |"
    )
    assert "| none |" in failed and "3: ValueError: boom" in failed
    assert (
        "\\checkmark" in out["latex"] and "65.0 $\\pm$ 5.0" in out["latex"] and out["latex"].endswith("\\end{tabular}")
    )
    assert (tmp_path / "out" / "table.md").read_text().strip() == out["markdown"]
    # rows 7 and 1 hold no comparison of the paper's (each needs two rows with the score)
    assert "row 7: " not in out["markdown"] and "not in this grid" in out["markdown"]
    assert json.loads((tmp_path / "out" / "jobs.json").read_text())[3]["metrics"] is None


def table_config(multirun: Path | list[Path], out: Path):
    given = f"[{','.join(map(str, multirun))}]" if isinstance(multirun, list) else str(multirun)
    return compose_config("table", [f"multirun_dir={given}", f"output_dir={out}"])


def test_a_grid_run_in_parts_is_one_table(tmp_path):
    # a seed per multirun folder: the rows pool the seeds of every folder
    parts = [tmp_path / f"seed{s}" for s in (0, 1)]
    for seed, part in enumerate(parts):
        fake_job(part, 0, ["experiment=builtin_cpu", "ablation=7_full", f"seed={seed}"], scores(60.0 + 10 * seed))
    fake_job(parts[1], 1, ["experiment=builtin_cpu", "ablation=6_no_slow_center", "seed=1"], None, "ValueError: boom")
    out = table(table_config(parts, tmp_path / "out"))
    lines = out["markdown"].split("\n\n")[0].splitlines()
    assert len(lines) == 2 + 2
    assert lines[2].startswith("| ablation=7_full |") and "65.0 ± 5.0" in lines[2] and "| 2 |" in lines[2]
    assert "seed1/1: ValueError: boom" in lines[3]
    with pytest.raises(FileNotFoundError, match="seed2: no such multirun folder"):
        table(table_config([*parts, tmp_path / "seed2"], tmp_path / "out2"))


def test_the_papers_comparisons_are_judged_against_the_spread_over_seeds(tmp_path):
    multirun = tmp_path / "multirun"
    grid = {  # row -> scores of seeds 0 and 1 (every score the same within a job)
        "1_semantic_on_reconstruction": (40.0, 42.0),  # row 2 beats it by 20, spread 2: agrees
        "2_instance_feature": (60.0, 62.0),
        "3_feature_hhe": (50.0, 52.0),  # below row 2 in mCov beyond the spread: disagrees
        "6_no_slow_center": (49.0, 51.0),  # 1 below row 7, spread 2: within it
        "7_full": (50.0, 52.0),
    }
    for num, (name, values) in enumerate((n, v) for n, vs in grid.items() for v in vs):
        fake_job(multirun, num, ["experiment=builtin_cpu", f"ablation={name}", f"seed={num % 2}"], scores(values))
    out = table(table_config(multirun, tmp_path / "out"))
    claims = {line.split(" | ")[0].lstrip("| "): line for line in out["markdown"].splitlines()}
    helps = claims["instance features help semantics"]
    assert "50.9 vs 47.7 (row 1: +3.2)" in helps and "61.0 ± 1.0 vs 41.0 ± 1.0 (row 1: +20.0)" in helps
    assert helps.endswith("| agrees |")
    assert claims["the feature HHE raises mCov"].endswith("| disagrees |")
    assert claims["slow-center raises the semantics"].endswith("| within the seed spread (2.0) |")
    assert claims["no semantic feature: a little more mCov"].endswith("| – | not in this grid |")
    # the best other row: the paper's row 3 (51.3), ours row 2 (61.0 > 51.0): the full model is not best
    best = claims["the full model: best denoised semantics"]
    assert "52.9 vs 51.3 (row 3: +1.6)" in best and "(row 2: -10.0)" in best and best.endswith("| disagrees |")
    assert "Ours vs paper" in out["latex"] and "$\\pm$" in out["latex"]


def test_a_grid_over_scenes_gets_a_table_of_each_scene_and_the_mean(tmp_path):
    multirun = tmp_path / "multirun"
    runs = [("7_full", "room-s0", 0, 80.0), ("7_full", "room-s0", 1, 82.0), ("7_full", "room-s1", 0, 70.0),
            ("3_feature_hhe", "room-s0", 0, 60.0), ("3_feature_hhe", "room-s1", 0, None)]  # fmt: skip
    for num, (row, scene, seed, value) in enumerate(runs):
        metrics = None if value is None else {"pq_scene": value, "miou": value + 1, "macc": value + 2}
        overrides = ["experiment=builtin_cpu", f"ablation={row}", f"data.scene={scene}", f"seed={seed}"]
        fake_job(multirun, num, overrides, metrics, None if value is not None else "RuntimeError: diverged")
    out = table(table_config(multirun, tmp_path / "out"))
    per_scene = out["markdown"].split("\n\n")[-1].splitlines()
    assert per_scene[0] == (
        "| Method | room-s0 PQ^scene | room-s0 mIoU | room-s0 mAcc | room-s1 PQ^scene | room-s1 mIoU | room-s1 mAcc "
        "| mean PQ^scene | mean mIoU | mean mAcc |"
    )
    # seeds pooled within a scene (81.0), then the mean over scenes ((81 + 70) / 2)
    assert per_scene[2] == "| ablation=7_full | 81.0 | 82.0 | 83.0 | 70.0 | 71.0 | 72.0 | 75.5 | 76.5 | 77.5 |"
    assert per_scene[3] == "| ablation=3_feature_hhe | 60.0 | 61.0 | 62.0 | – | – | – | – | – | – |"
    assert "room-s0 PQ\\^{}scene" in out["latex"]


def test_a_folder_that_is_not_a_multirun_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a pvlff-train multirun"):
        table(table_config(tmp_path, tmp_path / "out"))


def test_the_slurm_preset_is_submitit_with_its_cluster_settings():
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", ["hydra/launcher=slurm_gpu"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert launcher.partition == "gpu" and launcher.gpus_per_node == 1 and launcher.array_parallelism == 16
    assert launcher.timeout_min == 240 and launcher.mem_gb == 64 and launcher.cpus_per_task == 8
