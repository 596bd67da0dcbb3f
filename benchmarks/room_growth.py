"""How each stage's time, peak memory and disk grow with a room's frames and pixels, up to a room
of Replica's size (900 frames of 640x480).

The rooms are fixtures made by resampling a built-in room: frame i is the source's frame
i mod N, colour upsampled bilinearly, depth and labels by nearest neighbour, intrinsics scaled
(so every frame is a real view; the poses repeat past N frames). Each stage runs as its own
process, its memory sampled every 0.1 s from /proc: peak RSS (all resident pages) and peak
anonymous RSS (the pages that cannot be dropped: a memory-mapped frame counts in the first, not
the second).

Stages: read (the first read: decode, and store the frames where the room is at least
data.frames.min_mb), read again (the stored frames, memory-mapped, and the scene's fingerprint),
precompute (the default teachers, or --teachers; the semantic one kept as codes where --code-dim
is given),
train (--steps steps: setup, the steps and the held-out scores over --heldout-views evenly spaced
test views, default all), view (a process that loads the field, fits the
clusters and renders and segments one held-out view; `view_s` is that view alone).

Usage: .venv/bin/python benchmarks/room_growth.py [--sizes 80x120x160 200x240x320 ...]
       [--source room-s0] [--steps 100] [--code-dim 32] [--heldout-views 10] [--teachers teacher/vl=... ...]
       [--name room_growth] [--out outputs/growth]
Prints a table and writes benchmarks/results/<name>.json.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from results_file import write_result

from data_modules.readers.builtin import read_scene, write_scene
from data_modules.readers.frames import resize_colour, resize_nearest, scale_intrinsics
from data_modules.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def resampled_room(source: Scene, frames: int, size: tuple[int, int], name: str) -> Scene:
    """`frames` views of `source` at `size` (H, W): view i is the source's view i mod N."""
    pick = np.arange(frames) % source.num_frames
    labels = lambda a: np.stack([resize_nearest(a[i], size) for i in pick])  # noqa: E731
    test = np.arange(frames) % 4 == 0  # the benchmark's every 4th view held out, as Replica's
    return Scene(
        name=name,
        frame_ids=tuple(f"{i:04d}" for i in range(frames)),
        rgb=np.stack([resize_colour(source.rgb[i], size) for i in pick]),
        depth=labels(source.depth),
        intrinsics=scale_intrinsics(source.intrinsics, source.image_size, size),
        poses=source.poses[pick],
        split={"train": np.flatnonzero(~test), "test": np.flatnonzero(test)},
        ray_transform=source.ray_transform,
        classes=source.classes,
        semantic=labels(source.semantic),
        instance=labels(source.instance),
        points=source.points,
        metadata=source.metadata,
    )


