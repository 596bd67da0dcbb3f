"""The hash-grid encoding against a slow, obviously-correct reference (values and gradients)."""

from __future__ import annotations

import itertools
import math

import pytest
import torch

from pvlff.encoding import FrequencyEncoding, HashGridEncoding, HybridHashEncoding, level_resolutions


def reference_encode(enc: HashGridEncoding, x: torch.Tensor, table_size: int) -> torch.Tensor:
    """Point by point, level by level, corner by corner, with autograd doing the backward."""
    rows = []
    T = [min(table_size, (r + 1) ** 3) for r in enc.resolutions]
    offsets = [sum(T[:level]) for level in range(len(T))]
    for p in range(len(x)):
        feats = []
        for level, res in enumerate(enc.resolutions):
            pos = [float(v) * (res - 1) for v in x[p].clamp(0, 1)]
            base = [math.floor(v) for v in pos]
            acc = torch.zeros(enc.features_per_level, dtype=enc.table.dtype)
            for bits in itertools.product((0, 1), repeat=3):
                corner = [base[i] + bits[i] for i in range(3)]
                weight = 1.0
                for i in range(3):
                    f = pos[i] - base[i]
                    weight *= f if bits[i] else 1 - f
                if (res + 1) ** 3 <= table_size:  # the whole grid fits: index it densely
                    index = corner[0] + (res + 1) * (corner[1] + (res + 1) * corner[2])
                else:
                    index = (corner[0] * 1) ^ (corner[1] * 2654435761) ^ (corner[2] * 805459861)
                acc = acc + weight * enc.table[offsets[level] + index % T[level]]
            feats.append(acc)
        rows.append(torch.cat(feats))
    return torch.stack(rows)


@pytest.fixture
def encoding():
    torch.manual_seed(0)
    # 6 levels from 4 to 96: the coarse ones dense, the fine ones hashed into 2^10 entries
    return HashGridEncoding(6, 2, 10, 4, 96, init_scale=0.5).double()


def test_resolutions_grow_geometrically_to_the_finest():
    res = level_resolutions(16, 16, 1024)
    assert res[0] == 16 and abs(res[-1] - 1024) <= 1
    ratios = [b / a for a, b in zip(res[:-1], res[1:], strict=True)]
    assert max(ratios) - min(ratios) < 0.05


def test_values_match_the_reference(encoding):
    x = torch.rand(40, 3, dtype=torch.float64)
    x[0] = 0.0
    x[1] = 1.0  # the far corner of the grid
    assert 0 < encoding.dense_levels < 6  # both index paths are exercised
    torch.testing.assert_close(encoding(x), reference_encode(encoding, x, 2**10))


def test_gradients_match_the_reference(encoding):
    x = torch.rand(25, 3, dtype=torch.float64)
    upstream = torch.randn(25, encoding.out_dim, dtype=torch.float64)
    (encoding(x) * upstream).sum().backward()
    fast = encoding.table.grad.clone()
    encoding.table.grad = None
    (reference_encode(encoding, x, 2**10) * upstream).sum().backward()
    torch.testing.assert_close(fast, encoding.table.grad)
    assert fast.abs().sum() > 0


def test_gradcheck_of_the_custom_backward(encoding):
    x = torch.rand(6, 3, dtype=torch.float64)
    idx, w = encoding.indices_and_weights(x)
    from pvlff.encoding import _GatherInterpolate

    table = encoding.table.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda t: _GatherInterpolate.apply(t, idx, w), (table,))


def test_interpolation_is_continuous_across_cells(encoding):
    x = torch.full((2, 3), 0.37, dtype=torch.float64)
    x[1] += 1e-9
    out = encoding(x)
    assert (out[0] - out[1]).abs().max() < 1e-6


def test_hybrid_encoding_width_is_reported():
    hhe = HybridHashEncoding(HashGridEncoding(16, 2, 12, 16, 512, 1e-4), FrequencyEncoding(2))
    assert hhe.out_dim == 44  # 16 x 2 hash features + 3 x 2 x 2 frequency features, as published
    assert hhe(torch.rand(7, 3)).shape == (7, 44)
