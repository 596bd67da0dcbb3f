"""PLY vertex I/O in the formats scanners write."""

from __future__ import annotations

import numpy as np
import pytest

from data_modules.ply import PlyError, read_ply_vertices, write_ply


def test_binary_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    v = {
        "x": rng.normal(size=50).astype(np.float32),
        "red": rng.integers(0, 255, 50).astype(np.uint8),
        "label": rng.integers(0, 40, 50).astype(np.uint16),
        "w": rng.normal(size=50),
    }
    write_ply(tmp_path / "a.ply", v)
    back = read_ply_vertices(tmp_path / "a.ply")
    assert list(back) == list(v)
    for k in v:
        assert back[k].dtype == v[k].dtype
        np.testing.assert_array_equal(back[k], v[k])


def test_ascii_with_faces_after_vertices(tmp_path):
    text = "\n".join(
        [
            "ply",
            "format ascii 1.0",
            "comment made by a mesher",
            "element vertex 3",
            "property float x",
            "property float y",
            "property float z",
            "property ushort label",
            "element face 1",
            "property list uchar int vertex_indices",
            "end_header",
            "0 0 0 5",
            "1 0 0 7",
            "0 1 0 5",
            "3 0 1 2",
            "",
        ]
    )
    (tmp_path / "m.ply").write_text(text)
    v = read_ply_vertices(tmp_path / "m.ply")
    np.testing.assert_array_equal(v["label"], [5, 7, 5])
    np.testing.assert_array_equal(v["x"], [0, 1, 0])


def test_big_endian(tmp_path):
    data = np.array([(1.5, 3), (2.5, 4)], dtype=[("x", ">f4"), ("label", ">u2")])
    header = (
        b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty float x\nproperty ushort label\nend_header\n"
    )
    (tmp_path / "b.ply").write_bytes(header + data.tobytes())
    v = read_ply_vertices(tmp_path / "b.ply")
    np.testing.assert_array_equal(v["x"], [1.5, 2.5])
    np.testing.assert_array_equal(v["label"], [3, 4])


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"not a ply\n", "line 1: expected 'ply'"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "line 5: early end-of-file"),
        (
            b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nend_header\n\0\0\0\0",
            "element 'vertex': row 1: early end-of-file",
        ),
        (b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "expected the vertex element first"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quux x\nend_header\n1\n", "field type 'quux'"),
    ],
)
def test_bad_files_are_named(tmp_path, content, message):
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    with pytest.raises(PlyError, match=message) as err:
        read_ply_vertices(path)
    assert str(path) in str(err.value)
