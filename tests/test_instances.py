"""HDBSCAN instances: the tree of clusters, its levels, assignment, and saved clusters."""

from __future__ import annotations

import numpy as np
import pytest

from pvlff.inference.clustering import InstanceClusters, fit_clusters
from pvlff.inference.panoptic import (
    Denoising,
    class_share,
    denoise_majority,
    denoise_similarity,
    fuse,
    predict_labels,
    prompt_margin,
)
from pvlff.inference.prompts import Prompts


def nested_blobs(seed: int = 0) -> np.ndarray:
    """Two groups of two tight clusters each on the unit sphere of R^4 (1,000 points a cluster)."""
    rng = np.random.default_rng(seed)
    centres = np.array([[1, 0, 0, 0], [0.9, 0.3, 0, 0], [0, 0, 1, 0], [0, 0, 0.9, 0.3]], float)
    x = np.concatenate([c + 0.03 * rng.normal(size=(1000, 4)) for c in centres])
    return x / np.linalg.norm(x, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def clusters():
    return fit_clusters(nested_blobs(), 100, 10, "leaf", 0.0, {"test": 1})


def test_leaves_are_the_four_clusters_and_the_next_level_the_two_groups(clusters):
    x = nested_blobs()
    leaf = clusters.assign(x)
    assert len(clusters.centres) == 4 and clusters.levels == 2
    np.testing.assert_allclose(np.linalg.norm(clusters.centres, axis=1), 1, atol=1e-6)
    truth = np.repeat(np.arange(4), 1000)
    for level, groups in ((0, truth), (1, truth // 2)):
        seg = clusters.segments(leaf, level)
        # the segments are the true groups, up to numbering
        pairs = set(zip(seg.tolist(), groups.tolist(), strict=True))
        assert len(pairs) == len(set(groups.tolist())) == len(set(seg.tolist()))
    assert (clusters.segments(leaf, 5) == clusters.segments(leaf, 1)).all()  # never up to the root


def test_every_coarse_segment_is_a_union_of_finer_ones(clusters):
    leaf = clusters.assign(nested_blobs(1))
    for level in range(clusters.levels - 1):
        fine, coarse = clusters.segments(leaf, level), clusters.segments(leaf, level + 1)
        for segment in np.unique(fine):
            assert len(np.unique(coarse[fine == segment])) == 1


def test_saved_clusters_are_reused_only_with_the_same_settings(clusters, tmp_path):
    path = tmp_path / "last.clusters.npz"
    clusters.save(path)
    again = InstanceClusters.load(path, {"test": 1})
    np.testing.assert_array_equal(again.centres, clusters.centres)
    np.testing.assert_array_equal(again.parent, clusters.parent)
    assert InstanceClusters.load(path, {"test": 2}) is None
    assert InstanceClusters.load(tmp_path / "missing.npz", {"test": 1}) is None


def test_clustering_is_deterministic_and_refuses_too_few_points():
    a, b = (fit_clusters(nested_blobs(), 100, 10, "leaf", 0.0, {}) for _ in range(2))
    np.testing.assert_array_equal(a.centres, b.centres)
    with pytest.raises(ValueError, match="cannot form clusters"):
        fit_clusters(nested_blobs()[:150], 100, 10, "leaf", 0.0, {})


def test_majority_and_similarity_denoising_inside_instances():
    semantic = np.array([1, 1, 2, 3, 3, 3])
    instance = np.array([7, 7, 7, 9, 9, 9])
    np.testing.assert_array_equal(denoise_majority(semantic, instance), [1, 1, 1, 3, 3, 3])
    sims = np.array([[0.9, 0.1], [0.2, 0.3], [0.1, 0.2], [0.0, 1.0]])
    # instance 4 (rows 0-2): mean similarity [0.4, 0.2] -> prompt 0, although two rows prefer 1
    np.testing.assert_array_equal(denoise_similarity(sims, np.array([4, 4, 4, 5])), [0, 0, 0, 1])


def test_thing_scope_denoises_thing_pixels_and_leaves_stuff_alone():
    # classes: 0 void, 1 wall, 2 floor (stuff), 3 chair, 4 bed (things); a prompt for each of 1-4
    prompts = Prompts(["wall", "floor", "chair", "bed"], np.array([1, 2, 3, 4]), np.eye(4, dtype=np.float32))
    things = np.array([False, False, False, True, True])
    # instance 7: a chair (4 pixels, one read as a bed) that also took 2 wall pixels;
    # instance 8: floor (4 pixels) and one stray pixel read as a chair
    raw_prompt = np.array([0, 0, 2, 2, 2, 3, 1, 1, 1, 1, 2])
    similarity = np.eye(4)[raw_prompt] * 0.5 + 0.1
    segments = np.array([7, 7, 7, 7, 7, 7, 8, 8, 8, 8, 8])
    every = predict_labels(prompts, similarity, segments, Denoising("majority", "all", 1.0, None), 0, things)
    np.testing.assert_array_equal(every.semantic, [1, 1, 3, 3, 3, 4, 2, 2, 2, 2, 3])
    np.testing.assert_array_equal(every.denoised, [3, 3, 3, 3, 3, 3, 2, 2, 2, 2, 2])  # the wall became chair
    for method in ("majority", "similarity"):  # scope things: the wall stays wall, the stray pixel floor
        guarded = predict_labels(prompts, similarity, segments, Denoising(method, "things", 1.0, None), 0, things)
        np.testing.assert_array_equal(guarded.denoised, [1, 1, 3, 3, 3, 3, 2, 2, 2, 2, 2], err_msg=method)
    with pytest.raises(ValueError, match="denoise.scope"):
        Denoising("majority", "stuff", 1.0, None)
    with pytest.raises(ValueError, match="denoise.method must be"):
        Denoising("vote", "all", 1.0, None)


def test_a_class_that_holds_a_large_share_of_an_instance_keeps_its_pixels():
    prompts = Prompts(["wall", "floor", "chair", "bed"], np.array([1, 2, 3, 4]), np.eye(4, dtype=np.float32))
    things = np.array([False, False, False, True, True])
    # instance 7: a chair (3 pixels) merged with a bed (2 pixels): shares 0.6 and 0.4;
    # instance 8: floor (4 pixels) and one stray chair pixel: shares 0.8 and 0.2
    raw_prompt = np.array([2, 2, 2, 3, 3, 1, 1, 1, 1, 2])
    similarity = np.eye(4)[raw_prompt] * 0.5 + 0.1
    segments = np.array([7, 7, 7, 7, 7, 8, 8, 8, 8, 8])
    shares = class_share(np.array([1, 3, 3, 3, 4, 4]), np.array([5, 9, 9, 9, 9, 9]))
    np.testing.assert_allclose(shares, [1.0, 0.6, 0.6, 0.6, 0.4, 0.4])
    for share, expected in (
        (1.0, [3, 3, 3, 3, 3, 2, 2, 2, 2, 2]),  # every pixel takes its instance's class: the bed became chair
        (0.3, [3, 3, 3, 4, 4, 2, 2, 2, 2, 2]),  # the bed keeps its pixels, the stray chair pixel joins the floor
        (0.1, [3, 3, 3, 4, 4, 2, 2, 2, 2, 3]),  # every class keeps its pixels: the raw classes
    ):
        pred = predict_labels(prompts, similarity, segments, Denoising("majority", "all", share, None), 0, things)
        np.testing.assert_array_equal(pred.denoised, expected, err_msg=str(share))
    with pytest.raises(ValueError, match="min_share"):
        Denoising("majority", "all", 1.5, None)


def test_a_stuff_pixel_the_field_is_sure_of_keeps_its_class():
    prompts = Prompts(["wall", "floor", "chair", "bed"], np.array([1, 2, 3, 4]), np.eye(4, dtype=np.float32))
    things = np.array([False, False, False, True, True])
    # one chair's instance: four chair pixels, a floor pixel the field is sure of (margin 0.5),
    # one it is not (floor 0.40 against chair 0.38: margin 0.02) and a bed pixel it is sure of
    similarity = np.array(
        [[0.0, 0.0, 0.9, 0.1]] * 4 + [[0.0, 0.6, 0.1, 0.0], [0.0, 0.40, 0.38, 0.0], [0.0, 0.0, 0.1, 0.7]],
        dtype=np.float32,
    )
    segments = np.full(7, 7)
    np.testing.assert_allclose(prompt_margin(similarity), [0.8] * 4 + [0.5, 0.02, 0.6], atol=1e-6)
    for margin, expected in (
        (None, [3, 3, 3, 3, 3, 3, 3]),  # the published vote: every pixel becomes chair
        (0.1, [3, 3, 3, 3, 2, 3, 3]),  # the sure floor pixel stays floor; the unsure one and the thing take the vote
        (0.01, [3, 3, 3, 3, 2, 2, 3]),  # both floor pixels are sure enough; the bed pixel is a thing: voted
    ):
        pred = predict_labels(prompts, similarity, segments, Denoising("majority", "all", 1.0, margin), 0, things)
        np.testing.assert_array_equal(pred.denoised, expected, err_msg=str(margin))
    # relative to the leads themselves: the same decisions when every similarity is squeezed to a
    # CLIP-like range (x 0.05), where the cosine margin 0.1 keeps nothing
    squeezed = 0.05 * similarity
    for quantile, expected in ((0.6, [3, 3, 3, 3, 2, 3, 3]), (0.0, [3, 3, 3, 3, 2, 2, 3])):
        for sims in (similarity, squeezed):
            rule = Denoising("majority", "all", 1.0, quantile, "quantile")
            np.testing.assert_array_equal(predict_labels(prompts, sims, segments, rule, 0, things).denoised, expected)
    cosine = predict_labels(prompts, squeezed, segments, Denoising("majority", "all", 1.0, 0.1), 0, things)
    assert (cosine.denoised == 3).all()
    with pytest.raises(ValueError, match="stuff_margin"):
        Denoising("majority", "all", 1.0, 3.0)
    with pytest.raises(ValueError, match="denoise.stuff_margin must be null or a quantile in \\[0, 1\\]"):
        Denoising("majority", "all", 1.0, 1.5, "quantile")
    with pytest.raises(ValueError, match="denoise.stuff_margin_unit must be one of"):
        Denoising("majority", "all", 1.0, 0.1, "spread")


def test_fusion_keeps_instances_on_things_only():
    things = np.array([False, False, True])
    out = fuse(np.array([1, 2, 2, -1]), np.array([5, 6, 7, 8]), things)
    np.testing.assert_array_equal(out, [0, 6, 7, 0])


def test_excess_of_mass_selects_the_groups_where_leaf_selects_their_parts():
    rng = np.random.default_rng(0)
    centres = np.array([[1, 0, 0, 0], [1, 0.15, 0, 0], [0, 0, 1, 0], [0, 0, 1, 0.15]], float)
    x = np.concatenate([c + 0.03 * rng.normal(size=(1000, 4)) for c in centres])
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    leaf, eom = (fit_clusters(x, 100, 100, selection, 0.0, {}) for selection in ("leaf", "eom"))
    assert len(leaf.centres) == 4 and len(eom.centres) == 2
    # each selected group is the tree node whose children are two of the leaves
    assert sorted(eom.leaf_node.tolist()) == sorted(set(leaf.parent[leaf.leaf_node].tolist()))
    truth = np.repeat(np.arange(4), 1000) // 2
    pairs = set(zip(eom.segments(eom.assign(x), 0).tolist(), truth.tolist(), strict=True))
    assert len(pairs) == 2
    with pytest.raises(ValueError, match="instances.selection must be leaf or eom"):
        fit_clusters(x, 100, 100, "dbscan", 0.0, {})


def test_epsilon_keeps_one_cluster_for_what_splits_at_a_short_distance_and_parts_the_rest():
    rng = np.random.default_rng(0)
    # one object whose halves split at a short feature distance, and two objects far from it
    centres = np.array([[1, 0, 0, 0], [1, 0.08, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0]], float)
    x = np.concatenate([c + 0.02 * rng.normal(size=(1000, 4)) for c in centres])
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    leaves = fit_clusters(x, 100, 10, "leaf", 0.0, {})
    merged = fit_clusters(x, 100, 10, "leaf", 0.05, {})
    assert len(leaves.centres) == 4 and len(merged.centres) == 3
    # the kept cluster is the tree node above the two halves' leaves
    halves = leaves.assign(np.array([[1, 0, 0, 0], [1, 0.08, 0, 0]]) / np.array([[1], [np.hypot(1, 0.08)]]))
    assert leaves.parent[leaves.leaf_node[halves[0]]] == leaves.parent[leaves.leaf_node[halves[1]]]
    assert set(leaves.parent[leaves.leaf_node[halves]].tolist()) <= set(merged.leaf_node.tolist())
    truth = np.repeat([0, 0, 1, 2], 1000)
    pairs = set(zip(merged.segments(merged.assign(x), 0).tolist(), truth.tolist(), strict=True))
    assert len(pairs) == 3  # the halves one instance, the far objects one each
    with pytest.raises(ValueError, match="instances.epsilon must be >= 0"):
        fit_clusters(x, 100, 10, "leaf", -0.1, {})


def test_the_tree_shows_its_own_epsilon_between_an_objects_pieces_and_the_objects():
    from pvlff.inference.clustering import TreeEpsilon, split_distances, tree_epsilon

    assert tree_epsilon(np.array([0.01, 0.02, 0.03, 0.04, 0.05]), 0.5) == pytest.approx(0.03)
    assert tree_epsilon(np.array([0.01, 0.02, 0.03, 0.04, 0.05]), 0.0) == pytest.approx(0.01)
    assert tree_epsilon(np.array([]), 0.3) == 0.0
    # read from the tree, the epsilon keeps the halves of the first object one, as a fixed 0.05 does
    rng = np.random.default_rng(0)
    centres = np.array([[1, 0, 0, 0], [1, 0.08, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0]], float)
    x = np.concatenate([c + 0.02 * rng.normal(size=(1000, 4)) for c in centres])
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    tree = fit_clusters(x, 100, 10, "leaf", TreeEpsilon(0.5), {})
    fixed = fit_clusters(x, 100, 10, "leaf", 0.05, {})
    assert len(tree.centres) == len(fixed.centres) == 3 and 0 < tree.epsilon
    every = fit_clusters(x, 100, 10, "leaf", 0.0, {})
    import hdbscan

    condensed = hdbscan.HDBSCAN(min_cluster_size=100, min_samples=10).fit(x).condensed_tree_.to_numpy()
    distances = split_distances(condensed)
    assert (np.diff(distances) >= 0).all() and len(distances) == len(every.centres) - 1  # a binary tree of 4 leaves
    assert distances[0] < tree.epsilon < distances[-1]
