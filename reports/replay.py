"""A trajectory log re-plotted from the log alone (the paper's Figure 4 layout).

``replay`` draws one scenario into the file named; ``replay_all`` draws every
scenario of the log, one PNG (and SVG) each, named by ``figure_path``.
"""

from __future__ import annotations

import os
from pathlib import Path

from logbalance.reports.trajectory_figure import plot_trajectory
from logbalance.results.mcap_log import read_mcap


def figure_path(out_png: str | os.PathLike, scenario: int) -> Path:
    """Where ``replay_all`` draws ``scenario``: OUT's stem + ``_scenario_<id>.png``, beside OUT.

    Parameters
    ----------
    out_png : path-like
        The figure name given (e.g. ``run.png``).
    scenario : int
        The scenario id.
    """
    out = Path(out_png)
    return out.with_name(f"{out.stem}_scenario_{scenario}.png")


def replay_all(path: str | os.PathLike, out_png: str | os.PathLike) -> list[Path]:
    """Re-plot every scenario of a log, one figure each at ``figure_path(out_png, id)``.

    Parameters
    ----------
    path : path-like
        A log written by ``write_mcap``.
    out_png : path-like
        The name the figures' names derive from; an SVG is written beside each PNG.

    Returns
    -------
    list of Path
        The PNGs written, in the log's scenario order.
    """
    trajectories = read_mcap(path)
    if not trajectories:
        raise ValueError(f"{path}: the log holds no scenario")
    return [plot_trajectory(df, figure_path(out_png, df.attrs["scenario"]))[0] for df in trajectories]


def replay(path: str | os.PathLike, out_png: str | os.PathLike, scenario: int | None = None) -> Path:
    """Re-plot one scenario of a log from the log alone (the Figure 4 layout).

    Parameters
    ----------
    path : path-like
        A log written by ``write_mcap``.
    out_png : path-like
        The PNG to write; an SVG is written beside it.
    scenario : int, optional
        The scenario id to plot; the log's first scenario if omitted.

    Returns
    -------
    Path
        The PNG written.
    """
    trajectories = read_mcap(path)
    if not trajectories:
        raise ValueError(f"{path}: the log holds no scenario")
    if scenario is None:
        df = trajectories[0]
    else:
        by_id = {df.attrs["scenario"]: df for df in trajectories}
        if scenario not in by_id:
            raise ValueError(f"{path}: no scenario {scenario}; the log holds {sorted(by_id)}")
        df = by_id[scenario]
    png, _ = plot_trajectory(df, out_png)
    return png
