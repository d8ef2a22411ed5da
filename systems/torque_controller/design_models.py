"""The linear models the upper-layer LQR planners are designed on, and their gains.

Two sources for the same three model structures:

- "paper": the reduced models of the paper, with its constants.
  Case 1 and 3's pendulum length L is the COM's height above the contact at
  the equilibrium. Case 2's C1 = d2COM_x/dt2 per tau2 follows from the
  paper's Eqs. (case2_1, case2_2):
  alpha''/tau2 = -(l1 + l2) / (l1^2 l2 m1), beta''/alpha'' =
  -l1 (l1 m1 + l1 m2 + l2 m2) / (l2 m2 (l1 + l2)), and
  COM_x = -(alpha l1 (m1 + m2) + beta l2 m2) / m_total; C3 = beta''/tau2 and
  C4 = C1 (NOTES.md: C1 = 0.01786 (m/s^2)/(N m) for the paper's body).
- "linearized": the same structures with their constants read off Drake's
  Linearize of the full plant at the equilibrium, with tau1 held at its
  equilibrium value: C1 = C4 = d(COM_x'')/d tau2, C3 = d(beta'')/d tau2, and
  g/L from d(COM_x'')/d(COM_x) along a rigid lean.

Case 1 has a third design (Case1Params.design = "inner_loop"): a discrete-time
LQR on Drake's Linearize of the plant itself, sampled with the zero-order
hold, with the hip PD and the ankle PID closed, so that its input is the
planner's own output x_contact_des (case1_inner_loop_gain).

Gains come from pydrake.systems.controllers.LinearQuadraticRegulator and
DiscreteTimeLinearQuadraticRegulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator, LinearQuadraticRegulator
from scipy.linalg import expm

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import linearize_at_equilibrium
from logbalance.systems.body_features import FEATURES, F
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: Weight on every plant state [per unit squared] added to the inner-loop design's Q, so that
#: Q is positive definite; small enough not to change the gains' leading digits.
INNER_LOOP_STATE_WEIGHT = 1e-6


@dataclass(frozen=True)
class ReducedConstants:
    """Constants of the reduced models.

    Attributes
    ----------
    g_over_L : float
        g / L of the inverted pendulum COM_x'' = (g/L)(COM_x - x_contact) [1/s^2].
    C1 : float
        COM_x'' per tau2 in Case 2 [(m/s^2)/(N m)]; also C4 of Case 3.
    C3 : float
        beta'' per tau2 in Case 3 [(rad/s^2)/(N m)].
    source : str
        "paper" or "linearized".
    """

    g_over_L: float
    C1: float
    C3: float
    source: str

    @property
    def C4(self) -> float:
        return self.C1

    @property
    def omega0(self) -> float:
        """sqrt(g / L) [1/s]: the inverted pendulum's rate, by which Hof's XCoM extrapolates the COM."""
        return math.sqrt(self.g_over_L)


def paper_constants(p: BodyParams) -> ReducedConstants:
    """The reduced models' constants from the paper's own equations.

    Parameters
    ----------
    p : BodyParams
        The body.
    """
    eq = dynamics.equilibrium(p)
    com_y = float(dynamics.com(eq.q, np.zeros(3), p)[1])
    height = com_y - p.r  # COM above the contact point at the top of the log
    alpha_per_tau2 = -(p.l1 + p.l2) / (p.l1**2 * p.l2 * p.m1)
    beta_per_alpha = -p.l1 * (p.l1 * p.m1 + p.l1 * p.m2 + p.l2 * p.m2) / (p.l2 * p.m2 * (p.l1 + p.l2))
    beta_per_tau2 = beta_per_alpha * alpha_per_tau2
    c1 = -(p.l1 * (p.m1 + p.m2) * alpha_per_tau2 + p.l2 * p.m2 * beta_per_tau2) / p.total_mass
    return ReducedConstants(g_over_L=p.g / height, C1=c1, C3=beta_per_tau2, source="paper")


def linearized_constants(p: BodyParams) -> ReducedConstants:
    """The reduced models' constants from Drake's Linearize of the full plant.

    Parameters
    ----------
    p : BodyParams
        The body.
    """
    lin = linearize_at_equilibrium(p, output="com")
    a, b, c = lin.A(), lin.B(), lin.C()
    com_x_ddot = c[2] @ a  # d(COM_x'')/dx: COM_x_dot = c[2] x, so COM_x'' = c[2] (A x + B u)
    c1 = float(c[2] @ b[:, 1])
    c3 = float(b[5, 1])
    # A rigid lean about the ankle (theta fixed, eta fixed) moves COM_x by c[0] @ dq.
    lean = np.array([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    g_over_l = float((com_x_ddot @ lean) / (c[0] @ lean))
    return ReducedConstants(g_over_L=g_over_l, C1=c1, C3=c3, source="linearized")


def design_constants(p: BodyParams, controller: ControllerParams) -> ReducedConstants:
    """The constants of the design model the controller names.

    Parameters
    ----------
    p : BodyParams
        The body.
    controller : ControllerParams
        The controller's parameters.
    """
    if controller.design_model == "paper":
        return paper_constants(p)
    return linearized_constants(p)


@dataclass(frozen=True)
class LqrGains:
    """Upper-layer gains; each law is u = -K x on its model's state.

    Attributes
    ----------
    case1 : (1, 2) or (1, 8) array
        x_contact_des = -K [COM_x, COM_x_dot] (design "pendulum") or -K features
        (design "inner_loop", every feature in the order of FEATURES).
    case2 : (1, 2) array
        tau2 - tau2_eq = -K [COM_x, COM_x_dot].
    case3 : (2, 4) array
        [tau2 - tau2_eq, x_contact_des] = -K [beta_tilde, beta_tilde_dot, COM_x, COM_x_dot].
    constants : ReducedConstants
    case2_forward : (1, 2) array or None
        Case 2's gain while COM_x > 0 (Case2Params.q_com_dot_forward); None: ``case2`` there too.
    """

    case1: np.ndarray
    case2: np.ndarray
    case3: np.ndarray
    constants: ReducedConstants
    case2_forward: np.ndarray | None = None


def case1_model(k: ReducedConstants) -> tuple[np.ndarray, np.ndarray]:
    """COM_x'' = (g/L)(COM_x - x_contact): state [COM_x, COM_x_dot], input x_contact.

    Parameters
    ----------
    k : ReducedConstants
        The design model's constants.
    """
    a = np.array([[0.0, 1.0], [k.g_over_L, 0.0]])
    b = np.array([[0.0], [-k.g_over_L]])
    return a, b


def case2_model(k: ReducedConstants) -> tuple[np.ndarray, np.ndarray]:
    """Case 2's design model, the paper's COM_x'' = C1 tau2 on [COM_x, COM_x_dot], input tau2.

    Parameters
    ----------
    k : ReducedConstants
        The design model's constants (C1 [(m/s^2)/(N m)]).

    Returns
    -------
    (A, B) : (2, 2) and (2, 1) arrays
    """
    return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [k.C1]])


def case3_model(k: ReducedConstants) -> tuple[np.ndarray, np.ndarray]:
    """beta_tilde'' = C3 tau2; COM_x'' = (g/L)(COM_x - x_contact) + C4 tau2.

    Parameters
    ----------
    k : ReducedConstants
        The design model's constants.
    """
    a = np.zeros((4, 4))
    a[0, 1] = a[2, 3] = 1.0
    a[3, 2] = k.g_over_L
    b = np.zeros((4, 2))
    b[1, 0] = k.C3
    b[3, 0] = k.C4
    b[3, 1] = -k.g_over_L
    return a, b


def zoh_discretization(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """x' = A x + B u held over h s -> x[k+1] = Phi x[k] + Gamma u[k] (exact for a zero-order hold).

    Parameters
    ----------
    a : array (n, n)
        The continuous-time A.
    b : array (n, m)
        The continuous-time B.
    h : float
        The hold's period [s].
    """
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = expm(block * h)
    return e[:n, :n], e[:n, n:]


def feature_jacobian(p: BodyParams) -> np.ndarray:
    """d(features)/d(state) at the equilibrium, (8, 6), rows in the order of FEATURES.

    The COM rows come from Drake's Linearize of the plant's ``com`` output; the
    others are exact (differences of angles and their rates).

    Parameters
    ----------
    p : BodyParams
        The body.
    """
    c = linearize_at_equilibrium(p, output="com").C()
    j = np.zeros((len(FEATURES), 6))
    j[F["COM_x"]], j[F["COM_x_dot"]] = c[0], c[2]
    j[F["beta_tilde"], 2] = j[F["beta_tilde_dot"], 5] = 1.0
    j[F["eta_tilde"], [1, 2]] = j[F["eta_tilde_dot"], [4, 5]] = (-1.0, 1.0)
    j[F["theta"], 0] = j[F["theta_dot"], 3] = 1.0
    return j


def case1_inner_loop_model(p: BodyParams, controller: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """Case 1's sampled loop with the lower layers closed: x[k+1] = A x[k] + B x_contact_des[k].

    x is the plant state's deviation from the equilibrium [rad, rad/s]. Over
    one control period the held torques are the hip PD's and the ankle PID's
    proportional and derivative terms, tau1 = tau1_eq - kp (theta_des - theta)
    + kd theta_dot, with theta_des = -x_contact_des / r (the asin linearized;
    +x_contact_des / r with ControllerParams.literal_asin_sign). The PID's
    integral is left out: the planner cannot see it, and with the default
    ki the loop that has it stays stable (tests/test_controller.py).

    Parameters
    ----------
    p : BodyParams
        The body.
    controller : ControllerParams
        The controller's parameters.
    """
    h = controller.control_period
    lin = linearize_at_equilibrium(p, output="state")
    phi, gamma = zoh_discretization(lin.A(), lin.B(), h)
    j = feature_jacobian(p)
    ankle, hip = controller.ankle, controller.case1
    sign = 1.0 if controller.literal_asin_sign else -1.0  # theta_des = sign x_contact_des / r
    k_x = np.zeros((2, 6))
    k_x[0, 0], k_x[0, 3] = ankle.kp, ankle.kd
    k_x[1] = -hip.hip_kp * j[F["eta_tilde"]] - hip.hip_kd * j[F["eta_tilde_dot"]]
    k_v = np.array([[-ankle.kp * sign / p.r], [0.0]])
    return phi + gamma @ k_x, gamma @ k_v


def case1_inner_loop_gain(p: BodyParams, controller: ControllerParams) -> np.ndarray:
    """(1, 8) gain: x_contact_des = -K features, from a discrete LQR on case1_inner_loop_model.

    The cost weighs COM_x and COM_x_dot (Case1Params.q_com, q_com_dot), every
    state by INNER_LOOP_STATE_WEIGHT, and x_contact_des by r_contact. The gain
    on the plant's state is mapped onto the features by the pseudo-inverse of
    their Jacobian (exact: the features determine the state).

    Parameters
    ----------
    p : BodyParams
        The body.
    controller : ControllerParams
        The controller's parameters.
    """
    a, b = case1_inner_loop_model(p, controller)
    j = feature_jacobian(p)
    c1 = controller.case1
    q = (
        c1.q_com * np.outer(j[F["COM_x"]], j[F["COM_x"]])
        + c1.q_com_dot * np.outer(j[F["COM_x_dot"]], j[F["COM_x_dot"]])
        + INNER_LOOP_STATE_WEIGHT * np.eye(6)
    )
    k, _ = DiscreteTimeLinearQuadraticRegulator(a, b, q, np.array([[c1.r_contact]]))
    return k @ np.linalg.pinv(j)


def lqr_gains(p: BodyParams, controller: ControllerParams) -> LqrGains:
    """All upper-layer LQR gains for a body and controller configuration.

    Parameters
    ----------
    p : BodyParams
        The body.
    controller : ControllerParams
        The controller's parameters.
    """
    k = design_constants(p, controller)
    c1, c2, c3 = controller.case1, controller.case2, controller.case3
    if c1.design == "inner_loop":
        k1 = case1_inner_loop_gain(p, controller)
    else:
        a1, b1 = case1_model(k)
        k1, _ = LinearQuadraticRegulator(
            a1, b1, np.diag([c1.q_com, c1.q_com_dot]), np.array([[c1.r_contact]])
        )
    a2, b2 = case2_model(k)
    k2, _ = LinearQuadraticRegulator(a2, b2, np.diag([c2.q_com, c2.q_com_dot]), np.array([[c2.r_tau2]]))
    k2f = None
    if c2.q_com_dot_forward is not None:
        q2f = np.diag([c2.q_com, c2.q_com_dot_forward])
        k2f, _ = LinearQuadraticRegulator(a2, b2, q2f, np.array([[c2.r_tau2]]))
    a3, b3 = case3_model(k)
    k3, _ = LinearQuadraticRegulator(
        a3,
        b3,
        np.diag([c3.q_beta, c3.q_beta_dot, c3.q_com, c3.q_com_dot]),
        np.diag([c3.r_tau2, c3.r_contact]),
    )
    return LqrGains(case1=k1, case2=k2, case3=k3, constants=k, case2_forward=k2f)
