"""The muscle controller against the torque controller from one start, as the paper's Figure 5.

Four stacked panels sharing the time axis [s]: COM_x [m]; the global angles
theta, alpha, beta [rad]; the muscle forces F1..F4 [N]; the activations
a1..a4 [1]. The muscle controller is drawn in colour, the torque controller
from the same initial state thin and black on the first two panels (the
paper draws it so). Both start from the rigid lean with the given COM_x(0).

The figure is drawn from trajectory tables only (the simulator's
trajectory columns, the muscle run with F1..F4 and a1..a4);
``logbalance.studies.muscle_comparison`` simulates the two runs and writes
them:

    python -m logbalance.studies.muscle_comparison --com-x 0.01 --out DIR
    python -m logbalance.reports.muscle_figure DIR/muscle.parquet DIR/torque.parquet

writes DIR/muscle_figure.png and .svg.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from logbalance.reports.figures import save

ANGLE_STYLE = {"theta": "tab:blue", "alpha": "tab:orange", "beta": "tab:purple"}
MUSCLE_STYLE = {"1": "tab:blue", "2": "tab:orange", "3": "tab:green", "4": "tab:red"}


def plot_muscle_figure(
    muscle: pd.DataFrame, torque: pd.DataFrame | None, path: str | os.PathLike
) -> tuple[Path, Path]:
    """Draw the four panels (see the module docstring) and save ``path``.png and .svg.

    Parameters
    ----------
    muscle : DataFrame
        The muscle run's trajectory: t [s], COM_x [m], theta, alpha, beta [rad], F1..F4 [N], a1..a4 [1].
    torque : DataFrame or None
        The torque run's trajectory from the same start (t, COM_x, the angles); None: not drawn.
    path : path-like
        Where to save, without suffix.

    Returns
    -------
    (Path, Path)
        The PNG and the SVG.
    """
    fig = Figure(figsize=(7.0, 8.0), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    ax_com, ax_angle, ax_force, ax_act = axes
    t = muscle["t"].to_numpy()
    ax_com.plot(t, muscle["COM_x"], color="tab:blue", lw=1.4, label="muscle controller")
    for name, color in ANGLE_STYLE.items():
        ax_angle.plot(t, muscle[name], color=color, lw=1.4, label=rf"$\{name}$")
    if torque is not None:
        tt = torque["t"].to_numpy()
        ax_com.plot(tt, torque["COM_x"], color="k", lw=0.8, label="torque controller")
        for name in ANGLE_STYLE:
            ax_angle.plot(tt, torque[name], color="k", lw=0.8)
    for i, color in MUSCLE_STYLE.items():
        ax_force.plot(t, muscle[f"F{i}"], color=color, lw=1.2, label=f"$F_{i}$")
        ax_act.plot(t, muscle[f"a{i}"], color=color, lw=1.2, label=f"$a_{i}$")
    ax_com.set_ylabel(r"$\mathrm{COM}_x$ [m]")
    ax_angle.set_ylabel("angle [rad]")
    ax_force.set_ylabel("muscle force [N]")
    ax_act.set_ylabel("activation [1]")
    ax_act.set_ylim(-0.03, 1.03)
    ax_act.set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.legend(loc="upper right", fontsize=7, ncol=4)
    fig.suptitle(
        rf"Muscle controller from $\mathrm{{COM}}_x(0)$ = {muscle['COM_x'].iloc[0]:.3f} m", fontsize=10
    )
    return save(fig, path)


def main(argv: list[str] | None = None) -> None:
    """Draw the figure from the trajectory files named on the command line ``argv``; print the files."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("muscle", type=Path, help="the muscle run's trajectory (parquet)")
    parser.add_argument(
        "torque", type=Path, nargs="?", help="the torque run's trajectory (parquet), optional"
    )
    parser.add_argument("--out", type=Path, help="figure path without suffix (default: beside MUSCLE)")
    args = parser.parse_args(argv)
    try:
        muscle = pd.read_parquet(args.muscle)
        torque = pd.read_parquet(args.torque) if args.torque is not None else None
    except (OSError, ValueError) as err:
        raise SystemExit(f"muscle_figure: error: {err}") from None
    out = args.out if args.out is not None else args.muscle.parent / "muscle_figure"
    for path in plot_muscle_figure(muscle, torque, out):
        print(path)


if __name__ == "__main__":
    main()
