"""Furniture built from box parts, in an object frame: origin on the floor at the footprint
centre, x along the width, +y towards the back (the wall side), z up; the front faces -y.

Parts are what make class-agnostic masks hierarchical on these scenes: a chair is a seat, a
back and four legs in different materials, so a mask generator finds the seat, the back and
the whole chair at different scales, as SAM does on real furniture.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from data_modules.procedural.textures import Material


@dataclass(frozen=True)
class Part:
    centre: np.ndarray  # [3] object frame, metres
    half: np.ndarray  # [3] half extents, metres
    material: Material
    name: str = ""  # what a person calls it ("leg", "pillow"); "" where the part is the whole object


@dataclass
class ObjectModel:
    """One instance: its class, its parts, its floor footprint half-size (hx, hy), the separate
    instances it carries (books on a shelf, curtains beside a window), and what a person calls it
    where that is not its class's name (a box, books)."""

    class_name: str
    parts: list[Part]
    footprint: tuple[float, float]
    attachments: list[ObjectModel] = field(default_factory=list)
    noun: str = ""


# Base albedos (linear RGB) per material family; each part jitters its own copy.
_COLOURS = {
    "wood": [(0.55, 0.36, 0.2), (0.42, 0.27, 0.15), (0.68, 0.5, 0.32)],
    "fabric": [(0.25, 0.35, 0.55), (0.6, 0.25, 0.22), (0.35, 0.5, 0.3), (0.55, 0.5, 0.42), (0.3, 0.3, 0.33)],
    "metal": [(0.5, 0.5, 0.52), (0.2, 0.2, 0.22)],
    "ceramic": [(0.92, 0.92, 0.9), (0.85, 0.88, 0.9)],
    "stone": [(0.6, 0.58, 0.55), (0.3, 0.3, 0.32), (0.8, 0.78, 0.72)],
    "paint": [(0.85, 0.82, 0.75), (0.7, 0.78, 0.8), (0.8, 0.72, 0.62), (0.9, 0.9, 0.88)],
    "bright": [(0.85, 0.2, 0.2), (0.2, 0.6, 0.85), (0.9, 0.75, 0.2), (0.3, 0.7, 0.35), (0.6, 0.3, 0.7)],
}


# What each family's surfaces are called ("bright": the painted plastic of props, books and bags).
WORDS = {
    "wood": "wooden",
    "fabric": "fabric",
    "metal": "metal",
    "ceramic": "ceramic",
    "stone": "stone",
    "paint": "painted",
    "bright": "plastic",
}


