"""The hash grid side by side with nerfstudio's torch `HashEncoding`, forward + backward, on the
paper's layout and builtin_cpu's, at the same levels, features, table and finest resolution.

nerfstudio is never a project dependency: the benchmark installs it (and jaxtyping, which its
encodings import) with --no-deps into a throw-away folder and loads only its encodings module;
the one import of its scene box that needs viser gets an empty stand-in.

Usage: .venv/bin/python benchmarks/hash_grid_vs_nerfstudio.py [--points 65536] [--repeats 5]
Prints a table and writes benchmarks/results/hash_grid_vs_nerfstudio.json.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import torch
from results_file import write_result

from pvlff.model.encoding import HashGridEncoding

NERFSTUDIO = ["nerfstudio==1.1.5", "jaxtyping==0.3.11", "wadler-lindig==0.1.8"]
LAYOUTS = {  # name: (levels, features, log2 table size, base resolution, finest resolution)
    "paper 16 x 2, 2^19": (16, 2, 19, 16, 2048),
    "builtin_cpu 8 x 4, 2^16": (8, 4, 16, 16, 2048),
}


def nerfstudio_hash_encoding(folder: Path):
    """nerfstudio's HashEncoding class, installed into `folder`."""
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(folder), *NERFSTUDIO],
        check=True,
    )
    sys.path.insert(0, str(folder))
    for name in ("viser", "viser.transforms"):  # scene_box imports it; the encodings never call it
        sys.modules.setdefault(name, types.ModuleType(name))
    from nerfstudio.field_components.encodings import HashEncoding

    return HashEncoding


def throughput(encode, table: torch.Tensor, x: torch.Tensor, repeats: int) -> float:
    """Million points a second, forward + backward to the table (best of `repeats`)."""
    encode(x).sum().backward()  # warm up (and build the compiled kernel)
    best = float("inf")
    for _ in range(repeats):
        table.grad = None
        start = time.perf_counter()
        encode(x).square().sum().backward()
        best = min(best, time.perf_counter() - start)
    return len(x) / best / 1e6


def main() -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=65536)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.manual_seed(0)
    x = torch.rand(args.points, 3)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        ns_encoding = nerfstudio_hash_encoding(Path(folder))
        for name, (levels, feats, log2_t, base, finest) in LAYOUTS.items():
            ours = {b: HashGridEncoding(levels, feats, log2_t, base, finest, 1e-4, b) for b in ("cpp", "torch")}
            ns = ns_encoding(levels, base, finest, log2_t, feats, implementation="torch")
            row = {"layout": name, "points": args.points}
            for backend, enc in ours.items():
                row[f"pvlff_{backend}_mpts_s"] = round(throughput(enc, enc.table, x, args.repeats), 3)
            row["nerfstudio_mpts_s"] = round(throughput(ns, ns.hash_table, x, args.repeats), 3)
            row["cpp_over_nerfstudio"] = round(row["pvlff_cpp_mpts_s"] / row["nerfstudio_mpts_s"], 2)
            row["cpp_over_torch"] = round(row["pvlff_cpp_mpts_s"] / row["pvlff_torch_mpts_s"], 2)
            rows.append(row)
    head = ["layout", "pvlff cpp Mpts/s", "pvlff torch Mpts/s", "nerfstudio Mpts/s", "cpp / nerfstudio", "cpp / torch"]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for r in rows:
        cells = [r["layout"], r["pvlff_cpp_mpts_s"], r["pvlff_torch_mpts_s"], r["nerfstudio_mpts_s"]]
        cells += [f"{r['cpp_over_nerfstudio']}x", f"{r['cpp_over_torch']}x"]
        print("| " + " | ".join(map(str, cells)) + " |")
    return write_result("hash_grid_vs_nerfstudio", {"rows": rows, "nerfstudio": NERFSTUDIO})


if __name__ == "__main__":
    main()
