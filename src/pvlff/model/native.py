"""The compiled CPU kernels (csrc/), built with torch's C++ extension tooling on first use into
<TORCH_EXTENSIONS_DIR, by default ~/.cache/torch_extensions>/<name>: later processes load the
built library in well under a second, and a changed source is rebuilt."""

from __future__ import annotations

import fcntl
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


def build_directory() -> Path:
    """Where the kernels are built: one folder per torch release (a library built against another
    torch does not load)."""
    from torch.utils.cpp_extension import get_default_build_root

    name = "pvlff_hash_grid_torch_" + "".join(c if c.isalnum() else "_" for c in torch.__version__)
    return Path(os.environ.get("TORCH_EXTENSIONS_DIR") or get_default_build_root()) / name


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

    build = build_directory()
    build.mkdir(parents=True, exist_ok=True)
    # torch guards a build with a plain lock file, which a process killed while building leaves
    # behind, and every later load then waits for ever; an flock, released when its holder dies,
    # guards it here, and inside it any lock file left is such a leftover
    with open(build / ".pvlff-build.lock", "w") as guard:
        fcntl.flock(guard, fcntl.LOCK_EX)
        (build / "lock").unlink(missing_ok=True)
        try:
            return load(
                name=build.name,
                sources=[str(SOURCES / "hash_grid.cpp")],
                extra_cflags=CFLAGS,
                extra_ldflags=LDFLAGS,
                build_directory=str(build),
            )
        except (OSError, RuntimeError, ImportError) as err:
            source = SOURCES / "hash_grid.cpp"
            raise NativeBuildError(f"building the cpp hash grid from {source} failed: {err}") from err
