"""The field: output widths, the Table III switches, and what each head reads."""

from __future__ import annotations

import pytest
import torch

from pvlff.model.encoding import FrequencyEncoding, HashGridEncoding, HybridHashEncoding
from pvlff.model.field import PanopticField, spherical_harmonics, trunc_exp


def _hhe():
    return HybridHashEncoding(HashGridEncoding(4, 2, 10, 4, 32, 1e-2, "torch"), FrequencyEncoding(2))


def _field(
    feature_hhe: bool, decoupling: bool, semantic_dim: int, instance_dim: int, code_dim: int | None = None
) -> PanopticField:
    torch.manual_seed(0)
    small = {"width": 16, "hidden_layers": 1}
    hhe_2 = _hhe() if feature_hhe else None
    code_head = {"width": 8, "hidden_layers": 1}
    return PanopticField(
        _hhe(), hhe_2, 15, small, small, semantic_dim, code_dim, small, code_head, instance_dim, small, decoupling
    )


# the five switch combinations of Table III (slow-center is a loss switch)
ROWS = [
    (False, False, 384, 0),
    (False, False, 384, 8),
    (True, False, 384, 8),
    (True, False, 0, 8),
    (True, True, 384, 8),
]


@pytest.mark.parametrize(("feature_hhe", "decoupling", "semantic_dim", "instance_dim"), ROWS)
def test_every_table_row_builds_with_the_right_heads(feature_hhe, decoupling, semantic_dim, instance_dim):
    field = _field(feature_hhe, decoupling, semantic_dim, instance_dim)
    x, d = torch.rand(10, 3), torch.nn.functional.normalize(torch.randn(10, 3), dim=-1)
    out = field(x, d)
    assert out["sigma"].shape == (10,) and (out["sigma"] > 0).all()
    assert out["rgb"].shape == (10, 3) and ((out["rgb"] > 0) & (out["rgb"] < 1)).all()
    assert ("semantic_in" in out) == (semantic_dim > 0) and ("instance_in" in out) == (instance_dim > 0)
    if semantic_dim:
        assert out["semantic_in"].shape == (10, field.semantic_in_dim)
        assert field.semantic(out["semantic_in"]).shape == (10, semantic_dim)
    if instance_dim:
        assert field.instance(out["instance_in"]).shape == (10, instance_dim)
    assert (field.hhe_2 is not None) == feature_hhe


def test_a_coded_semantic_head_outputs_its_code_width():
    field = _field(True, True, 384, 8, code_dim=12)
    out = field(torch.rand(5, 3), torch.nn.functional.normalize(torch.randn(5, 3), dim=-1))
    assert field.semantic(out["semantic_in"]).shape == (5, 12) and field.semantic_dim == 384
    assert field.semantic[0].out_features == 8  # the code's own head, narrower than the teacher's width's
    assert _field(True, True, 384, 8).semantic[0].out_features == 16


def test_decoupled_semantics_read_the_reconstruction_branch_and_instances_the_feature_branch():
    field = _field(True, True, 384, 8)
    x, d = torch.rand(6, 3), torch.nn.functional.normalize(torch.randn(6, 3), dim=-1)
    out = field(x, d)
    field.zero_grad()
    field.instance(out["instance_in"]).sum().backward(retain_graph=True)
    assert field.hhe_1.grid.table.grad is None and field.hhe_2.grid.table.grad.abs().sum() > 0
    field.zero_grad()
    field.semantic(out["semantic_in"]).sum().backward()
    assert field.hhe_2.grid.table.grad is None and field.hhe_1.grid.table.grad.abs().sum() > 0


def test_shared_trunk_feeds_both_heads_from_the_feature_hhe():
    field = _field(True, False, 384, 8)
    out = field(torch.rand(6, 3), torch.nn.functional.normalize(torch.randn(6, 3), dim=-1))
    field.semantic(out["semantic_in"]).sum().backward()
    assert field.hhe_1.grid.table.grad is None and field.hhe_2.grid.table.grad.abs().sum() > 0


def test_decoupling_without_a_feature_hhe_is_refused():
    with pytest.raises(ValueError, match="feature_decoupling needs feature_hhe"):
        _field(False, True, 384, 8)


def test_spherical_harmonics_are_orthonormal_on_the_sphere():
    d = torch.nn.functional.normalize(torch.randn(200000, 3, dtype=torch.float64), dim=-1)
    sh = spherical_harmonics(d)
    gram = 4 * torch.pi * sh.T @ sh / len(d)
    torch.testing.assert_close(gram, torch.eye(16, dtype=torch.float64), atol=0.03, rtol=0)


def test_trunc_exp_clamps_its_gradient():
    x = torch.tensor([0.0, 30.0], requires_grad=True)
    trunc_exp(x).sum().backward()
    assert x.grad[0] == 1.0 and x.grad[1] == pytest.approx(torch.exp(torch.tensor(15.0)).item())
