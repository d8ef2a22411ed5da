"""Your own controller: an LQR designed on Drake's linearization of HumanOnLog at its equilibrium.

    python examples/lqr_controller.py [--lean 0.01] [--duration 2.0]

``linearize_at_equilibrium`` is Drake's ``Linearize`` of the plant at the
upright equilibrium (state x_eq, torques tau_eq [N m], no hip force) from
the ``tau`` input to the ``state`` output: x_dot = A (x - x_eq) +
B (tau - tau_eq), x = [theta, alpha, beta, theta_dot, alpha_dot, beta_dot]
[rad, rad/s]. ``LinearQuadraticRegulator(A, B, Q, R)`` gives the gain K
[N m/rad, N m s/rad], and the controller tau = tau_eq - K (x - x_eq) is an
AffineSystem (no state, feedthrough only) wired between the plant's named
ports. From a rigid lean of ``--lean`` m the script prints COM_x [m], the
normal force F_n [N] and the torques [N m] every 0.25 s, and the smallest
F_n over the run (a positive F_n means the foot stays on the log).

Frames: the paper's plane, x forward, y up, the log's axis at the origin.
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, VectorLogSink

from logbalance.plants import BodyParams, HumanOnLog, equilibrium, linearize_at_equilibrium, rigid_lean

#: LQR state weights on [theta, alpha, beta] [1/rad^2] and their rates [s^2/rad^2].
Q = np.diag([10.0, 1000.0, 1000.0, 1.0, 1.0, 1.0])
#: LQR torque weights on [tau1, tau2] [1/(N m)^2].
R = np.diag([1e-3, 1e-3])
#: How often the logs sample [s].
LOG_PERIOD = 0.01


def lqr_controller(body: BodyParams) -> tuple[AffineSystem, np.ndarray]:
    """The LQR as an AffineSystem from the plant's state to tau, and the closed loop's eigenvalues [1/s]."""
    linear = linearize_at_equilibrium(body)
    A, B = linear.A(), linear.B()
    K, _ = LinearQuadraticRegulator(A, B, Q, R)
    eq = equilibrium(body)
    # tau = tau_eq - K (x - x_eq) = D x + y0, with D = -K and y0 = tau_eq + K x_eq.
    controller = AffineSystem(
        A=np.zeros((0, 0)),
        B=np.zeros((0, 6)),
        f0=np.zeros(0),
        C=np.zeros((2, 0)),
        D=-K,
        y0=eq.tau + K @ eq.state,
    )
    return controller, np.linalg.eigvals(A - B @ K)


def build_diagram(body: BodyParams) -> Diagram:
    """Plant and LQR in feedback, with logs of the COM, the contact and the torques."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(body))
    controller, _ = lqr_controller(body)
    builder.AddNamedSystem("lqr", controller)
    builder.Connect(plant.get_state_output_port(), controller.get_input_port())
    builder.Connect(controller.get_output_port(), plant.get_tau_input_port())
    for name, port in (
        ("com_log", plant.get_com_output_port()),
        ("contact_log", plant.get_contact_output_port()),
        ("tau_log", controller.get_output_port()),
    ):
        sink = builder.AddNamedSystem(name, VectorLogSink(port.size(), LOG_PERIOD))
        builder.Connect(port, sink.get_input_port())
    return builder.Build()


def simulate(*, lean: float = 0.01, duration: float = 2.0, body: BodyParams = BodyParams()):
    """Run the LQR loop from a rigid lean of COM_x = ``lean`` [m] for ``duration`` [s].

    Returns the sample times [s] and the logs by name: ``com`` (4, k), ``contact`` (4, k), ``tau`` (2, k).
    """
    diagram = build_diagram(body)
    context = diagram.CreateDefaultContext()
    diagram.GetSubsystemByName("plant").GetMyMutableContextFromRoot(context).SetContinuousState(
        rigid_lean(lean, body)
    )
    Simulator(diagram, context).AdvanceTo(duration)
    logs = {
        name: diagram.GetSubsystemByName(f"{name}_log").FindLog(context) for name in ("com", "contact", "tau")
    }
    return logs["com"].sample_times(), {name: log.data() for name, log in logs.items()}


def main() -> None:
    """Parse the arguments, design the LQR, simulate, print COM_x [m], F_n [N] and tau [N m]."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lean", type=float, default=0.01, help="initial COM_x [m] (default 0.01)")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s] (default 2)")
    args = parser.parse_args()
    _, poles = lqr_controller(BodyParams())
    print(f"closed-loop eigenvalues, largest real part: {poles.real.max():.3f} 1/s")
    times, data = simulate(lean=args.lean, duration=args.duration)
    print(f"{'t [s]':>6} {'COM_x [m]':>12} {'F_n [N]':>9} {'tau1 [N m]':>11} {'tau2 [N m]':>11}")
    for k in sorted({*range(0, len(times), round(0.25 / LOG_PERIOD)), len(times) - 1}):
        com_x, f_n = data["com"][0, k], data["contact"][0, k]
        print(f"{times[k]:6.2f} {com_x:12.6f} {f_n:9.1f} {data['tau'][0, k]:11.2f} {data['tau'][1, k]:11.2f}")
    print(f"smallest F_n = {data['contact'][0].min():.1f} N; final COM_x = {data['com'][0, -1]:.6f} m")


if __name__ == "__main__":
    main()
