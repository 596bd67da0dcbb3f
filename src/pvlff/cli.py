"""Console scripts: thin Hydra entry points over the plain stage functions."""

from __future__ import annotations

import logging
import os
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from pvlff.config import compose_stage, config_dir
from pvlff.runs import announce_sweep, in_place_args

log = logging.getLogger(__name__)


def _run(config_name: str, stage) -> None:
    announce_sweep(sys.argv[1:])

    @hydra.main(config_path=str(config_dir()), config_name=config_name, version_base="1.3")
    def main(cfg: DictConfig) -> None:
        hydra_cfg = HydraConfig.get()
        if hydra_cfg.mode != RunMode.MULTIRUN:
            stage(cfg)
            return
        failed = Path(hydra_cfg.runtime.output_dir) / "FAILED.txt"
        failed.unlink(missing_ok=True)  # a job run again (a sweep resumed) fails or not afresh
        try:  # one failed job of a sweep must not stop the others: it leaves FAILED.txt instead
            stage(cfg)
        except Exception:
            failed.write_text(traceback.format_exc())
            log.exception("job %s failed (%s); the sweep goes on", hydra_cfg.job.num, failed)

    main()


def generate() -> None:
    """pvlff-generate: render a built-in procedural scene."""
    from pvlff.stages.generate import generate as stage

    _run("generate", stage)


def precompute() -> None:
    """pvlff-precompute: run the 2D teachers over a scene and cache their outputs."""
    from pvlff.stages.precompute import precompute as stage

    _run("precompute", stage)


def train() -> None:
    """pvlff-train: fit the panoptic feature field to a scene."""
    from pvlff.stages.train import train as stage

    try:
        sys.argv[1:] = in_place_args(sys.argv[1:], train_dir_of)
    except (FileNotFoundError, ValueError) as err:  # before Hydra, which would print them as it prints its own
        sys.exit(f"pvlff-train: {err}")
    # wandb's service of a parent Python process (a notebook, a driver script, a test runner) is
    # inherited through the environment; a run killed under it leaves its id held there, and the
    # run resumed in place could not take it back. This process starts its own.
    os.environ.pop("WANDB_SERVICE", None)
    _run("train", stage)


def train_dir_of(overrides: list[str]) -> Path:
    """Where pvlff-train with `overrides` puts its runs."""
    cfg = compose_stage("train", [o for o in overrides if not o.startswith("hydra.")])
    return Path(cfg.paths.output_root) / "train"


def evaluate() -> None:
    """pvlff-eval: segment and score a trained field against the scene's labels."""
    from pvlff.stages.evaluate import evaluate as stage

    _run("eval", stage)


def query() -> None:
    """pvlff-query: where phrases apply in a trained field (pictures, points, instances)."""
    from pvlff.stages.query import query as stage

    _run("query", stage)


def view() -> None:
    """pvlff-view: a web viewer of a trained field's map (localhost)."""
    from pvlff.stages.view import view as stage

    _run("view", stage)


def table() -> None:
    """pvlff-table: the paper's Table III from a pvlff-train multirun."""
    from pvlff.stages.table import table as stage

    _run("table", stage)
