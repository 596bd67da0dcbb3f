"""How much a phrase applies to each pixel or point, and which instances (at which level of the
hierarchy) it picks out.

Two rules (`relevancy.rule`):
- `lerf`: LERF's (Kerr et al. 2023, section 3.3): against each canonical negative phrase ("object",
  "things", "stuff", "texture"), the pairwise softmax of the query's and the negative's
  similarity, and the lowest of those; 0.5 means the query fits no better than the closest
  negative. With a CLIP-family teacher's cosines (a right prompt at 0.2-0.35, leads of a few
  hundredths) a synonym or a paraphrase rarely clears a negative by a margin that a name does.
- `vocabulary`: the phrase is read through a vocabulary of prompts (the class names by default).
  On the text side the phrase names the prompts within `own_margin` of its most similar one,
  provided it is as close to that one as the vocabulary's nearest other class is (less
  `gate_margin`) and closer than every canonical negative (margins in units of the vocabulary's
  own spread of text similarities, so no absolute cosine). On the field side a
  point is relevant where its most similar prompt is one the phrase names: the same decision as
  the field's semantic labels, so a synonym or a paraphrase finds what its name finds. A phrase
  that names no prompt ("a piano" in a room of furniture) falls back to `lerf`, which keeps any
  phrase open to the field.

Either rule may contrast a phrase's attributes (`relevancy.attribute_contrast`, the words by group
in `relevancy.attributes`): a phrase holding a word
of an attribute group ("the red chair": a colour) matches only where the features are at least
as similar to it as to every variant with another word of that group ("the blue chair", "the
green chair", ...), so an attribute picks out the objects that have it without an absolute cosine,
and an attribute nothing in the room has ("the purple chair" among brown and red ones) matches
little.

The level is chosen per query (the paper's future work): the level whose matched
segments best cover the relevant points (highest IoU), so a phrase for a whole object takes the
object, and a phrase for a part takes the parts where the hierarchy has them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _unit(features: np.ndarray) -> np.ndarray:
    flat = features.reshape(-1, features.shape[-1]).astype(np.float32, copy=False)  # the division copies once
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
    # the softmax of two is a sigmoid of the difference
    return _sigmoid(temperature * (query_sim[:, None] - negative_sims) / scale).min(-1)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """Written through tanh so that a lead over a small scale (a scene's spread of a few
    hundredths) never overflows exp."""
    return 0.5 + 0.5 * np.tanh(0.5 * x)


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


def text_spread(prompts: np.ndarray) -> float:
    """The standard deviation of the pairwise cosines of a vocabulary's unit embeddings [K, C]:
    the unit its text-side margins are read in."""
    if len(prompts) < 2:
        raise ValueError("the vocabulary rule needs at least two prompts to read a spread from")
    sims = prompts @ prompts.T
    spread = float(sims[~np.eye(len(prompts), dtype=bool)].std())
    if not spread > 0:
        raise ValueError("the vocabulary's prompts are equally similar to each other: no spread to read margins in")
    return spread


def named_prompts(
    query: np.ndarray,
    prompts: np.ndarray,
    meanings: np.ndarray,
    negatives: np.ndarray,
    own_margin: float,
    gate_margin: float,
    spread: float,
) -> np.ndarray | None:
    """For a unit query [C], the vocabulary [K, C] with the meaning (class) of each prompt [K] and
    the canonical negatives [M, C]: which prompts [K] bool the phrase names (those within
    `own_margin` spreads of its most similar prompt), or None where it names none: its most
    similar prompt is farther from it than that prompt's nearest prompt of another meaning (less
    `gate_margin` spreads), or than a canonical negative. So a phrase names a class when it is as
    close to it as the vocabulary's classes are to each other: "a place to sleep" names the bed,
    "a piano" names no table."""
    sims = prompts @ query
    best = int(sims.argmax())
    neighbour = np.where(meanings == meanings[best], -np.inf, prompts @ prompts[best]).max()
    if sims[best] < neighbour - gate_margin * spread or sims[best] < (negatives @ query).max():
        return None
    return sims >= sims[best] - own_margin * spread


def vocabulary_relevancy(
    features: np.ndarray, named: np.ndarray, prompts: np.ndarray, temperature: float, scale: float
) -> np.ndarray:
    """features [..., C] -> relevancy [...] in (0, 1): the sigmoid of how far the best named prompt
    [K] bool leads the best other prompt [K, C] (t / s as in `relevancy`); 0.5 at the boundary of
    the field's own labels."""
    flat = _unit(features)
    if named.all():
        return np.ones(features.shape[:-1])
    sims = flat @ prompts.T
    lead = sims[:, named].max(-1) - sims[:, ~named].max(-1)
    return _sigmoid(temperature * lead / scale).reshape(features.shape[:-1])


def attribute_variants(phrase: str, groups: dict[str, list[str]]) -> list[str]:
    """The phrase with each word of an attribute group swapped for every other word of that group
    ("the red chair" -> "the blue chair", ...); [] where it holds none."""
    words = phrase.split()
    variants = []
    for i, word in enumerate(words):
        for group in groups.values():
            if word.lower() in group:
                variants += [" ".join([*words[:i], other, *words[i + 1 :]]) for other in group if other != word.lower()]
    return variants


def attribute_gate(features: np.ndarray, query: np.ndarray, variants: np.ndarray) -> np.ndarray:
    """[...] bool: where features [..., C] are at least as similar to the unit query [C] as to every
    unit variant [V, C] of it (all True without variants)."""
    if not len(variants):
        return np.ones(features.shape[:-1], bool)
    flat = _unit(features)
    return ((flat @ query) >= (flat @ variants.T).max(-1)).reshape(features.shape[:-1])


@dataclass(frozen=True)
class PhraseRule:
    """How much a phrase applies to features, by one of the two rules (module docstring)."""

    negatives: np.ndarray  # [M, C] unit, the canonical negatives
    temperature: float
    scale: float  # `relevancy_scale`
    threshold: float  # of the lerf rule (the vocabulary rule's fallback)
    vocabulary: np.ndarray | None  # [K, C] unit prompts; None: the lerf rule
    meanings: np.ndarray | None = None  # [K] the class each prompt stands for (prompts of one class: one meaning)
    own_margin: float = 0.0  # vocabulary rule, in units of `spread`
    gate_margin: float = 0.0
    spread: float = 1.0  # `text_spread` of the vocabulary

    def __call__(
        self, features: np.ndarray, query: np.ndarray, variants: np.ndarray | None = None
    ) -> tuple[np.ndarray, float]:
        """features [..., C], a unit query [C] and its attribute variants [V, C] (None or none: no
        contrast) -> relevancy [...] and the value at which it matches (0 where a variant fits better)."""
        rel, threshold = self._relevancy(features, query)
        if variants is not None and len(variants):
            rel = np.where(attribute_gate(features, query, variants), rel, 0.0)
        return rel, threshold

    def _relevancy(self, features: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, float]:
        if self.vocabulary is not None:
            named = named_prompts(
                query, self.vocabulary, self.meanings, self.negatives, self.own_margin, self.gate_margin, self.spread
            )
            if named is not None:
                return vocabulary_relevancy(features, named, self.vocabulary, self.temperature, self.scale), 0.5
        return relevancy(features, query, self.negatives, self.temperature, self.scale), self.threshold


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
