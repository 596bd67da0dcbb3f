"""The table stage: collect every job of a pvlff-train multirun (its config and its evaluation)
into the paper's Table III layout, as markdown and LaTeX, with the mean and spread over seeds;
under it the paper's own comparisons beside ours (a grid of conf/ablation rows) and the per-scene
table of Tables I and II (a grid swept over data.scene)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pvlff.tables import claims as table_claims
from pvlff.tables import scenes as table_scenes

log = logging.getLogger(__name__)

SWITCHES = (("Feature HHE", "feature_hhe"), ("Decoupling", "feature_decoupling"), ("Instance", "instance_feature"))
SCORES = (
    ("mCov", "mcov", None),
    ("mWCov", "mwcov", None),
    ("mIoU", "miou", "miou_denoised"),
    ("mAcc", "macc", "macc_denoised"),
)


def read_job(job: Path, name: str) -> dict:
    """A job's switches, the overrides that name its row, its seed, and its evaluation or failure."""
    cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
    overrides = [str(o) for o in OmegaConf.load(job / ".hydra" / "overrides.yaml")]
    vl = cfg.teacher.get("vl")
    metrics_path = job / "eval" / "metrics.json"
    failed = (job / "FAILED.txt").is_file() or not metrics_path.is_file()
    return {
        "job": name,
        "overrides": [o for o in overrides if not o.startswith("seed=")],
        "seed": int(cfg.seed),
        "scene": str(cfg.data.scene),
        "switches": [bool(cfg.model[key]) for _, key in SWITCHES] + [bool(cfg.model.slow_center.enabled)],
        "teacher": vl.name if vl is not None else "none",
        "metrics": None if failed else json.loads(metrics_path.read_text()),
        "failure": (job / "FAILED.txt").read_text().strip().splitlines()[-1] if (job / "FAILED.txt").is_file() else
                   (None if metrics_path.is_file() else "no eval/metrics.json"),
    }  # fmt: skip


def collect(multiruns: list[Path]) -> list[dict]:
    """The jobs of one multirun or of several (a grid run in parts, e.g. a seed each), named
    `<job>` or `<multirun>/<job>`."""
    jobs = []
    for multirun in multiruns:
        if not multirun.is_dir():
            raise FileNotFoundError(f"{multirun}: no such multirun folder")
        found = [p for p in multirun.iterdir() if (p / ".hydra" / "config.yaml").is_file()]
        if not found:
            raise FileNotFoundError(f"{multirun}: no job folders with .hydra/config.yaml (not a pvlff-train multirun)")
        for job in sorted(found, key=lambda p: int(p.name) if p.name.isdigit() else p.name):
            jobs.append(read_job(job, f"{multirun.name}/{job.name}" if len(multiruns) > 1 else job.name))
    return jobs


def _cell(values: list[float | None]) -> str:
    """Mean (and spread over seeds) of a score; '–' where not predicted."""
    known = [v for v in values if v is not None]
    if not known:
        return "–"
    mean = float(np.mean(known))
    return f"{mean:.1f}" if len(known) == 1 else f"{mean:.1f} ± {float(np.std(known)):.1f}"


def rows(jobs: list[dict], leave_out: str | None = None) -> list[dict]:
    """One row per distinct configuration (seeds pooled, and the overrides starting with
    `leave_out` too), named by the overrides in which the jobs differ, in the order the sweep ran
    them."""
    common = set.intersection(*(set(j["overrides"]) for j in jobs))
    grouped: dict[str, list[dict]] = {}
    for job in jobs:
        kept = [o for o in job["overrides"] if o not in common and not (leave_out and o.startswith(leave_out))]
        grouped.setdefault(",".join(kept) or "defaults", []).append(job)
    return [{"name": name, "jobs": members} for name, members in grouped.items()]


def grid_lines(jobs: list[dict], latex: bool) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the Table III grid."""
    mark = ("\\checkmark", "") if latex else ("✓", "")
    head = ["Row"] + [t for t, _ in SWITCHES] + ["Slow center", "Teacher"]
    for title, _, denoised in SCORES:
        head.append(f"{title} ({title}*)" if denoised else title)
    head += ["seeds", "failed"]
    lines = []
    for row in rows(jobs):
        first = row["jobs"][0]
        done = [j["metrics"] for j in row["jobs"] if j["metrics"] is not None]
        cells = [row["name"]] + [mark[0] if on else mark[1] for on in first["switches"]] + [first["teacher"]]
        for _, key, denoised in SCORES:
            text = _cell([m.get(key) for m in done])
            cells.append(f"{text} ({_cell([m.get(denoised) for m in done])})" if denoised else text)
        failed = [f"{j['job']}: {j['failure']}" for j in row["jobs"] if j["metrics"] is None]
        cells += [str(len(row["jobs"])), "; ".join(failed) if failed else ""]
        lines.append(cells)
    return head, lines


def render(head: list[str], lines: list[list[str]], latex: bool) -> str:
    """A table as markdown or as a LaTeX tabular (first column left, the rest centred)."""
    if latex:
        body = [" & ".join(map(_tex, cells)) + " \\\\" for cells in lines]
        spec = "l" + "c" * (len(head) - 1)
        top = " & ".join(map(_tex, head)) + " \\\\"
        return "\n".join(["\\begin{tabular}{" + spec + "}", "\\toprule", top, "\\midrule", *body,
                          "\\bottomrule", "\\end{tabular}"])  # fmt: skip
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return "\n".join(out + ["| " + " | ".join(cells) + " |" for cells in lines])


def _tex(text: str) -> str:
    return text.replace("_", "\\_").replace("^", "\\^{}").replace("±", "$\\pm$").replace("–", "--")


def render_all(cfg: DictConfig, jobs: list[dict], latex: bool) -> str:
    """The grid, then the paper's comparisons (where the grid has Table III rows) and the
    per-scene table (where it sweeps more than one scene)."""
    parts = [render(*grid_lines(jobs, latex), latex)]
    claims = table_claims.comparisons(rows(jobs), cfg.paper_rows, cfg.comparisons) if cfg.paper_rows else []
    if claims:
        head = [
            "Paper's comparison (Table III)",
            "Rows",
            "Score",
            "Paper",
            "Ours (mean ± sd over seeds)",
            "Ours vs paper",
        ]
        parts.append(render(head, [table_claims.cells(c) for c in claims], latex))
    if len({j["scene"] for j in jobs}) > 1:
        parts.append(render(*table_scenes.lines(rows(jobs, leave_out=table_scenes.SCENE)), latex))
    return "\n\n".join(parts)


def table(cfg: DictConfig) -> dict:
    """Print and write (table.md, table.tex, jobs.json in the stage's run folder) the table of a
    multirun; failed jobs are listed in the table, not dropped."""
    given = cfg.multirun_dir
    multiruns = [Path(p) for p in given] if OmegaConf.is_list(given) else [Path(given)]
    jobs = collect(multiruns)
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    markdown, latex = render_all(cfg, jobs, latex=False), render_all(cfg, jobs, latex=True)
    (out / "table.md").write_text(markdown + "\n")
    (out / "table.tex").write_text(latex + "\n")
    (out / "jobs.json").write_text(json.dumps(jobs, indent=1))
    print(markdown)
    failed = [j["job"] for j in jobs if j["metrics"] is None]
    log.info("%d jobs of %s, %d failed %s -> %s", len(jobs), given, len(failed), failed or "", out)
    return {"jobs": jobs, "markdown": markdown, "latex": latex}
