"""Losses on hand-built inputs; the EMA copy and the slow mask centres."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from conftest import TINY, compose_config
from pvlff.model.field import build_field
from pvlff.model.losses import contrastive_loss, depth_loss, depth_weights, rgb_loss, semantic_loss, slow_center_loss
from pvlff.model.slow_center import EmaCopy, MaskCentres


def test_contrastive_loss_by_hand():
    a = torch.tensor([1.0, 0.0])
    p = torch.tensor([1.0, 0.0])  # cos 1
    n1, n2 = torch.tensor([0.0, 1.0]), torch.tensor([-1.0, 0.0])  # cos 0 and -1
    loss = contrastive_loss(torch.stack([a, p, n1, n2])[None], temperature=0.1, anchors_only=True)
    expected = -math.log(math.exp(10) / (math.exp(10) + math.exp(0) + math.exp(-10)))
    assert abs(loss.item() - expected) < 1e-6


def test_contrastive_loss_prefers_anchors_near_their_positive_and_moves_only_anchors():
    torch.manual_seed(0)
    good = torch.randn(8, 16, 4)
    good[:, 1] = good[:, 0] + 0.01 * torch.randn(8, 4)  # positives next to the anchors
    bad = good.clone()
    bad[:, 1] = -good[:, 0]  # positives opposite the anchors
    assert contrastive_loss(good, 0.1, True) < contrastive_loss(bad, 0.1, True)
    groups = good.clone().requires_grad_(True)
    contrastive_loss(groups, 0.1, True).backward()
    assert groups.grad[:, 0].abs().sum() > 0 and groups.grad[:, 1:].abs().sum() == 0  # detached


def test_contrastive_loss_on_every_ray_pulls_the_positive_and_pushes_the_negatives():
    torch.manual_seed(0)
    groups = torch.nn.functional.normalize(torch.randn(8, 16, 4), dim=-1).requires_grad_(True)
    loss = contrastive_loss(groups, 0.1, anchors_only=False)
    assert loss == contrastive_loss(groups, 0.1, anchors_only=True)  # the same value, more gradient
    loss.backward()
    anchor, grad = groups.detach()[:, 0], groups.grad
    # a step against the gradient brings the positive towards the anchor, each negative away
    assert ((grad[:, 1] * anchor).sum(-1) < 0).all()
    assert ((grad[:, 2:] * anchor[:, None]).sum(-1) > 0).all()


def test_slow_center_loss_is_zero_at_the_centre_and_grows_away():
    a = torch.tensor([[3.0, 4.0]])
    assert slow_center_loss(a, a * 2).item() < 1e-6
    far = slow_center_loss(a, torch.tensor([[-4.0, 3.0]]))  # orthogonal
    assert abs(far.item() - (0.2 + 1.4 + 1.0)) < 1e-6  # |(0.6,0.8) - (-0.8,0.6)|_1 + (1 - 0)


def test_depth_loss_skips_invalid_depth():
    pred = torch.tensor([1.0, 2.0, 3.0, 4.0])
    target = torch.tensor([1.5, 0.0, float("nan"), 3.0])
    assert depth_loss(pred, target, 0.01).item() == 0.75  # mean of 0.5 and 1.0
    assert depth_loss(pred, torch.zeros(4), 0.01).item() == 0.0


def test_semantic_and_rgb_losses():
    assert semantic_loss(torch.zeros(2, 4), torch.ones(2, 4)).item() == 1.0
    assert rgb_loss(torch.zeros(3, 3), torch.full((3, 3), 0.5)).item() == 0.25


def test_near_rays_weigh_more_in_the_semantic_term_and_power_0_is_the_published_loss():
    depth = torch.tensor([1.0, 2.0, 4.0, 0.0, float("nan")])  # two rays without a depth take the median, 2
    assert depth_weights(depth, 0.01, 0.0) is None and depth_weights(torch.zeros(3), 0.01, 1.0) is None
    weights = depth_weights(depth, 0.01, 1.0)
    torch.testing.assert_close(weights, torch.tensor([1.0, 0.5, 0.25, 0.5, 0.5]) / 0.55)
    assert weights.mean().item() == pytest.approx(1.0)
    pred, teacher = torch.zeros(5, 2), torch.tensor([[1.0, 1.0], *[[0.0, 0.0]] * 4])
    # the near ray's error counts more than under equal weights
    assert semantic_loss(pred, teacher, weights).item() > semantic_loss(pred, teacher).item() == pytest.approx(0.2)


def test_ema_copy_follows_slowly_and_only_the_parts_it_follows():
    live = nn.Sequential(nn.Linear(2, 2), nn.Linear(2, 2))
    ema = EmaCopy(live, decay=0.9, follow=("1",))
    start = [layer.weight.clone() for layer in ema.module]
    with torch.no_grad():
        for layer in live:
            layer.weight.add_(1.0)
    ema.update(live)
    torch.testing.assert_close(ema.module[1].weight, start[1] + 0.1)
    torch.testing.assert_close(ema.module[0].weight, start[0])  # not followed: as copied
    assert not any(p.requires_grad for p in ema.parameters())


def test_the_instance_branch_names_what_the_instance_head_reads():
    for feature_hhe in (True, False):
        overrides = [*TINY, f"model.feature_hhe={feature_hhe}", f"model.feature_decoupling={feature_hhe}"]
        model = compose_config("train", overrides).model
        field = build_field(model, 2.0, 4)
        x = torch.rand(5, 3)
        names, params = zip(*field.named_parameters(), strict=True)
        grads = torch.autograd.grad(field.instance(field.instance_trunk(x)).sum(), params, allow_unused=True)
        used = {n for n, g in zip(names, grads, strict=True) if g is not None}
        assert {n.split(".")[0] for n in used} == set(field.instance_branch)


def test_mask_centres_start_at_the_first_mean_then_move_with_momentum():
    centres = MaskCentres(num_masks=5, dim=2, momentum=0.75)
    centres.update(torch.tensor([3, 3]), torch.tensor([[1.0, 0.0], [1.0, 0.0]]))
    c, seen = centres.lookup(torch.tensor([3, 1]))
    assert seen.tolist() == [True, False]
    torch.testing.assert_close(c[0], torch.tensor([1.0, 0.0]))
    centres.update(torch.tensor([3]), torch.tensor([[0.0, 2.0]]))
    torch.testing.assert_close(centres.lookup(torch.tensor([3]))[0][0], torch.tensor([0.75, 0.25]))
