"""pvlff-eval: segment and score a trained field against the scene's labels; the Hydra entry of
conf/eval.yaml around pvlff.inference.evaluation.evaluate."""

from __future__ import annotations

from pvlff.inference.evaluation import evaluate
from pvlff.stages import run_stage


def main() -> None:
    run_stage("eval", evaluate)
