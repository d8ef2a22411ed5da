"""Local stability of the sampled-data closed loop at the equilibrium, in a fixed case.

The plant is linearized by Drake (Linearize) and discretized exactly for the
zero-order hold: Phi = expm(A h), Gamma = int_0^h expm(A s) ds B. The
controller is linearized through its own Diagram, by central differences of
its ``tau`` output with respect to the held sample and its memory (the ankle
PID's integral), with the supervisor held in the chosen case. With
z_k = (x_k, I_k):

    x[k+1] = Phi x[k] + Gamma (K_x x[k] + K_I I[k])
    I[k+1] = I[k] + h E x[k]          (E: d(theta_des - theta)/dx)

The loop is locally stable when every eigenvalue of that map lies inside the
unit circle; ``continuous_equivalent`` gives log(lambda)/h, whose real parts
are then negative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import linearize_at_equilibrium
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import zoh_discretization
from logbalance.systems.torque_controller.switched_controller import build_switched_controller


@dataclass(frozen=True)
class SampledDataStability:
    """Eigenvalues of the linearized sampled-data loop.

    Attributes
    ----------
    eigenvalues : complex array
        Of the discrete map over one control period.
    continuous_equivalent : complex array
        log(eigenvalues) / h [1/s].
    period : float
        The control period h [s].
    """

    eigenvalues: np.ndarray
    continuous_equivalent: np.ndarray
    period: float

    @property
    def spectral_radius(self) -> float:
        """The largest |eigenvalue| of the one-period map."""
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        """Whether every eigenvalue lies inside the unit circle."""
        return self.spectral_radius < 1.0


def _controller_outputs(controller: Diagram, x: np.ndarray, integral: float, case: int):
    context = controller.CreateDefaultContext()
    controller.get_input_port(0).FixValue(context, x)
    for name, value in (("sample", x), ("ankle_pid", [integral]), ("supervisor", [case])):
        sub = controller.GetSubsystemByName(name)
        sub.GetMyMutableContextFromRoot(context).SetDiscreteState(0, np.asarray(value, float))
    tau = controller.GetOutputPort("tau").Eval(context)
    theta_des = controller.GetOutputPort("theta_des").Eval(context)[0]
    return tau, theta_des


@dataclass(frozen=True)
class LinearLoop:
    """The linearized sampled-data plant and controller at the equilibrium, in one case.

    Attributes
    ----------
    phi, gamma : arrays (6, 6), (6, 2)
        The plant's zero-order-hold discretization over h.
    k_x, k_i : arrays (2, 6), (2,)
        d tau / d x and d tau / d I of the controller [N m per unit].
    e_x : array (6,)
        d (theta_des - theta) / dx, the PID integral's input.
    period : float
        The control period h [s].
    """

    phi: np.ndarray
    gamma: np.ndarray
    k_x: np.ndarray
    k_i: np.ndarray
    e_x: np.ndarray
    period: float


def plant_map(body: BodyParams, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of the body linearized at its equilibrium, held over ``period``.

    Parameters
    ----------
    body : BodyParams
        The body.
    period : float
        The control period h [s].
    """
    lin = linearize_at_equilibrium(body, output="state")
    return zoh_discretization(lin.A(), lin.B(), period)


def linear_loop(
    body: BodyParams = BodyParams(), params: ControllerParams = ControllerParams(), case: int = 1
) -> LinearLoop:
    """The loop of the module docstring, the controller linearized by central differences.

    Parameters
    ----------
    body : BodyParams
        The plant's body.
    params : ControllerParams
        The controller.
    case : int
        The supervisor's case, held.
    """
    eq = dynamics.equilibrium(body)
    h = params.control_period
    phi, gamma = plant_map(body, h)
    controller = build_switched_controller(body=body, params=params)
    step = 1e-7
    k_x, e_x = np.zeros((2, 6)), np.zeros(6)
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = step
        tau_p, des_p = _controller_outputs(controller, eq.state + dx, 0.0, case)
        tau_m, des_m = _controller_outputs(controller, eq.state - dx, 0.0, case)
        k_x[:, j] = (tau_p - tau_m) / (2 * step)
        e_x[j] = ((des_p - (eq.state[0] + dx[0])) - (des_m - (eq.state[0] - dx[0]))) / (2 * step)
    tau_p, _ = _controller_outputs(controller, eq.state, step, case)
    tau_m, _ = _controller_outputs(controller, eq.state, -step, case)
    return LinearLoop(phi, gamma, k_x, (tau_p - tau_m) / (2 * step), e_x, h)


def sampled_data_stability(
    body: BodyParams = BodyParams(), params: ControllerParams = ControllerParams(), case: int = 1
) -> SampledDataStability:
    """Eigenvalues of the loop linearized at the equilibrium with the supervisor in ``case``.

    Parameters
    ----------
    body : BodyParams
        The body; the loop is linearized at its equilibrium.
    params : ControllerParams
        The controller; its control period is the map's period h [s].
    case : int
        The supervisor's case held fixed (1, 2 or 3).
    """
    loop = linear_loop(body, params, case)
    h, phi, gamma, k_x, k_i, e_x = loop.period, loop.phi, loop.gamma, loop.k_x, loop.k_i, loop.e_x
    closed = np.zeros((7, 7))
    closed[:6, :6] = phi + gamma @ k_x
    closed[:6, 6] = gamma @ k_i
    closed[6, :6] = h * e_x
    closed[6, 6] = 1.0
    eig = np.linalg.eigvals(closed)
    return SampledDataStability(
        eigenvalues=eig, continuous_equivalent=np.log(eig.astype(complex)) / h, period=h
    )
