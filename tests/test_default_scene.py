"""The default built-in scene, generated in full (slow: about 30 s)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import compose_config
from data_modules.procedural.layout import STRUCTURE
from data_modules.readers.builtin import read_scene
from pvlff.generation import generate


@pytest.mark.slow
def test_default_scene(tmp_path):
    scene = read_scene(generate(compose_config("generate", [f"paths.output_root={tmp_path}", "progress=false"])))
    assert scene.num_frames == 80 and scene.image_size == (120, 160)
    assert len(scene.split["test"]) == 20
    classes = scene.classes
    # several instances of every thing are seen in the views
    seen = {}
    for inst in np.unique(scene.instance):
        if inst > 0:
            cls = int(scene.semantic[scene.instance == inst][0])
            seen.setdefault(classes.names[cls], set()).add(int(inst))
    for thing in ["bed", "chair", "sofa", "television", "toilet", "sink", "bag"]:
        assert len(seen.get(thing, ())) >= 2, f"{thing}: {seen.get(thing)}"
    assert {"door", "window", "curtain", "cabinet", "table", "shelves", "counter", "lamp"} <= seen.keys()
    assert (scene.semantic == classes.void_id).any()  # unlabelled clutter
    structural = [classes.id_of(n) for n in STRUCTURE]
    for v in range(scene.num_frames):
        ids, counts = np.unique(scene.instance[v][~np.isin(scene.semantic[v], structural)], return_counts=True)
        assert ((ids > 0) & (counts >= 0.005 * scene.instance[v].size)).sum() >= 3, f"view {v}"
    assert len(scene.points.xyz) > 50_000
    assert (tmp_path / "scenes" / "room-s0" / "contact_sheet.png").stat().st_size > 50_000
