"""Forward + backward throughput of the hash-grid encoding, against autograd's gather.

Usage: .venv/bin/python benchmarks/hash_encoding.py
Prints a table and writes benchmarks/results/hash_encoding.json.
"""

from __future__ import annotations

import time

import torch
from results_file import write_result

from pvlff.encoding import HashGridEncoding


def autograd_forward(enc: HashGridEncoding, x: torch.Tensor) -> torch.Tensor:
    """The straightforward version: the same indices, autograd's gather and backward."""
    idx, w = enc.indices_and_weights(x)
    return (enc.table[idx] * w.unsqueeze(-1)).sum(2).reshape(len(x), -1)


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
    for log2_t in (17, 19):
        enc = HashGridEncoding(16, 2, log2_t, 16, 512, 1e-4)
        for points in (16384, 65536, 262144):
            repeats = max(2, 262144 // points)
            fast = throughput(lambda e, x: e(x), enc, points, repeats)
            slow = throughput(autograd_forward, enc, points, repeats)
            rows.append(
                {
                    "log2_table": log2_t,
                    "points": points,
                    "fast_mpts_s": round(fast, 3),
                    "autograd_mpts_s": round(slow, 3),
                }
            )
    print(f"{'table':>8}{'points':>9}{'fast Mpts/s':>13}{'autograd Mpts/s':>17}")
    for r in rows:
        print(f"{'2^' + str(r['log2_table']):>8}{r['points']:>9}{r['fast_mpts_s']:>13.3f}{r['autograd_mpts_s']:>17.3f}")
    return write_result("hash_encoding", {"levels": 16, "features_per_level": 2, "rows": rows})


if __name__ == "__main__":
    main()
