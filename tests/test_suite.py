"""benchmarks/suite.py: the split files are what they say (the drawn rooms are the rule's draw,
no room in two splits), a room's settings reach the generator, and the table's means are right."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from conftest import compose_config


@pytest.fixture
def suite(benchmark_module):
    return benchmark_module("suite")


def test_the_drawn_splits_are_the_rules_draw_and_no_two_splits_share_a_room(suite):
    rule = OmegaConf.load(suite.SUITE / "rule.yaml")
    dev = OmegaConf.to_container(OmegaConf.load(suite.SUITE / "dev.yaml"))
    assert dev["split"] == "dev" and [r["seed"] for r in dev["rooms"]] == [0, 1, 2]
    names = lambda split: {f"{r['name']}-s{r['seed']}" for r in split["rooms"]}  # noqa: E731
    seen = names(dev)
    for split in ("test", "test2", "dev_drawn"):
        committed = OmegaConf.to_container(OmegaConf.load(suite.SUITE / f"{split}.yaml"))
        assert committed == suite.draw_split(split)  # nobody picked or edited a drawn room
        assert not seen & names(committed)
        seen |= names(committed)
        for room in committed["rooms"]:
            x, y, z = room["scene"]["room"]["size"]
            assert rule.size.x[0] <= x <= rule.size.x[1] and rule.size.z[0] <= z <= rule.size.z[1]
            assert all(room["scene"]["counts"][c] >= 1 for c in rule.at_least_one)
    assert all(len(OmegaConf.load(suite.SUITE / f"{split}.yaml").rooms) >= 5 for split in ("test", "test2"))
    seeds = [int(s) for drawn in rule.splits.values() for s in drawn.seeds]
    assert len(seeds) == len(set(seeds))  # every split's own seeds


def test_a_rooms_settings_reach_the_generators_config(suite):
    room = OmegaConf.to_container(OmegaConf.load(suite.SUITE / "test.yaml"))["rooms"][0]
    cfg = compose_config("generate", suite.scene_overrides(room, "exact"))
    assert cfg.seed == room["seed"] and cfg.scene_dir.endswith(f"{room['name']}-s{room['seed']}")
    assert list(cfg.scene.room.size) == room["scene"]["room"]["size"]
    assert dict(cfg.scene.counts) == room["scene"]["counts"]
    assert cfg.scene.render.ambient == room["scene"]["render"]["ambient"]
    assert [list(p) for p in cfg.scene.lighting.positions] == room["scene"]["lighting"]["positions"]
    dev_room = compose_config("generate", suite.scene_overrides({"name": "room", "seed": 1, "scene": {}}, "exact"))
    assert dev_room.scene == compose_config("generate", []).scene and dev_room.seed == 1


def test_the_table_gives_each_room_and_the_mean_and_sd_over_rooms(suite):
    def metrics(pq):
        scores = dict.fromkeys(suite.COLUMNS, pq)
        return {**scores, "baseline_2d": {"miou": 10.0, "pq_frame": None, "mcov": 5.0}}

    commits = {"trained": "abc123", "evaluated": "def456"}
    rows = [{"scene": s, "seed": 0, "metrics": metrics(pq), "commits": commits} for s, pq in (("a", 60.0), ("b", 70.0))]
    text = suite.table(rows, "dev", "default")
    assert "split **dev**" in text and "trained at abc123, evaluated at def456" in text
    assert "| a | 0 | 60.0 |" in text and "| b | 0 | 70.0 |" in text
    assert "| **mean ± sd** | | 65.0 ± 7.1 |" in text  # sample sd of 60 and 70
    assert text.rstrip().endswith("| 10.0 ± 0.0 | – | 5.0 ± 0.0 |")


def test_under_the_pvlff_protocol_scenes_are_totalled_by_their_summed_class_statistics(suite):
    def metrics(iou, counts):
        scores = dict.fromkeys(suite.COLUMNS, 50.0)
        totals = {"iou": iou, "acc": iou, "counts": counts}
        return {**scores, "semantic_totals": {"miou": totals}, "baseline_2d": {}}

    commits = {"trained": "abc", "evaluated": "abc"}
    rows = [  # scene a: class IoUs 0.9, 0.2 (mean 55); b: 0.1, 0.9 (50); classes summed: 1.9 / 3, 2.9 / 4
        {"scene": "a", "seed": 0, "metrics": metrics([0, 1.8, 0.2], [0, 2, 1]), "commits": commits},
        {"scene": "b", "seed": 0, "metrics": metrics([0, 0.1, 2.7], [0, 1, 3]), "commits": commits},
    ]
    assert suite.scene_totals(rows)["miou"] == pytest.approx(100 * (1.9 / 3 + 2.9 / 4) / 2)
    assert "| **totalled (pvlff protocol)** | | – | – | – | – | 67.9 | – |" in suite.table(rows, "dev", "x")
    del rows[1]["metrics"]["semantic_totals"]  # a scene scored under the benchmark's rules: no total
    assert suite.scene_totals(rows) == {} and "totalled" not in suite.table(rows, "dev", "x")


def test_the_evaluation_overrides_reach_both_the_first_evaluation_and_a_reevaluation(suite, monkeypatch, tmp_path):
    calls, real_run = [], suite.subprocess.run

    def fake_run(cmd, **kwargs):
        if cmd[0] == "git":  # the commit stamp
            return real_run(cmd, **kwargs)
        calls.append([str(c) for c in cmd])
        if str(cmd[0]).endswith("pvlff-train"):  # a finished run: its evaluation on disk
            (tmp_path / "eval").mkdir(exist_ok=True)
            (tmp_path / "eval" / "metrics.json").write_text("{}")

    monkeypatch.setattr(suite.subprocess, "run", fake_run)
    room = {"name": "room", "seed": 1, "scene": {}}
    suite.run_room(room, 0, tmp_path, ["trainer.max_steps=5"], ["protocol=pvlff"], reevaluate=False, sensor="exact")
    train = next(c for c in calls if c[0].endswith("pvlff-train"))
    assert "eval_overrides=['panels=false','protocol=pvlff']" in train and "trainer.max_steps=5" in train
    suite.run_room(room, 0, tmp_path, [], ["protocol=pvlff"], reevaluate=True, sensor="exact")
    again = calls[-1]
    assert again[0].endswith("pvlff-eval") and again[-1] == "protocol=pvlff" and f"run_dir={tmp_path}" in again


def test_a_room_not_in_the_split_is_refused_before_anything_runs(suite, monkeypatch):
    monkeypatch.setattr(suite, "run_room", lambda *a, **k: pytest.fail("a room ran"))
    with pytest.raises(SystemExit, match=r"teacher/instance=rgbd.*not in conf/suite/dev.yaml.*after --"):
        suite.run_split("dev", [0], "t", [], [], ["room-s0", "teacher/instance=rgbd"], reevaluate=False, sensor="exact")
