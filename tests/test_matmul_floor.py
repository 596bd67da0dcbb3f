"""benchmarks/matmul_floor.py: the floating-point operations it charges to a step are those of
every matrix product the step runs, forward and backward, and nothing else."""

from __future__ import annotations

import pytest
import torch
from torch import nn


def test_a_steps_matrix_products_are_counted_forward_and_backward(benchmark_module):
    profiled = benchmark_module("matmul_floor").profiled

    layer = nn.Linear(48, 32)  # addmm forward; mm for each of the two gradients
    x = torch.randn(1000, 48, requires_grad=True)
    groups = torch.randn(4, 16, 8)

    def step():
        y = layer(x).relu()
        (y.sum() + torch.bmm(groups, groups.transpose(1, 2)).sum() + torch.exp(y).sum()).backward()

    figures = profiled(step, 3)
    assert figures["matmul_gflop"] == pytest.approx((3 * 2 * 1000 * 48 * 32 + 2 * 4 * 16 * 8 * 16) / 1e9)
    # profiled inside, timed outside the profiler; no ratio of the two: a busy machine skews either
    assert figures["matmul_ms"] > 0 and figures["ms"] > 0
