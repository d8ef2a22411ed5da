"""The human on the log under the paper's switched controller, in a plain Drake Simulator.

    python examples/switched_controller.py [--lean 0.02] [--duration 3.0]

The body starts leaning rigidly about the ankle with its centre of mass
``--lean`` metres ahead of the log's axis (``rigid_lean``: foot level, the
hip at its equilibrium angle, at rest). The switched controller (the paper's
Figure 2) takes the plant's ``state`` and returns the joint torques ``tau``
[N m]; two VectorLogSinks record the plant's ``com`` output
[COM_x, COM_y, COM_x_dot, COM_y_dot] [m, m/s] and the controller's ``case``
(1, 2 or 3). The script prints COM_x and COM_y [m] and the case every
0.25 s of simulated time [s].

Frames: the paper's plane, x forward, y up, the log's axis at the origin.
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from logbalance.plants import BodyParams, HumanOnLog, rigid_lean
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

#: How often the logs sample [s].
LOG_PERIOD = 0.01


def build_diagram(body: BodyParams) -> Diagram:
    """Plant and switched controller in feedback, with logs of the COM and the case."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(body))
    controller = builder.AddNamedSystem("controller", build_switched_controller(body=body))
    builder.Connect(plant.get_state_output_port(), controller.get_state_input_port())
    builder.Connect(controller.get_tau_output_port(), plant.get_tau_input_port())
    com_log = builder.AddNamedSystem("com_log", VectorLogSink(4, LOG_PERIOD))
    builder.Connect(plant.get_com_output_port(), com_log.get_input_port())
    case_log = builder.AddNamedSystem("case_log", VectorLogSink(1, LOG_PERIOD))
    builder.Connect(controller.get_case_output_port(), case_log.get_input_port())
    return builder.Build()


def simulate(*, lean: float = 0.02, duration: float = 3.0, body: BodyParams = BodyParams()):
    """Run the loop from a rigid lean of COM_x = ``lean`` [m] for ``duration`` [s].

    Returns the sample times [s], the COM samples (4, k) [m, m/s] and the cases (k,).
    """
    diagram = build_diagram(body)
    context = diagram.CreateDefaultContext()
    x0 = rigid_lean(lean, body)
    plant = diagram.GetSubsystemByName("plant")
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    # The controller samples the state with a ZeroOrderHold named "sample"; start it holding x0
    # (not zeros), so the first control period already acts on the true state.
    controller = diagram.GetSubsystemByName("controller")
    controller.GetSubsystemByName("sample").GetMyMutableContextFromRoot(context).SetDiscreteState(x0)
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(duration)
    com = diagram.GetSubsystemByName("com_log").FindLog(context)
    case = diagram.GetSubsystemByName("case_log").FindLog(context)
    return com.sample_times(), com.data(), case.data()[0].astype(int)


def main() -> None:
    """Parse the arguments, simulate, print COM_x and COM_y [m] and the case over time."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lean", type=float, default=0.02, help="initial COM_x [m] (default 0.02)")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time [s] (default 3)")
    args = parser.parse_args()
    times, com, cases = simulate(lean=args.lean, duration=args.duration)
    print(f"{'t [s]':>6} {'COM_x [m]':>12} {'COM_y [m]':>10} case")
    rows = sorted({*range(0, len(times), round(0.25 / LOG_PERIOD)), len(times) - 1})
    for k in rows:
        print(f"{times[k]:6.2f} {com[0, k]:12.6f} {com[1, k]:10.6f} {cases[k]:4d}")
    print(f"cases visited: {sorted(set(cases.tolist()))}; final COM_x = {com[0, -1]:.6f} m")
    if not np.all(np.isfinite(com)):
        raise SystemExit("the simulation diverged")


if __name__ == "__main__":
    main()
