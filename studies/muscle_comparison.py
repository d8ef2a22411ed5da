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

``muscle_usage`` re-runs the muscle-driven scenarios of a finished study
(the same inputs, rebuilt from the spec) with every trajectory recorded and
reduces each to what the muscles were asked for: the peak and least
activation of each muscle, the time it spent saturated (a_i = 1), and its
peak force against its capacity F_i^0 + F_i^max, beside the run's success:

    python -m logbalance.studies.muscle_comparison --usage SPEC --out STUDY_DIR

writes STUDY_DIR/figures/muscle_usage.parquet and prints its summary.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import pandas as pd

from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.muscle_params import MuscleParams
from logbalance.plants.validation import InputError
from logbalance.results.atomic import atomic_output
from logbalance.studies.chunk import Chunk
from logbalance.studies.simulation_study import scenario_inputs
from logbalance.studies.spec import load_spec
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: The files ``write_pair`` writes: the muscle run's and the torque run's trajectory.
MUSCLE_FILE, TORQUE_FILE = "muscle.parquet", "torque.parquet"
#: The file ``muscle_usage``'s table is written to, in the study directory's figures/.
USAGE_FILE = "muscle_usage.parquet"
#: Activation [1] from which a muscle counts as saturated.
SATURATED = 1.0 - 1e-9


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


def trajectory_usage(trajectory: pd.DataFrame, capacity: np.ndarray, period: float) -> dict[str, float]:
    """One recorded muscle run reduced to its activations' extremes, saturation and peak forces.

    Parameters
    ----------
    trajectory : DataFrame
        The run's trajectory with MUSCLE_COLUMNS (F1..F4 [N], a1..a4 [1]).
    capacity : array (4,)
        F_i^0 + F_i^max [N], the most each muscle can pull.
    period : float
        The trajectory's sample period [s] (saturated time is samples times it).

    Returns
    -------
    dict
        a<i>_max, a<i>_min [1], a<i>_saturated [s], F<i>_max [N] and F<i>_share (peak over capacity)
        for i = 1..4.
    """
    out: dict[str, float] = {}
    for i in range(1, 5):
        a, f = trajectory[f"a{i}"].to_numpy(), trajectory[f"F{i}"].to_numpy()
        out[f"a{i}_max"], out[f"a{i}_min"] = float(a.max()), float(a.min())
        out[f"a{i}_saturated"] = float(np.count_nonzero(a >= SATURATED) * period)
        out[f"F{i}_max"] = float(f.max())
        out[f"F{i}_share"] = float(f.max() / capacity[i - 1])
    return out


def muscle_usage(spec_path: str | os.PathLike, *, record_period: float = 0.01, chunk_size: int = 100):
    """Per muscle-driven scenario of the study: success and ``trajectory_usage``; see the module.

    Parameters
    ----------
    spec_path : path-like
        The study's spec; its muscle-driven scenarios are re-run with recording.
    record_period : float
        Sample period of the recorded trajectories [s].
    chunk_size : int
        Scenarios simulated together.

    Returns
    -------
    DataFrame
        scenario, the swept values, success, stabilized, valid, and the usage columns.
    """
    spec = load_spec(spec_path)
    groups: dict[tuple, list[int]] = {}
    for i in range(spec.n_scenarios):
        values = spec.values(i)
        if spec.parameter_set(values).muscles.enabled:
            groups.setdefault(spec.parameter_set_key(values), []).append(i)
    rows = []
    for ids in groups.values():
        for start in range(0, len(ids), chunk_size):
            part = tuple(ids[start : start + chunk_size])
            inputs = scenario_inputs(spec, Chunk(index=0, scenarios=part, batch_size=max(2, len(part))))
            p = inputs.parameters
            capacity = mg.equilibrium_forces(p.body, p.muscles.actuators) + np.array(
                p.muscles.actuators.F_max
            )
            sim = BatchSimulator(
                body=p.body,
                controller=p.controller,
                batch_size=max(2, len(part)),
                horizon=p.horizon,
                max_kicks=max(1, spec.max_kicks),
                criteria=p.criteria,
                validity=p.validity,
                integrator=p.integrator,
                stabilization=p.stabilization,
                muscles=p.muscles,
            )
            result = sim.run(inputs.x0, inputs.kicks, record=range(len(part)), record_period=record_period)
            for j, scenario in enumerate(part):
                m = result.metrics.iloc[j]
                row = {"scenario": scenario, **inputs.table.iloc[j][list(spec.swept_paths)].to_dict()}
                row.update(
                    success=bool(m["success"]), stabilized=bool(m["stabilized"]), valid=bool(m["valid"])
                )
                row.update(trajectory_usage(result.trajectories[j], capacity, record_period))
                rows.append(row)
    return pd.DataFrame(rows)


def usage_summary(usage: pd.DataFrame) -> pd.DataFrame:
    """Per swept value and outcome: runs, the share with a muscle saturated, the extremes over runs.

    Parameters
    ----------
    usage : DataFrame
        ``muscle_usage``'s table.
    """
    keys = [c for c in usage.columns if "." in c]
    saturated = usage[[f"a{i}_saturated" for i in range(1, 5)]]
    frame = usage.assign(
        any_saturated=(saturated > 0).any(axis=1),
        saturated_time=saturated.max(axis=1),
        a_min=usage[[f"a{i}_min" for i in range(1, 5)]].min(axis=1),
        a_max=usage[[f"a{i}_max" for i in range(1, 5)]].max(axis=1),
        force_share=usage[[f"F{i}_share" for i in range(1, 5)]].max(axis=1),
    )
    return (
        frame.groupby([*keys, "success"])
        .agg(
            runs=("scenario", "size"),
            saturated_runs=("any_saturated", "sum"),
            median_saturated_time=("saturated_time", "median"),
            a3_saturated_runs=("a3_saturated", lambda v: int((v > 0).sum())),
            a4_saturated_runs=("a4_saturated", lambda v: int((v > 0).sum())),
            least_activation=("a_min", "min"),
            most_activation=("a_max", "max"),
            most_force_share=("force_share", "max"),
        )
        .reset_index()
    )


def main(argv: list[str] | None = None) -> None:
    """Simulate both controllers from the command line ``argv`` and write the trajectories."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--com-x", type=float, default=0.01, help="initial COM_x [m] (rigid lean)")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--horizon", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--layers", default="case1", help="muscle controller layers: case1 or switched")
    parser.add_argument("--activation-dynamics", action="store_true", help="first-order activation dynamics")
    parser.add_argument(
        "--usage", metavar="SPEC", help="re-run SPEC's muscle runs; write --out/figures/" + USAGE_FILE
    )
    args = parser.parse_args(argv)
    if args.usage is not None:
        usage = muscle_usage(args.usage)
        path = Path(args.out) / "figures" / USAGE_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(path) as tmp:
            usage.to_parquet(tmp)
        print(path)
        print(usage_summary(usage).to_string(index=False))
        return
    muscles = MuscleControl(
        enabled=True, layers=args.layers, actuators=MuscleParams(activation_dynamics=args.activation_dynamics)
    )
    muscle, torque = simulate_pair(args.com_x, horizon=args.horizon, muscles=muscles)
    for path in write_pair(muscle, torque, args.out):
        print(path)


if __name__ == "__main__":
    main()