class Materials:
    """Draws jittered materials from a seeded generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def _colour(self, family: str) -> np.ndarray:
        options = _COLOURS[family]
        base = np.asarray(options[self.rng.integers(len(options))])
        return np.clip(base + self.rng.uniform(-0.06, 0.06, 3), 0.02, 0.98)

    def __call__(
        self, family: str, kind: str, scale: float, contrast: float = 0.35, word: str | None = None
    ) -> Material:
        """A material of `family`'s colours; `word` names what it is made of where the family's
        word does not (white linen drawn from the paint colours)."""
        colour = self._colour(family)
        accent = np.clip(colour * (1 - contrast) + self.rng.uniform(-0.1, 0.1, 3), 0.0, 1.0)
        seed = int(self.rng.integers(1 << 30))
        return Material(kind, tuple(colour), tuple(accent), scale, seed, WORDS[family] if word is None else word)

    def emissive(self, colour: tuple[float, float, float], word: str) -> Material:
        c = tuple(np.clip(np.asarray(colour) + self.rng.uniform(-0.03, 0.03, 3), 0, 1))
        return Material("emissive", c, c, 1.0, int(self.rng.integers(1 << 30)), word)


def box(x: float, y: float, z0: float, w: float, d: float, h: float, material: Material, name: str = "") -> Part:
    """A part of size (w, d, h) centred at (x, y) whose bottom is at height z0."""
    return Part(np.array([x, y, z0 + h / 2]), np.array([w / 2, d / 2, h / 2]), material, name)


def legs(w: float, d: float, h: float, thick: float, inset: float, material: Material) -> list[Part]:
    xs, ys = w / 2 - inset - thick / 2, d / 2 - inset - thick / 2
    return [box(sx * xs, sy * ys, 0.0, thick, thick, h, material, "leg") for sx in (-1, 1) for sy in (-1, 1)]


def chair(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d, seat_h = rng.uniform(0.42, 0.5), rng.uniform(0.42, 0.5), rng.uniform(0.43, 0.48)
    frame, cushion = mats("wood", "wood", 0.3), mats("fabric", rng.choice(["stripes", "noise", "checker"]), 0.1)
    parts = legs(w, d, seat_h - 0.05, 0.04, 0.02, frame)
    parts.append(box(0, 0, seat_h - 0.05, w, d, 0.05, cushion, "seat"))
    back_h = rng.uniform(0.35, 0.5)
    parts.append(box(0, d / 2 - 0.025, seat_h, w, 0.05, back_h, frame if rng.random() < 0.5 else cushion, "back"))
    return ObjectModel("chair", parts, (w / 2, d / 2))


def sofa(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d = rng.uniform(1.7, 2.2), rng.uniform(0.85, 0.95)
    body, cushion = mats("fabric", "noise", 0.3), mats("fabric", rng.choice(["stripes", "checker", "plain"]), 0.08)
    arm_w, base_top, back_d = 0.18, 0.42, 0.2
    parts = legs(w, d, 0.08, 0.06, 0.03, mats("wood", "plain", 1.0))
    parts += [
        box(0, 0, 0.08, w, d, base_top - 0.08, body, "base"),
        box(-(w - arm_w) / 2, 0, base_top, arm_w, d, 0.2, body, "armrest"),
        box((w - arm_w) / 2, 0, base_top, arm_w, d, 0.2, body, "armrest"),
        box(0, (d - back_d) / 2, base_top, w - 2 * arm_w, back_d, 0.43, body, "backrest"),
    ]
    n = int(rng.integers(2, 4))
    inner, seat_d = w - 2 * arm_w, d - back_d
    cw = inner / n
    for i in range(n):
        x = -inner / 2 + cw * (i + 0.5)
        parts.append(box(x, -back_d / 2, base_top, cw - 0.02, seat_d - 0.02, 0.12, cushion, "cushion"))
        parts.append(
            box(x, (d - back_d) / 2 - back_d / 2 - 0.06, base_top + 0.12, cw - 0.04, 0.12, 0.3, cushion, "cushion")
        )
    return ObjectModel("sofa", parts, (w / 2, d / 2))


def bed(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d = rng.uniform(1.4, 1.8), rng.uniform(1.95, 2.1)
    frame = mats("wood", "wood", 0.4)
    linen = mats("paint", "plain", 1.0, contrast=0.1, word="fabric")
    blanket = mats("fabric", rng.choice(["stripes", "checker"]), 0.25)
    parts = [
        box(0, 0, 0.0, w, d, 0.3, frame, "frame"),
        box(0, d / 2 - 0.03, 0.0, w, 0.06, rng.uniform(0.9, 1.1), frame, "headboard"),
        box(0, -0.03, 0.3, w - 0.08, d - 0.1, 0.2, linen, "mattress"),
        box(0, -d / 2 + 0.6, 0.5, w - 0.04, 1.2, 0.04, blanket, "blanket"),
    ]
    pillow = mats("paint", "plain", 1.0, contrast=0.05, word="fabric")
    for sx in (-1, 1):
        parts.append(box(sx * w / 4, d / 2 - 0.3, 0.5, w / 2 - 0.12, 0.35, 0.12, pillow, "pillow"))
    return ObjectModel("bed", parts, (w / 2, d / 2))


def television(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w = rng.uniform(0.9, 1.3)
    h = w * 0.58
    metal = mats("metal", "plain", 1.0)
    centre_z = rng.uniform(0.95, 1.15)
    parts = [
        box(0, 0.05, 0.0, 0.45, 0.3, 0.03, metal, "stand"),
        box(0, 0.05, 0.03, 0.07, 0.05, centre_z - 0.03, metal, "stand"),
        box(0, 0.0, centre_z - h / 2, w, 0.05, h, metal, "frame"),
        box(
            0,
            -0.03,
            centre_z - h / 2 + 0.03,
            w - 0.06,
            0.012,
            h - 0.06,
            mats.emissive((0.08, 0.1, 0.16), "glass"),
            "screen",
        ),
    ]
    return ObjectModel("television", parts, (w / 2, 0.15))


def toilet(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    ceramic, lid = mats("ceramic", "plain", 1.0, 0.05), mats("ceramic", "plain", 1.0, 0.15)
    parts = [
        box(0, -0.02, 0.0, 0.36, 0.5, 0.4, ceramic, "bowl"),
        box(0, -0.04, 0.4, 0.4, 0.46, 0.03, lid, "seat"),
        box(0, 0.21, 0.4, 0.42, 0.18, 0.38, ceramic, "tank"),
        box(0, 0.21, 0.78, 0.44, 0.2, 0.03, lid, "lid"),
    ]
    return ObjectModel("toilet", parts, (0.22, 0.3))


def sink(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    ceramic, metal = mats("ceramic", "plain", 1.0, 0.05), mats("metal", "plain", 1.0)
    w = rng.uniform(0.5, 0.6)
    parts = [
        box(0, 0.05, 0.0, 0.16, 0.16, 0.78, ceramic, "pedestal"),
        box(0, 0.0, 0.78, w, 0.42, 0.14, ceramic, "basin"),
        box(0, 0.16, 0.92, 0.04, 0.04, 0.14, metal, "faucet"),
        box(0, 0.1, 1.02, 0.04, 0.16, 0.03, metal, "faucet"),
    ]
    return ObjectModel("sink", parts, (w / 2, 0.21))


def bag(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d, h = rng.uniform(0.3, 0.42), rng.uniform(0.15, 0.22), rng.uniform(0.3, 0.45)
    cloth = mats("bright", rng.choice(["stripes", "noise", "plain"]), 0.06, word="fabric")
    trim = mats("fabric", "plain", 1.0)
    parts = [
        box(0, 0, 0.0, w, d, h, cloth, "body"),
        box(0, -d / 2 - 0.015, 0.05, w * 0.7, 0.03, h * 0.45, trim, "pocket"),
        box(-w / 4, 0, h, 0.03, 0.03, 0.15, trim, "strap"),
        box(w / 4, 0, h, 0.03, 0.03, 0.15, trim, "strap"),
        box(0, 0, h + 0.15, w / 2 + 0.03, 0.03, 0.03, trim, "strap"),
    ]
    return ObjectModel("bag", parts, (w / 2, d / 2 + 0.03))


def refrigerator(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d, h = rng.uniform(0.6, 0.75), 0.65, rng.uniform(1.7, 1.9)
    shell, door, handle = (
        mats("ceramic", "plain", 1.0, 0.05),
        mats("ceramic", "noise", 0.5, 0.08),
        mats("metal", "plain", 1.0),
    )
    split = h * 0.68
    parts = [
        box(0, 0.02, 0.0, w, d - 0.04, h, shell, "body"),
        box(0, -d / 2 + 0.01, 0.02, w - 0.02, 0.02, split - 0.03, door, "door"),
        box(0, -d / 2 + 0.01, split + 0.01, w - 0.02, 0.02, h - split - 0.03, door, "door"),
        box(w / 2 - 0.06, -d / 2 - 0.02, split - 0.5, 0.03, 0.04, 0.4, handle, "handle"),
        box(w / 2 - 0.06, -d / 2 - 0.02, split + 0.1, 0.03, 0.04, 0.25, handle, "handle"),
    ]
    return ObjectModel("refrigerator", parts, (w / 2, d / 2 + 0.04))


def cabinet(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d, h = rng.uniform(0.8, 1.2), rng.uniform(0.42, 0.5), rng.uniform(0.75, 1.0)
    body, door, metal = mats("wood", "wood", 0.5), mats("wood", "wood", 0.3), mats("metal", "plain", 1.0)
    parts = [box(0, 0.01, 0.0, w, d - 0.02, h, body, "body"), box(0, 0.0, h, w + 0.02, d + 0.02, 0.03, door, "top")]
    for sx in (-1, 1):
        parts.append(box(sx * w / 4, -d / 2 - 0.0075, 0.05, w / 2 - 0.02, 0.015, h - 0.1, door, "door"))
        parts.append(box(sx * 0.06, -d / 2 - 0.025, h * 0.55, 0.02, 0.02, 0.12, metal, "handle"))
    return ObjectModel("cabinet", parts, (w / 2 + 0.01, d / 2 + 0.03))


def _props_on(
    rng: np.random.Generator, mats: Materials, top_z: float, w: float, d: float, count: int
) -> list[ObjectModel]:
    props = []
    for _ in range(count):
        pw, pd, ph = rng.uniform(0.08, 0.25), rng.uniform(0.08, 0.2), rng.uniform(0.05, 0.3)
        x, y = rng.uniform(-(w - pw) / 2, (w - pw) / 2), rng.uniform(-(d - pd) / 2, (d - pd) / 2)
        material = mats("bright", rng.choice(["plain", "stripes", "checker"]), 0.05)
        props.append(ObjectModel("otherprop", [box(x, y, top_z, pw, pd, ph, material)], (pw / 2, pd / 2), noun="box"))
    return props


def table(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    low = rng.random() < 0.35  # coffee table or dining table
    w, d, h = (
        (rng.uniform(0.9, 1.2), rng.uniform(0.5, 0.6), 0.45)
        if low
        else (rng.uniform(1.2, 1.6), rng.uniform(0.75, 0.9), 0.74)
    )
    top, leg = mats("wood", rng.choice(["wood", "plain"]), 0.4), mats("wood", "plain", 1.0)
    parts = legs(w, d, h - 0.04, 0.06, 0.04, leg) + [box(0, 0, h - 0.04, w, d, 0.04, top, "top")]
    props = _props_on(rng, mats, h, w * 0.5, d * 0.5, int(rng.integers(1, 3)))
    return ObjectModel("table", parts, (w / 2, d / 2), props)


def shelves(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d, h = rng.uniform(0.8, 1.1), 0.35, rng.uniform(1.6, 2.0)
    wood = mats("wood", "wood", 0.4)
    parts = [box(-w / 2 + 0.01, 0, 0.0, 0.02, d, h, wood, "side"), box(w / 2 - 0.01, 0, 0.0, 0.02, d, h, wood, "side")]
    parts.append(box(0, d / 2 - 0.005, 0.0, w - 0.04, 0.01, h, mats("paint", "plain", 1.0), "back panel"))
    levels = int(rng.integers(4, 6))
    books = []
    for i in range(levels):
        z = 0.05 + i * (h - 0.1) / (levels - 1)
        parts.append(box(0, 0, z - 0.02, w - 0.04, d, 0.02, wood, "shelf"))
        if i < levels - 1:  # a row of books on every board but the top one
            x, row = -w / 2 + 0.05, []
            while x < w / 2 - 0.15 and len(row) < 12:
                bw = rng.uniform(0.02, 0.05)
                bh = rng.uniform(0.15, min(0.28, (h - 0.1) / (levels - 1) - 0.04))
                row.append(box(x + bw / 2, -0.02, z, bw, 0.2, bh, mats("bright", "plain", 1.0, word="paper"), "book"))
                x += bw + rng.uniform(0.0, 0.03)
            books.append(ObjectModel("otherprop", row, (w / 2, d / 2), noun="books"))
    return ObjectModel("shelves", parts, (w / 2, d / 2), books)


def counter(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, d, h = rng.uniform(1.6, 2.2), 0.6, 0.88
    body, top, front = (
        mats("paint", "plain", 1.0),
        mats("stone", rng.choice(["noise", "checker"]), 0.2),
        mats("wood", "wood", 0.3),
    )
    parts = [
        box(0, 0.02, 0.0, w, d - 0.04, h - 0.04, body, "body"),
        box(0, -0.01, h - 0.04, w + 0.02, d + 0.02, 0.04, top, "countertop"),
    ]
    n = int(np.round(w / 0.5))
    for i in range(n):
        x = -w / 2 + w / n * (i + 0.5)
        parts.append(box(x, -d / 2 + 0.01, 0.1, w / n - 0.02, 0.02, h - 0.2, front, "drawer"))
    props = _props_on(rng, mats, h, w * 0.8, d * 0.6, int(rng.integers(1, 3)))
    return ObjectModel("counter", parts, (w / 2 + 0.01, d / 2 + 0.01), props)


def lamp(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    metal = mats("metal", "plain", 1.0)
    h = rng.uniform(1.4, 1.7)
    parts = [
        box(0, 0, 0.0, 0.3, 0.3, 0.03, metal, "base"),
        box(0, 0, 0.03, 0.03, 0.03, h - 0.03, metal, "pole"),
        box(0, 0, h - 0.05, 0.4, 0.4, 0.3, mats.emissive((0.98, 0.9, 0.7), "glowing"), "shade"),
    ]
    return ObjectModel("lamp", parts, (0.2, 0.2))


def door(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, h = rng.uniform(0.85, 0.95), 2.05
    leaf, frame, metal = mats("wood", "wood", 0.5), mats("paint", "plain", 1.0), mats("metal", "plain", 1.0)
    parts = [
        box(0, 0.0, 0.0, w, 0.04, h, leaf, "panel"),
        box(-w / 2 - 0.04, 0.0, 0.0, 0.08, 0.06, h + 0.08, frame, "frame"),
        box(w / 2 + 0.04, 0.0, 0.0, 0.08, 0.06, h + 0.08, frame, "frame"),
        box(0, 0.0, h, w, 0.06, 0.08, frame, "frame"),
        box(w / 2 - 0.1, -0.04, 1.0, 0.1, 0.04, 0.03, metal, "handle"),
    ]
    return ObjectModel("door", parts, (w / 2 + 0.08, 0.03))


def window(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    w, h, z0 = rng.uniform(1.0, 1.4), rng.uniform(1.0, 1.2), rng.uniform(0.85, 1.0)
    frame = mats("paint", "plain", 1.0)
    sky = mats.emissive((0.75, 0.85, 0.95), "glass")
    # the wall is at y = +0.08 (the footprint's back); glass and frame touch it
    parts = [
        box(0, 0.07, z0, w, 0.02, h, sky, "pane"),
        box(0, 0.05, z0 - 0.06, w + 0.12, 0.06, 0.06, frame, "frame"),
        box(0, 0.05, z0 + h, w + 0.12, 0.06, 0.06, frame, "frame"),
        box(-w / 2 - 0.03, 0.05, z0, 0.06, 0.06, h, frame, "frame"),
        box(w / 2 + 0.03, 0.05, z0, 0.06, 0.06, h, frame, "frame"),
        box(0, 0.045, z0, 0.04, 0.05, h, frame, "frame"),
    ]
    cloth = mats("fabric", rng.choice(["stripes", "noise"]), 0.12)
    top = min(z0 + h + 0.4, 2.5)
    curtains = [
        ObjectModel("curtain", [box(sx * (w / 2 + 0.25), -0.01, 0.05, 0.4, 0.04, top - 0.05, cloth)], (0.2, 0.02))
        for sx in (-1, 1)
    ]
    return ObjectModel("window", parts, (w / 2 + 0.5, 0.08), curtains)


def clutter(rng: np.random.Generator, mats: Materials) -> ObjectModel:
    """Unlabelled objects (GT class void), as real scans have."""
    w, d, h = rng.uniform(0.2, 0.5), rng.uniform(0.2, 0.5), rng.uniform(0.1, 0.5)
    return ObjectModel("void", [box(0, 0, 0.0, w, d, h, mats("stone", "noise", 0.1))], (w / 2, d / 2), noun="box")


BUILDERS: dict[str, Callable[[np.random.Generator, Materials], ObjectModel]] = {
    f.__name__.replace("clutter", "void"): f
    for f in (
        chair,
        sofa,
        bed,
        television,
        toilet,
        sink,
        bag,
        refrigerator,
        cabinet,
        table,
        shelves,
        counter,
        lamp,
        door,
        window,
        clutter,
    )
}
