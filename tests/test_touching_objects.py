"""The instance field holds two objects that touch apart: two chairs side by side, trained on the
SAM stand-in's masks, end in two instances that each cover their chair."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from touching_chairs import chair_scores_over_seeds, make_scene

from data_modules.readers.builtin import read_scene


@pytest.fixture(scope="module")
def two_chairs(tmp_path_factory) -> tuple[Path, Path]:
    return make_scene(tmp_path_factory.mktemp("two_chairs"))


def test_the_scene_has_two_touching_chairs(two_chairs):
    scene = read_scene(two_chairs[0])
    chair = scene.classes.names.index("chair")
    ids = np.unique(scene.instance[scene.semantic == chair])
    assert len(ids) == 2
    # somewhere a pixel of one chair lies next to a pixel of the other
    a, b = (scene.instance == ids[0]), (scene.instance == ids[1])
    assert (a[:, :, :-1] & b[:, :, 1:]).any() or (b[:, :, :-1] & a[:, :, 1:]).any()


@pytest.mark.slow
def test_the_instance_field_keeps_two_touching_chairs_apart(two_chairs, tmp_path):
    # excess-of-mass selection keeps the largest clusters that hold: it merges the two chairs
    # unless F_I parts them, where leaves also split a chair into pieces, which is not what this
    # test is about. Whether F_I parts them at this budget depends on the draw (seeds 0, 1, 2 read
    # chair mCov 44.2, 77.7, 81.9 when written: seed 0 covers both chairs with one segment), so
    # the test holds the field to it over three seeds.
    # The clustering is held as the figures were read (the selection epsilon fixed at 0.015), so
    # the test is about the field, whatever pvlff-eval's default epsilon rule.
    clustering = ["instances.selection=eom", "instances.epsilon=0.015"]
    chairs = chair_scores_over_seeds(*two_chairs, tmp_path, [0, 1, 2], clustering)
    # one segment over both chairs covers them at mCov 50 at best (|A| / |A u B| and |B| / |A u B|
    # average to 1/2), so above it the instances tell the touching chairs apart
    assert np.mean([c["mcov"] for c in chairs]) >= 55.0, chairs
    assert sum(c["tp"] == 2 for c in chairs) >= 2, chairs  # each chair matched by a segment of its own
