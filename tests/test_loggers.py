"""The logger group builds working Lightning loggers, alone or several at once."""

from __future__ import annotations

import pytest
from omegaconf import open_dict

from conftest import compose_config
from pvlff.config import instantiate_group


def _loggers(names: list[str], tmp_path):
    cfg = compose_config("train", [f"logger=[{','.join(names)}]"])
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
    assert [type(lg).__name__ for lg in loggers] == ["CSVLogger", "TensorBoardLogger", "WandbLogger"]
    wandb_logger = loggers[2]
    assert "offline-run-" in wandb_logger.experiment.dir  # nothing is sent anywhere
    for lg in loggers:
        lg.log_metrics({"psnr": 20.0}, step=1)
    wandb_logger.experiment.finish()
    assert list((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
    assert list((tmp_path / "wandb").rglob("*.wandb"))
