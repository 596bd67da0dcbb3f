"""How much a phrase applies to each pixel or point, and which instances (at which level of the
hierarchy) it picks out.

Relevancy is LERF's (Kerr et al. 2023, section 3.3): against each canonical negative phrase
("object", "things", "stuff", "texture"), the pairwise softmax of the query's and the negative's
similarity, and the lowest of those; 0.5 means the query fits no better than the closest
negative. The level is chosen per query (the paper's future work): the level whose matched
segments best cover the relevant points (highest IoU), so a phrase for a whole object takes the
object, and a phrase for a part takes the parts where the hierarchy has them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _unit(features: np.ndarray) -> np.ndarray:
    flat = features.reshape(-1, features.shape[-1]).astype(np.float32)
    return flat / np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12)


def relevancy(
    features: np.ndarray, query: np.ndarray, negatives: np.ndarray, temperature: float, scale: float = 1.0
) -> np.ndarray:
    """features [..., C] (any norm), query [C] and negatives [M, C] unit -> relevancy [...] in (0, 1):
    min over negatives of exp(t q / s) / (exp(t q / s) + exp(t n / s)) with q, n cosine similarities
    and s the `scale` of the teacher's similarities (1: LERF's raw cosines; `relevancy_scale` of
    `scene`: in units of the scene's own spread, so one threshold fits teachers of any similarity
    range)."""
    flat = _unit(features)
    return lerf_relevancy(flat @ query, flat @ negatives.T, temperature, scale).reshape(features.shape[:-1])


def lerf_relevancy(query_sim: np.ndarray, negative_sims: np.ndarray, temperature: float, scale: float) -> np.ndarray:
    """`relevancy` from the cosine similarities to the query [N] and to the negatives [N, M]."""
    # the softmax of two is a sigmoid of the difference: stable for any temperature
    pair = 1.0 / (1.0 + np.exp(-temperature * (query_sim[:, None] - negative_sims) / scale))
    return pair.min(-1)


def spread_of(negative_sims: np.ndarray) -> float:
    """The spread of a scene's similarities, read from its own features without labels: the
    standard deviation over the features of their cosine similarities to each canonical negative
    [N, M], averaged over the negatives. A CLIP-family teacher's cosines sit within a few
    hundredths, an exact text embedding's within tenths; a lead divided by this is a lead in the
    scene's terms."""
    spread = float(negative_sims.std(axis=0).mean())
    if not np.isfinite(spread) or spread <= 0:
        raise ValueError("the features' similarities to the negatives do not vary: no scale to read from them")
    return spread


def relevancy_scale(setting, features: np.ndarray, negatives: np.ndarray) -> float:
    """`relevancy.scale` as a number: `scene` reads it from the features [..., C] and the negatives
    [M, C] (`spread_of`), a number is taken as it is."""
    if setting == "scene":
        return spread_of(_unit(features) @ negatives.T)
    if isinstance(setting, int | float) and setting > 0:
        return float(setting)
    raise ValueError(f"relevancy.scale must be 'scene' or a positive number, got {setting!r}")


@dataclass(frozen=True)
class LevelMatch:
    """The instances a phrase picks out at one level of the hierarchy."""

    level: int
    segments: list[int]  # ids of the matched segments at that level
    iou: float  # of their union with the relevant elements


def match_segments(segments: np.ndarray, relevant: np.ndarray, min_share: float) -> list[int]:
    """Ids of the segments [N] (0: none) of which at least `min_share` of the elements are relevant [N]."""
    ids, inverse = np.unique(segments, return_inverse=True)
    share = np.bincount(inverse, weights=relevant.astype(np.float64)) / np.bincount(inverse)
    return [int(i) for i, s in zip(ids, share, strict=True) if i != 0 and s >= min_share]


def match_levels(by_level: np.ndarray, relevant: np.ndarray, min_share: float) -> list[LevelMatch]:
    """For segment ids at every level [L, N] and the relevant elements [N]: the matched segments
    of each level and the IoU of their union with the relevant elements."""
    matches = []
    for level, segments in enumerate(by_level):
        ids = match_segments(segments, relevant, min_share)
        chosen = np.isin(segments, ids)
        union = np.count_nonzero(chosen | relevant)
        iou = np.count_nonzero(chosen & relevant) / union if union else 0.0
        matches.append(LevelMatch(level, ids, float(iou)))
    return matches


def best_level(matches: list[LevelMatch]) -> LevelMatch:
    """The level of highest IoU; of equals, the one in fewest pieces (the same points as whole
    instances), then the finest."""
    return max(matches, key=lambda m: (m.iou, -len(m.segments), -m.level))
