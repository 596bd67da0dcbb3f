"""The comparisons the paper draws from its Table III, beside ours: for each, the paper's two
scores and their difference, our means over seeds and theirs, and whether ours agrees with the
paper beyond the seed spread (the sum of the two rows' standard deviations)."""

from __future__ import annotations

import re

import numpy as np

ROW = re.compile(r"^ablation=(\d+)_")


def row_number(job: dict) -> int | None:
    """The Table III row of a job: its ablation's leading digits (None without an ablation)."""
    numbers = [int(m.group(1)) for o in job["overrides"] if (m := ROW.match(o))]
    return numbers[0] if numbers else None


def jobs_by_row(rows: list[dict]) -> dict[int, list[dict]]:
    """The finished jobs' metrics of each Table III row of the grid; a row number that names two
    configurations of the grid (another setting swept beside the ablation) is left out, as its
    seeds would pool unlike runs."""
    numbered: dict[int, list[list[dict]]] = {}
    for row in rows:
        number = row_number(row["jobs"][0])
        if number is not None:
            numbered.setdefault(number, []).append([j["metrics"] for j in row["jobs"] if j["metrics"] is not None])
    return {n: groups[0] for n, groups in numbered.items() if len(groups) == 1}


def _stats(metrics: list[dict], score: str) -> tuple[float, float, int] | None:
    """Mean, standard deviation and count of a score over seeds; None where none predicted it."""
    values = [m.get(score) for m in metrics]
    if not values or any(v is None for v in values):
        return None
    return float(np.mean(values)), float(np.std(values)), len(values)


def verdict(paper_diff: float, ours: tuple[float, float, int], theirs: tuple[float, float, int]) -> str:
    diff, spread = ours[0] - theirs[0], ours[1] + theirs[1]
    same = np.sign(diff) == np.sign(paper_diff)
    if min(ours[2], theirs[2]) < 2:
        return ("same sign" if same else "opposite sign") + " (one seed: no spread)"
    if abs(diff) <= spread:
        return f"within the seed spread ({spread:.1f})"
    return "agrees" if same else "disagrees"


def compare(claim: dict, ours: dict[int, list[dict]], paper: dict) -> dict:
    """One comparison: `claim` names a row, the row it is compared with (or `best`: the best
    other row that has the score) and the score."""
    row, against, score = int(claim["row"]), claim["against"], str(claim["score"])
    out = {"claim": str(claim["claim"]), "score": score, "row": row, "against": against}
    others = [n for n in paper if n != row and paper[n][score] is not None]
    paper_against = max(others, key=lambda n: paper[n][score]) if against == "best" else int(against)
    out["paper"] = (paper[row][score], paper[paper_against][score], paper_against)
    mine = {n: s for n, m in ours.items() if (s := _stats(m, score)) is not None}
    ours_against = (
        max((n for n in mine if n != row), key=lambda n: mine[n][0], default=None)
        if against == "best"
        else int(against)
    )
    if row not in mine or ours_against not in mine:
        out.update(ours=None, verdict="not in this grid")
        return out
    out["ours"] = (mine[row], mine[ours_against], ours_against)
    out["verdict"] = verdict(out["paper"][0] - out["paper"][1], mine[row], mine[ours_against])
    return out


def comparisons(rows: list[dict], paper: dict, claims: list[dict]) -> list[dict]:
    ours = jobs_by_row(rows)
    return [compare(c, ours, paper) for c in claims] if ours else []


def cells(c: dict) -> list[str]:
    """A comparison as table cells: claim, rows, score, paper, ours, verdict."""
    a, b, paper_against = c["paper"]
    rows = f"{c['row']} vs {'best other' if c['against'] == 'best' else c['against']}"
    paper = f"{a:.1f} vs {b:.1f} (row {paper_against}: {a - b:+.1f})"
    if c["ours"] is None:
        ours = "–"
    else:
        a_stats, b_stats, ours_against = c["ours"]
        ours = f"{_spread(*a_stats)} vs {_spread(*b_stats)} (row {ours_against}: {a_stats[0] - b_stats[0]:+.1f})"
    return [c["claim"], rows, c["score"], paper, ours, c["verdict"]]


def _spread(mean: float, sd: float, count: int) -> str:
    return f"{mean:.1f}" if count == 1 else f"{mean:.1f} ± {sd:.1f}"
