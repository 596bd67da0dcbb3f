"""The scene suite: train and evaluate one config over a split of built-in rooms and write one
table (per room, and mean ± sd over rooms and seeds), naming the split and the commit.

- `draw --split test|dev_drawn`: write conf/suite/<split>.yaml from conf/suite/rule.yaml (done
  once, before any of its rooms is scored; tests/test_suite.py checks each file is the rule's draw).
  dev_drawn holds dev rooms of the test rooms' distribution, so dev and test differ only in seeds.
- `run --split dev|dev_drawn|test [--seeds 0 1 2] [--tag NAME] [--rooms ...] [--reevaluate] [--eval
  pvlff-eval overrides, e.g. protocol=pvlff] [--sensor NAME] [-- pvlff-train overrides]`: for every room,
  generate it (skipped when up to date), then `pvlff-train experiment=builtin_cpu
  evaluate_after=true` into outputs/suite/<tag>/<room>/seed<k> (teacher caches computed on
  demand; a finished run is skipped, an interrupted one resumes: the suite can run in parts),
  then the table: outputs/suite/<tag>/<split>.md and .json, and benchmarks/results/suite_<tag>_<split>.json.

Tune on dev, report on test: a default chosen by looking at test scores is a defect.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf
from results_file import write_result

from data_modules.classes import ClassSet
from data_modules.procedural.generator import scene_rngs
from data_modules.procedural.layout import LayoutError, build_room
from pvlff.config import config_dir
from pvlff.inference.paper_protocol import semantic_totals

BIN = Path(sys.executable).parent
COMMITS = "suite_commits.json"  # in a run folder
SUITE = config_dir() / "suite"
COLUMNS = {  # key in eval/metrics.json -> column title
    "pq_scene": "PQ^scene",
    "pq_things": "PQ things",
    "pq_stuff": "PQ stuff",
    "pq_frame": "PQ per frame",
    "miou": "mIoU",
    "miou_denoised": "mIoU*",
    "mcov": "mCov",
    "mwcov": "mWCov",
}


def scene_overrides(room: dict, sensor: str) -> list[str]:
    """pvlff-generate overrides of a suite room (its `scene` deltas as dotted keys, values as YAML)
    seen by `sensor` (conf/sensor/)."""

    def walk(prefix: str, value) -> list[str]:
        if isinstance(value, dict):
            return [o for k, v in value.items() for o in walk(f"{prefix}.{k}", v)]
        return [f"{prefix}={json.dumps(value)}"]

    return [*walk("scene", room["scene"]), f"scene.name={room['name']}", f"seed={room['seed']}", f"sensor={sensor}"]


def scene_name(room: dict, sensor: str) -> str:
    """The folder and name of a suite room as `sensor` hands it over (conf/sensor/*.yaml's suffix)."""
    return f"{room['name']}-s{room['seed']}" + ("" if sensor == "exact" else f"-{sensor}")


def draw_room(rule, base, name: str, seed: int, classes: ClassSet) -> dict:
    """One room of the rule (conf/suite/rule.yaml): the first draw whose layout places."""
    rng = np.random.default_rng([rule.rule_seed, seed])
    for _ in range(rule.redraws):
        size = [round(float(rng.uniform(*rule.size[a])), 1) for a in ("x", "y", "z")]
        counts = {}
        for thing, count in base.counts.items():
            low = 1 if thing in rule.at_least_one else 0
            counts[thing] = max(low, int(count) + int(rng.integers(rule.count_delta[0], rule.count_delta[1] + 1)))
        jitter = rng.uniform(-rule.light_position_jitter, rule.light_position_jitter, np.shape(base.lighting.positions))
        positions = np.clip(np.asarray(base.lighting.positions) + jitter, 0.1, 0.95).round(3).tolist()
        scale = rng.uniform(*rule.light_intensity_scale, len(base.lighting.intensities))
        intensities = (np.asarray(base.lighting.intensities) * scale).round(3).tolist()
        scene = {
            "room": {"size": size},
            "counts": counts,
            "lighting": {"positions": positions, "intensities": intensities},
            "render": {"ambient": round(float(rng.uniform(*rule.ambient)), 3)},
        }
        candidate = OmegaConf.merge(base, scene)
        try:
            build_room(candidate, classes, scene_rngs(seed)[0])
        except LayoutError:
            continue
        return {"name": name, "seed": seed, "scene": scene}
    raise LayoutError(f"{name} room seed {seed}: no placeable layout in {rule.redraws} draws of the rule")


def draw_split(split: str) -> dict:
    rule = OmegaConf.load(SUITE / "rule.yaml")
    base = OmegaConf.load(config_dir() / "scene" / "room.yaml")
    classes = ClassSet.from_config(OmegaConf.load(config_dir() / "classes" / "panoptic21.yaml"))
    drawn = rule.splits[split]
    return {"split": split, "rooms": [draw_room(rule, base, drawn.name, int(s), classes) for s in drawn.seeds]}


def write_split(split: str) -> Path:
    path = SUITE / f"{split}.yaml"
    use = OmegaConf.load(SUITE / "rule.yaml").splits[split].use
    header = f"# The {split} rooms, drawn by conf/suite/rule.yaml (benchmarks/suite.py draw): {use}.\n"
    path.write_text(header + OmegaConf.to_yaml(OmegaConf.create(draw_split(split))))
    return path


def commit() -> str:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    code = ["src", "data_modules", "conf", "benchmarks/*.py"]  # not the result files the benchmarks write
    dirty = subprocess.run(["git", "status", "--porcelain", "--", *code], capture_output=True, text=True)
    return (out.stdout.strip() or "unknown") + ("+changes" if dirty.stdout.strip() else "")


def run_room(
    room: dict, seed: int, folder: Path, overrides: list[str], eval_overrides: list[str], reevaluate: bool,
    sensor: str,
) -> dict:  # fmt: skip
    """Generate a room as `sensor` hands it over and train + evaluate on it (with `eval_overrides`
    of pvlff-eval) into `folder` (skipped when finished there, evaluated again with `reevaluate`)."""
    subprocess.run([BIN / "pvlff-generate", *scene_overrides(room, sensor), "progress=false"], check=True)
    scene = scene_name(room, sensor)
    train = [
        "experiment=builtin_cpu",
        f"data.scene={scene}",
        f"seed={seed}",
        "evaluate_after=true",
        "eval_overrides=[" + ",".join(f"'{o}'" for o in ["panels=false", *eval_overrides]) + "]",
        "trainer.enable_progress_bar=false",
        f"hydra.run.dir={folder}",
        *overrides,
    ]
    stamps = folder / COMMITS  # the code each step of this run ran at
    if not (folder / "eval" / "metrics.json").is_file():
        subprocess.run([BIN / "pvlff-train", *train], check=True, env=os.environ)
        stamps.write_text(json.dumps({"trained": commit(), "evaluated": commit()}))
    elif reevaluate:  # the trained run kept, its evaluation redone with today's pvlff-eval settings
        again = [f"run_dir={folder}", f"output_dir={folder}/eval", f"hydra.run.dir={folder}/eval", "panels=false"]
        again += eval_overrides
        subprocess.run([BIN / "pvlff-eval", *again], check=True, env=os.environ)
        stamps.write_text(json.dumps({**read_commits(folder), "evaluated": commit()}))
    return json.loads((folder / "eval" / "metrics.json").read_text())


def read_commits(folder: Path) -> dict:
    """{"trained", "evaluated"}: the commits a suite run was trained and evaluated at."""
    path = folder / COMMITS
    return json.loads(path.read_text()) if path.is_file() else {"trained": "unrecorded", "evaluated": "unrecorded"}


def mean_sd(values: list[float | None]) -> str:
    v = [x for x in values if x is not None]
    if not v:
        return "–"
    return f"{np.mean(v):.1f} ± {np.std(v, ddof=1):.1f}" if len(v) > 1 else f"{v[0]:.1f}"


def table(rows: list[dict], split: str, tag: str) -> str:
    trained, evaluated = ({r["commits"][k] for r in rows} for k in ("trained", "evaluated"))
    head = (
        f"Scene suite, split **{split}**, config `{tag}`, trained at {', '.join(sorted(trained))}, "
        f"evaluated at {', '.join(sorted(evaluated))}; seeds {sorted({r['seed'] for r in rows})}."
    )
    titles = ["room", "seed", *COLUMNS.values(), "2D mIoU", "2D PQ per frame", "2D mCov"]
    lines = [head, "", "| " + " | ".join(titles) + " |", "|---" * len(titles) + "|"]

    def cells(r) -> list[str]:
        m, b = r["metrics"], r["metrics"]["baseline_2d"]
        own = [m.get(k) for k in COLUMNS]
        return [*own, b.get("miou"), b.get("pq_frame"), b.get("mcov")]

    for r in rows:
        lines.append(f"| {r['scene']} | {r['seed']} | " + " | ".join(mean_sd([c]) for c in cells(r)) + " |")
    columns = list(zip(*[cells(r) for r in rows], strict=True))
    lines.append("| **mean ± sd** | | " + " | ".join(mean_sd(list(c)) for c in columns) + " |")
    totalled = scene_totals(rows)
    if totalled:  # the pvlff protocol's way across scenes: per-class statistics summed, then the mean
        own = [totalled.get(k) for k in COLUMNS] + [None] * 3
        lines.append("| **totalled (pvlff protocol)** | | " + " | ".join(mean_sd([c]) for c in own) + " |")
    return "\n".join(lines)


def scene_totals(rows: list[dict]) -> dict:
    """mIoU and mIoU* of the rows' scenes totalled as the pvlff protocol totals them (per-class sums
    and view counts added up over the scenes), where every row was evaluated under it; else {}."""
    if not rows or any("semantic_totals" not in r["metrics"] for r in rows):
        return {}
    out = {}
    for key in rows[0]["metrics"]["semantic_totals"]:
        parts = [r["metrics"]["semantic_totals"][key] for r in rows]
        sums = {k: np.sum([p[k] for p in parts], axis=0) for k in ("iou", "acc")}
        out[key] = semantic_totals(sums, np.sum([p["counts"] for p in parts], axis=0))["miou"]
    return out


def run_split(
    split: str, seeds: list[int], tag: str, overrides: list[str], eval_overrides: list[str], only: list[str],
    reevaluate: bool, sensor: str,
) -> dict:  # fmt: skip
    """Every room of `split` (or those named in `only`, e.g. room-s0) at every seed, then the table."""
    rooms = OmegaConf.to_container(OmegaConf.load(SUITE / f"{split}.yaml"))["rooms"]
    unknown = sorted(set(only) - {f"{r['name']}-s{r['seed']}" for r in rooms})
    if unknown:  # also what an override written without `--` after --rooms becomes
        raise SystemExit(f"--rooms: {unknown} not in conf/suite/{split}.yaml (pvlff-train overrides go after --)")
    rooms = [r for r in rooms if not only or f"{r['name']}-s{r['seed']}" in only]
    out = Path(os.environ.get("PVLFF_OUTPUTS", "outputs")) / "suite" / tag
    rows = []
    for room in rooms:
        for seed in seeds:
            scene = scene_name(room, sensor)
            folder = out / scene / f"seed{seed}"
            metrics = run_room(room, seed, folder, overrides, eval_overrides, reevaluate, sensor)
            rows.append({"scene": scene, "seed": seed, "metrics": metrics, "commits": read_commits(folder)})
    text = table(rows, split, tag)
    print(text)
    (out / f"{split}.md").write_text(text + "\n")
    keys = [*COLUMNS, "baseline_2d"]
    figures = {
        "split": split,
        "tag": tag,
        "sensor": sensor,
        "tabulated_at": commit(),
        "overrides": overrides,
        "eval_overrides": eval_overrides,
        "totalled_pvlff_protocol": scene_totals(rows),
        "rows": [
            {
                "scene": r["scene"],
                "seed": r["seed"],
                "commits": r["commits"],
                **{k: r["metrics"].get(k) for k in keys if k != "baseline_2d"},
                "baseline_2d": {
                    k: r["metrics"]["baseline_2d"].get(k) for k in ("miou", "pq_frame", "pq_scene", "mcov")
                },
            }
            for r in rows
        ],  # fmt: skip
    }
    (out / f"{split}.json").write_text(json.dumps(figures, indent=1))
    return write_result(f"suite_{tag}_{split}", figures)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    splits = sorted(p.stem for p in SUITE.glob("*.yaml") if p.stem != "rule")
    draw = sub.add_parser("draw", help="write a drawn split's file from the rule")
    draw.add_argument("--split", choices=sorted(OmegaConf.load(SUITE / "rule.yaml").splits), required=True)
    run = sub.add_parser("run", help="train and evaluate over a split")
    run.add_argument("--split", choices=splits, required=True)
    run.add_argument("--seeds", nargs="+", type=int, default=[0])
    run.add_argument("--tag", default="default")
    run.add_argument("--rooms", nargs="+", default=[], help="only these rooms of the split (e.g. room-s0)")
    run.add_argument("--reevaluate", action="store_true", help="evaluate finished runs again (new pvlff-eval settings)")
    run.add_argument("--eval", nargs="*", default=[], help="pvlff-eval overrides (e.g. protocol=pvlff)")
    run.add_argument(
        "--sensor", default="exact", help="what the rooms' capture hands over (conf/sensor/, e.g. scannet_like)"
    )
    run.add_argument("overrides", nargs="*", help="pvlff-train overrides (after --)")
    args = parser.parse_args()
    if args.command == "draw":
        print(f"wrote {write_split(args.split)}")
    else:
        run_split(args.split, args.seeds, args.tag, args.overrides, args.eval, args.rooms, args.reevaluate, args.sensor)
