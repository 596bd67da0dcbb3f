"""pvlff-generate: render a built-in procedural scene; the Hydra entry of
conf/generate.yaml around pvlff.generation.generate."""

from __future__ import annotations

from pvlff.generation import generate
from pvlff.stages import run_stage


def main() -> None:
    run_stage("generate", generate)
