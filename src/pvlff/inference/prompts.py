"""Open-vocabulary prompts: which words to query, what scene class each stands for, which classes
are scored, and their embeddings through the semantic teacher's text encoder.

Three ways to give them (`prompt_set`):
- the scene's class names;
- phrases, in a text file (one a line) or a list, where `class: phrase, phrase` makes several
  phrases stand for one class (`sofa: couch, settee, sofa`) and a lone phrase stands for the
  class of that name, or for none;
- a label map in the published CSV layout (`id,prompt,evaluated,type`, conf/prompts/): every row
  a prompt, the rows with evaluated=1 the classes scored.

A pixel takes the prompt of highest similarity, then that prompt's class. A prompt of no scored
class predicts void, and ground truth of a class that is not scored is left out: so the published
evaluation scores them (ethz-asl/pvlff, autolabel/evaluation.py, OpenVocabEvaluator2D.eval: the
ground truth is masked to the evaluated labels, and a pixel whose prompt is not evaluated counts
against its true class and for none).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from data_modules.class_map import ClassMap
from data_modules.classes import ClassSet
from pvlff.teachers.base import FeatureTeacher


class PromptError(ValueError):
    """Prompts that cannot be read or do not fit the scene's class set."""


@dataclass(frozen=True)
class PromptSet:
    words: list[str]  # [P]
    class_ids: np.ndarray  # [P] scene class each prompt stands for, -1 if none (scored as void)
    evaluated: np.ndarray | None  # [K] bool, the scene classes scored; None: every class but void

    def encode(self, teacher: FeatureTeacher) -> Prompts:
        """Embed the prompts with the teacher's text side (NoTextEncoderError if it has none)."""
        embeddings = np.asarray(teacher.encode_text(self.words), dtype=np.float32)
        if embeddings.shape != (len(self.words), teacher.dim):
            raise ValueError(f"teacher {teacher.name!r} embedded {len(self.words)} prompts as {embeddings.shape}")
        embeddings /= np.maximum(np.linalg.norm(embeddings, axis=1, keepdims=True), 1e-12)
        return Prompts(self.words, self.class_ids, embeddings, self.evaluated)


