"""A trajectory as a self-contained, replayable Meshcat HTML page.

The diagram is the plant's drawing alone, no physics:

    TrajectorySource (state columns, first-order hold) -> HumanOnLogGeometry
        -> SceneGraph -> MeshcatVisualizer

Drake's Simulator steps it through the trajectory's time span while Meshcat
records one frame every 1 / frames_per_second s of trajectory time; the
recording is published and Meshcat's ``StaticHtml()`` (viewer code and scene
inlined) is written atomically. The page plays in a browser with no server and
no network, which ``external_references`` checks before the file is written.
(The inlined three.js names one CDN address, for WebXR controller models, which
it fetches only in a VR session; it is a string in code, not a loaded resource.)

Meshcat servers. pydrake 1.51.1 never frees a Diagram that holds a Python
LeafSystem, and such a diagram's MeshcatVisualizer keeps its Meshcat (and so
its web server) alive for the rest of the process. A fresh Meshcat per call
would therefore leak one server, and one port of 7000-7099, per animation.
Unless given one, ``animate_html`` reuses a single process-wide Meshcat
(``shared_meshcat``), bound to 127.0.0.1 only; it stops when the process ends.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from logbalance.plants.body_params import BodyParams
from logbalance.plants.geometry import add_scene
from logbalance.plants.human_on_log import STATE_NAMES
from logbalance.results.atomic import atomic_output

#: Camera on the paper's viewing side (world -y; see ``scene``) [m], and its target [m].
CAMERA_POSITION = (0.4, -1.7, 0.9)
CAMERA_TARGET = (0.0, 0.0, 0.7)

_shared: Meshcat | None = None

# A tag whose src/href leaves the file: an absolute URL (http:, https:, ftp:) or a
# protocol-relative one ("//host/..."). data: URIs and relative paths stay inside.
_EXTERNAL = re.compile(
    r"""<(script|link|img|iframe)\b[^>]*?\b(src|href)\s*=\s*["']?\s*((?:[a-z][a-z0-9+.-]*:)?//[^"'\s>]*)""",
    re.IGNORECASE,
)
_CSS_IMPORT = re.compile(r"""@import\s+(?:url\()?\s*["']?((?:[a-z]+:)?//[^"')\s;]*)""", re.IGNORECASE)


def shared_meshcat() -> Meshcat:
    """The process-wide Meshcat used by ``animate_html``, created on first use on 127.0.0.1."""
    global _shared
    if _shared is None:
        _shared = Meshcat(MeshcatParams(host="127.0.0.1"))
    return _shared


def external_references(html: str) -> list[str]:
    """URLs that the page ``html`` would load from outside itself: script/link/img/iframe src or href,
    CSS @import."""
    return [m.group(3) for m in _EXTERNAL.finditer(html)] + _CSS_IMPORT.findall(html)


def state_trajectory(trajectory: pd.DataFrame) -> PiecewisePolynomial:
    """The plant state [rad, rad/s] of a trajectory as a first-order hold over its t [s].

    Rows with a repeated time (a logger may sample an instant twice) keep the
    last sample, since a piecewise polynomial needs strictly increasing breaks.
    """
    t = trajectory["t"].to_numpy(float)
    x = trajectory[list(STATE_NAMES)].to_numpy(float)
    keep = np.r_[np.diff(t) > 0, True]
    t, x = t[keep], x[keep]
    if t.size < 2:
        raise ValueError(f"trajectory spans {t.size} distinct time(s); an animation needs at least 2")
    return PiecewisePolynomial.FirstOrderHold(t, x.T)


def animate_html(
    trajectory: pd.DataFrame,
    body: BodyParams,
    path: str | os.PathLike,
    *,
    meshcat: Meshcat | None = None,
    frames_per_second: float = 30.0,
) -> Path:
    """Record a trajectory in Meshcat and write the recording as one standalone HTML file.

    Parameters
    ----------
    trajectory : DataFrame
        Columns t [s] and theta, alpha, beta [rad], theta_dot, alpha_dot,
        beta_dot [rad/s] (the plant's state); other columns are ignored.
    body : BodyParams
        The body to draw [m, kg].
    path : path-like
        The HTML file to write, replaced atomically.
    meshcat : Meshcat, optional
        The Meshcat to record in; its scene and recording are cleared first.
        ``shared_meshcat()`` (bound to 127.0.0.1) if omitted.
    frames_per_second : float
        Animation frame rate [1/s] in trajectory time.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    RuntimeError
        If Meshcat's page would load anything from outside the file.
    """
    meshcat = shared_meshcat() if meshcat is None else meshcat
    states = state_trajectory(trajectory)
    meshcat.Delete()
    meshcat.DeleteRecording()

    builder = DiagramBuilder()
    source = builder.AddNamedSystem("trajectory", TrajectorySource(states))
    scene_graph = add_scene(builder, source.get_output_port(), body)
    params = MeshcatVisualizerParams(publish_period=1.0 / frames_per_second)
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
    diagram = builder.Build()

    meshcat.SetCameraPose(np.array(CAMERA_POSITION), np.array(CAMERA_TARGET))
    # Meshcat's grid lies at z = 0, through the log's axis; move it to the ground
    # the log rests on.
    meshcat.SetTransform("/Grid", RigidTransform([0.0, 0.0, -body.r]))
    meshcat.SetProperty("/Axes", "visible", False)

    simulator = Simulator(diagram)
    simulator.get_mutable_context().SetTime(states.start_time())
    # Also set each pose in the live scene, so the page's static scene (shown
    # before and after the animation plays) holds real poses, not identities.
    meshcat.StartRecording(frames_per_second=frames_per_second, set_visualizations_while_recording=True)
    simulator.Initialize()
    simulator.AdvanceTo(states.end_time())
    meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()

    external = external_references(html)
    if external:
        raise RuntimeError(
            f"Meshcat's page would load {external[:3]} from outside the file; not writing {path}"
        )
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return path
