"""pvlff-view: a web viewer of a trained field's map (localhost); the Hydra entry of
conf/view.yaml around pvlff.viz.viewer.view."""

from __future__ import annotations

from pvlff.stages import run_stage
from pvlff.viz.viewer import view


def main() -> None:
    run_stage("view", view)
