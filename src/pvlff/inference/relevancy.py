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


def relevancy(features: np.ndarray, query: np.ndarray, negatives: np.ndarray, temperature: float) -> np.ndarray:
    """features [..., C] (any norm), query [C] and negatives [M, C] unit -> relevancy [...] in (0, 1):
    min over negatives of exp(t q) / (exp(t q) + exp(t n)) with q, n cosine similarities."""
    flat = features.reshape(-1, features.shape[-1]).astype(np.float32)
    flat /= np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12)
    q = flat @ query  # [N]
    n = flat @ negatives.T  # [N, M]
    # the softmax of two is a sigmoid of the difference: stable for any temperature
    pair = 1.0 / (1.0 + np.exp(-temperature * (q[:, None] - n)))
    return pair.min(-1).reshape(features.shape[:-1])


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
