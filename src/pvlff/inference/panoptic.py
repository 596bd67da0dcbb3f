"""From per-pixel (or per-point) predictions to panoptic output: semantic denoising inside
instances, and the fusion of classes and instances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pvlff.inference.prompts import Prompts


def class_counts(semantic: np.ndarray, instance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elements of each class in each instance [I, K+1] (column c: class c-1) and the row of
    every element [N]. semantic, instance: int arrays of one shape; classes >= -1."""
    sem = semantic.reshape(-1) + 1
    _, inst_idx = np.unique(instance.reshape(-1), return_inverse=True)
    counts = np.zeros((inst_idx.max() + 1, sem.max() + 1), np.int64)
    np.add.at(counts, (inst_idx, sem), 1)
    return counts, inst_idx


def denoise_majority(semantic: np.ndarray, instance: np.ndarray) -> np.ndarray:
    """Every element of an instance takes the instance's most frequent class (over all views).
    semantic, instance: int arrays of one shape; classes >= -1 (-1 kept as a class)."""
    counts, inst_idx = class_counts(semantic, instance)
    return (counts.argmax(1)[inst_idx] - 1).reshape(semantic.shape)


def class_share(semantic: np.ndarray, instance: np.ndarray) -> np.ndarray:
    """For every element, the share of its instance's elements that hold its class.
    semantic, instance: int arrays of one shape; returns floats of that shape."""
    counts, inst_idx = class_counts(semantic, instance)
    share = counts / counts.sum(1, keepdims=True)
    return share[inst_idx, semantic.reshape(-1) + 1].reshape(semantic.shape)


def prompt_margin(similarity: np.ndarray) -> np.ndarray:
    """How far the most similar entry leads the runner-up: similarity [..., G] -> [...]
    (the whole top similarity with a single prompt)."""
    if similarity.shape[-1] < 2:
        return similarity[..., 0]
    top2 = np.partition(similarity, -2, axis=-1)[..., -2:]
    return top2[..., 1] - top2[..., 0]


def denoise_similarity(similarity: np.ndarray, instance: np.ndarray) -> np.ndarray:
    """Every element of an instance takes the prompt of highest mean similarity over the
    instance. similarity [..., P], instance [...]; returns prompt indices [...]."""
    sims = similarity.reshape(-1, similarity.shape[-1])
    _, inst_idx = np.unique(instance.reshape(-1), return_inverse=True)
    sums = np.zeros((inst_idx.max() + 1, sims.shape[1]))
    np.add.at(sums, inst_idx, sims)
    return sums.argmax(1)[inst_idx].reshape(instance.shape)


def is_thing(semantic: np.ndarray, thing_mask: np.ndarray) -> np.ndarray:
    """Where class ids [...] are thing classes (thing_mask [K] bool); unknown ids (< 0) are not."""
    out = np.zeros(semantic.shape, bool)
    known = semantic >= 0
    out[known] = thing_mask[semantic[known]]
    return out


def fuse(semantic: np.ndarray, instance: np.ndarray, thing_mask: np.ndarray) -> np.ndarray:
    """Panoptic instance ids: the instance id on thing classes, 0 on stuff (one segment per class)
    and on unknown classes (< 0). thing_mask [K] bool over class ids."""
    return np.where(is_thing(semantic, thing_mask), instance, 0)


@dataclass(frozen=True)
class PanopticPrediction:
    """What a prediction says of every pixel or point (any one shape [...]); None where not
    predicted. Class ids are the scene's, a prompt of no scene class reads as void."""

    semantic: np.ndarray | None  # raw: the class of the most similar prompt
    denoised: np.ndarray | None  # after denoising inside the instances
    segments: np.ndarray | None  # instance ids (0: none)


DENOISE_SCOPES = ("all", "things")
MARGIN_UNITS = ("cosine", "quantile")


