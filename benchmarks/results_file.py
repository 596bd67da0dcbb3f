"""Where a benchmark's figures go: benchmarks/results/<name>.json (or another file), with the date
and machine."""

from __future__ import annotations

import json
import platform
from datetime import date
from pathlib import Path

import torch


def write_result(name: str, figures: dict, out: Path | None = None) -> dict:
    result = {
        "benchmark": name,
        "date": date.today().isoformat(),
        "machine": f"{platform.machine()}, python {platform.python_version()}, torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads",
        **figures,
    }
    out = out or Path(__file__).parent / "results" / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    return result
