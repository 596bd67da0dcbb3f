"""Read and write the vertex element of PLY files (ascii and binary, as scanners and meshers
write them) through plyfile, with errors that name the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import plyfile


class PlyError(ValueError):
    pass


def write_ply(path: Path, vertices: dict[str, np.ndarray]) -> None:
    """Write a binary little-endian PLY whose vertex properties are the given [M] arrays."""
    names = list(vertices)
    m = len(vertices[names[0]])
    arrays = {n: np.asarray(vertices[n]) for n in names}
    bad = [n for n, a in arrays.items() if a.shape != (m,) or a.dtype.kind not in "iuf"]
    if bad:
        raise PlyError(f"{path}: vertex properties {bad} must be [{m}] arrays of numbers")
    data = np.empty(m, dtype=[(n, "<" + a.dtype.str[1:]) for n, a in arrays.items()])
    for n, a in arrays.items():
        data[n] = a
    try:
        plyfile.PlyData([plyfile.PlyElement.describe(data, "vertex")], byte_order="<").write(str(path))
    except (ValueError, TypeError) as e:  # a dtype PLY has no type for (e.g. 64-bit integers)
        raise PlyError(f"{path}: {e}") from None


def read_ply_vertices(path: Path) -> dict[str, np.ndarray]:
    """The vertex properties of a PLY file as [M] arrays in native byte order (the vertex element
    must come first, as in every scanner's and mesher's files; other elements are not kept)."""
    path = Path(path)
    try:
        data = plyfile.PlyData.read(str(path))
    except plyfile.PlyParseError as e:
        raise PlyError(f"{path}: not a readable PLY file ({e})") from None
    names = [e.name for e in data.elements]
    if not names or names[0] != "vertex":
        raise PlyError(f"{path}: expected the vertex element first, got {names}")
    vertex = data["vertex"].data
    lists = [n for n in vertex.dtype.names if vertex.dtype[n].kind == "O"]
    if lists:
        raise PlyError(f"{path}: list properties {lists} in the vertex element are not supported")
    return {n: vertex[n].astype(vertex.dtype[n].newbyteorder("=")) for n in vertex.dtype.names}
