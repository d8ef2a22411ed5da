"""The plant's geometry in SceneGraph, and the Meshcat animation as one offline HTML file.

pydrake 1.51.1 never frees a Diagram holding a Python LeafSystem, so the
Meshcat server of an animation lives as long as its process: the animation is
made in a child process, which is how this test stops the server it starts
(and checks that it did, and that it listened on 127.0.0.1 only).
"""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys
import textwrap

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.geometry import FOOT_THICKNESS, add_scene, stick_figure
from logbalance.plants.human_on_log import STATE_NAMES, HumanOnLog
from logbalance.reports.animation import external_references
from logbalance.reports.render_check import chromium_path, render_html

BODY = BodyParams()
DURATION = 1.0  # s
FPS = 30.0  # 1/s, animate_html's default

CHILD = textwrap.dedent(
    """
    import json, sys
    import pandas as pd
    from logbalance.plants.body_params import BodyParams
    from logbalance.reports.animation import animate_html, shared_meshcat

    def listeners(port):
        # Local addresses of the sockets listening on port, from the kernel's tables.
        found = []
        for table in ("/proc/net/tcp", "/proc/net/tcp6"):
            with open(table) as f:
                for line in f.read().splitlines()[1:]:
                    local, state = line.split()[1], line.split()[3]
                    address, hex_port = local.split(":")
                    if state == "0A" and int(hex_port, 16) == port:
                        found.append(address)
        return found

    animate_html(pd.read_parquet(sys.argv[1]), BodyParams(), sys.argv[2])
    meshcat = shared_meshcat()
    port = meshcat.port()
    print(json.dumps({"url": meshcat.web_url(), "port": port, "listeners": listeners(port)}))
    """
)


def listening(port: int) -> bool:
    """Whether any socket listens on this TCP port (IPv4 or IPv6)."""
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.read().splitlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and int(fields[1].split(":")[1], 16) == port:
                    return True
    return False


def open_loop(body: BodyParams, offset: np.ndarray, period: float = 0.02) -> pd.DataFrame:
    """State samples [s, rad, rad/s] of the plant holding its equilibrium torques.

    It starts at the equilibrium plus ``offset`` and, unstabilized, starts to fall.
    """
    eq = dynamics.equilibrium(body)
    plant = HumanOnLog(body)
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    plant.get_tau_input_port().FixValue(context, eq.tau)
    context.SetContinuousState(eq.state + offset)
    rows = []
    for t in np.arange(0.0, DURATION + period / 2, period):
        simulator.AdvanceTo(t)
        rows.append([t, *context.get_continuous_state_vector().CopyToVector()])
    return pd.DataFrame(rows, columns=["t", *STATE_NAMES])


@pytest.fixture(scope="module")
def trajectory() -> pd.DataFrame:
    return open_loop(BODY, np.array([0.0, 0.01, 0.03, 0.0, 0.0, 0.0]))


@pytest.fixture(scope="module")
def animation(trajectory, tmp_path_factory):
    """(html path, the child's report) of one animation made in a child process that has ended."""
    folder = tmp_path_factory.mktemp("animation")
    trajectory.to_parquet(folder / "trajectory.parquet")
    html = folder / "run.html"
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(folder / "trajectory.parquet"), str(html)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return html, json.loads(done.stdout.strip().splitlines()[-1])


def meshcat_commands(html: str) -> list[bytes]:
    """The msgpack commands Meshcat's static page replays, decoded from their data: URIs."""
    return [
        base64.b64decode(b)
        for b in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    ]


def msgpack_array_length(data: bytes, at: int) -> int:
    """Length of the msgpack array that starts at byte ``at``."""
    tag = data[at]
    if 0x90 <= tag <= 0x9F:
        return tag & 0x0F
    if tag == 0xDC:
        return int.from_bytes(data[at + 1 : at + 3], "big")
    if tag == 0xDD:
        return int.from_bytes(data[at + 1 : at + 5], "big")
    raise ValueError(f"byte {at} (0x{tag:02x}) does not start a msgpack array")


def test_meshcat_listened_on_loopback_only_and_stopped_with_its_process(animation):
    _, report = animation
    assert report["url"].startswith("http://127.0.0.1:")
    # 0100007F is 127.0.0.1 in the kernel's little-endian hex; nothing on IPv6.
    assert report["listeners"] == ["0100007F"]
    assert not listening(report["port"])


