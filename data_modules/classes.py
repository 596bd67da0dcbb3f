"""A semantic class set: names by id, which ids are things, and the void id."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ClassSet:
    """Class names indexed by id (ids are 0..K-1, contiguous), thing flags and the void id."""

    name: str
    names: tuple[str, ...]
    thing: tuple[bool, ...]
    void_id: int

    def __post_init__(self) -> None:
        if len(self.names) != len(self.thing):
            raise ValueError(f"class set {self.name!r}: {len(self.names)} names but {len(self.thing)} thing flags")
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"class set {self.name!r}: duplicate class names")
        if not 0 <= self.void_id < len(self.names):
            raise ValueError(f"class set {self.name!r}: void id {self.void_id} out of range")

    @classmethod
    def from_config(cls, cfg: Mapping) -> ClassSet:
        """Build from a `conf/classes/*.yaml` mapping; entries must list ids 0..K-1 in order."""
        entries: Sequence[Mapping] = cfg["classes"]
        ids = [int(e["id"]) for e in entries]
        if ids != list(range(len(entries))):
            raise ValueError(f"class set {cfg['name']!r}: ids must be 0..{len(entries) - 1} in order, got {ids}")
        return cls(
            name=str(cfg["name"]),
            names=tuple(str(e["name"]) for e in entries),
            thing=tuple(bool(e["thing"]) for e in entries),
            void_id=int(cfg["void_id"]),
        )

    def to_config(self) -> dict:
        """The inverse of `from_config` (plain types, for JSON)."""
        return {
            "name": self.name,
            "void_id": self.void_id,
            "classes": [
                {"id": i, "name": n, "thing": t} for i, (n, t) in enumerate(zip(self.names, self.thing, strict=True))
            ],
        }

    def __len__(self) -> int:
        return len(self.names)

    def id_of(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"class {name!r} is not in class set {self.name!r} ({', '.join(self.names)})") from None

    @property
    def thing_ids(self) -> tuple[int, ...]:
        return tuple(i for i, t in enumerate(self.thing) if t)

    @property
    def thing_mask(self) -> np.ndarray:
        """[K] bool, True for thing classes."""
        return np.asarray(self.thing, dtype=bool)
