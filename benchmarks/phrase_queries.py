"""Phrase queries at a scene's labelled points, scored against its GT over a grid of relevancy
settings: how well class names, synonyms and paraphrases find their class's points (IoU of the
matching points with the class's points); in a room that describes itself (scene.json's objects
and parts), how well attribute phrases ("the red chair", "a wooden table": the objects of that
kind with that colour or material, where the room's objects of that kind differ in it) and part
phrases ("the pillow") find theirs; and how much of the room a phrase naming nothing in it
matches (share of points). The issue's marks: names and synonyms IoU >= 0.8,
paraphrases >= 0.5, absent phrases <= 2% of the points. Run it on dev runs to choose the
relevancy defaults (conf/query.yaml), once on test runs to report them.

Usage: .venv/bin/python benchmarks/phrase_queries.py RUN_DIR [RUN_DIR ...] [--name NAME]
[--scales scene 1] [--temperatures ...] [--thresholds ...] (the lerf rule) [--own-margins ...]
[--gate-margins ...] [--fallback-thresholds ...] (the vocabulary rule; its fallback is lerf at
conf/query.yaml's temperature, over --scales and these thresholds). Prints a table, writes
benchmarks/results/phrase_queries_<NAME>.json.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from results_file import write_result

from pvlff.config import config_dir
from pvlff.inference.phrase_query import attribute_groups, embed, text_teacher
from pvlff.inference.prompts import prompt_set
from pvlff.inference.relevancy import PhraseRule, attribute_variants, spread_of, text_spread
from pvlff.inference.trained_run import load_field

# phrase -> the class it means; the synonyms are conf/prompts/panoptic21_synonyms.txt's
PARAPHRASES = {
    "a place to sleep": "bed",
    "somewhere to sit with friends": "sofa",
    "a seat for one person": "chair",
    "a screen to watch shows on": "television",
    "where you wash your hands": "sink",
    "where you go to the bathroom": "toilet",
    "something to carry things in": "bag",
    "the surface you walk on": "floor",
    "a piece of furniture to eat at": "table",
    "storage with doors": "cabinet",
}
ABSENT = ["a piano", "a bicycle", "a bathtub", "a christmas tree", "an aquarium", "a guitar"]
# phrase -> the part name it means (parts a person names on their own; "leg" or "frame" could be
# anything's)
PARTS = {
    "the pillow": "pillow",
    "a cushion": "cushion",
    "the blanket": "blanket",
    "the headboard": "headboard",
    "the mattress": "mattress",
    "the screen": "screen",
    "the lamp shade": "shade",
    "the faucet": "faucet",
    "the countertop": "countertop",
}


def synonyms() -> dict[str, str]:
    """phrase -> class of the synonym file, the class's own name left out."""
    out = {}
    for line in (config_dir() / "prompts" / "panoptic21_synonyms.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, words = line.split(":", 1)
            out.update({w.strip(): name.strip() for w in words.split(",") if w.strip() != name.strip()})
    return out


def described_phrases(part: np.ndarray, metadata: dict) -> dict[str, dict[str, np.ndarray]]:
    """{"attribute": {phrase: truth}, "part": {phrase: truth}} at points [N] lying on the parts
    `part` (-1 none) of a room that describes itself (truth: [N] bool, the points the phrase means).
    Attribute phrases are made where a kind's objects differ in colour or material, of labelled
    objects only (void clutter is nothing a query means)."""
    objects, parts = metadata.get("objects"), metadata.get("parts")
    if not objects or not parts:
        return {}
    part_object = np.array([p["object"] for p in parts])
    obj = np.where(part >= 0, part_object[np.maximum(part, 0)], -1)  # [N]
    attribute: dict[str, np.ndarray] = {}
    labelled = [i for i, o in enumerate(objects) if o["instance"]]
    for noun in sorted({objects[i]["noun"] for i in labelled}):
        kin = [i for i in labelled if objects[i]["noun"] == noun]
        for key, form in (("colour", "the {} {}"), ("material", "a {} {}")):
            values = {objects[i][key] for i in kin}
            if len(values) > 1:
                for value in sorted(values):
                    attribute[form.format(value, noun)] = np.isin(obj, [i for i in kin if objects[i][key] == value])
    names = np.array([p["name"] for p in parts])[np.maximum(part, 0)]
    by_part = {phrase: (part >= 0) & (names == name) for phrase, name in PARTS.items()}
    return {"attribute": attribute, "part": {p: t for p, t in by_part.items() if t.any()}}


def run_points(run: Path):
    """The run's field at its scene's labelled points: F_S [N, C], GT classes [N], the class
    set, the teacher's text side, and the attribute and part phrases with their truth."""
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="eval", overrides=[f"run_dir={run}", "output_dir=unused"])
    train_cfg, scene, module, _ = load_field(run, cfg.checkpoint)
    pts = scene.points
    with torch.no_grad():
        out = module.query_points(torch.from_numpy(pts.xyz).float(), cfg.chunk)
    described = described_phrases(pts.part, scene.metadata) if pts.part is not None else {}
    return out["semantic"].numpy(), pts.semantic, scene.classes, text_teacher(train_cfg, run), described


