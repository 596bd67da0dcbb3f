"""How far the training step and the rendering of a view are from this machine's floor: the
floating-point operations of their matrix products (torch.profiler counts them), the time those
products take inside the step or the render, and the least time they could take at the best rate
this machine's BLAS reaches (square products of several sizes, or the step's own products where
they ran faster). A target below that floor needs fewer operations (narrower heads, fewer rays or
samples), not faster code. The demo's floor: its steps and the views it renders as `make demo`
runs it (the panels, and the test views once: evaluate_after takes the held-out scores from the
evaluation's renders), matrix products alone.

Usage: .venv/bin/python benchmarks/matmul_floor.py [run folder] [-- hydra overrides for the step]
(the render part: the newest pvlff-train run by default; the step: experiment=builtin_cpu on
outputs/scenes/room-s0). Prints a table and writes benchmarks/results/matmul_floor.json.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch
from inference import CHUNK, segment_view, view_segmenters
from results_file import write_result
from torch.profiler import ProfilerActivity, profile
from train_step import step_builder

from pvlff.inference.trained_run import load_field
from pvlff.runs import run_folder

MATMULS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm")
SQUARES = (512, 1024, 2048)  # square products at which BLAS reaches its best rate
REPEATS = 8


def square_rate() -> float:
    """The best GFLOP/s of float32 square products of the SQUARES sizes, best of REPEATS each, on
    torch's threads."""
    rates = []
    for n in SQUARES:
        a, b = torch.randn(n, n), torch.randn(n, n)
        a @ b
        best = float("inf")
        for _ in range(REPEATS):
            start = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - start)
        rates.append(2 * n**3 / best / 1e9)
    return max(rates)


def profiled(fn, times: int) -> dict[str, float]:
    """Wall ms of one call of fn (mean of `times`, outside the profiler), and per call inside it: the
    matrix products' GFLOP and their ms."""
    fn()
    start = time.perf_counter()
    for _ in range(times):
        fn()
    wall = (time.perf_counter() - start) / times * 1000
    with profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
        for _ in range(times):
            fn()
    events = [e for e in prof.key_averages() if e.key in MATMULS]
    return {
        "ms": wall,
        "matmul_gflop": sum(e.flops for e in events) / times / 1e9,
        "matmul_ms": sum(e.self_cpu_time_total for e in events) / times / 1000,
    }


def main(run_dir: str, overrides: list[str]) -> dict:
    squares = square_rate()
    cfg, training_step = step_builder(overrides)
    step = training_step(cfg, np.random.default_rng(0))[2]
    rows = {"training step": {**profiled(step, REPEATS), "target_ms": 60.0}}
    train_cfg, scene, module, _ = load_field(run_folder(run_dir, Path("outputs/train")), "last.ckpt")
    frame, prompts, clusters = view_segmenters(train_cfg, scene, module)
    h, w = scene.image_size
    with torch.no_grad():
        view = profiled(lambda: segment_view(module, frame, (h, w), CHUNK, prompts, clusters), 3)
    rows[f"render + segment one view, {w}x{h}"] = {**view, "target_ms": 500.0}
    rate = max(squares, *(r["matmul_gflop"] / r["matmul_ms"] * 1000 for r in rows.values()))
    for row in rows.values():
        row["floor_ms"] = row["matmul_gflop"] / rate * 1000  # the products alone at the best rate
        row["rest_ms"] = row["ms"] - row["matmul_ms"]
    steps = cfg.trainer.max_steps
    views = len(scene.split["test"]) + steps // train_cfg.callbacks.panel.every_n_steps
    view_floor = rows[f"render + segment one view, {w}x{h}"]["floor_ms"]
    minutes = (rows["training step"]["floor_ms"] * steps + view_floor * views) / 60000
    print(
        f"best float32 matrix-product rate ({torch.get_num_threads()} threads): {rate:.1f} GFLOP/s "
        f"(square products {squares:.1f})"
    )
    print(f"{'':<36}{'ms':>9}{'target':>9}{'GFLOP':>8}{'in mm':>9}{'floor':>9}{'rest':>9}")
    for name, r in rows.items():
        print(
            f"{name:<36}{r['ms']:>9.1f}{r['target_ms']:>9.0f}{r['matmul_gflop']:>8.2f}"
            f"{r['matmul_ms']:>9.1f}{r['floor_ms']:>9.1f}{r['rest_ms']:>9.1f}"
        )
    print(f"the demo's {steps} steps and {views} views at the floor: {minutes:.1f} min of matrix products alone")
    figures = {
        "overrides": ["experiment=builtin_cpu", *overrides],
        "best_rate_gflops": round(rate, 1),
        "square_rate_gflops": round(squares, 1),
        "rows": {name: {k: round(v, 2) for k, v in r.items()} for name, r in rows.items()},
        "demo_steps": steps,
        "demo_views": views,
        "demo_floor_minutes": round(minutes, 2),
    }
    return write_result("matmul_floor", figures)


if __name__ == "__main__":
    args = sys.argv[1:]
    split = args.index("--") if "--" in args else len(args)
    main(args[0] if split else "latest", args[split + 1 :])
