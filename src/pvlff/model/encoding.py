"""Encodings of 3D points normalised to [0, 1]^3: a multiresolution hash grid, a low-frequency
positional encoding, and their concatenation (the paper's hybrid hash encoding, HHE).

The hash grid has three implementations of one function on one table (level-major, each level
at its own offset): a compiled CPU kernel (csrc/hash_grid.cpp, the fastest on CPU), tiny-cuda-nn
for CUDA inputs, and the pure-torch reference, which runs anywhere. The torch path computes all
corner indices and trilinear weights in one vectorised pass, one gather, and a hand-written
backward that accumulates gradients with weighted bincounts instead of autograd's per-corner
gathers; corner-major [8, L, P] layouts keep every elementwise op on long contiguous rows
(broadcasting over trailing size-2 axes was 3x slower here). Gradients flow to the table, not
to the input points (poses are not optimised).
"""

from __future__ import annotations

import math
import warnings

import torch
from torch import nn

from pvlff.model.native import NativeBuildError, hash_grid_kernels

BACKENDS = ("auto", "torch", "cpp", "tcnn")

_PRIMES = (1, 2654435761, 805459861)


def growth_factor(levels: int, base_resolution: int, finest_resolution: int) -> float:
    """instant-ngp's per-level scale: resolutions grow by it from base to finest."""
    if levels == 1:
        return 1.0
    return math.exp((math.log(finest_resolution) - math.log(base_resolution)) / (levels - 1))


def level_scales(levels: int, base_resolution: int, finest_resolution: int) -> torch.Tensor:
    """[L] float32 scale of each level, base * growth^l - 1, in tiny-cuda-nn's float32 arithmetic
    (so that both backends place the same cells)."""
    log2_growth = torch.tensor(math.log2(growth_factor(levels, base_resolution, finest_resolution)))
    return torch.exp2(torch.arange(levels, dtype=torch.float32) * log2_growth) * base_resolution - 1.0


