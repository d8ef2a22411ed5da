"""The muscle controller and the torque controller run from one start: the trajectories of the paper's
Figure 5.

Both loops start from the rigid lean with the given COM_x(0) [m]
(``plants.initial_conditions.rigid_lean``) and are simulated by the same
``BatchSimulator`` settings; each run's trajectory is the simulator's table
(``TRAJECTORY_COLUMNS``, the muscle run also ``MUSCLE_COLUMNS``), sampled
every ``record_period`` s. ``reports.muscle_figure`` draws the figure from
the two files.

    python -m logbalance.studies.muscle_comparison --com-x 0.01 --out DIR

writes DIR/muscle.parquet and DIR/torque.parquet and prints their paths.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pandas as pd

from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.muscle_params import MuscleParams
from logbalance.plants.validation import InputError
from logbalance.results.atomic import atomic_output
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: The files ``write_pair`` writes: the muscle run's and the torque run's trajectory.
MUSCLE_FILE, TORQUE_FILE = "muscle.parquet", "torque.parquet"


def simulate_pair(
    com_x0: float,
    *,
    horizon: float = 10.0,
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
    muscles: MuscleControl = MuscleControl(enabled=True),
    record_period: float = 0.01,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Simulate the muscle and the torque controller from ``rigid_lean(com_x0)``; return both trajectories.

    Parameters
    ----------
    com_x0 : float
        The initial COM_x [m] of the rigid lean.
    horizon : float
        Simulated time [s].
    body : BodyParams
        The body, for both runs.
    controller : ControllerParams
        The torque controller's parameters, for both runs (the muscle controller maps its torques).
    muscles : MuscleControl
        The muscle run's settings; ``enabled`` must be True. The torque run has the muscles off.
    record_period : float
        Sampling period of the trajectories [s].

    Returns
    -------
    (DataFrame, DataFrame)
        The muscle run's trajectory (TRAJECTORY_COLUMNS and MUSCLE_COLUMNS) and the torque run's.
    """
    if not muscles.enabled:
        raise InputError("simulate_pair: muscles.enabled must be True (the torque run is made alongside)")
    x0 = rigid_lean(com_x0, body)[None]
    out = []
    for mc in (muscles, MuscleControl()):
        sim = BatchSimulator(body=body, controller=controller, horizon=horizon, muscles=mc)
        out.append(sim.run(x0, record=[0], record_period=record_period).trajectories[0])
    return out[0], out[1]


def write_pair(muscle: pd.DataFrame, torque: pd.DataFrame, out_dir: str | os.PathLike) -> tuple[Path, Path]:
    """Write the two trajectories as ``out_dir``/MUSCLE_FILE and TORQUE_FILE (parquet, atomically).

    Parameters
    ----------
    muscle, torque : DataFrame
        The trajectories ``simulate_pair`` returns.
    out_dir : path-like
        The directory (created if missing).

    Returns
    -------
    (Path, Path)
        The muscle file and the torque file.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for table, name in ((muscle, MUSCLE_FILE), (torque, TORQUE_FILE)):
        path = out / name
        with atomic_output(path) as tmp:
            table.to_parquet(tmp)
        written.append(path)
    return written[0], written[1]


def main(argv: list[str] | None = None) -> None:
    """Simulate both controllers from the command line ``argv`` and write the trajectories."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--com-x", type=float, default=0.01, help="initial COM_x [m] (rigid lean)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--horizon", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--layers", default="case1", help="muscle controller layers: case1 or switched")
    parser.add_argument("--activation-dynamics", action="store_true", help="first-order activation dynamics")
    args = parser.parse_args(argv)
    muscles = MuscleControl(
        enabled=True, layers=args.layers, actuators=MuscleParams(activation_dynamics=args.activation_dynamics)
    )
    muscle, torque = simulate_pair(args.com_x, horizon=args.horizon, muscles=muscles)
    for path in write_pair(muscle, torque, args.out):
        print(path)


if __name__ == "__main__":
    main()
