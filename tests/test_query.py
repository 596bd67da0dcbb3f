"""pvlff-query: relevancy, the level chosen per phrase, and the stage's files and refusals."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from conftest import compose_config, trained_run
from data_modules.camera import PINHOLE, backproject
from data_modules.ply import read_ply_vertices
from pvlff.inference.relevancy import best_level, match_levels, relevancy
from pvlff.stages.query import query, visible_points
from pvlff.teachers.base import NoTextEncoderError


def test_relevancy_is_lerfs_lowest_pairwise_softmax_against_the_negatives():
    rng = np.random.default_rng(0)
    unit = rng.normal(size=(4, 6))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    query_emb, negatives = unit[0], unit[1:]
    features = rng.normal(size=(5, 7, 6)) * 3  # any norm
    got = relevancy(features, query_emb, negatives, 2.0)
    f = features / np.linalg.norm(features, axis=-1, keepdims=True)
    q, n = np.exp(2.0 * f @ query_emb), np.exp(2.0 * f @ negatives.T)
    np.testing.assert_allclose(got, (q[..., None] / (q[..., None] + n)).min(-1), rtol=1e-5)
    assert got.shape == (5, 7)


def test_the_level_is_the_one_whose_segments_cover_the_phrase_whole_objects_or_parts():
    # ten points of one chair: a seat (0-4) and a back (5-9) at level 0, the chair at level 1,
    # merged with the table (10-14) at level 2
    by_level = np.array([[1] * 5 + [2] * 5 + [3] * 5, [4] * 10 + [3] * 5, [5] * 15])
    chair = np.arange(15) < 10
    back = (np.arange(15) >= 5) & chair
    whole = best_level(match_levels(by_level, chair, 0.5))
    assert (whole.level, whole.segments, whole.iou) == (1, [4], 1.0)  # one object, not its two parts
    part = best_level(match_levels(by_level, back, 0.5))
    assert (part.level, part.segments, part.iou) == (0, [2], 1.0)  # the part alone
    nothing = best_level(match_levels(by_level, np.zeros(15, bool), 0.5))
    assert nothing.segments == [] and nothing.iou == 0.0


def test_a_view_sees_the_points_before_its_depth_and_not_those_behind(small_scene):
    frame = int(small_scene.split["test"][0])
    v, u = np.nonzero(small_scene.depth[frame] > 0)

    surface = backproject(small_scene.depth[frame], small_scene.intrinsics, PINHOLE, small_scene.poses[frame])[v, u]
    cam = small_scene.poses[frame][:3, 3]
    behind = cam + (surface - cam) * 1.3  # the same rays, past the surface
    assert visible_points(surface, small_scene, np.array([frame]), 0.05).tolist() == [len(surface)]
    assert visible_points(behind, small_scene, np.array([frame]), 0.05).tolist() == [0]


@pytest.fixture(scope="module")
def answered(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("query")
    cfg = compose_config(
        "query",
        [
            f"run_dir={run}",
            f"output_dir={out}",
            "phrases=[sofa,'the floor']",
            "relevancy.threshold=0.6",
            "pictures.count=2",
        ],
    )
    return query(cfg), out


def test_every_phrase_gets_its_points_instances_and_a_picture(answered, small_scene):
    result, out = answered
    assert json.loads((out / "query.json").read_text()) == result
    assert list(result["phrases"]) == ["sofa", "the floor"]
    for name, folder in (("sofa", "sofa"), ("the floor", "the_floor")):
        answer = result["phrases"][name]
        points = read_ply_vertices(out / folder / "points.ply")
        assert len(points["x"]) == answer["points_matching"] > 0
        assert points["relevancy"].min() >= 0.6
        assert answer["points"] == len(small_scene.points.xyz)
        assert answer["level"] in [m["level"] for m in answer["levels"]]
        best = max(m["iou"] for m in answer["levels"])
        assert next(m for m in answer["levels"] if m["level"] == answer["level"])["iou"] == best
        for inst in answer["instances"]:
            assert 0 < inst["points_matching"] <= inst["points"]
            assert np.all(np.array(inst["bbox_min"]) <= np.array(inst["bbox_max"]))
        picture = plt.imread(out / folder / "relevancy.png")
        assert picture.std() > 0.05 and picture.shape[0] > picture.shape[1] / 3  # two rows of three
    # the floor is most of the scene's lower points: it matches far more than the sofa does
    assert result["phrases"]["the floor"]["points_matching"] > result["phrases"]["sofa"]["points_matching"]


def test_a_fixed_level_is_kept(run, tmp_path):
    cfg = compose_config(
        "query", [f"run_dir={run}", f"output_dir={tmp_path}", "phrases=[sofa]", "match.level=1", "pictures.count=1"]
    )
    assert query(cfg)["phrases"]["sofa"]["level"] == 1


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("phrases=[]", "at least one phrase"),
        ("phrases=[sofa,' ']", "an empty phrase"),
        ("phrases=[a,b,c,d]", "more than max_phrases=3"),
        ("phrases=[a,a]", "repeated"),
        ("phrases=[sofa,'Sofa!']", "would share an output folder"),
        ("match.level=-1", "match.level must be auto or a level >= 0"),
    ],
)
def test_bad_phrases_and_levels_are_refused_before_anything_loads(tmp_path, override, match):
    # a run folder that does not exist: the refusal comes first
    cfg = compose_config(
        "query", ["run_dir=/no/such/run", f"output_dir={tmp_path}", "phrases=[sofa]", "max_phrases=3", override]
    )
    with pytest.raises(ValueError, match=match):
        query(cfg)
    assert not (tmp_path / "query.json").exists()


def test_a_run_without_a_text_side_is_refused_by_name(small_scene_dir, cache_root, tmp_path):
    dino = trained_run(
        small_scene_dir, cache_root, tmp_path / "dino", ["teacher/vl=random_conv", "trainer.max_steps=4"]
    )
    cfg = compose_config("query", [f"run_dir={dino}", f"output_dir={tmp_path / 'q'}", "phrases=[sofa]"])
    with pytest.raises(NoTextEncoderError, match=f"{dino}: its semantic teacher .* has no text side"):
        query(cfg)


def test_relevancy_on_the_scenes_own_scale_is_the_same_for_a_teacher_of_any_similarity_range():
    from pvlff.inference.relevancy import relevancy_scale

    rng = np.random.default_rng(0)
    text = np.linalg.qr(rng.normal(size=(32, 6)))[0].T  # [6, 32] orthonormal: query, 4 negatives, 1 more
    query, negatives = text[0], text[1:5]
    side = np.linalg.qr(np.concatenate([text.T, rng.normal(size=(32, 1))], 1))[0][:, -1]  # shared by no prompt
    mix = rng.dirichlet(np.ones(6), 200) @ text  # [200, 32] points, mixtures of the prompts
    mix /= np.linalg.norm(mix, axis=1, keepdims=True)
    # an exact embedding (cosines up to 1) and a CLIP-like one (the same, mostly a shared direction)
    exact, clip = mix, 0.25 * mix + np.sqrt(1 - 0.25**2) * side
    rel = {}
    for name, feats in (("exact", exact), ("clip", clip)):
        scale = relevancy_scale("scene", feats, negatives)
        rel[name] = relevancy(feats, query, negatives, 2.0, scale)
        raw = relevancy(feats, query, negatives, 10.0, relevancy_scale(1.0, feats, negatives))
        rel[f"{name}_raw"] = raw
    np.testing.assert_allclose(rel["exact"], rel["clip"], atol=1e-5)
    assert (rel["exact_raw"] >= 0.95).sum() > 10 * max((rel["clip_raw"] >= 0.95).sum(), 1)  # raw cosines: not
    with pytest.raises(ValueError, match="relevancy.scale must be 'scene' or a positive number"):
        relevancy_scale("auto", exact, negatives)
