"""pvlff-table: the paper's Table III from a pvlff-train multirun; the Hydra entry of
conf/table.yaml around pvlff.tables.grid.table."""

from __future__ import annotations

from pvlff.stages import run_stage
from pvlff.tables.grid import table


def main() -> None:
    run_stage("table", table)
