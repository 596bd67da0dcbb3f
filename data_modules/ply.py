"""Read and write the vertex element of PLY files (ascii and binary), as scanners and meshers write them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_NAMES = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
}


class PlyError(ValueError):
    pass


def write_ply(path: Path, vertices: dict[str, np.ndarray]) -> None:
    """Write a binary little-endian PLY whose vertex properties are the given [M] arrays."""
    names = list(vertices)
    m = len(vertices[names[0]])
    dtype = np.dtype([(n, "<" + np.asarray(vertices[n]).dtype.str[1:]) for n in names])
    for n in names:
        if np.asarray(vertices[n]).dtype.str[1:] not in _NAMES or len(vertices[n]) != m:
            raise PlyError(f"{path}: vertex property {n!r} must be a [{m}] array of a PLY scalar type")
    data = np.empty(m, dtype=dtype)
    for n in names:
        data[n] = vertices[n]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {m}"]
    header += [f"property {_NAMES[dtype[n].str[1:]]} {n}" for n in names] + ["end_header"]
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(data.tobytes())


def read_ply_vertices(path: Path) -> dict[str, np.ndarray]:
    """The vertex properties of a PLY file as [M] arrays (other elements are not read)."""
    path = Path(path)
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            raise PlyError(f"{path}: not a PLY file (first line is not 'ply')")
        fmt, elements, current = None, [], None
        while True:
            line = f.readline()
            if not line:
                raise PlyError(f"{path}: header has no end_header line")
            words = line.decode("ascii", errors="replace").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "end_header":
                break
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                current = {"name": words[1], "count": int(words[2]), "props": []}
                elements.append(current)
            elif words[0] == "property" and current is not None:
                current["props"].append(words[1:])
        if not elements or elements[0]["name"] != "vertex":
            raise PlyError(f"{path}: expected the vertex element first, got {[e['name'] for e in elements]}")
        vertex = elements[0]
        if any(p[0] == "list" for p in vertex["props"]):
            raise PlyError(f"{path}: list properties in the vertex element are not supported")
        try:
            fields = [(p[1], _TYPES[p[0]]) for p in vertex["props"]]
        except KeyError as e:
            raise PlyError(f"{path}: unknown property type {e.args[0]!r}") from None
        count = vertex["count"]
        if fmt == "ascii":
            rows = [f.readline().split() for _ in range(count)]
            if len(rows) < count or any(len(r) < len(fields) for r in rows):
                raise PlyError(f"{path}: expected {count} vertex rows of {len(fields)} values")
            table = np.array([r[: len(fields)] for r in rows], dtype=np.float64).reshape(count, len(fields))
            return {n: table[:, i].astype(t) for i, (n, t) in enumerate(fields)}
        endian = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
        if endian is None:
            raise PlyError(f"{path}: unknown format {fmt!r}")
        dtype = np.dtype([(n, endian + t) for n, t in fields])
        raw = f.read(dtype.itemsize * count)
        if len(raw) < dtype.itemsize * count:
            raise PlyError(f"{path}: file ends after {len(raw) // dtype.itemsize} of {count} vertices")
        data = np.frombuffer(raw, dtype=dtype, count=count)
        return {n: data[n].astype(data[n].dtype.newbyteorder("=")) for n, _ in fields}
