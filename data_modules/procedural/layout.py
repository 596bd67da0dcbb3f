"""Lay out a room: walls, floor and ceiling, then furniture placed without overlap.

Room frame: the floor spans [0, X] x [0, Y] at z = 0, the ceiling is at z = Z, metres, z up.
Walls are numbered 0: y = 0, 1: x = X, 2: y = Y, 3: x = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from data_modules.classes import ClassSet
from data_modules.procedural.furniture import BUILDERS, Materials, ObjectModel, Part, box
from data_modules.procedural.geometry import Boxes, GroupedBoxes, yaw_matrix

STRUCTURE = ("wall", "floor", "ceiling")
# yaw that turns an object's back (+y) towards each wall
_WALL_YAW = (np.pi, -np.pi / 2, 0.0, np.pi / 2)


class LayoutError(RuntimeError):
    """The requested furniture does not fit the room."""


@dataclass(frozen=True)
class PlacedObject:
    instance_id: int  # 0 for void clutter
    class_id: int
    centre: np.ndarray  # [3] world centre of its parts' bounding box
    structural: bool  # wall, floor or ceiling
    noun: str  # what a person calls it (its class's name unless the model says otherwise)


@dataclass(frozen=True)
class Room:
    size: np.ndarray  # [3] X, Y, Z
    boxes: GroupedBoxes  # all parts, world frame, grouped by object
    materials: list  # [P] Material of each part
    part_class: np.ndarray  # [P] class id
    part_instance: np.ndarray  # [P] instance id
    part_object: np.ndarray  # [P] index into `objects`
    part_names: list[str]  # [P] what a person calls each part ("" where it is the whole object)
    objects: list[PlacedObject]
    lights: np.ndarray  # [L, 3] world positions
    light_intensity: np.ndarray  # [L]

    @property
    def instance_classes(self) -> dict[int, int]:
        return {o.instance_id: o.class_id for o in self.objects if o.instance_id > 0}


def _corners(centre: np.ndarray, yaw: float, half: tuple[float, float]) -> np.ndarray:
    """[4, 2] corners of an oriented footprint rectangle."""
    hx, hy = half
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return local @ yaw_matrix(yaw)[:2, :2].T + centre


def _overlap(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Separating-axis test of two convex quads [4, 2], touching within `gap` counts as overlap."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            pa, pb = a @ axis, b @ axis
            if pa.max() + gap <= pb.min() or pb.max() + gap <= pa.min():
                return False
    return True


class _Placer:
    def __init__(self, size: np.ndarray, cfg, rng: np.random.Generator):
        self.size, self.cfg, self.rng = size, cfg, rng
        self.footprints: list[np.ndarray] = []
        self.tables: list[tuple[np.ndarray, float, tuple[float, float]]] = []
        self.last: dict[str, tuple[np.ndarray, float, tuple[float, float]]] = {}  # class -> centre, yaw, half

    def _fits(self, corners: np.ndarray) -> bool:
        x, y = corners[:, 0], corners[:, 1]
        eps = 1e-6
        if x.min() < -eps or y.min() < -eps or x.max() > self.size[0] + eps or y.max() > self.size[1] + eps:
            return False
        return not any(_overlap(corners, f, self.cfg.gap) for f in self.footprints)

    def _against_wall(self, half: tuple[float, float], keep_clear: float):
        wall = int(self.rng.integers(4))
        length = self.size[0] if wall in (0, 2) else self.size[1]
        margin = half[0] + self.cfg.corner_clearance
        if length <= 2 * margin:
            return None
        s = self.rng.uniform(margin, length - margin)
        dist = half[1] + self.cfg.wall_gap  # from the wall to the footprint centre
        X, Y = self.size[:2]
        centre = [np.array([s, dist]), np.array([X - dist, s]), np.array([s, Y - dist]), np.array([dist, s])][wall]
        yaw = _WALL_YAW[wall]
        # the collision footprint extends `keep_clear` metres further into the room (door swing)
        inward = yaw_matrix(yaw)[:2, :2] @ np.array([0.0, -keep_clear / 2])
        return centre, yaw, _corners(centre + inward, yaw, (half[0], half[1] + keep_clear / 2))

    def _free(self, half: tuple[float, float]):
        centre = self.rng.uniform([0, 0], self.size[:2])
        yaw = self.rng.uniform(0, 2 * np.pi)
        return centre, yaw, _corners(centre, yaw, half)

    def _at_table(self, half: tuple[float, float]):
        if not self.tables:
            return None
        t_centre, t_yaw, t_half = self.tables[int(self.rng.integers(len(self.tables)))]
        side = int(self.rng.integers(4))  # the chair's back points away from the table
        along = self.rng.uniform(-0.5, 0.5)
        off = half[1] + 1.5 * self.cfg.gap  # just clear of the table's footprint
        offs = [
            (along * t_half[0], -t_half[1] - off),
            (t_half[0] + off, along * t_half[1]),
            (along * t_half[0], t_half[1] + off),
            (-t_half[0] - off, along * t_half[1]),
        ]
        centre = t_centre + yaw_matrix(t_yaw)[:2, :2] @ np.array(offs[side])
        yaw = t_yaw + (0.0, np.pi / 2, np.pi, -np.pi / 2)[side] + np.pi
        return centre, yaw, _corners(centre, yaw, half)

    def _beside(self, half: tuple[float, float], class_name: str):
        """Side by side with the last object of the same class, facing the same way, `gap` apart
        (0: touching); the first of a class is placed freely."""
        if class_name not in self.last:
            return None
        centre, yaw, other = self.last[class_name]
        side = 1.0 if self.rng.random() < 0.5 else -1.0
        apart = other[0] + half[0] + self.cfg.gap + 1e-6  # a micron more, so rounding never reads as overlap
        offset = yaw_matrix(yaw)[:2, :2] @ np.array([side * apart, 0.0])
        return centre + offset, yaw, _corners(centre + offset, yaw, half)

    def place(self, model: ObjectModel, mode: str, keep_clear: float) -> tuple[np.ndarray, float]:
        strategies = {
            "wall": [lambda half: self._against_wall(half, keep_clear)],
            "free": [self._free],
            "wall_or_free": [lambda half: self._against_wall(half, keep_clear), self._free],
            "table": [self._at_table, self._free],
            "beside": [lambda half: self._beside(half, model.class_name), self._free],
        }[mode]
        for strategy in strategies:
            for _ in range(self.cfg.max_tries):
                found = strategy(model.footprint)
                if found is not None and self._fits(found[2]):
                    self.footprints.append(found[2])
                    self.last[model.class_name] = (found[0], found[1], model.footprint)
                    if model.class_name == "table":
                        self.tables.append((found[0], found[1], model.footprint))
                    return found[0], found[1]
        raise LayoutError(
            f"could not place a {model.class_name} ({mode}) in a {self.size[0]:g} x {self.size[1]:g} m room "
            f"after {self.cfg.max_tries} tries per strategy: enlarge scene.room.size or lower scene.counts"
        )


def _structure(size: np.ndarray, thickness: float, mats: Materials) -> list[tuple[str, list[Part]]]:
    X, Y, Z = size
    t = thickness
    wall_mat = mats("paint", "noise", 2.0, contrast=0.12)
    skirting = mats("wood", "plain", 1.0)
    floor = [box(X / 2, Y / 2, -t, X + 2 * t, Y + 2 * t, t, mats("wood", "tiles", 0.5, contrast=0.3, word="tiled"))]
    ceiling = [box(X / 2, Y / 2, Z, X + 2 * t, Y + 2 * t, t, mats("paint", "plain", 1.0, contrast=0.05))]
    board = "skirting board"
    walls = [
        [box(X / 2, -t / 2, 0, X + 2 * t, t, Z, wall_mat), box(X / 2, 0.01, 0, X, 0.02, 0.08, skirting, board)],
        [box(X + t / 2, Y / 2, 0, t, Y + 2 * t, Z, wall_mat), box(X - 0.01, Y / 2, 0, 0.02, Y, 0.08, skirting, board)],
        [box(X / 2, Y + t / 2, 0, X + 2 * t, t, Z, wall_mat), box(X / 2, Y - 0.01, 0, X, 0.02, 0.08, skirting, board)],
        [box(-t / 2, Y / 2, 0, t, Y + 2 * t, Z, wall_mat), box(0.01, Y / 2, 0, 0.02, Y, 0.08, skirting, board)],
    ]
    return [("floor", floor), ("ceiling", ceiling)] + [("wall", w) for w in walls]


def build_room(cfg, classes: ClassSet, rng: np.random.Generator) -> Room:
    """Lay out the room described by `cfg` (the `scene` config group)."""
    size = np.asarray(cfg.room.size, dtype=float)
    mats = Materials(rng)
    centres, halves, yaws, materials, part_class, part_instance, part_object, objects = [], [], [], [], [], [], [], []
    part_names = []

    def add(class_name: str, parts: list[Part], position: np.ndarray, yaw: float, noun: str = "") -> None:
        class_id = classes.id_of(class_name)
        instance_id = 0 if class_id == classes.void_id else len([o for o in objects if o.instance_id]) + 1
        rot = yaw_matrix(yaw)
        world = [rot @ p.centre + position for p in parts]
        for p, c in zip(parts, world, strict=True):
            centres.append(c)
            halves.append(p.half)
            yaws.append(yaw)
            materials.append(p.material)
            part_class.append(class_id)
            part_instance.append(instance_id)
            part_object.append(len(objects))
            part_names.append(p.name)
        centre = np.mean(world, axis=0)
        objects.append(PlacedObject(instance_id, class_id, centre, class_name in STRUCTURE, noun or class_name))

    for class_name, parts in _structure(size, cfg.room.wall_thickness, mats):
        add(class_name, parts, np.zeros(3), 0.0)

    placer = _Placer(size, cfg.placement, rng)
    for class_name, count in cfg.counts.items():
        if class_name not in BUILDERS:
            raise KeyError(f"scene.counts: no builder for {class_name!r}; known: {sorted(BUILDERS)}")
        mode = cfg.placement.mode[class_name]
        for _ in range(count):
            model = BUILDERS[class_name](rng, mats)
            xy, yaw = placer.place(model, mode, cfg.placement.keep_clear.get(class_name, 0.0))
            position = np.array([xy[0], xy[1], 0.0])
            add(model.class_name, model.parts, position, yaw, model.noun)
            for carried in model.attachments:
                add(carried.class_name, carried.parts, position, yaw, carried.noun)

    lights = np.asarray(cfg.lighting.positions, dtype=float) * size
    return Room(
        size=size,
        boxes=GroupedBoxes.build(Boxes(np.array(centres), np.array(halves), np.array(yaws)), np.array(part_object)),
        materials=materials,
        part_class=np.array(part_class),
        part_instance=np.array(part_instance),
        part_object=np.array(part_object),
        part_names=part_names,
        objects=objects,
        lights=lights,
        light_intensity=np.asarray(cfg.lighting.intensities, dtype=float),
    )
