"""pvlff-train: fit the panoptic feature field to a scene (conf/train.yaml,
pvlff.training.fit.train); `resume=<run folder>|latest` runs that run's own command in its folder."""

from __future__ import annotations

import os
import sys

from pvlff.config import train_dir_of
from pvlff.runs import in_place_args
from pvlff.stages import run_stage
from pvlff.training.fit import train


def main() -> None:
    try:
        sys.argv[1:] = in_place_args(sys.argv[1:], train_dir_of)
    except (FileNotFoundError, ValueError) as err:  # before Hydra, which would print them as it prints its own
        sys.exit(f"pvlff-train: {err}")
    # wandb's service of a parent Python process (a notebook, a driver script, a test runner) is
    # inherited through the environment; a run killed under it leaves its id held there, and the
    # run resumed in place could not take it back. This process starts its own.
    os.environ.pop("WANDB_SERVICE", None)
    run_stage("train", train)
