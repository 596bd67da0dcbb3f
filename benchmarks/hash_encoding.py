"""Forward + backward throughput of the hash-grid encoding, against autograd's gather.

Usage: .venv/bin/python benchmarks/hash_encoding.py
Prints a table and writes benchmarks/results/hash_encoding.json.
"""

from __future__ import annotations

import time

import torch
from results_file import write_result

from pvlff.model.encoding import HashGridEncoding


def autograd_forward(enc: HashGridEncoding, x: torch.Tensor) -> torch.Tensor:
    """The straightforward version: the same indices, autograd's gather and backward."""
    idx, w = enc.indices_and_weights(x)
    return (enc.table[idx] * w.unsqueeze(-1)).sum(0).permute(1, 0, 2).reshape(len(x), -1)


def throughput(fn, enc, points: int, repeats: int) -> float:
    x = torch.rand(points, 3)
    fn(enc, x).sum().backward()  # warm up
    start = time.perf_counter()
    for _ in range(repeats):
        enc.table.grad = None
        fn(enc, x).square().sum().backward()
    return points * repeats / (time.perf_counter() - start) / 1e6


def main() -> dict:
    torch.manual_seed(0)
    rows = []
    # (levels, features, log2 table, finest): the published layout at two table sizes, then builtin_cpu's
    for levels, feats, log2_t, finest in ((16, 2, 17, 512), (16, 2, 19, 512), (8, 4, 16, 250)):
        enc = HashGridEncoding(levels, feats, log2_t, 16, finest, 1e-4, "torch")
        for points in (20480, 65536, 262144):
            repeats = max(2, 262144 // points)
            fast = throughput(lambda e, x: e(x), enc, points, repeats)
            slow = throughput(autograd_forward, enc, points, repeats)
            rows.append(
                {
                    "grid": f"{levels}x{feats}",
                    "log2_table": log2_t,
                    "points": points,
                    "fast_mpts_s": round(fast, 3),
                    "autograd_mpts_s": round(slow, 3),
                }
            )
    print(f"{'grid':>6}{'table':>7}{'points':>9}{'fast Mpts/s':>13}{'autograd Mpts/s':>17}")
    for r in rows:
        table = "2^" + str(r["log2_table"])
        print(f"{r['grid']:>6}{table:>7}{r['points']:>9}{r['fast_mpts_s']:>13.3f}{r['autograd_mpts_s']:>17.3f}")
    return write_result("hash_encoding", {"rows": rows})


if __name__ == "__main__":
    main()
