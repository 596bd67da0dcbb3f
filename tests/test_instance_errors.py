"""benchmarks/instance_errors.py: each GT object's best cluster is cut into parts, reaches into a
neighbour, both or neither, on hand-worked cases and on a trained run."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def errors(benchmark_module):
    return benchmark_module("instance_errors")


def test_each_best_cluster_is_one_kind_by_its_precision_and_recall(errors):
    precision = np.array([1.0, 0.5, 0.9, 0.6, 0.7])
    recall = np.array([0.4, 0.9, 0.8, 0.6, 0.7])  # the last: 0.7 of both is covered, 30% else is reaching
    got = errors.kinds(precision, recall)
    assert {k: v.tolist() for k, v in got.items()} == {
        "fragmented": [True, False, False, False, False],
        "merged": [False, True, False, False, True],
        "both": [False, False, False, True, False],
        "covered": [False, False, True, False, False],
    }


def test_a_trained_runs_objects_are_sorted_into_the_four_kinds(errors, run):
    row = errors.run_errors(run)
    assert row["gt_things"] > 0
    kinds = [row[k] for k in ("fragmented", "merged", "both", "covered")]
    assert sum(kinds) == pytest.approx(1.0, abs=1e-3) and all(0 <= k <= 1 for k in kinds)
    assert 0 < row["best_iou"] <= min(row["precision"], row["recall"]) + 1e-9
