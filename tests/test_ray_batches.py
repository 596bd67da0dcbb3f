"""Ray batches: groups inside and outside masks, teacher features, and refusals of bad caches."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch

from conftest import compose_config
from data_modules.ray_batches import RayBatchSampler, RaySettings
from data_modules.teacher_cache import CacheError, FeatureCache, MaskCache, scene_fingerprint
from pvlff.teachers.precompute import precompute

SETTINGS = RaySettings(3, 6, 16, "area", "outside", 0.95)


@pytest.fixture(scope="module")
def caches(small_scene_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("cache")
    cfg = compose_config("precompute", [f"data.reader.path={small_scene_dir}", f"cache_root={root}", "progress=false"])
    found = precompute(cfg)
    return FeatureCache(found["vl"]), MaskCache(found["instance"])


def test_groups_put_anchor_and_positive_inside_the_mask_and_negatives_outside(small_scene, caches):
    features, masks = caches
    sampler = RayBatchSampler(
        small_scene, features, masks, SETTINGS, small_scene.split["train"], scene_fingerprint(small_scene)
    )
    batch = sampler.sample(np.random.default_rng(0))
    r = 3 * 6 * 16
    assert batch["uv"].shape == (r, 2) and batch["rgb"].shape == (r, 3) and batch["teacher"].shape == (r, 384)
    assert set(batch["frame"].tolist()) <= set(small_scene.split["train"].tolist())
    pix = (batch["uv"].numpy() - 0.5).astype(int)[:, ::-1]
    frames = batch["frame"].numpy()
    for g, mask_id in enumerate(batch["mask_id"].numpy()):
        frame = frames[g * 16]
        local = mask_id - sampler.mask_offsets[frame]
        m = masks.frame(frame)[local]
        rows = pix[g * 16 : (g + 1) * 16]
        inside = m[rows[:, 0], rows[:, 1]]
        assert inside[:2].all() and not inside[2:].any()
        assert (frames[g * 16 : (g + 1) * 16] == frame).all()
    # colours and depth are those of the pixels
    np.testing.assert_allclose(
        batch["rgb"][0].numpy(), small_scene.rgb[frames[0], pix[0, 0], pix[0, 1]] / 255, atol=1e-6
    )
    assert batch["depth"][0].item() == pytest.approx(small_scene.depth[frames[0], pix[0, 0], pix[0, 1]])


def test_large_masks_are_chosen_more_often(small_scene, caches):
    features, masks = caches
    sampler = RayBatchSampler(
        small_scene,
        None,
        masks,
        RaySettings(1, 400, 3, "area", "outside", 0.95),
        np.array([0]),
        scene_fingerprint(small_scene),
    )
    ids = sampler.sample(np.random.default_rng(1))["mask_id"].numpy()
    areas = masks.frame(0).reshape(len(masks.packed(0)), -1).sum(1)
    chosen_area = areas[ids].mean()
    assert chosen_area > 1.5 * areas.mean()  # area-weighted choice


def test_uniform_mask_choice_ignores_area(small_scene, caches):
    _, masks = caches
    settings = RaySettings(1, 4000, 3, "uniform", "outside", 0.95)
    sampler = RayBatchSampler(small_scene, None, masks, settings, np.array([0]), scene_fingerprint(small_scene))
    ids = sampler.sample(np.random.default_rng(1))["mask_id"].numpy()
    areas = masks.frame(0).reshape(len(masks.packed(0)), -1).sum(1)
    usable = (areas >= 2) & (areas < small_scene.image_size[0] * small_scene.image_size[1])
    assert abs(areas[ids].mean() - areas[usable].mean()) < 0.15 * areas[usable].mean()


def test_negatives_can_stay_outside_every_mask_containing_the_chosen_one(small_scene, caches):
    _, masks = caches
    settings = RaySettings(1, 300, 16, "area", "outside_containing", 0.95)
    sampler = RayBatchSampler(small_scene, None, masks, settings, np.array([0]), scene_fingerprint(small_scene))
    batch = sampler.sample(np.random.default_rng(2))
    frame_masks = masks.frame(0).reshape(len(masks.packed(0)), -1)
    f = frame_masks.astype(np.float32)
    contains = (f @ f.T) >= 0.95 * f.sum(1)[:, None]  # [i, j]: i lies in j (and i in itself)
    pix = (batch["uv"].numpy() - 0.5).astype(int)[:, ::-1]
    flat = pix[:, 0] * small_scene.image_size[1] + pix[:, 1]
    nested_groups = 0
    for g, mask_id in enumerate(batch["mask_id"].numpy()):
        region = frame_masks[contains[mask_id]].any(0)  # the chosen mask and every mask containing it
        negatives = flat[g * 16 + 2 : (g + 1) * 16]
        if region.all():
            continue  # nothing lies outside: the sampler falls back to outside the chosen mask
        assert not region[negatives].any()
        nested_groups += contains[mask_id].sum() > 1
    assert nested_groups > 10  # the multiscale masks nest: the rule was exercised
    with pytest.raises(ValueError, match="data.rays.negatives must be outside or outside_containing"):
        RaySettings(1, 1, 3, "area", "inside", 0.95)


def test_teacher_feature_is_the_nearest_cell(small_scene, caches):
    features, masks = caches
    sampler = RayBatchSampler(small_scene, features, masks, SETTINGS, np.array([2]), scene_fingerprint(small_scene))
    batch = sampler.sample(np.random.default_rng(2))
    pix = (batch["uv"].numpy() - 0.5).astype(int)[:, ::-1]
    grid = features.frame(2)
    step = small_scene.image_size[0] // grid.shape[0]  # pixels per teacher cell (the teacher's downscale)
    assert step > 1 and small_scene.image_size[1] // grid.shape[1] == step
    for k in range(0, len(pix), 37):
        cell = grid[pix[k, 0] // step, pix[k, 1] // step]
        np.testing.assert_array_equal(batch["teacher"][k].numpy(), cell.astype(np.float32))


def test_frames_without_masks_give_plain_rays(small_scene, caches):
    features, masks = caches
    empty = copy.copy(masks)  # the same entry, but frame 0 has no masks
    empty.areas = lambda i: np.zeros(0, np.int64)
    sampler = RayBatchSampler(small_scene, None, empty, SETTINGS, np.array([0]), scene_fingerprint(small_scene))
    batch = sampler.sample(np.random.default_rng(3))
    assert (batch["mask_id"] == -1).all() and len(batch["uv"]) == 3 * 6 * 16


def test_a_mask_cache_without_a_single_mask_is_refused(small_scene, caches):
    features, masks = caches
    empty = copy.copy(masks)
    empty.meta = {**masks.meta, "masks_per_frame": [0] * small_scene.num_frames}
    with pytest.raises(CacheError, match=f"{masks.path}: no training frame has a mask"):
        RayBatchSampler(
            small_scene, features, empty, SETTINGS, small_scene.split["train"], scene_fingerprint(small_scene)
        )


def test_a_cache_of_another_scene_is_refused(small_scene, caches):
    features, masks = caches
    other = dataclasses.replace(small_scene, rgb=small_scene.rgb[::-1].copy())
    with pytest.raises(CacheError, match="computed for another scene"):
        RayBatchSampler(other, features, masks, SETTINGS, other.split["train"], scene_fingerprint(other))


def test_masks_of_the_wrong_size_are_refused(small_scene, caches):
    features, masks = caches
    wrong = copy.copy(masks)
    wrong.image_size = (10, 12)
    with pytest.raises(CacheError, match=r"masks are \(10, 12\), the scene's images \(36, 48\)"):
        RayBatchSampler(
            small_scene, features, wrong, SETTINGS, small_scene.split["train"], scene_fingerprint(small_scene)
        )


def test_ranks_share_the_rays_of_a_step_and_draw_different_ones(small_scene, caches):
    from data_modules.ray_batches import _Stream

    features, masks = caches
    sampler = RayBatchSampler(
        small_scene, features, masks, SETTINGS, small_scene.split["train"], scene_fingerprint(small_scene)
    )
    shared = sampler.share(3)
    assert shared.settings.images_per_step == 1 and sampler.settings.images_per_step == 3
    first, second = (next(iter(_Stream(shared, seed=0, rank=rank, start=0))) for rank in (0, 1))
    assert len(first["uv"]) == len(second["uv"]) == 6 * 16  # a third of the step's 3 * 6 * 16 rays each
    assert not torch.equal(first["uv"], second["uv"])
    with pytest.raises(ValueError, match="images_per_step=3 does not split over 2 ranks"):
        sampler.share(2)


def test_a_stream_started_at_a_step_gives_the_batches_an_uninterrupted_one_gives_there(small_scene, caches):
    from itertools import islice

    from torch.utils.data import DataLoader

    from data_modules.ray_batches import _Stream

    features, masks = caches
    sampler = RayBatchSampler(
        small_scene, features, masks, SETTINGS, small_scene.split["train"], scene_fingerprint(small_scene)
    )
    straight = list(islice(_Stream(sampler, seed=0, rank=0, start=0), 6))
    resumed = list(islice(_Stream(sampler, seed=0, rank=0, start=3), 3))
    workers = DataLoader(_Stream(sampler, seed=0, rank=0, start=3), batch_size=None, num_workers=2)
    by_workers = list(islice(workers, 3))  # workers 0, 1, 0 make steps 3, 4, 5
    for ours, theirs, loaded in zip(straight[3:], resumed, by_workers, strict=True):
        for key in ("frame", "uv", "mask_id", "teacher"):
            assert torch.equal(ours[key], theirs[key]) and torch.equal(ours[key], loaded[key])
    assert not torch.equal(straight[3]["uv"], straight[4]["uv"])
