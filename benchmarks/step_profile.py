"""Where a training step's time goes, by operator: torch's profiler over a few steady-state steps
of `experiment=builtin_cpu` on room-s0 (after the warm-up), each operator's own time (children
excluded) summed over the steps; the matrix products (mm, addmm, bmm) and the compiled hash
grid's kernels apart from the rest (sampling, gathers, copies, compositing, the optimizer).

Usage: .venv/bin/python benchmarks/step_profile.py [--steps 5] [--top 25] [--name NAME] [hydra
overrides for pvlff-train ...]. Prints a table and writes benchmarks/results/<NAME, default step_profile>.json.
"""

from __future__ import annotations

import argparse

import numpy as np
from results_file import write_result
from torch.profiler import ProfilerActivity, profile
from train_step import step_builder

MATRIX = ("aten::mm", "aten::addmm", "aten::bmm")
HASH_GRID = ("_CompiledGrid", "_CompiledGridBackward")  # pvlff.model.native's autograd function


def main(overrides: list[str], steps: int, top: int, name: str) -> dict:
    cfg, training_step = step_builder(overrides)
    _, _, step = training_step(cfg, np.random.default_rng(0))
    for _ in range(3):
        step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(steps):
            step()
    rows = [
        {"op": e.key, "self_ms": e.self_cpu_time_total / 1000 / steps, "calls": e.count / steps}
        for e in prof.key_averages()
    ]
    rows.sort(key=lambda r: -r["self_ms"])
    total = sum(r["self_ms"] for r in rows)
    matrix = sum(r["self_ms"] for r in rows if r["op"] in MATRIX)
    grid = sum(r["self_ms"] for r in rows if r["op"] in HASH_GRID)
    print(
        f"{steps} steps profiled: {total:.1f} ms a step of operators' own time: {matrix:.1f} matrix products, "
        f"{grid:.1f} hash grid, {total - matrix - grid:.1f} the rest"
    )
    print(f"{'operator':<48}{'ms a step':>10}{'share':>8}{'calls':>8}")
    for r in rows[:top]:
        print(f"{r['op'][:47]:<48}{r['self_ms']:>10.2f}{100 * r['self_ms'] / total:>7.1f}%{r['calls']:>8.0f}")
    figures = {
        "overrides": ["experiment=builtin_cpu", *overrides],
        "steps": steps,
        "ms_per_step": round(total, 2),
        "matrix_ms_per_step": round(matrix, 2),
        "hash_grid_ms_per_step": round(grid, 2),
        "operators": [{k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()} for r in rows[:top]],
    }
    return write_result(name, figures)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument("--name", default="step_profile")
    args, hydra_overrides = parser.parse_known_args()
    main(hydra_overrides, args.steps, args.top, args.name)
