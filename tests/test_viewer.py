"""Viewer: the replay page renders the robot in a real browser; the live server starts and stops."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import urllib.request

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import scenarios

pytest.importorskip(
    "meshcat", reason="meshcat is an optional dependency (pip install sensorless-admittance[viz])"
)
from sensorless_admittance.visualization import Viewer, export_replay  # noqa: E402 - after the importorskip

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("REQUIRE_CHROMIUM"),
    reason="Debian's chromium is not installed (apt-get install chromium); .ci/run installs it",
)
PIXEL_DIFF = 40  # an RGB channel must differ by more than this to count as changed
MIN_ROBOT_FRACTION = 0.005  # the arm changes about 1.1 % of the pixels at this camera; require half


def screenshot(page, png, tmp_path, size=(640, 480)):
    if CHROMIUM is None:
        pytest.fail("REQUIRE_CHROMIUM is set but chromium is not installed")
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--use-gl=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / ('profile-' + png.stem)}",
        f"--window-size={size[0]},{size[1]}",
        "--timeout=6000",
        f"--screenshot={png}",
        page.as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB"), dtype=int)


@pytest.fixture(scope="module")
def planar_run():
    robot = sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z"))
    ctrl = scenarios.default_controller(robot)
    scenario = scenarios.contact_demo(ctrl, scenarios.planar_ik(0.46, 0.15), duration=0.4)
    return robot, scenario, scenario.run()


@needs_chromium
def test_replay_page_draws_the_robot(planar_run, tmp_path):
    robot, scenario, log = planar_run
    with Viewer(robot) as viewer:
        page = export_replay(
            viewer, log, tmp_path / "replay.html", environment=scenario.environment
        )
        viewer.visualizer["robot"].set_property("visible", False)  # the same scene without the arm
        empty = tmp_path / "empty.html"
        empty.write_text(viewer.visualizer.static_html(), encoding="utf-8")
    text = page.read_text(encoding="utf-8")
    assert "sa-legend" in text and "<script" in text
    assert "http://" not in text.split("<script", 1)[0]  # nothing fetched before the inline viewer
    shot = screenshot(page, tmp_path / "replay.png", tmp_path)
    bare = screenshot(empty, tmp_path / "empty.png", tmp_path)
    assert shot.shape == bare.shape
    assert shot.std() > 5  # not a blank page
    changed = (np.abs(shot - bare) > PIXEL_DIFF).any(axis=2)
    changed[-160:, :260] = False  # ignore the legend box, bottom left
    assert changed.mean() > MIN_ROBOT_FRACTION, (
        f"robot covers only {changed.mean():.4f} of the image"
    )
    rows, cols = np.nonzero(changed)
    h, w = changed.shape
    assert (
        h * 0.1 < rows.mean() < h * 0.9 and w * 0.1 < cols.mean() < w * 0.9
    )  # in view, not at an edge


def ws_messages(url: str, send=None, quiet: float = 1.0) -> list[bytes]:
    """Connect to the viewer's websocket like a browser; collect what arrives.

    ``send`` runs once the initial scene has arrived (to push frames).
    """
    import asyncio

    import tornado.websocket

    async def run():
        ws = await tornado.websocket.websocket_connect(url, max_message_size=1 << 30)
        got = []

        async def drain():
            while True:
                try:
                    msg = await asyncio.wait_for(ws.read_message(), quiet)
                except asyncio.TimeoutError:
                    return
                if msg is None:
                    return
                got.append(msg)

        await drain()
        n_scene = len(got)
        if send is not None:
            await asyncio.get_running_loop().run_in_executor(None, send)
            await drain()
        ws.close()
        return got, n_scene

    return asyncio.run(run())


def test_live_viewer_starts_serves_and_stops(planar_run):
    robot, scenario, log = planar_run
    viewer = Viewer(robot)
    proc = viewer.visualizer.window.server_proc
    try:
        assert viewer.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(viewer.url, timeout=10) as resp:
            assert resp.status == 200
            assert b"meshcat" in resp.read().lower()
        ws_url = "ws://" + viewer.url.split("//", 1)[1].split("/", 1)[0] + "/"

        def push_frames():
            for k in range(0, len(log.t), 40):
                viewer.display(
                    log.q[k], force_true=log.wrench[k, :3], force_est=np.zeros(3),
                    reference=log.reference_position[k], commanded=log.commanded_position[k],
                )  # fmt: skip

        got, n_scene = ws_messages(ws_url, send=push_frames)
        assert n_scene > 0 and sum(len(m) for m in got[:n_scene]) > 1000  # the scene, on connect
        n_frames = len(range(0, len(log.t), 40))
        assert len(got) - n_scene >= n_frames  # every pushed frame reached the browser side
        assert proc.poll() is None
    finally:
        viewer.close()
    assert proc.poll() is not None  # the server process is gone
    with pytest.raises(OSError):
        urllib.request.urlopen(viewer.url, timeout=2)


def test_missing_meshcat_gives_install_hint(planar, monkeypatch):
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat now raises ImportError
    with pytest.raises(
        sa.exceptions.OptionalDependencyError, match=r"pip install \"sensorless-admittance\[viz\]\""
    ):
        Viewer(planar)


def test_environment_drawing_and_display_validate(planar_run):
    robot, scenario, _ = planar_run
    with Viewer(robot) as viewer:
        viewer.draw_environment(scenario.environment)
        with pytest.raises(sa.exceptions.ShapeError):
            viewer.display(np.zeros(5))


def test_no_server_at_the_given_address_is_a_clear_error(planar):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(sa.exceptions.ViewerError, match="no meshcat server answers"):
        Viewer(planar, zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.5)


def test_connects_to_a_running_server(planar_run):
    robot, _, log = planar_run
    with Viewer(robot) as owner:  # starts a server
        url = owner.visualizer.window.zmq_url
        guest = Viewer(robot, zmq_url=url, root="guest")
        guest.display(log.q[-1])
        assert guest.visualizer.window.server_proc is None  # it did not start its own
        guest.close()  # leaves the owner's server running
        assert owner.visualizer.window.server_proc.poll() is None


def test_missing_meshes_are_a_clear_error(tmp_path):
    text = (
        sa.planar_2dof_urdf()
        .read_text()
        .replace(
            '<geometry><cylinder radius="0.025" length="0.3"/></geometry>',
            '<geometry><mesh filename="package://nowhere/link.stl"/></geometry>',
            1,
        )
    )
    path = tmp_path / "meshes.urdf"
    path.write_text(text)
    robot = sa.RobotModel.from_urdf(path, "ee", axes=("x", "z"))  # dynamics need no meshes
    before = subprocess.run(["pgrep", "-fc", "meshcat.servers"], capture_output=True, text=True)
    with pytest.raises(sa.exceptions.ModelLoadError, match="package_dirs"):
        Viewer(robot)
    after = subprocess.run(["pgrep", "-fc", "meshcat.servers"], capture_output=True, text=True)
    assert after.stdout == before.stdout  # no server was started for nothing
