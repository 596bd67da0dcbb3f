"""The hash-grid encoding against a slow, obviously-correct reference (values and gradients)."""

from __future__ import annotations

import copy
import itertools
import math
import os
import shutil
import subprocess
import sys

import pytest
import torch

from conftest import compose_config
from pvlff.config import config_dir
from pvlff.model import native
from pvlff.model.encoding import FrequencyEncoding, HashGridEncoding, HybridHashEncoding, level_scales


def reference_encode(enc: HashGridEncoding, x: torch.Tensor, table_size: int, base: int, finest: int) -> torch.Tensor:
    """Point by point, level by level, corner by corner (tiny-cuda-nn's grid), with autograd
    doing the backward."""
    levels = enc.levels
    # tiny-cuda-nn: scale = exp2f(level * log2(per_level_scale)) * base - 1, all in float32
    log2_growth = torch.tensor(math.log2((finest / base) ** (1 / (levels - 1))), dtype=torch.float32)
    f32 = [
        torch.exp2(torch.tensor(float(level), dtype=torch.float32) * log2_growth) * base - 1 for level in range(levels)
    ]
    scales = [float(sc) for sc in f32]
    res = [math.ceil(sc) + 1 for sc in scales]
    rows_per_level = [min(math.ceil(r**3 / 8) * 8, table_size) for r in res]
    offsets = [sum(rows_per_level[:level]) for level in range(levels)]
    rows = []
    for p in range(len(x)):
        feats = []
        for level in range(levels):
            pos = [float(v) * scales[level] + 0.5 for v in x[p].clamp(0, 1)]
            base_corner = [math.floor(v) for v in pos]
            acc = torch.zeros(enc.features_per_level, dtype=enc.table.dtype)
            for bits in itertools.product((0, 1), repeat=3):
                corner = [base_corner[i] + bits[i] for i in range(3)]
                weight = 1.0
                for i in range(3):
                    f = pos[i] - base_corner[i]
                    weight *= f if bits[i] else 1 - f
                r = res[level]
                if r**3 <= table_size:  # the whole grid fits: index it densely
                    index = corner[0] + r * (corner[1] + r * corner[2])
                else:
                    index = (corner[0] * 1) ^ (corner[1] * 2654435761) ^ (corner[2] * 805459861)
                acc = acc + weight * enc.table[offsets[level] + index % rows_per_level[level]]
            feats.append(acc)
        rows.append(torch.cat(feats))
    return torch.stack(rows)


@pytest.fixture
def encoding():
    torch.manual_seed(0)
    # 6 levels from 4 to 96: the coarse ones dense, the fine ones hashed into 2^10 entries
    return HashGridEncoding(6, 2, 10, 4, 96, init_scale=0.5, backend="torch").double()


def test_resolutions_grow_geometrically_to_the_finest():
    res = (level_scales(16, 16, 1024) + 1).tolist()
    assert res[0] == pytest.approx(16) and res[-1] == pytest.approx(1024, rel=1e-5)
    ratios = [b / a for a, b in zip(res[:-1], res[1:], strict=True)]
    assert max(ratios) - min(ratios) < 1e-4


def test_values_match_the_reference(encoding):
    x = torch.rand(40, 3, dtype=torch.float64)
    x[0] = 0.0
    x[1] = 1.0  # the far corner of the grid
    assert 0 < encoding.dense_levels < 6  # both index paths are exercised
    torch.testing.assert_close(encoding(x), reference_encode(encoding, x, 2**10, 4, 96))


def test_gradients_match_the_reference(encoding):
    x = torch.rand(25, 3, dtype=torch.float64)
    upstream = torch.randn(25, encoding.out_dim, dtype=torch.float64)
    (encoding(x) * upstream).sum().backward()
    fast = encoding.table.grad.clone()
    encoding.table.grad = None
    (reference_encode(encoding, x, 2**10, 4, 96) * upstream).sum().backward()
    torch.testing.assert_close(fast, encoding.table.grad)
    assert fast.abs().sum() > 0


def test_gradcheck_of_the_custom_backward(encoding):
    x = torch.rand(6, 3, dtype=torch.float64)
    idx, w = encoding.indices_and_weights(x)
    from pvlff.model.encoding import _GatherInterpolate

    table = encoding.table.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda t: _GatherInterpolate.apply(t, idx, w), (table,))


def test_interpolation_is_continuous_across_cells(encoding):
    x = torch.full((2, 3), 0.37, dtype=torch.float64)
    x[1] += 1e-9
    out = encoding(x)
    assert (out[0] - out[1]).abs().max() < 1e-6


def test_hybrid_encoding_width_is_reported():
    hhe = HybridHashEncoding(HashGridEncoding(16, 2, 12, 16, 512, 1e-4, "torch"), FrequencyEncoding(2))
    assert hhe.out_dim == 44  # 16 x 2 hash features + 3 x 2 x 2 frequency features, as published
    assert hhe(torch.rand(7, 3)).shape == (7, 44)


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend must be one of"):
        HashGridEncoding(4, 2, 10, 4, 32, 1e-2, "cuda")


def _hhe_layouts() -> list:
    """(name, levels, features, log2 table size, base resolution) of every grid in conf/model/hhe."""
    out = []
    for path in sorted((config_dir() / "model" / "hhe").glob("*.yaml")):
        g = compose_config("train", [f"model/hhe@model.hhe_1={path.stem}"]).model.hhe_1.grid
        out.append((path.stem, g.levels, g.features_per_level, g.log2_table_size, g.base_resolution))
    return out