def test_html_holds_the_recording_and_loads_nothing_from_outside(animation):
    html_path, _ = animation
    html = html_path.read_text(encoding="utf-8")
    assert external_references(html) == []
    assert not re.search(r"<script[^>]*\bsrc\s*=\s*[\"']?\s*(https?:)?//", html, re.IGNORECASE)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?\s*(https?:)?//", html, re.IGNORECASE)
    animations = [c for c in meshcat_commands(html) if b"set_animation" in c[:32]]
    assert len(animations) == 1
    recording = animations[0]
    for frame in (b"/drake/visualizer/foot", b"/drake/visualizer/leg", b"/drake/visualizer/torso"):
        assert frame in recording
    # One keyframe per 1/30 s of the 1 s trajectory, both ends included.
    keys = recording.index(b"\xa4keys") + len(b"\xa4keys")
    assert msgpack_array_length(recording, keys) == round(DURATION * FPS) + 1


def test_external_references_finds_remote_scripts_and_stylesheets_only():
    page = """
        <script src="https://cdn.example.org/three.js"></script>
        <link rel="stylesheet" href="//fonts.example.org/a.css">
        <style>@import url("http://example.org/b.css");</style>
        <script src="data:text/javascript;base64,AAAA"></script>
        <script>var url = "https://only.a.string/";</script>
        <link rel="icon" href="favicon.ico">
    """
    assert external_references(page) == [
        "https://cdn.example.org/three.js",
        "//fonts.example.org/a.css",
        "http://example.org/b.css",
    ]


def test_scene_graph_poses_put_the_masses_where_the_plant_does():
    builder = DiagramBuilder()
    plant = builder.AddSystem(HumanOnLog(BODY))
    scene_graph = add_scene(builder, plant.GetOutputPort("state"), BODY)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q = np.array([0.2, -0.1, -0.6])
    diagram.GetMutableSubsystemContext(plant, context).SetContinuousState(np.r_[q, 0.0, 0.0, 0.0])
    query = scene_graph.get_query_output_port().Eval(diagram.GetSubsystemContext(scene_graph, context))
    inspector = query.inspector()
    assert inspector.num_geometries() == 7  # log, foot, leg, torso, three masses
    poses = {
        inspector.GetName(g).split("::")[-1]: query.GetPoseInWorld(g) for g in inspector.GetAllGeometryIds()
    }
    points = stick_figure(q, BODY)
    np.testing.assert_allclose(poses["m0"].translation(), points["ankle"], atol=1e-12)
    np.testing.assert_allclose(poses["m1"].translation(), points["hip"], atol=1e-12)
    np.testing.assert_allclose(poses["m2"].translation(), points["head"], atol=1e-12)
    np.testing.assert_allclose(poses["log"].translation(), np.zeros(3), atol=1e-12)
    # The foot's box lies on the sole, half its thickness out along the log's normal.
    theta = q[0]
    normal = np.array([-np.sin(theta), 0.0, np.cos(theta)])
    foot_centre = (points["heel"] + points["toe"]) / 2 + normal * FOOT_THICKNESS / 2
    np.testing.assert_allclose(poses["foot"].translation(), foot_centre, atol=1e-12)
    # The leg's cylinder axis (its z) runs from the ankle to the hip.
    leg = poses["leg"]
    axis = leg.rotation().matrix()[:, 2]
    np.testing.assert_allclose(axis, (points["hip"] - points["ankle"]) / BODY.l1, atol=1e-12)
    np.testing.assert_allclose(leg.translation(), (points["hip"] + points["ankle"]) / 2, atol=1e-12)


@pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed")
@pytest.mark.slow  # an external headless browser: it hung 120 s here on 2026-12-13, after passing in 3.6 s
def test_chromium_draws_the_figure_on_the_log(animation, tmp_path):
    html_path, _ = animation
    png = render_html(html_path, tmp_path / "shot.png", window_size=(800, 600))
    pixels = matplotlib.image.imread(png)[..., :3]
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    assert pixels.shape == (600, 800, 3)
    # The log is brown, the leg and torso blue, the masses red; the background is grey.
    assert np.sum((r - b > 0.25) & (r > g)) > 1000, "no log"
    assert np.sum(b - r > 0.3) > 1000, "no leg or torso"
    assert np.sum((r - g > 0.4) & (r - b > 0.4)) > 100, "no masses"