@dataclass(frozen=True)
class Denoising:
    """How classes are denoised inside instances. method: majority (the vote of raw classes) or
    similarity (the prompt of highest mean similarity). scope: all, every element takes its
    instance's class (published); things, only elements of a raw thing class take it and stuff
    keeps its raw class (a cluster that straddles wall and floor cannot turn one into the other,
    while stray thing pixels on a surface still join it). min_share: a raw class holding at least
    this share of an instance keeps its elements there, and only smaller shares (strays) take the
    instance's class: a cluster that straddles two objects keeps both, where a vote would hand
    the minority's pixels to the majority (1: every element takes the instance's class, as
    published). stuff_margin: an element of a raw stuff class whose most similar class leads the
    runner-up class by at least this cosine margin keeps its class: a cluster that reaches across a
    surface cannot take the surface's elements the field is sure of, while unsure ones still take
    the vote (thing elements are left to min_share: a thing class kept against its instance would
    make a segment of its own); None: none is kept for its margin (published). stuff_margin_unit:
    cosine (the margin is a cosine difference) or quantile (the margin is the `stuff_margin`
    quantile of the leads of the raw stuff elements labelled together, a view's or a point set's:
    relative to the teacher's own similarity scale, so one value fits an exact embedding and a
    CLIP-family teacher whose leads are a few hundredths)."""

    method: str
    scope: str
    min_share: float
    stuff_margin: float | None
    stuff_margin_unit: str = "cosine"

    def __post_init__(self):
        if self.method not in ("majority", "similarity"):
            raise ValueError(f"denoise.method must be majority or similarity, got {self.method!r}")
        if self.scope not in DENOISE_SCOPES:
            raise ValueError(f"denoise.scope must be one of {DENOISE_SCOPES}, got {self.scope!r}")
        if not 0.0 <= self.min_share <= 1.0:
            raise ValueError(f"denoise.min_share must lie in [0, 1], got {self.min_share}")
        if self.stuff_margin_unit not in MARGIN_UNITS:
            raise ValueError(f"denoise.stuff_margin_unit must be one of {MARGIN_UNITS}, got {self.stuff_margin_unit!r}")
        top = 2.0 if self.stuff_margin_unit == "cosine" else 1.0
        if self.stuff_margin is not None and not 0.0 <= self.stuff_margin <= top:
            unit = self.stuff_margin_unit
            raise ValueError(f"denoise.stuff_margin must be null or a {unit} in [0, {top:g}], got {self.stuff_margin}")

    def sure_stuff(self, semantic: np.ndarray, similarity: np.ndarray, thing_mask: np.ndarray) -> np.ndarray:
        """[...] bool: the raw stuff elements whose lead [..., G] reaches the stuff margin."""
        stuff = ~is_thing(semantic, thing_mask)
        lead = prompt_margin(similarity)
        if self.stuff_margin_unit == "cosine":
            return stuff & (lead >= self.stuff_margin)
        if not stuff.any():
            return stuff
        return stuff & (lead >= np.quantile(lead[stuff], self.stuff_margin))


def predict_labels(
    prompts: Prompts | None,
    similarity: np.ndarray | None,
    segments: np.ndarray | None,
    denoising: Denoising,
    void_id: int,
    thing_mask: np.ndarray,
) -> PanopticPrediction:
    """Similarity to the prompts [..., P] -> raw classes (the class of the top prompt) -> classes
    denoised inside `segments` [...] as `denoising` says; thing_mask [K] bool over class ids."""
    if prompts is None or similarity is None:
        return PanopticPrediction(None, None, segments)
    similarity, class_ids = prompts.by_class(similarity)  # [..., G], [G]: synonyms are one meaning
    class_ids = np.where(class_ids < 0, void_id, class_ids)
    semantic = class_ids[similarity.argmax(-1)]
    if segments is None:
        return PanopticPrediction(semantic, None, segments)
    if denoising.method == "majority":
        denoised = denoise_majority(semantic, segments)
    else:
        denoised = class_ids[denoise_similarity(similarity, segments)]
    if denoising.scope == "things":
        denoised = np.where(is_thing(semantic, thing_mask), denoised, semantic)
    if denoising.min_share < 1:
        denoised = np.where(class_share(semantic, segments) >= denoising.min_share, semantic, denoised)
    if denoising.stuff_margin is not None:
        denoised = np.where(denoising.sure_stuff(semantic, similarity, thing_mask), semantic, denoised)
    return PanopticPrediction(semantic, denoised, segments)