@dataclass(frozen=True)
class Prompts:
    words: list[str]  # [P]
    class_ids: np.ndarray  # [P] scene class each prompt stands for, -1 if none (scored as void)
    embeddings: np.ndarray  # [P, C] unit rows in the teacher's feature space
    evaluated: np.ndarray | None = None  # [K] bool, the scene classes scored; None: every class but void

    def classify(self, features: np.ndarray, chunk: int = 65536) -> tuple[np.ndarray, np.ndarray]:
        """Prompt index [...] of highest cosine similarity for features [..., C], and the
        similarities [..., P]."""
        flat = features.reshape(-1, features.shape[-1]).astype(np.float32)
        flat /= np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12)
        sims = np.concatenate([part @ self.embeddings.T for part in np.split(flat, range(chunk, len(flat), chunk))])
        return sims.argmax(-1).reshape(features.shape[:-1]), sims.reshape(*features.shape[:-1], -1)

    @property
    def meanings(self) -> np.ndarray:
        """[P] what each prompt means: its class id, or -1 - its index for a prompt of no class (a
        meaning of its own)."""
        return np.where(self.class_ids >= 0, self.class_ids, -1 - np.arange(len(self.words)))

    def by_class(self, similarity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Similarities to the prompts [..., P] -> to their meanings [..., G] and the class of each
        meaning [G] (-1: none): the prompts of one class become one meaning (their highest
        similarity, so the argmax picks the class of the top prompt), a prompt of no class stays
        one of its own. In order of first appearance; unchanged where no two prompts share a class."""
        groups: dict[int, list[int]] = {}
        for p, m in enumerate(self.meanings.tolist()):
            groups.setdefault(m, []).append(p)
        if len(groups) == len(self.words):
            return similarity, self.class_ids
        grouped = np.stack([similarity[..., cols].max(-1) for cols in groups.values()], axis=-1)
        return grouped, np.array([max(k, -1) for k in groups], dtype=np.int64)


def prompt_set(
    source: str,
    classes: ClassSet,
    file: str | None,
    words: list[str],
    class_map: str | None,
    max_prompts: int,
) -> PromptSet:
    """The prompts of `source`: "classes" (the scene's class names but void), "file" (a text file
    of phrases and `class: phrase, ...` groups, blank lines and # comments skipped, or a label-map
    CSV) or "list" (`words`, each a phrase or a group). `class_map` (a conf/classes/maps CSV) names
    the scene class of a label map's dataset ids; without it a label map's evaluated prompts must
    be scene class names."""
    if source == "classes":
        ids = [i for i in range(len(classes)) if i != classes.void_id]
        found = PromptSet([classes.names[i] for i in ids], np.array(ids, dtype=np.int64), None)
    elif source == "file":
        if not file or not Path(file).is_file():
            raise FileNotFoundError(f"prompts.file: {file!r} is not a file (phrases one a line, or a label-map CSV)")
        path = Path(file)
        is_map = path.suffix.lower() == ".csv"
        found = read_label_map(path, classes, class_map) if is_map else read_phrase_file(path, classes)
    elif source == "list":
        lines = [(f"prompts.words[{i}]", str(w)) for i, w in enumerate(words) if str(w).strip()]
        found = phrases(lines, classes)
    else:
        raise PromptError(f"prompts.source must be classes, file or list, got {source!r}")
    if not found.words:
        raise PromptError(f"no prompts from prompts.source={source!r}: give at least one class name or phrase")
    if len(found.words) > max_prompts:
        raise PromptError(
            f"{len(found.words)} prompts from prompts.source={source!r}: more than prompts.max={max_prompts} "
            "(every prompt is a similarity per pixel and view; raise prompts.max if you mean it)"
        )
    duplicates = sorted({w for w in found.words if found.words.count(w) > 1})
    if duplicates:
        raise PromptError(f"duplicate prompts from prompts.source={source!r}: {duplicates}")
    return found


def read_phrase_file(path: Path, classes: ClassSet) -> PromptSet:
    """A text file of phrases and groups (`prompt_set`)."""
    lines = [(f"{path}:{n}", line) for n, line in enumerate(path.read_text().splitlines(), 1)]
    return phrases([(at, line) for at, line in lines if line.strip() and not line.strip().startswith("#")], classes)


def phrases(lines: list[tuple[str, str]], classes: ClassSet) -> PromptSet:
    """Phrases and `class: phrase, phrase` groups, each with where it was read ([(where, text)])."""
    words, ids = [], []
    for where, text in lines:
        name, sep, rest = text.partition(":")
        if not sep:
            words.append(text.strip())
            ids.append(classes.names.index(words[-1]) if words[-1] in classes.names else -1)
            continue
        name = name.strip()
        if name not in classes.names or classes.names.index(name) == classes.void_id:
            raise PromptError(
                f"{where}: {name!r} is not a class of the scene's set {classes.name!r} "
                f"({', '.join(n for i, n in enumerate(classes.names) if i != classes.void_id)})"
            )
        group = [p.strip() for p in rest.split(",")]
        if not all(group):
            raise PromptError(f"{where}: an empty phrase in the group of {name!r} (phrases are separated by commas)")
        words += group
        ids += [classes.names.index(name)] * len(group)
    return PromptSet(words, np.array(ids, dtype=np.int64), None)


LABEL_MAP_COLUMNS = ("id", "prompt", "evaluated")
THING_TYPES = {"1": True, "0": False}  # the layout's type column: 1 thing, 0 stuff, -1 not evaluated


def read_label_map(path: Path, classes: ClassSet, class_map: str | None) -> PromptSet:
    """A label map in the published layout (an unnamed index column first is allowed, # lines are
    comments): every row a prompt; a row with evaluated=1 stands for its scene class (its id
    through `class_map`, else its prompt as a class name), and its type, where given, must agree
    with the class set's things."""
    lines = [(n, line) for n, line in enumerate(path.read_text().splitlines(), 1) if line and not line.startswith("#")]
    rows = list(csv.DictReader(line for _, line in lines))
    if not rows or any(c not in rows[0] for c in LABEL_MAP_COLUMNS):
        raise PromptError(f"{path}: a label map needs the columns {', '.join(LABEL_MAP_COLUMNS)} (and optionally type)")
    lut = ClassMap(Path(class_map), classes.name, classes).lut if class_map else None
    words, ids, evaluated = [], [], np.zeros(len(classes), bool)
    for (n, _), row in zip(lines[1:], rows, strict=True):
        where, word = f"{path}:{n}", (row["prompt"] or "").strip()
        if not word:
            raise PromptError(f"{where}: an empty prompt")
        if row["evaluated"].strip() not in ("0", "1"):
            raise PromptError(f"{where}: evaluated must be 0 or 1, got {row['evaluated']!r}")
        words.append(word)
        ids.append(-1)
        if row["evaluated"].strip() == "0":
            continue
        ids[-1] = label_map_class(where, row, lut, classes)
        evaluated[ids[-1]] = True
        kind = (row.get("type") or "").strip()
        if kind and THING_TYPES.get(kind) != classes.thing[ids[-1]]:
            what = "thing" if classes.thing[ids[-1]] else "stuff"
            raise PromptError(
                f"{where}: type {kind!r} for {word!r}, but {classes.names[ids[-1]]!r} is {what} "
                f"in {classes.name!r} (1 thing, 0 stuff)"
            )
    if not evaluated.any():
        raise PromptError(f"{path}: no row has evaluated=1, so nothing would be scored")
    return PromptSet(words, np.array(ids, dtype=np.int64), evaluated)


def label_map_class(where: str, row: dict, lut: np.ndarray | None, classes: ClassSet) -> int:
    """The scene class of an evaluated label-map row (`read_label_map`)."""
    word = row["prompt"].strip()
    if lut is None:
        if word in classes.names and classes.names.index(word) != classes.void_id:
            return classes.names.index(word)
        raise PromptError(
            f"{where}: evaluated prompt {word!r} is not a class of {classes.name!r}; "
            "give prompts.class_map to map its id"
        )
    try:
        found = int(lut[int(row["id"])])
    except (ValueError, IndexError):
        raise PromptError(f"{where}: id {row['id']!r} is not in the class map") from None
    if found < 0 or found == classes.void_id:
        raise PromptError(f"{where}: evaluated prompt {word!r} (id {row['id']}) maps to no class of {classes.name!r}")
    return found


def leave_out_unscored(semantic: np.ndarray, instance: np.ndarray, prompts: Prompts | None, void_id: int):
    """Ground truth (class ids, instance ids [...]) with the classes the prompts do not score set to
    void and instance 0, as the published evaluation leaves them out; unchanged where all are."""
    if prompts is None or prompts.evaluated is None:
        return semantic, instance
    keep = prompts.evaluated[semantic] | (semantic == void_id)
    return np.where(keep, semantic, void_id), np.where(keep, instance, 0)