def rules_of(args, defaults, negatives: np.ndarray, vocabulary, neg_sims: np.ndarray) -> dict[str, PhraseRule]:
    """The grid of rules to score: lerf over scales x temperatures x thresholds, vocabulary (its
    Prompts) over own margins x gate margins x its fallback's scales x fallback thresholds (lerf
    at conf/query.yaml's temperature, `defaults`; the thresholds default to its threshold)."""
    rules = {}
    for scale_setting, t, threshold in itertools.product(args.scales, args.temperatures, args.thresholds):
        scale = spread_of(neg_sims) if scale_setting == "scene" else float(scale_setting)
        rules[f"lerf|{scale_setting}|{t}|{threshold}"] = PhraseRule(negatives, t, scale, threshold, None)
    spread = text_spread(vocabulary.embeddings)
    fallbacks = itertools.product(args.scales, args.fallback_thresholds or [defaults.threshold])
    for margin, gate, (scale_setting, threshold) in itertools.product(args.own_margins, args.gate_margins, fallbacks):
        scale = spread_of(neg_sims) if scale_setting == "scene" else float(scale_setting)
        rules[f"vocabulary|{margin}|{gate}|{scale_setting}|{threshold}"] = PhraseRule(
            negatives, defaults.temperature, scale, threshold, vocabulary.embeddings,
            vocabulary.meanings, margin, gate, spread,
        )  # fmt: skip
    return rules


def score_run(run: Path, args, defaults) -> dict:
    feats, gt, classes, teacher, described = run_points(run)
    names = classes.names
    present = {names[c] for c in np.unique(gt) if c != classes.void_id}
    by_class = {"name": {n: n for n in present}}
    by_class["synonym"] = {p: c for p, c in synonyms().items() if c in present}
    by_class["paraphrase"] = {p: c for p, c in PARAPHRASES.items() if c in present}
    phrases = {k: {p: gt == names.index(c) for p, c in group.items()} for k, group in by_class.items()}
    phrases.update(described)
    words = [w for kind in phrases.values() for w in kind] + ABSENT
    queries, negatives = embed(teacher, words), embed(teacher, list(defaults.negatives))
    vocabulary = prompt_set("classes", classes, None, [], None, len(classes)).encode(teacher)
    unit = feats / np.linalg.norm(feats, axis=1, keepdims=True)
    variants = {w: embed(teacher, attribute_variants(w, attribute_groups(defaults))) for w in words}
    rows = {}
    grid = rules_of(args, defaults, negatives, vocabulary, unit @ negatives.T)
    for (key, rule), contrast in itertools.product(grid.items(), (False, True)):
        scores = {kind: [] for kind in phrases}
        absent = []
        for word, q in zip(words, queries, strict=True):
            rel, threshold = rule(unit, q, variants[word] if contrast else None)
            match = rel >= threshold
            if word in ABSENT:
                absent.append(float(match.mean()))
                continue
            kind = next(k for k, group in phrases.items() if word in group)
            truth = phrases[kind][word]
            scores[kind].append(float((match & truth).sum() / max((match | truth).sum(), 1)))
        rows[f"{key}|{'contrast' if contrast else 'no contrast'}"] = {
            **{f"{k}_iou": float(np.mean(v)) for k, v in scores.items() if v},
            "absent_share": float(np.mean(absent)),
            "absent_share_max": float(np.max(absent)),
            "scale_value": rule.scale,
        }
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--name", default="dev")
    parser.add_argument("--scales", nargs="+", default=["scene", "1"])
    parser.add_argument("--temperatures", nargs="+", type=float, default=[1.0, 2.0, 4.0, 10.0])
    parser.add_argument("--thresholds", nargs="+", type=float, default=[0.6, 0.7, 0.8, 0.9, 0.95])
    parser.add_argument("--own-margins", nargs="+", type=float, default=[0.0, 0.25, 0.5])
    parser.add_argument("--gate-margins", nargs="+", type=float, default=[-0.5, 0.0, 0.5, 1.0])
    parser.add_argument("--fallback-thresholds", nargs="+", type=float, default=None)
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        defaults = compose(config_name="query", overrides=["phrases=[x]"]).relevancy
    per_run = {str(r): score_run(r, args, defaults) for r in args.runs}
    keys = list(next(iter(per_run.values())).keys())
    scored = {k: sorted({m for r in per_run for m in per_run[r][k]}) for k in keys}  # a kind one room lacks too
    means = {k: {m: float(np.mean([per_run[r][k][m] for r in per_run if m in per_run[r][k]])) for m in scored[k]}
             for k in keys}  # fmt: skip
    kinds = [k for k in ("name", "synonym", "paraphrase", "attribute", "part") if f"{k}_iou" in means[keys[0]]]
    print("| rule | settings | " + " | ".join(f"{k}s" for k in kinds) + " | absent (mean, max) |")
    print("|---" * (3 + len(kinds)) + "|")
    for k, m in means.items():
        rule, settings = k.split("|", 1)
        absent = f"{100 * m['absent_share']:.1f}%, {100 * m['absent_share_max']:.1f}%"
        scores = " | ".join(f"{m[f'{kind}_iou']:.2f}" for kind in kinds)
        print(f"| {rule} | {settings.replace('|', ', ')} | {scores} | {absent} |")
    figures = {"runs": list(per_run), "negatives": list(defaults.negatives), "means": means, "per_run": per_run}
    write_result(f"phrase_queries_{args.name}", figures)


if __name__ == "__main__":
    main()
