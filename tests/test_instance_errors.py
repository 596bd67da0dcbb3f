"""benchmarks/instance_errors.py: each GT object's best cluster and whether it is cut into parts,
reaches into a neighbour, both or neither, on a hand-worked case and on a trained run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def errors(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import instance_errors

    return instance_errors


def test_the_best_cluster_of_each_object_and_its_precision_and_recall(errors):
    # object 0: 10 points, cluster 5 holds 4 of them and nothing else, cluster 6 the other 6
    # and 6 points of object 1 (10 points) besides; cluster 7 the rest of object 1 and 2 unlabelled
    gt = np.array([0] * 10 + [1] * 10 + [-1] * 2)
    segments = np.array([5] * 4 + [6] * 6 + [6] * 6 + [7] * 4 + [7] * 2)
    covers = errors.best_covers(segments, gt)
    # object 0: cluster 5 IoU 4/10, cluster 6 IoU 6/16: cluster 5, precision 1, recall 0.4
    # object 1: cluster 6 IoU 6/16, cluster 7 IoU 4/12: cluster 6, precision 6/12, recall 0.6
    np.testing.assert_allclose(covers, [[0.4, 1.0, 0.4], [6 / 16, 0.5, 0.6]])


def test_a_trained_runs_objects_are_sorted_into_the_four_kinds(errors, run):
    row = errors.run_errors(run)
    assert row["gt_things"] > 0
    kinds = [row[k] for k in ("fragmented", "merged", "both", "covered")]
    assert sum(kinds) == pytest.approx(1.0, abs=1e-3) and all(0 <= k <= 1 for k in kinds)
    assert 0 < row["best_iou"] <= min(row["precision"], row["recall"]) + 1e-9