# only a missing tool skips it: a kernel that fails to build fails the test
@pytest.mark.skipif(
    not (shutil.which(os.environ.get("CXX", "c++")) and shutil.which("ninja")), reason="no C++ compiler or ninja here"
)
@pytest.mark.parametrize("layout", _hhe_layouts(), ids=lambda layout: layout[0])
@pytest.mark.parametrize("finest", [256, 2048])  # a room's finest grids, coarse and fine
def test_the_compiled_grid_matches_the_torch_path_on_every_configured_layout(layout, finest):
    _, levels, features, log2_table, base = layout
    torch.manual_seed(0)
    enc = HashGridEncoding(levels, features, log2_table, base, finest, init_scale=0.5, backend="cpp")
    assert 0 < enc.dense_levels < levels  # both dense and hashed levels are exercised
    x = torch.cat([torch.rand(5000, 3), torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [-0.2, 0.5, 1.3]])])
    upstream = torch.randn(len(x), enc.out_dim)
    results = []
    for encode in (enc, enc.reference):
        enc.table.grad = None
        out = encode(x)
        (out * upstream).sum().backward()
        results.append((out.detach(), enc.table.grad.clone()))
    (fast, fast_grad), (ref, ref_grad) = results
    torch.testing.assert_close(fast, ref, atol=1e-6, rtol=1e-5)  # same cells, weights and rows
    torch.testing.assert_close(fast_grad, ref_grad, atol=1e-5, rtol=1e-4)  # sums in another order
    assert fast_grad.abs().sum() > 0
    torch.testing.assert_close(copy.deepcopy(enc)(x), fast)  # the slow-center EMA branch is a deep copy


def test_the_compiled_kernel_runs_its_loops_on_torchs_threads():
    # a build without OpenMP runs at::parallel_for on one thread, at half the speed on 2 cores
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        assert native.hash_grid_kernels().loop_threads(8) == 2
        torch.set_num_threads(1)
        assert native.hash_grid_kernels().loop_threads(8) == 1
    finally:
        torch.set_num_threads(threads)


def test_auto_falls_back_to_torch_with_a_warning_and_cpp_says_what_is_missing(monkeypatch):
    native.hash_grid_kernels.cache_clear()
    monkeypatch.setattr(native.shutil, "which", lambda tool: None if tool == "ninja" else "/usr/bin/" + tool)
    try:
        with pytest.raises(native.NativeBuildError, match="'ninja' was not found"):
            HashGridEncoding(4, 2, 10, 4, 32, 1e-2, "cpp")
        with pytest.warns(UserWarning, match="slower torch path"):
            enc = HashGridEncoding(4, 2, 10, 4, 32, 1e-2, "auto")
        x = torch.rand(10, 3)
        torch.testing.assert_close(enc(x), enc.reference(x))
    finally:
        native.hash_grid_kernels.cache_clear()


def _tcnn_importable() -> bool:
    try:
        import tinycudann  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


@pytest.mark.skipif(_tcnn_importable(), reason="tiny-cuda-nn is installed here")
def test_the_tcnn_backend_without_tiny_cuda_nn_says_what_is_missing():
    with pytest.raises(ImportError, match="tiny-cuda-nn"):
        HashGridEncoding(4, 2, 10, 4, 32, 1e-2, "tcnn")


@pytest.mark.skipif(not (torch.cuda.is_available() and _tcnn_importable()), reason="needs CUDA and tiny-cuda-nn")
@pytest.mark.parametrize("features", [2, 4])
def test_tcnn_and_pvlff_agree_on_values_and_gradients(features):
    torch.manual_seed(0)
    enc = HashGridEncoding(8, features, 14, 16, 256, init_scale=0.5, backend="tcnn").cuda()
    assert 0 < enc.dense_levels < 8
    x = torch.rand(20000, 3, device="cuda")
    upstream = torch.randn(20000, enc.out_dim, device="cuda")
    outputs, grads = [], []
    for points in (x, x.cpu()):  # tiny-cuda-nn on the GPU, pvlff's own path on the CPU
        enc.table.grad = None
        out = enc.to(points.device)(points)
        (out * upstream.to(points.device)).sum().backward()
        outputs.append(out.detach().cpu())
        grads.append(enc.table.grad.cpu())
    torch.testing.assert_close(outputs[0], outputs[1], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(grads[0], grads[1], atol=1e-3, rtol=1e-3)
    assert grads[1].abs().sum() > 0


def test_a_build_lock_left_by_a_killed_build_does_not_stop_the_next_load(tmp_path):
    # the kernel as this machine built it, in an extensions folder of its own, with the lock file
    # torch leaves when a process is killed while building: the next process loads, not waits
    native.hash_grid_kernels()
    built = native.build_directory()
    name = built.name
    shutil.copytree(built, tmp_path / name, symlinks=True)
    (tmp_path / name / "lock").touch()
    load = "from pvlff.model.native import hash_grid_kernels; hash_grid_kernels()"
    env = {**os.environ, "TORCH_EXTENSIONS_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", load], env=env, timeout=300, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert not (tmp_path / name / "lock").exists()
