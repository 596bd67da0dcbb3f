"""The logger group builds working Lightning loggers, alone or several at once."""

from __future__ import annotations

import csv

import pytest
from lightning.pytorch.loggers import WandbLogger
from omegaconf import open_dict

from conftest import compose_config
from pvlff.config import instantiate_group
from pvlff.runs import RUN_ID_FILE
from pvlff.training.loggers import ResumableCSVLogger, ResumableTensorBoardLogger


def _loggers(names: list[str], tmp_path):
    cfg = compose_config("train", [f"logger=[{','.join(names)}]", f"trainer.default_root_dir={tmp_path}"])
    with open_dict(cfg):
        for name in names:
            cfg.logger[name].save_dir = str(tmp_path / name)
    return instantiate_group(cfg.logger)


def test_csv_logger_writes_metrics(tmp_path):
    (logger,) = _loggers(["csv"], tmp_path)
    logger.log_metrics({"loss": 0.5}, step=3)
    logger.save()
    text = (tmp_path / "csv" / "csv" / "metrics.csv").read_text()
    assert "loss" in text and "0.5" in text


def test_several_loggers_at_once(tmp_path):
    pytest.importorskip("tensorboard", reason="the tensorboard extra is not installed")
    pytest.importorskip("wandb", reason="the wandb extra is not installed")
    loggers = _loggers(["csv", "tensorboard", "wandb"], tmp_path)
    assert [type(lg) for lg in loggers] == [ResumableCSVLogger, ResumableTensorBoardLogger, WandbLogger]
    wandb_logger = loggers[2]
    assert "offline-run-" in wandb_logger.experiment.dir  # nothing is sent anywhere
    for lg in loggers:
        lg.log_metrics({"psnr": 20.0}, step=1)
    wandb_logger.experiment.finish()
    assert list((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
    assert list((tmp_path / "wandb").rglob("*.wandb"))


def _csv_steps(path) -> list[int]:
    with open(path, newline="") as file:
        return [int(row["step"]) for row in csv.DictReader(file)]


@pytest.mark.parametrize(("resumed_step", "steps"), [(3, [1, 2, 3, 4]), (None, [4])])
def test_the_csv_log_of_a_run_resumed_in_place_keeps_its_rows_up_to_the_step_and_appends(tmp_path, resumed_step, steps):
    (first,) = _loggers(["csv"], tmp_path)
    for step in range(1, 6):  # steps 4 and 5 were logged after the checkpoint of step 3
        first.log_metrics({"loss": 1.0 / step}, step=step)
    first.save()
    (again,) = _loggers(["csv"], tmp_path)
    again.continue_from(resumed_step)  # None: a run started afresh in the folder
    again.log_metrics({"loss": 0.25, "psnr": 20.0}, step=4)  # a new column rewrites the header
    again.save()
    assert _csv_steps(tmp_path / "csv" / "csv" / "metrics.csv") == steps


def test_tensorboard_of_a_run_resumed_in_place_hides_the_steps_logged_after_the_resumed_one(tmp_path):
    pytest.importorskip("tensorboard", reason="the tensorboard extra is not installed")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (first,) = _loggers(["tensorboard"], tmp_path)
    for step in range(1, 6):  # steps 4 and 5 were logged after the checkpoint of step 3
        first.log_metrics({"loss": float(step)}, step=step)
    first.finalize("success")
    (again,) = _loggers(["tensorboard"], tmp_path)
    again.continue_from(3)
    again.log_metrics({"loss": 40.0}, step=4)
    again.finalize("success")
    events = EventAccumulator(again.log_dir)
    events.Reload()
    assert [(e.step, e.value) for e in events.Scalars("loss")] == [(1, 1.0), (2, 2.0), (3, 3.0), (4, 40.0)]


def test_wandb_takes_the_run_folders_id(tmp_path):
    pytest.importorskip("wandb", reason="the wandb extra is not installed")
    (tmp_path / RUN_ID_FILE).write_text("a1b2c3d4")
    cfg = compose_config("train", ["logger=[wandb]", f"trainer.default_root_dir={tmp_path}"])
    assert cfg.logger.wandb.id == "a1b2c3d4" and cfg.logger.wandb.resume == "allow"
    (tmp_path / RUN_ID_FILE).unlink()
    assert cfg.logger.wandb.id is None  # before the run claimed the folder: wandb picks one