class _GatherInterpolate(torch.autograd.Function):
    """out[l, p] = sum_c w[c, l, p] * table[idx[c, l, p]], with a bincount backward."""

    @staticmethod
    @torch.amp.custom_fwd(
        device_type="cuda", cast_inputs=torch.float32
    )  # fp32 under autocast: tables lose detail in bf16
    def forward(ctx, table: torch.Tensor, idx: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        # table [E, F], idx [8, L, P] int64, w [8, L, P] -> [L, P, F]
        feats = table.index_select(0, idx.reshape(-1)).view(*idx.shape, table.shape[1])
        ctx.save_for_backward(idx, w)
        ctx.table_rows = table.shape[0]
        ctx.saved_table = table.detach() if ctx.needs_input_grad[2] else None
        return torch.einsum("clpf,clp->lpf", feats, w)

    @staticmethod
    @torch.amp.custom_bwd(device_type="cuda")
    def backward(ctx, grad_out: torch.Tensor):
        idx, w = ctx.saved_tensors
        grad = (grad_out.unsqueeze(0) * w.unsqueeze(-1)).reshape(-1, grad_out.shape[-1])  # [8 L P, F]
        rows = idx.reshape(-1)
        # one weighted bincount per feature beats scatter_add_ and index_add_ on two cores (benchmarks/)
        columns = [torch.bincount(rows, weights=grad[:, f], minlength=ctx.table_rows) for f in range(grad.shape[1])]
        grad_w = None
        if ctx.needs_input_grad[2]:  # the points move (camera refinement): d out / d w is the corner's row
            table = ctx.saved_table
            grad_w = torch.einsum("clpf,lpf->clp", table.index_select(0, rows).view(*idx.shape, -1), grad_out)
        return torch.stack(columns, dim=1), None, grad_w


class _CompiledGrid(torch.autograd.Function):
    """The compiled CPU kernel: points [P, 3] -> [P, L * F]; the backward recomputes corners
    from the points instead of saving [8, L, P] indices and weights."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, x: torch.Tensor, grid: HashGridEncoding) -> torch.Tensor:
        ctx.save_for_backward(x)
        ctx.grid, ctx.table_rows = grid, table.shape[0]
        ctx.table = table.detach() if ctx.needs_input_grad[1] else None
        return hash_grid_kernels().forward(x, table, *grid.kernel_layout())

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        (x,) = ctx.saved_tensors
        grad = None
        if ctx.needs_input_grad[0]:  # not while a frozen field aligns a camera
            grad = hash_grid_kernels().backward(grad_out, x, ctx.table_rows, *ctx.grid.kernel_layout())
        grad_x = None
        if ctx.needs_input_grad[1]:  # the points move (camera refinement)
            grad_x = hash_grid_kernels().point_backward(grad_out, x, ctx.table, *ctx.grid.kernel_layout())
        return grad, grad_x, None


def _outer(a: torch.Tensor, b: torch.Tensor, c: torch.Tensor, op) -> torch.Tensor:
    """[8, L, P] combinations op(op(a_i, b_j), c_k) of three [2, L, P] per-axis terms, corner
    order i + 2j + 4k (x fastest). Corners outermost keeps every broadcast over long rows."""
    ab = op(a.unsqueeze(0), b.unsqueeze(1))  # [2 (j), 2 (i), L, P]
    return op(ab.unsqueeze(0), c.unsqueeze(1).unsqueeze(1)).reshape(8, *a.shape[1:])


def _lo_hi(lo: torch.Tensor, step) -> torch.Tensor:
    """[2, ...]: a corner term and the same term one cell further along its axis."""
    return torch.stack([lo, lo + step])


class TcnnGrid:
    """tiny-cuda-nn's HashGrid for CUDA inputs: the same function as HashGridEncoding's own path
    (same cells, hashing and row layout), computed on the HashGridEncoding's table, so that a
    checkpoint is the same for both backends. The native module binds to the current CUDA device
    when first called and is rebuilt after copying (the EMA branch is a deep copy)."""

    def __init__(self, grid: HashGridEncoding, base_resolution: int, log2_table_size: int, finest_resolution: int):
        try:
            import tinycudann  # noqa: F401 (imported here to fail early, with the reason)
        except (ImportError, OSError) as err:  # tinycudann raises OSError where it finds no CUDA
            raise ImportError(
                "hash grid backend 'tcnn' needs tiny-cuda-nn's PyTorch bindings "
                f"(bindings/torch of NVlabs/tiny-cuda-nn, built for this GPU): {err}"
            ) from err
        self.config = {
            "otype": "HashGrid",
            "n_levels": grid.levels,
            "n_features_per_level": grid.features_per_level,
            "log2_hashmap_size": log2_table_size,
            "base_resolution": base_resolution,
            "per_level_scale": growth_factor(grid.levels, base_resolution, finest_resolution),
            "interpolation": "Linear",
        }
        self.module = None

    def __getstate__(self) -> dict:
        return {"config": self.config, "module": None}

    def __call__(self, x: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
        """[P, 3] CUDA points in [0, 1]^3 -> [P, L * F] float32, gradients to table [E, F]."""
        if self.module is None:
            import tinycudann

            module = tinycudann.Encoding(3, self.config, dtype=torch.float32)
            if module.params.numel() != table.numel():
                raise RuntimeError(
                    f"tiny-cuda-nn lays out {module.params.numel()} grid values, pvlff {table.numel()}: "
                    "this tiny-cuda-nn version places its grid differently"
                )
            del module.params  # the HashGridEncoding's table is the parameter
            self.module = module
        self.module.params = table.reshape(-1)
        return self.module(x.clamp(0.0, 1.0))


class HashGridEncoding(nn.Module):
    """Multiresolution hash grid: [P, 3] points in [0, 1]^3 -> [P, levels * features_per_level].

    tiny-cuda-nn's grid exactly: level l scales points by base * growth^l - 1 and shifts them
    half a cell; a level whose grid fits its table is indexed densely (no collisions); finer levels
    hash their corners with the primes of instant-ngp into 2^log2_table_size entries. With
    backend="tcnn", CUDA inputs go through tiny-cuda-nn (the same function) and CPU inputs here. Indices and
    trilinear weights are built per axis and combined by broadcasting (no [P, L, 8, 3] tensor),
    in int32 arithmetic (hash products wrap as in instant-ngp's uint32; only the low bits are kept).

    backend: cpp runs CPU inputs through the compiled kernel (an error where it cannot be built),
    tcnn runs CUDA inputs through tiny-cuda-nn (an error where it is not installed), torch runs
    everything on the reference path; auto takes the fastest that works here (cpp on CPU, tcnn
    on CUDA), warning once where it falls back to torch.
    """

    def __init__(
        self,
        levels: int,
        features_per_level: int,
        log2_table_size: int,
        base_resolution: int,
        finest_resolution: int,
        init_scale: float,
        backend: str,
    ):
        super().__init__()
        if backend not in BACKENDS:
            raise ValueError(f"hash grid backend must be one of {BACKENDS}, got {backend!r}")
        scales = level_scales(levels, base_resolution, finest_resolution)
        # tiny-cuda-nn's grid: level l has ceil(scale) + 1 vertices a side, dense while they fit the
        # table (rows padded to a multiple of 8), hashed beyond
        self.resolutions = [math.ceil(float(sc)) + 1 for sc in scales]
        table_size = 2**log2_table_size
        dense = [r**3 <= table_size for r in self.resolutions]
        if dense != sorted(dense, reverse=True):
            raise ValueError("level resolutions must grow, so that dense levels come first")
        sizes = [min(-(-(r**3) // 8) * 8, table_size) for r in self.resolutions]
        self.dense_levels = sum(dense)
        offsets = [0]
        for size in sizes[:-1]:
            offsets.append(offsets[-1] + size)
        self.register_buffer("_offsets", torch.tensor(offsets, dtype=torch.int32), persistent=False)
        self.register_buffer("_scales", scales, persistent=False)
        self.register_buffer("_sizes", torch.tensor(sizes, dtype=torch.int32), persistent=False)
        self.register_buffer("_stride", torch.tensor(self.resolutions, dtype=torch.int32), persistent=False)
        self.register_buffer(
            "_primes",
            torch.tensor([p - 2**32 if p >= 2**31 else p for p in _PRIMES], dtype=torch.int32),
            persistent=False,
        )
        self.hash_mask = table_size - 1
        self.table = nn.Parameter(torch.empty(sum(sizes), features_per_level).uniform_(-init_scale, init_scale))
        self.levels, self.features_per_level = levels, features_per_level
        self.backend = backend
        self._compiled = backend in ("cpp", "auto") and _compiled_kernels_available(backend == "cpp")
        self._tcnn = None
        if backend in ("tcnn", "auto"):
            try:
                self._tcnn = TcnnGrid(self, base_resolution, log2_table_size, finest_resolution)
            except ImportError:
                if backend == "tcnn":
                    raise

    @property
    def out_dim(self) -> int:
        return self.levels * self.features_per_level

    def indices_and_weights(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Table rows [8, L, P] (int64) and trilinear weights [8, L, P] of points x [P, 3]."""
        scales = self._scales.to(x.dtype).view(1, -1, 1)
        pos = x.clamp(0.0, 1.0).t().unsqueeze(1) * scales + 0.5  # [3, L, P], tiny-cuda-nn's half-cell offset
        cell = pos.floor()
        frac = pos - cell
        w = _outer(*(torch.stack([1 - f, f]) for f in frac), torch.mul)
        bx, by, bz = cell.to(torch.int32)
        d = self.dense_levels
        s = self._stride[:d].view(-1, 1)
        dense = _outer(_lo_hi(bx[:d], 1), _lo_hi(by[:d] * s, s), _lo_hi(bz[:d] * (s * s), s * s), torch.add)
        # the last cell's far corner wraps around the level's rows, as in tiny-cuda-nn
        dense = torch.remainder(dense, self._sizes[:d].view(1, -1, 1))
        p = self._primes
        hashed = _outer(
            _lo_hi(bx[d:] * p[0], p[0]), _lo_hi(by[d:] * p[1], p[1]), _lo_hi(bz[d:] * p[2], p[2]), torch.bitwise_xor
        )
        idx = torch.cat([dense, hashed & self.hash_mask], dim=1) + self._offsets.view(1, -1, 1)
        return idx.long(), w

    def kernel_layout(self) -> tuple:
        """The level layout the compiled kernel reads: scales, offsets, sizes, strides, the number
        of dense levels and the hash mask."""
        return self._scales, self._offsets, self._sizes, self._stride, self.dense_levels, self.hash_mask

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.is_cuda and self._tcnn is not None:
            return self._tcnn(x, self.table)
        if not x.is_cuda and self._compiled and self.table.dtype == torch.float32:
            return _CompiledGrid.apply(self.table, x.float().contiguous(), self)
        return self.reference(x)

    def reference(self, x: torch.Tensor) -> torch.Tensor:
        """The pure-torch path: [P, 3] -> [P, L * F], on any device."""
        idx, w = self.indices_and_weights(x)
        out = _GatherInterpolate.apply(self.table, idx, w.to(self.table.dtype))  # [L, P, F]
        return out.permute(1, 0, 2).reshape(len(x), self.out_dim)


def _compiled_kernels_available(required: bool) -> bool:
    """Whether the compiled CPU kernel loads; where it does not, an error if `required`, else one
    warning (auto falls back to the torch path)."""
    try:
        hash_grid_kernels()
        return True
    except NativeBuildError as err:
        if required:
            raise
        warnings.warn(f"{err}; the hash grid runs on the slower torch path", stacklevel=3)
        return False


class FrequencyEncoding(nn.Module):
    """[P, 3] points in [0, 1]^3 -> [P, 3 * 2 * frequencies]: sin and cos of 2^k * pi * x."""

    def __init__(self, frequencies: int):
        super().__init__()
        self.register_buffer(
            "_scales", math.pi * 2.0 ** torch.arange(frequencies, dtype=torch.float32), persistent=False
        )

    @property
    def out_dim(self) -> int:
        return 3 * 2 * len(self._scales)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        angles = (x.unsqueeze(-1) * self._scales).reshape(len(x), -1)
        return torch.cat([torch.sin(angles), torch.cos(angles)], dim=-1)


class HybridHashEncoding(nn.Module):
    """The paper's HHE: hash grid features next to a low-frequency positional encoding."""

    def __init__(self, grid: HashGridEncoding, frequency: FrequencyEncoding):
        super().__init__()
        self.grid, self.frequency = grid, frequency

    @property
    def out_dim(self) -> int:
        return self.grid.out_dim + self.frequency.out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.grid(x), self.frequency(x)], dim=-1)
