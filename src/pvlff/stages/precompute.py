"""pvlff-precompute: run the 2D teachers over a scene and cache their outputs; the Hydra entry of
conf/precompute.yaml around pvlff.teachers.precompute.precompute."""

from __future__ import annotations

from pvlff.stages import run_stage
from pvlff.teachers.precompute import precompute


def main() -> None:
    run_stage("precompute", precompute)
