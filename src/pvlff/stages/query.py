"""pvlff-query: where phrases apply in a trained field (pictures, points, instances); the Hydra entry of
conf/query.yaml around pvlff.inference.phrase_query.query."""

from __future__ import annotations

from pvlff.inference.phrase_query import query
from pvlff.stages import run_stage


def main() -> None:
    run_stage("query", query)
