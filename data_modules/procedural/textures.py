"""Procedural surface textures evaluated at surface coordinates in metres.

Textures are anchored to each part's own frame, so a surface point has the same colour in every
view (what a radiance field needs), while its patterns (tiles, stripes, wood grain, noise) make
colour-based segmenters split one object into many regions, as real textures do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("plain", "noise", "tiles", "stripes", "wood", "checker", "emissive")


@dataclass(frozen=True)
class Material:
    kind: str  # one of KINDS; "emissive" surfaces are not shaded (lamp shades, window glass, screens)
    colour: tuple[float, float, float]  # base albedo, linear [0, 1]
    accent: tuple[float, float, float]  # second colour of the pattern
    scale: float  # pattern period in metres
    seed: int  # decorrelates the noise of different parts
    word: str = ""  # what the surface is made of, as a person names it ("wooden", "fabric"); "" unnamed

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown texture kind {self.kind!r}; expected one of {KINDS}")


def _hash01(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """Deterministic pseudo-random value in [0, 1) per integer lattice point."""
    h = (ix.astype(np.int64) * 73856093) ^ (iy.astype(np.int64) * 19349663) ^ (seed * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFFFF) / float(0x1000000)


def value_noise(u: np.ndarray, v: np.ndarray, seed: int) -> np.ndarray:
    """Smooth value noise in [0, 1), one lattice cell per unit of (u, v)."""
    iu, iv = np.floor(u), np.floor(v)
    fu, fv = u - iu, v - iv
    su, sv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)
    a, b = _hash01(iu, iv, seed), _hash01(iu + 1, iv, seed)
    c, d = _hash01(iu, iv + 1, seed), _hash01(iu + 1, iv + 1, seed)
    return (a * (1 - su) + b * su) * (1 - sv) + (c * (1 - su) + d * su) * sv


def fractal_noise(u: np.ndarray, v: np.ndarray, seed: int, octaves: int = 3) -> np.ndarray:
    total, amp, norm = np.zeros_like(u), 1.0, 0.0
    for o in range(octaves):
        total += amp * value_noise(u * 2**o, v * 2**o, seed + 101 * o)
        norm += amp
        amp *= 0.5
    return total / norm


def albedo(material: Material, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """[R, 3] albedo at surface coordinates u, v [R] (metres along the face)."""
    base, accent = np.asarray(material.colour), np.asarray(material.accent)
    su, sv = u / material.scale, v / material.scale
    grain = fractal_noise(su * 4, sv * 4, material.seed)
    if material.kind in ("plain", "emissive"):
        mix = 0.15 * grain
    elif material.kind == "noise":
        mix = fractal_noise(su, sv, material.seed)
    elif material.kind == "tiles":
        fu, fv = su - np.floor(su), sv - np.floor(sv)
        grout = (np.minimum(fu, 1 - fu) < 0.04) | (np.minimum(fv, 1 - fv) < 0.04)
        tile = 0.35 * _hash01(np.floor(su), np.floor(sv), material.seed)
        mix = np.where(grout, 1.0, tile + 0.1 * grain)
    elif material.kind == "stripes":
        mix = (np.floor(su * 2) % 2) * 0.9 + 0.1 * grain
    elif material.kind == "wood":
        rings = np.sin(2 * np.pi * (su * 3 + 2.0 * fractal_noise(su * 0.5, sv * 8, material.seed)))
        mix = 0.5 + 0.5 * rings
    else:  # checker
        mix = ((np.floor(su) + np.floor(sv)) % 2) * 0.85 + 0.15 * grain
    return base * (1 - mix[:, None]) + accent * mix[:, None]
