"""A standard flat-ground posture controller, applied to the log: the paper's baseline.

Designed as if the foot stood on flat ground: the body is a double inverted
pendulum (leg, torso) on a fixed ankle, its model the plant's own equations
(plants.dynamics) with the foot held at theta = 0, linearized about the
upright equilibrium; an LQR on (alpha, beta, rates) gives both torques,
tau = tau_eq - K (x - x_eq). On the log the foot is free to roll, which the
design ignores. Same ports as the switched controller: input ``state``,
outputs ``tau``, ``case`` (always 1) and ``theta_des`` (always 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import check_batch_size
from logbalance.plants.validation import check_fields
from logbalance.systems.batched import BatchedSystem, apply_gain


@dataclass(frozen=True)
class FlatGroundParams:
    """LQR weights of the flat-ground design (fixed_ankle_model's state and input).

    Attributes
    ----------
    q_angle : float
        Weight on alpha and on beta [1/rad^2], > 0.
    q_rate : float
        Weight on their rates [s^2/rad^2], >= 0.
    r_tau : float
        Weight on tau1 and on tau2 [1/(N m)^2], > 0.
    """

    q_angle: float = 100.0
    q_rate: float = 10.0
    r_tau: float = 1e-4

    def __post_init__(self) -> None:
        check_fields(self, "q_angle", "r_tau")
        check_fields(self, "q_rate", bound="nonnegative")


def fixed_ankle_model(p: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the fixed-ankle double pendulum about the equilibrium, by central differences.

    State (alpha, beta, alpha_dot, beta_dot); input (tau1, tau2). The theta row
    of Eq. (1) is dropped, theta = theta_dot = 0: the ground holds the foot.

    Parameters
    ----------
    p : BodyParams
        The body.
    """
    eq = dynamics.equilibrium(p)

    def accel(x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        q = np.array([0.0, x[0], x[1]])
        v = np.array([0.0, x[2], x[3]])
        m = dynamics.mass_matrix(q, p)[1:, 1:]
        rhs = (dynamics.generalized_force(q, tau, np.zeros(2), p) - dynamics.bias(q, v, p))[1:]
        return np.linalg.solve(m, rhs)

    x0 = np.array([eq.state[1], eq.state[2], 0.0, 0.0])
    h = 1e-6
    a = np.zeros((4, 4))
    b = np.zeros((4, 2))
    a[0, 2] = a[1, 3] = 1.0
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        a[2:, j] = (accel(x0 + d, eq.tau) - accel(x0 - d, eq.tau)) / (2 * h)
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        b[2:, j] = (accel(x0, eq.tau + d) - accel(x0, eq.tau - d)) / (2 * h)
    return a, b


class FlatGroundLQR(BatchedSystem):
    """Input ``state``; outputs ``tau``, ``case``, ``theta_des``; direct feedthrough."""

    def __init__(self, body: BodyParams, params: FlatGroundParams, batch_size: int = 1):
        super().__init__(batch_size)
        a, b = fixed_ankle_model(body)
        q = np.diag([params.q_angle, params.q_angle, params.q_rate, params.q_rate])
        self.gain, _ = LinearQuadraticRegulator(a, b, q, params.r_tau * np.eye(2))
        eq = dynamics.equilibrium(body)
        x_eq = eq.state[[1, 2, 4, 5]]
        self.declare_input("state", 6)

        def tau(context):
            x = self.read(context, "state")[:, [1, 2, 4, 5]]
            return eq.tau - apply_gain(self.gain, x - x_eq)

        self.declare_direct_output("tau", 2, tau, ("state",))
        self.declare_direct_output("case", 1, lambda c: np.ones(self.batch_size), ("state",))
        self.declare_direct_output("theta_des", 1, lambda c: np.zeros(self.batch_size), ("state",))


def build_flat_ground_controller(
    *,
    body: BodyParams = BodyParams(),
    params: FlatGroundParams = FlatGroundParams(),
    period: float = 1e-3,
    batch_size=1,
) -> Diagram:
    """The baseline sampled at ``period`` [s]; ports as the switched controller's.

    Parameters
    ----------
    body : BodyParams
        The body.
    params : FlatGroundParams
        The LQR's weights.
    period : float
        Sample period [s].
    batch_size : int
        Instances N.
    """
    n = check_batch_size(batch_size)
    builder = DiagramBuilder()
    sample = builder.AddNamedSystem("sample", ZeroOrderHold(period, 6 * n))
    lqr = builder.AddNamedSystem("flat_ground_lqr", FlatGroundLQR(body, params, n))
    builder.Connect(sample.get_output_port(), lqr.GetInputPort("state"))
    builder.ExportInput(sample.get_input_port(), "state")
    for name in ("tau", "case", "theta_des"):
        builder.ExportOutput(lqr.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("flat_ground_controller")
    return diagram
