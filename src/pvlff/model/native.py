"""The compiled CPU kernels (csrc/), built with torch's C++ extension tooling on first use and
cached by torch (TORCH_EXTENSIONS_DIR, by default ~/.cache/torch_extensions): later processes
load the built library in well under a second, and a changed source is rebuilt."""

from __future__ import annotations

import functools
import os
import shutil
from pathlib import Path

import torch

SOURCES = Path(__file__).parent / "csrc"
# -ffp-contract=off: no fused multiply-adds, so that cells and weights are those of the torch path;
# -fopenmp: at::parallel_for runs its loop in OpenMP threads only where the extension is compiled
# with OpenMP (torch's own backend), else on one thread
CFLAGS = ["-O3", "-ffp-contract=off", "-fopenmp"]
LDFLAGS = ["-fopenmp"]


class NativeBuildError(RuntimeError):
    """The kernels cannot be built or loaded here (no compiler, a failed build)."""


@functools.cache
def hash_grid_kernels():
    """The compiled hash grid module (forward, backward); raises NativeBuildError saying why not."""
    for tool in (os.environ.get("CXX", "c++"), "ninja"):  # the compiler torch calls, and its build tool
        if shutil.which(tool) is None:
            raise NativeBuildError(
                f"the cpp hash grid needs a C++ compiler and ninja on PATH; {tool!r} was not found "
                "(apt install g++ ninja-build, or pip install ninja), or use model.hash_backend=torch"
            )
    from torch.utils.cpp_extension import load  # imported on use: it pulls in setuptools

    # one build per torch release: a library built against another torch does not load
    name = "pvlff_hash_grid_torch_" + "".join(c if c.isalnum() else "_" for c in torch.__version__)
    try:
        return load(name=name, sources=[str(SOURCES / "hash_grid.cpp")], extra_cflags=CFLAGS, extra_ldflags=LDFLAGS)
    except (OSError, RuntimeError, ImportError) as err:
        raise NativeBuildError(f"building the cpp hash grid from {SOURCES / 'hash_grid.cpp'} failed: {err}") from err
