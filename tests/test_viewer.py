"""pvlff-view: its colouring and picking, its refusal of non-loopback hosts, and (slow) the real
server opened in headless Chromium, a query typed into it and the points it highlights."""

from __future__ import annotations

import re
import shutil
import socket
import subprocess
import sys

import numpy as np
import pytest

from conftest import compose_config
from pvlff.viz.browser import query_in_browser, wait_for
from pvlff.viz.viewer import PointMap, check_host, framing, view

CHROMIUM = shutil.which("chromium")


def toy_map() -> PointMap:
    # four points on the x axis: instances 1, 1, 2, 2 at level 0, one instance at level 1
    return PointMap(
        xyz=np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], np.float32),
        rgb=np.full((4, 3), 200, np.uint8),
        semantic=np.eye(4, dtype=np.float32),
        classes=np.array([1, 1, 2, 2]),
        class_palette=np.array([[0, 0, 0], [255, 0, 0], [0, 255, 0]], np.uint8),
        segments=np.array([[1, 1, 2, 2], [3, 3, 3, 3]]),
    )


def test_points_are_coloured_by_mode_and_the_picked_instance_stays_bright():
    points = toy_map()
    assert points.colours("class", 0, None, 0.5, None).tolist() == [[255, 0, 0]] * 2 + [[0, 255, 0]] * 2
    inst = points.colours("instance", 0, None, 0.5, None)
    assert (inst[0] == inst[1]).all() and (inst[1] != inst[2]).any()
    hot = points.colours("relevancy", 0, np.array([0.9, 0.1, 0.2, 0.95]), 0.5, None)
    assert hot[0].tolist() == hot[3].tolist() == [255, 40, 20] and hot[1].tolist() == [120, 120, 120]
    picked = points.colours("rgb", 0, None, 0.5, 2)
    assert picked[:2].tolist() == [[60, 60, 60]] * 2 and picked[2:].tolist() == [[200, 200, 200]] * 2
    assert (points.colours("rgb", 1, None, 0.5, 3) == 200).all()  # level 1: all one instance
    with pytest.raises(ValueError, match="colour mode"):
        points.colours("depth", 0, None, 0.5, None)


def test_a_click_picks_the_nearest_point_along_its_ray():
    points = toy_map()
    down_x = np.array([1.0, 0.0, 0.0])
    assert points.pick(np.array([-1.0, 0.01, 0.0]), down_x, 0.05) == 0  # the first on the ray
    assert points.pick(np.array([2.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0]), 0.05) == 2
    assert points.pick(np.array([0.0, 1.0, 0.0]), down_x, 0.05) is None  # passes all at 1 m


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.5"])
def test_only_loopback_is_served_unless_told(host):
    with pytest.raises(ValueError, match="binds loopback only .* allow_remote=true"):
        check_host(host, False)
    check_host(host, True)
    check_host("127.0.0.1", False)
    with pytest.raises(ValueError, match="loopback only"):
        view(compose_config("view", [f"host={host}"]))  # before anything is loaded


@pytest.mark.parametrize("corner", [(0.6, 0.5, 0.4), (7.4, 5.9, 1.0), (4.0, 3.2, 0.3)])
def test_the_camera_turns_to_frame_what_a_phrase_matched(corner):
    """Whatever corner of a room the matched points lie in, the camera stands inside the room and
    every matched point lies inside its field of view."""
    rng = np.random.default_rng(0)
    lo, hi = np.zeros(3), np.array([8.0, 6.5, 2.7])
    matched = np.asarray(corner) + rng.uniform(-0.3, 0.3, (200, 3))
    fov = np.radians(60)
    position, look_at = framing(matched, lo, hi, np.array([0.0, 0.0, 1.0]), fov, 1.4)
    assert np.all(position > lo) and np.all(position < hi)
    np.testing.assert_allclose(look_at, (matched.min(0) + matched.max(0)) / 2)
    axis = (look_at - position) / np.linalg.norm(look_at - position)
    rays = (matched - position) / np.linalg.norm(matched - position, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip(rays @ axis, -1, 1))).max() < np.degrees(fov) / 2
    assert position[2] > look_at[2]  # from a little above


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_the_viewer_in_a_browser_highlights_the_points_a_typed_query_matches(run, tmp_path):
    port = free_port()
    log = tmp_path / "view.log"
    args = [f"run_dir={run}", f"port={port}", f"hydra.run.dir={tmp_path / 'hydra'}"]
    code = "from pvlff.cli import view; view()"
    with log.open("w") as out:
        server = subprocess.Popen([sys.executable, "-c", code, *args], stdout=out, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: "pvlff-view serving" in log.read_text() or server.poll() is not None, 300, "the server")
        assert server.poll() is None, log.read_text()

        def answered() -> bool:
            return "query 'the wall'" in log.read_text()

        # the briefly trained field calls most of the room wall, so the phrase matches points
        share = query_in_browser(f"http://127.0.0.1:{port}", "the wall", tmp_path / "viewer.png", answered, 60)
        assert share > 0.05  # a wall's worth of the picture turned red or grey
        hits = re.search(r"query 'the wall': (\d+) of", log.read_text())
        assert int(hits.group(1)) > 0, log.read_text()
        wait_for(lambda: "camera at" in log.read_text(), 30, "the camera to turn to the matched points")
        assert (tmp_path / "viewer.png").is_file()
    finally:
        server.terminate()
        server.wait(timeout=30)
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0  # stopped: nothing listens there any more
