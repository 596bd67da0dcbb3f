"""The console scripts' stages: each module is the Hydra entry (its config in conf/) around one
library function; only pvlff.cli imports them, and no stage imports another."""

from __future__ import annotations

import logging
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from pvlff.config import check_renamed, config_dir
from pvlff.runs import announce_sweep

log = logging.getLogger(__name__)


def run_stage(config_name: str, stage: Callable[[DictConfig], object]) -> None:
    """Compose conf/<config_name>.yaml with the command line and call `stage` with it; in a
    multirun, a job that fails leaves FAILED.txt in its folder and the sweep goes on."""
    try:
        check_renamed(sys.argv[1:])
    except ValueError as err:  # before Hydra, which would only say that the old key is not in the config
        sys.exit(f"{Path(sys.argv[0]).name}: {err}")
    announce_sweep(sys.argv[1:])  # the jobs, wherever a launcher runs them, learn what the sweep varies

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
