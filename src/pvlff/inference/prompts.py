"""Open-vocabulary prompts: which words to query, what scene class each stands for, and their
embeddings through the semantic teacher's text encoder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from data_modules.classes import ClassSet
from pvlff.teachers.base import FeatureTeacher


@dataclass(frozen=True)
class Prompts:
    words: list[str]  # [P]
    class_ids: np.ndarray  # [P] scene class each prompt stands for, -1 if none (scored as void)
    embeddings: np.ndarray  # [P, C] unit rows in the teacher's feature space

    def classify(self, features: np.ndarray, chunk: int = 65536) -> tuple[np.ndarray, np.ndarray]:
        """Prompt index [...] of highest cosine similarity for features [..., C], and the
        similarities [..., P]."""
        flat = features.reshape(-1, features.shape[-1]).astype(np.float32)
        flat /= np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12)
        sims = np.concatenate([part @ self.embeddings.T for part in np.split(flat, range(chunk, len(flat), chunk))])
        return sims.argmax(-1).reshape(features.shape[:-1]), sims.reshape(*features.shape[:-1], -1)


def prompt_words(source: str, classes: ClassSet, file: str | None, words: list[str]) -> list[str]:
    """The prompts of `source`: "classes" (the scene's class names but void), "file" (one prompt
    a line in `file`, blank lines and # comments skipped) or "list" (`words`)."""
    if source == "classes":
        found = [n for i, n in enumerate(classes.names) if i != classes.void_id]
    elif source == "file":
        if not file or not Path(file).is_file():
            raise FileNotFoundError(f"prompts.file: {file!r} is not a file (one prompt a line)")
        lines = (line.strip() for line in Path(file).read_text().splitlines())
        found = [line for line in lines if line and not line.startswith("#")]
    elif source == "list":
        found = [str(w).strip() for w in words if str(w).strip()]
    else:
        raise ValueError(f"prompts.source must be classes, file or list, got {source!r}")
    if not found:
        raise ValueError(f"no prompts from prompts.source={source!r}: give at least one class name or phrase")
    if len(set(found)) != len(found):
        raise ValueError(f"duplicate prompts: {sorted({w for w in found if found.count(w) > 1})}")
    return found


def encode_prompts(words: list[str], classes: ClassSet, teacher: FeatureTeacher) -> Prompts:
    """Embed the prompts with the teacher's text side (NoTextEncoderError if it has none)."""
    embeddings = np.asarray(teacher.encode_text(words), dtype=np.float32)
    if embeddings.shape != (len(words), teacher.dim):
        raise ValueError(f"teacher {teacher.name!r} embedded {len(words)} prompts as {embeddings.shape}")
    embeddings /= np.maximum(np.linalg.norm(embeddings, axis=1, keepdims=True), 1e-12)
    ids = np.array([classes.names.index(w) if w in classes.names else -1 for w in words], dtype=np.int64)
    return Prompts(words, ids, embeddings)
