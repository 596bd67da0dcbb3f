"""What a built-in room says of itself: each object's colour (named from its texture's mean
colour), material, size class and parts, and a short description ("a small red fabric chair",
"a white painted wall"), as a person would describe what the generator made. They go into
scene.json, where teachers that describe a view read them and attribute queries are scored.
"""

from __future__ import annotations

import colorsys

import numpy as np

from data_modules.procedural.layout import Room
from data_modules.procedural.textures import Material, albedo

# size classes: an object's bounding volume against the median of its kind in the room
SMALL, LARGE = 0.75, 1.33


def colour_name(rgb: np.ndarray) -> str:
    """The everyday name of a surface's reflectance [3] in [0, 1] (linear RGB, as the materials
    hold it: the colour of the surface, not of its light)."""
    h, s, v = colorsys.rgb_to_hsv(*np.clip(np.asarray(rgb, dtype=float), 0, 1))
    hue = 360 * h
    if v < 0.25:
        return "black"
    pale = v > 0.6 and (s < 0.15 or (s < 0.25 and not 55 <= hue < 330))  # warm pale tones are beige
    if s < 0.15 and not pale:
        return "grey"
    if pale or (15 <= hue < 55 and s < 0.35 and v > 0.6):
        return "beige" if s >= 0.1 and (hue < 55 or hue >= 330) else "white"
    if 10 <= hue < 50 and v < 0.75:
        return "brown"
    for name, top in (("red", 15), ("orange", 40), ("yellow", 70), ("green", 170), ("blue", 255), ("purple", 320)):
        if hue < top:
            return name
    return "pink" if hue < 345 else "red"


def surface_colour(material: Material, extent: float = 2.0, samples: int = 48) -> np.ndarray:
    """[3] the mean reflectance of a material's texture over an `extent` metre square."""
    u, v = np.meshgrid(*(np.linspace(0, extent, samples),) * 2, indexing="ij")
    return albedo(material, u.ravel(), v.ravel()).mean(0)


PLURAL = ("books", "shelves")  # nouns that take no article


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def _phrase(*words: str) -> str:
    """Words with their article: ("small", "red", "fabric", "chair") -> "a small red fabric chair"."""
    text = " ".join(w for w in words if w)
    return text if words[-1] in PLURAL else f"{_article(text)} {text}"


def describe_room(room: Room) -> dict:
    """{"objects": [...], "parts": [...]}: per object (in `room.objects` order) its instance id,
    class id, noun, colour, material, size, part names and description; per part (in the room's
    part order, the index a part map stores) its object, name, colour, material and description."""
    half = room.boxes.parts.half
    area = 8 * (half[:, 0] * half[:, 1] + half[:, 0] * half[:, 2] + half[:, 1] * half[:, 2])  # [P] m^2
    colours = [colour_name(surface_colour(m)) for m in room.materials]
    words = [m.word for m in room.materials]
    volume = np.prod(2 * room.boxes.bounds.half, axis=1)  # [O] one bound per object, in object order
    nouns = [o.noun for o in room.objects]

    objects = []
    for i, obj in enumerate(room.objects):
        mine = np.flatnonzero(room.part_object == i)
        looks: dict[tuple[str, str], float] = {}
        for p in mine:  # the look that covers the most surface names the object
            looks[colours[p], words[p]] = looks.get((colours[p], words[p]), 0.0) + area[p]
        colour, material = max(looks, key=looks.get)
        kin = [volume[j] for j, n in enumerate(nouns) if n == obj.noun]
        ratio = volume[i] / np.median(kin)
        size = "small" if ratio < SMALL else "large" if ratio > LARGE else "medium"
        shown_size = "" if obj.structural or size == "medium" else size
        objects.append(
            {
                "instance": obj.instance_id,
                "class": obj.class_id,
                "noun": obj.noun,
                "colour": colour,
                "material": material,
                "size": size,
                "parts": sorted({room.part_names[p] for p in mine} - {""}),
                "description": _phrase(shown_size, colour, material, obj.noun),
            }
        )
    parts = []
    for p, name in enumerate(room.part_names):
        owner = objects[int(room.part_object[p])]
        text = f"{_phrase(colours[p], words[p], name)} of the {owner['noun']}" if name else ""
        parts.append(
            {
                "object": int(room.part_object[p]),
                "name": name,
                "colour": colours[p],
                "material": words[p],
                "description": text or owner["description"],
            }
        )
    return {"objects": objects, "parts": parts}
