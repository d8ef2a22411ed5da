"""The muscle controller against the torque controller from one start, as the paper's Figure 5.

Four stacked panels sharing the time axis [s]: COM_x [m]; the global angles
theta, alpha, beta [rad]; the muscle forces F1..F4 [N]; the activations
a1..a4 [1]. The muscle controller is drawn in colour, the torque controller
from the same initial state thin and black on the first two panels (the
paper draws it so). Both start from the rigid lean with the given COM_x(0).

Reports otherwise read results files only; this one is the exception the
issue asks for (``muscle_figure`` simulates, ``plot_muscle_figure`` only
draws), so the drawing can also be fed from recorded trajectories.

    python -m logbalance.reports.muscle_figure --com-x 0.01 --out DIR

writes DIR/muscle_figure.png and .svg.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.reports.figures import save
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.torque_controller.controller_params import ControllerParams

ANGLE_STYLE = {"theta": "tab:blue", "alpha": "tab:orange", "beta": "tab:purple"}
MUSCLE_STYLE = {"1": "tab:blue", "2": "tab:orange", "3": "tab:green", "4": "tab:red"}


def simulate_pair(
    com_x0: float,
    *,
    horizon: float = 10.0,
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
    muscles: MuscleControl = MuscleControl(enabled=True),
    record_period: float = 0.01,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(muscle, torque) trajectories [TRAJECTORY_COLUMNS (+ MUSCLE_COLUMNS)] from rigid_lean(com_x0 [m])."""
    if not muscles.enabled:
        raise ValueError("simulate_pair: muscles.enabled must be True (the torque run is made alongside)")
    x0 = rigid_lean(com_x0, body)[None]
    out = []
    for mc in (muscles, MuscleControl()):
        sim = BatchSimulator(body=body, controller=controller, horizon=horizon, muscles=mc)
        out.append(sim.run(x0, record=[0], record_period=record_period).trajectories[0])
    return out[0], out[1]


def plot_muscle_figure(
    muscle: pd.DataFrame, torque: pd.DataFrame | None, path: str | os.PathLike
) -> tuple[Path, Path]:
    """Draw the four panels (see the module docstring) and save ``path``.png and .svg."""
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


def muscle_figure(
    com_x0: float,
    out_dir: str | os.PathLike,
    *,
    horizon: float = 10.0,
    muscles: MuscleControl = MuscleControl(enabled=True),
    name: str = "muscle_figure",
) -> tuple[Path, Path]:
    """Simulate the muscle and torque controllers from rigid_lean(com_x0 [m]) and save the figure."""
    muscle, torque = simulate_pair(com_x0, horizon=horizon, muscles=muscles)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return plot_muscle_figure(muscle, torque, out / name)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--com-x", type=float, default=0.01, help="initial COM_x [m] (rigid lean)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--horizon", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--layers", default="case1", help="muscle controller layers: case1 or switched")
    parser.add_argument("--activation-dynamics", action="store_true", help="first-order activation dynamics")
    args = parser.parse_args(argv)
    from logbalance.plants.muscle_params import MuscleParams

    muscles = MuscleControl(
        enabled=True, layers=args.layers, actuators=MuscleParams(activation_dynamics=args.activation_dynamics)
    )
    for path in muscle_figure(args.com_x, args.out, horizon=args.horizon, muscles=muscles):
        print(path)


if __name__ == "__main__":
    main()