def measured(command: list[str], env: dict) -> tuple[dict, str]:
    """Seconds, peak RSS and peak anonymous RSS (MB) of one process, and the last line it printed."""
    start = time.perf_counter()
    proc = subprocess.Popen(command, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = {"rss": 0, "anon": 0}

    def sample():
        status = Path(f"/proc/{proc.pid}/status")
        while proc.poll() is None:
            try:
                fields = dict(line.split(":", 1) for line in status.read_text().splitlines())
            except (FileNotFoundError, ProcessLookupError, ValueError):
                break
            peak["rss"] = max(peak["rss"], int(fields.get("VmRSS", "0 kB").split()[0]))
            peak["anon"] = max(peak["anon"], int(fields.get("RssAnon", "0 kB").split()[0]))
            time.sleep(0.1)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    printed, err = proc.communicate()
    sampler.join()
    if proc.returncode:
        raise RuntimeError(f"{' '.join(command)} failed:\n{err[-3000:]}")
    figures = {
        "s": round(time.perf_counter() - start, 1),
        "peak_rss_mb": round(peak["rss"] / 1024),
        "peak_anon_mb": round(peak["anon"] / 1024),
    }
    return figures, (printed.strip().splitlines() or [""])[-1]


def disk_mb(*paths: Path) -> float:
    return round(sum(f.stat().st_size for p in paths for f in Path(p).rglob("*") if f.is_file()) / 2**20, 1)


def main(
    sizes: list[str],
    source: str,
    steps: int,
    code_dim: int | None,
    heldout_views: int | None,
    teachers: list[str],
    name_of_result: str,
    out: Path,
) -> dict:
    env = {**os.environ, "PVLFF_OUTPUTS": str(out.resolve())}
    src = read_scene(ROOT / "outputs" / "scenes" / source)
    rows = []
    for spec in sizes:
        frames, h, w = (int(x) for x in spec.split("x"))
        name = f"growth-{spec}"
        scene_dir = out / "scenes" / name
        if not (scene_dir / "scene.json").is_file():
            write_scene(resampled_room(src, frames, (h, w), name), scene_dir, {"resampled_from": source})
        shutil.rmtree(out / "cache" / name, ignore_errors=True)  # every stage from cold
        shutil.rmtree(out / "cache" / "frames", ignore_errors=True)
        data = [f"data.scene={name}", *teachers]
        code = [f"vl_cache_code_dim={code_dim}"] if code_dim else []
        read = [sys.executable, "-c", READ, str(out.resolve()), name]
        row = {"room": spec, "frames": frames, "pixels": h * w, "scene_mb": disk_mb(scene_dir)}
        row["read"], _ = measured(read, env)
        row["read_again"], _ = measured(read, env)
        row["frame_store_mb"] = disk_mb(out / "cache" / "frames") if (out / "cache" / "frames").exists() else 0.0
        row["precompute"], _ = measured([str(BIN / "pvlff-precompute"), *data, *code, "progress=false"], env)
        row["cache_mb"] = disk_mb(out / "cache" / name)
        run = out / "train" / name
        shutil.rmtree(run, ignore_errors=True)
        train = [str(BIN / "pvlff-train"), "experiment=builtin_cpu", *data, *code, f"trainer.max_steps={steps}"]
        train += [f"hydra.run.dir={run}", f"heldout_views={'null' if heldout_views is None else heldout_views}"]
        row["train"], _ = measured([*train, "evaluate_after=false", "trainer.enable_progress_bar=false"], env)
        row["view"], seconds = measured([sys.executable, "-c", VIEW, str(run)], env)
        row["view_s"] = float(seconds)
        rows.append(row)
        print_row(row)
    figures = {"source": source, "steps": steps, "code_dim": code_dim, "heldout_views": heldout_views}
    figures |= {"teachers": teachers, "rooms": rows}
    return write_result(name_of_result, figures)


READ = """
import sys
from hydra import compose, initialize_config_dir
from data_modules.frame_store import open_scene
from data_modules.teacher_cache import scene_fingerprint
from pvlff.config import config_dir
with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
    cfg = compose(config_name="train", overrides=[f"paths.output_root={sys.argv[1]}", f"data.scene={sys.argv[2]}"])
scene = open_scene(cfg.data.reader, cfg.data.frames, cfg.data.screening)
scene_fingerprint(scene)
"""

VIEW = """
import sys
from pathlib import Path
sys.path.insert(0, "benchmarks")
from inference import CHUNK, segment_view, view_segmenters
from pvlff.inference.trained_run import load_field
train_cfg, scene, module, _ = load_field(Path(sys.argv[1]), "last.ckpt")
frame, prompts, clusters = view_segmenters(train_cfg, scene, module)
print(segment_view(module, frame, scene.image_size, CHUNK, prompts, clusters))
"""


def print_row(row: dict) -> None:
    """One room: disk, then per stage seconds and peak RSS / peak anonymous RSS."""
    stages = ("read", "read_again", "precompute", "train", "view")
    cells = "  ".join(f"{s} {row[s]['s']:.1f} s {row[s]['peak_rss_mb']}/{row[s]['peak_anon_mb']} MB" for s in stages)
    disk = f"scene {row['scene_mb']:.0f} MB, store {row['frame_store_mb']:.0f} MB, cache {row['cache_mb']:.0f} MB"
    print(f"{row['room']}: {disk}; {cells}; one view {row['view_s']:.2f} s", flush=True)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", nargs="+", default=["80x120x160", "200x240x320", "450x480x640", "900x480x640"])
    p.add_argument("--source", default="room-s0")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--code-dim", type=int, default=None)
    p.add_argument("--heldout-views", type=int, default=None, help="held-out views scored after training (all)")
    p.add_argument("--teachers", nargs="*", default=[], help="teacher overrides, e.g. teacher/vl=simulated_lseg")
    p.add_argument("--name", default="room_growth", help="benchmarks/results/<name>.json")
    p.add_argument("--out", type=Path, default=Path("outputs/growth"))
    a = p.parse_args()
    main(a.sizes, a.source, a.steps, a.code_dim, a.heldout_views, a.teachers, a.name, a.out)
