"""A Foxglove layout for a trajectory log: the 3-D scene of one scenario beside plots of its signals.

Foxglove imports a layout from a JSON file (Layouts, Import from file): the
panels' settings by panel id (``configById``) and their arrangement (``layout``,
a tree of splits). This one holds a 3-D panel showing the scenario's
``scene`` topic in the frame "world" from the side (``CAMERA``; the paper's
plane is the world x-z plane, ``logbalance.plants.geometry``) and, stacked
beside it, plots of theta, alpha and beta [rad], COM_x [m] and tau1, tau2
[N m] against the log time. Topics
name one scenario (``mcap_log.topic``), so a layout is for one scenario of a
log; ``write_layout`` writes one beside the log (``layout_path``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from logbalance.results.atomic import atomic_output
from logbalance.results.mcap_log import SCENE_CHANNEL, read_mcap, topic

#: The plots, top to bottom: panel title -> (channel, fields) of the log.
PLOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "angles [rad]": ("state", ("theta", "alpha", "beta")),
    "COM_x [m]": ("com", ("COM_x",)),
    "torques [N m]": ("torques", ("tau1", "tau2")),
}
#: The 3-D panel's camera (Foxglove's orbit camera: angles in degrees, lengths in m): a side view of the
#: figure, nearly level (phi 80 deg from straight above), aimed at about the hip's height.
CAMERA = {
    "perspective": True,
    "distance": 3.5,
    "phi": 80.0,
    "thetaOffset": 0.0,
    "target": [0.0, 0.0, 0.0],
    "targetOffset": [0.0, 0.0, 0.9],
    "targetOrientation": [0.0, 0.0, 0.0, 1.0],
    "fovy": 45.0,
    "near": 0.01,
    "far": 100.0,
}


def layout_path(log: str | os.PathLike) -> Path:
    """Where ``write_layout`` puts a log's layout: beside it, ``<log stem>.foxglove_layout.json``.

    Parameters
    ----------
    log : path-like
        The MCAP log.
    """
    log = Path(log)
    return log.with_name(f"{log.stem}.foxglove_layout.json")


def foxglove_layout(scenario: int) -> dict[str, Any]:
    """The layout of one scenario of a log: a 3-D panel of its scene and plots of ``PLOTS``.

    Parameters
    ----------
    scenario : int
        The scenario id whose topics the panels show.
    """
    scene_panel = "3D!scene"
    config: dict[str, Any] = {
        scene_panel: {
            "cameraState": CAMERA,
            "followMode": "follow-none",
            "followTf": "world",
            "scene": {},
            "transforms": {},
            "topics": {topic(scenario, SCENE_CHANNEL): {"visible": True}},
            "layers": {"grid": {"layerId": "foxglove.Grid", "visible": True, "size": 4, "divisions": 20}},
            "publish": {},
            "imageMode": {},
            "foxglovePanelTitle": f"scenario {scenario}",
        }
    }
    plots = []
    for k, (title, (channel, fields)) in enumerate(PLOTS.items()):
        panel = f"Plot!{channel}{k}"
        plots.append(panel)
        config[panel] = {
            "foxglovePanelTitle": title,
            "paths": [
                {
                    "value": f"{topic(scenario, channel)}.{field}",
                    "enabled": True,
                    "timestampMethod": "receiveTime",  # an MCAP message's log_time
                }
                for field in fields
            ],
            "showLegend": True,
            "legendDisplay": "floating",
            "showXAxisLabels": True,
            "showYAxisLabels": True,
            "isSynced": True,
            "xAxisVal": "timestamp",
        }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {"first": scene_panel, "second": _column(plots), "direction": "row", "splitPercentage": 50},
    }


def _column(panels: list[str]) -> Any:
    """The panels stacked top to bottom in equal heights (a tree of column splits)."""
    if len(panels) == 1:
        return panels[0]
    return {
        "first": panels[0],
        "second": _column(panels[1:]),
        "direction": "column",
        "splitPercentage": 100.0 / len(panels),
    }


def write_layout(log: str | os.PathLike, scenario: int | None = None) -> Path:
    """Write the layout of one scenario of ``log`` to ``layout_path(log)``, atomically.

    Parameters
    ----------
    log : path-like
        An MCAP log written by ``write_mcap``.
    scenario : int, optional
        The scenario shown; default: the log's first.

    Returns
    -------
    Path
        The layout written.
    """
    if scenario is None:
        frames = read_mcap(log)
        if not frames:
            raise ValueError(f"{log}: the log holds no scenario to lay out")
        scenario = int(frames[0].attrs["scenario"])
    path = layout_path(log)
    with atomic_output(path) as tmp:
        Path(tmp).write_text(json.dumps(foxglove_layout(scenario), indent=2) + "\n")
    return path
