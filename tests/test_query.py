"""pvlff-query: relevancy, the level chosen per phrase, and the stage's files and refusals."""

from __future__ import annotations

import json
import warnings

import matplotlib.pyplot as plt
import numpy as np
import pytest

from conftest import compose_config, trained_run
from data_modules.camera import PINHOLE, backproject
from data_modules.ply import read_ply_vertices
from pvlff.inference.phrase_query import query, visible_points
from pvlff.inference.relevancy import PhraseRule, best_level, match_levels, relevancy, text_spread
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


def test_relevancy_on_a_small_scale_saturates_without_overflow():
    from pvlff.inference.relevancy import lerf_relevancy, vocabulary_relevancy

    sims = np.array([0.9, -0.9, 0.3])  # [3] query similarities
    negatives = np.array([[-0.9], [0.9], [0.3]])  # [3, 1]
    prompts = np.eye(2)  # [2, 2]: the first named, the second not
    features = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])  # [3, 2]: lead +1, -1, 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow in exp would raise here
        got = lerf_relevancy(sims, negatives, temperature=10.0, scale=0.005)
        vocabulary = vocabulary_relevancy(features, np.array([True, False]), prompts, 10.0, 0.005)
    np.testing.assert_allclose(got, [1.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(vocabulary, [1.0, 0.0, 0.5], atol=1e-12)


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
def answered(small_scene_dir, cache_root, tmp_path_factory):
    # a field of a few steps tells the sofa from the floor when taught by the stand-ins built from
    # the prompts; the described ones (CLIP-low cosines, context where an object looks small, as
    # all of the small scene's do) leave it little more than the walls in 60 steps
    teachers = ["teacher/vl=realistic_lseg", "teacher/instance=realistic_sam"]
    run = trained_run(small_scene_dir, cache_root, tmp_path_factory.mktemp("prompts") / "run", teachers)
    out = tmp_path_factory.mktemp("query")
    cfg = compose_config(
        "query",
        [
            f"run_dir={run}",
            f"output_dir={out}",
            "phrases=[sofa,'the floor']",
            "relevancy.rule=lerf",  # a field of a few steps: LERF's leads, not its own labels, find both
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
        assert points["relevancy"].min() >= answer["threshold"]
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


def test_by_the_vocabulary_rule_a_synonym_matches_the_points_its_name_matches(run, tmp_path):
    cfg = compose_config(
        "query", [f"run_dir={run}", f"output_dir={tmp_path}", "phrases=[wall,'the wall',a piano]", "pictures.count=1"]
    )
    answers = query(cfg)["phrases"]
    assert answers["wall"]["threshold"] == answers["the wall"]["threshold"] == 0.5
    assert answers["wall"]["points_matching"] == answers["the wall"]["points_matching"] > 0
    assert answers["a piano"]["threshold"] == cfg.relevancy.threshold  # names no class: LERF's answer


def test_a_fixed_level_is_kept_and_pictures_count_0_draws_none(run, tmp_path):
    cfg = compose_config(
        "query", [f"run_dir={run}", f"output_dir={tmp_path}", "phrases=[sofa]", "match.level=1", "pictures.count=0"]
    )
    assert query(cfg)["phrases"]["sofa"]["level"] == 1
    assert (tmp_path / "sofa" / "points.ply").is_file() and not (tmp_path / "sofa" / "relevancy.png").exists()


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("phrases=[]", "at least one phrase"),
        ("phrases=[sofa,' ']", "an empty phrase"),
        ("phrases=[a,b,c,d]", "more than max_phrases=3"),
        ("phrases=[a,a]", "repeated"),
        ("phrases=[sofa,'Sofa!']", "would share an output folder"),
        ("match.level=-1", "match.level must be auto or a level >= 0"),
        ("relevancy.rule=best", "relevancy.rule must be one of lerf, vocabulary"),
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


def clip_like(vectors: np.ndarray, side: np.ndarray, cosine: float) -> np.ndarray:
    """Unit rows mostly along a direction `side` that none of them has: all their pairwise cosines
    squeezed towards cosine**0 = 1 as a CLIP text or image space has them."""
    out = cosine * vectors + np.sqrt(1 - cosine**2) * side
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def test_the_vocabulary_rule_finds_by_a_synonym_what_the_name_finds_and_an_absent_phrase_nothing():
    rng = np.random.default_rng(1)
    basis = np.linalg.qr(rng.normal(size=(32, 12)))[0].T  # [12, 32] orthonormal directions
    prompts = basis[:5] + 0.3 * rng.normal(size=(5, 11)) @ basis[:11]  # sofa, bed, chair, wall, floor: not orthogonal
    prompts /= np.linalg.norm(prompts, axis=1, keepdims=True)
    negatives = basis[5:9]  # object, things, stuff, texture
    sofa, bed = prompts[0], prompts[1]
    synonym = 0.8 * sofa + 0.6 * basis[9]  # "couch": close to sofa only
    neighbour = np.delete(prompts @ bed, 1).max()  # bed's nearest other class
    assert neighbour > 0.1
    # "a piano": nearest the bed of all prompts and nearer it than any negative, but half as near
    # as the bed's nearest class is to it
    absent = 0.5 * neighbour * bed + np.sqrt(1 - (0.5 * neighbour) ** 2) * basis[10]
    side = basis[11]
    truth = rng.integers(0, 5, 400)  # each point's class
    points = clip_like(prompts[truth] + 0.15 * rng.normal(size=(400, 32)), side, 0.25)  # [400, 32]
    labels = (points @ prompts.T).argmax(1)  # the field's own labels by the class names
    assert 40 < (labels == 0).sum() < 200
    for cosine in (1.0, 0.3):  # the same decisions in a text space of exact and of CLIP-like cosines
        text = [clip_like(v, side, cosine) for v in (prompts, negatives, synonym, absent)]
        p, n, syn, gone = (t / np.linalg.norm(t, axis=-1, keepdims=True) for t in text)
        rule = PhraseRule(n, 10.0, 1.0, 0.7, p, np.arange(5), own_margin=0.25, gate_margin=0.0, spread=text_spread(p))
        lerf = PhraseRule(n, 10.0, 1.0, 0.7, None)
        for phrase in (p[0], syn):
            rel, threshold = rule(points, phrase)
            assert threshold == 0.5 and np.array_equal(rel >= threshold, labels == 0)
        rel, threshold = rule(points, gone)  # names no prompt: LERF's answer, next to nothing here
        assert threshold == 0.7 and np.array_equal(rel, lerf(points, gone)[0])
        assert (rel >= threshold).mean() < 0.02, (rel >= threshold).mean()
    rel, _ = lerf(points, synonym / np.linalg.norm(synonym))
    assert (rel >= 0.7).sum() < 0.5 * (labels == 0).sum()  # LERF alone misses most of them


def test_an_attribute_picks_out_the_objects_that_have_it_and_an_absent_one_little():
    """Two chairs' features, a red and a blue one (their text embeddings): "the red chair" keeps the
    red one, "the blue chair" the blue one, a colour neither has matches neither; "the chair",
    with no attribute word, keeps both."""
    from pvlff.inference.relevancy import attribute_gate, attribute_variants
    from pvlff.teachers.text import SentenceTextEncoder

    groups = {"colour": ["red", "blue", "green", "purple"], "size": ["small", "large"]}
    assert attribute_variants("the red chair", groups) == ["the blue chair", "the green chair", "the purple chair"]
    assert attribute_variants("a small Red chair", groups) == [
        "a large Red chair",
        "a small blue chair",
        "a small green chair",
        "a small purple chair",
    ]
    assert attribute_variants("the chair", groups) == []
    text = SentenceTextEncoder(None, "cpu", 8)
    feats = text.encode(["a red fabric chair", "a blue wooden chair"])
    for phrase, keep in (
        ("the red chair", [True, False]),
        ("the blue chair", [False, True]),
        ("the chair", [True, True]),
    ):
        variants = text.encode(attribute_variants(phrase, groups))
        assert attribute_gate(feats, text.encode([phrase])[0], variants).tolist() == keep, phrase
    absent = attribute_gate(
        feats, text.encode(["the green chair"])[0], text.encode(attribute_variants("the green chair", groups))
    )
    assert not absent.any()
    rule = PhraseRule(text.encode(["object"]), 10.0, 1.0, 0.0, None)
    rel, threshold = rule(
        feats, text.encode(["the red chair"])[0], text.encode(attribute_variants("the red chair", groups))
    )
    assert rel[0] >= threshold and rel[1] == 0.0  # the blue chair's relevancy is gated to nothing


def test_the_attribute_contrast_is_a_switch_of_the_relevancy_settings():
    from pvlff.inference.phrase_query import embed_variants

    class Words:  # a text side that embeds each word as its own axis
        dim = 64

        def encode_text(self, words):
            return np.eye(self.dim)[[hash(w) % self.dim for w in words]]

    cfg = compose_config("query", ["phrases=[x]"]).relevancy
    assert cfg.attribute_contrast  # on by default
    assert len(embed_variants(Words(), cfg, "the red chair")) == len(cfg.attributes.colour) - 1
    assert len(embed_variants(Words(), cfg, "the chair")) == 0
    cfg.attribute_contrast = False
    assert len(embed_variants(Words(), cfg, "the red chair")) == 0
