"""The Case 1 planner designed on the muscle loop's own linearization ("inner_loop").

The pendulum model of the paper's Case 1 assumes the ankle puts the contact
where the planner asks at once. With muscles the ankle is a PID in force
units through the muscles' moment arms, on top of passive forces, so this
design closes the muscle controller's lower layers around the linearized
plant and muscles and designs the planner on what results:

    x' = A x + B_f f                        Drake's Linearize of plant + MuscleActuators at a = 0,
                                            f = active forces a_i F_i^max [N] (muscle_hip_lqr)
    f1 - f2 = kp (theta_des - theta) - kd theta_dot + g_ff x      the ankle PID and Eq. (pid_filter)
    [f3, f4] = s (bias - K_hip [eta_tilde, eta_tilde_dot])         the hip LQR through its softplus
    theta_des = -x_contact_des / r                                 the asin, linearized

x the plant state's deviation from the equilibrium [rad, rad/s]. Eq.
(pid_filter) gives the ankle force to muscle 1 when positive and to muscle 2
when negative; their moment arms are equal at the equilibrium, so f1 - f2 is
one input through muscle 1's column. g_ff is the gradient of the passive
feed-forward (``MuscleAnkleParams.passive_feedforward``; zero without it),
s = sigmoid(k c) the softplus's slope at the co-contraction bias c (1/2
without co-contraction). The PID's integral is left out, as in the torque
controller's inner-loop design (``design_models.case1_inner_loop_model``).
Held over the control period with a zero-order hold, the loop is
x[k+1] = A_d x[k] + B_d x_contact_des[k]; a discrete LQR with the weights of
``Case1Params`` gives the planner's (1, 8) gain on the features.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator

from logbalance.plants import dynamics
from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.systems.body_features import F
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.muscle_controller.muscle_hip_lqr import (
    co_contraction_bias,
    hip_lqr_gain,
    linearize_with_muscles,
)
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import (
    INNER_LOOP_STATE_WEIGHT,
    feature_jacobian,
    zoh_discretization,
)

#: Step [rad] of the central differences of the passive feed-forward's gradient.
_FF_STEP = 1e-6


def passive_feedforward_gradient(body: BodyParams, muscles: MuscleControl) -> np.ndarray:
    """(6,) gradient [N/rad] of (tau_p(q) - tau1_eq) / h1(q) over the state at the equilibrium.

    tau_p(q) = F2^0 h2(q) - F1^0 h1(q) [N m], the muscles' ankle torque at zero
    activation; zero on the rates. Zero when the feed-forward is off.

    Parameters
    ----------
    body : BodyParams
        The body.
    muscles : MuscleControl
        The muscles and whether the ankle has the feed-forward.
    """
    grad = np.zeros(6)
    if not muscles.ankle.passive_feedforward:
        return grad
    m = muscles.actuators
    f0 = mg.equilibrium_forces(body, m)
    q0 = dynamics.equilibrium(body).q

    def tau_p(q: np.ndarray) -> float:
        h = np.asarray(mg.moment_arms(q, body, m), dtype=float)
        return float(f0[1] * h[1] - f0[0] * h[0])

    def ff(q: np.ndarray) -> float:
        return (tau_p(q) - tau_p(q0)) / float(mg.moment_arms(q, body, m)[0])

    for j in range(3):
        dq = np.zeros(3)
        dq[j] = _FF_STEP
        grad[j] = (ff(q0 + dq) - ff(q0 - dq)) / (2 * _FF_STEP)
    return grad


def muscle_inner_loop_model(
    body: BodyParams, controller: ControllerParams, muscles: MuscleControl
) -> tuple[np.ndarray, np.ndarray]:
    """(A_d (6, 6), B_d (6, 1)): the sampled muscle loop with the lower layers closed; see the module.

    Parameters
    ----------
    body : BodyParams
        The body.
    controller : ControllerParams
        The control period and the asin's sign.
    muscles : MuscleControl
        The muscles, the hip layer and the ankle PID.
    """
    m = muscles.actuators
    lin = linearize_with_muscles(body, m)
    b_f = lin.B() / np.asarray(m.F_max)  # per newton of active force
    phi, gamma = zoh_discretization(lin.A(), b_f, controller.control_period)
    j = feature_jacobian(body)
    ankle, hip = muscles.ankle, muscles.hip
    k_x = np.zeros((4, 6))  # forces [f1 - f2, 0, f3, f4] per state
    k_x[0, 0], k_x[0, 3] = -ankle.kp, -ankle.kd
    k_x[0] += passive_feedforward_gradient(body, muscles)
    bias = co_contraction_bias(body, m, hip)
    slope = 1.0 / (1.0 + np.exp(-hip.sharpness * bias))  # the softplus's derivative at the bias
    k_hip = hip_lqr_gain(body, m, hip)
    k_x[2:] = -(slope[:, None] * k_hip) @ np.vstack([j[F["eta_tilde"]], j[F["eta_tilde_dot"]]])
    sign = 1.0 if controller.literal_asin_sign else -1.0  # theta_des = sign x_contact_des / r
    k_v = np.zeros((4, 1))
    k_v[0, 0] = ankle.kp * sign / body.r
    return phi + gamma @ k_x, gamma @ k_v


def muscle_inner_loop_gain(
    body: BodyParams, controller: ControllerParams, muscles: MuscleControl
) -> np.ndarray:
    """(1, 8) gain: x_contact_des = -K features, a discrete LQR on ``muscle_inner_loop_model``.

    The cost weighs COM_x and COM_x_dot (``controller.case1.q_com``,
    ``q_com_dot``), every state by INNER_LOOP_STATE_WEIGHT, and x_contact_des by
    ``controller.case1.r_contact``, as the torque controller's inner-loop design.

    Parameters
    ----------
    body : BodyParams
        The body.
    controller : ControllerParams
        The Case 1 weights and the control period.
    muscles : MuscleControl
        The muscles and their lower layers.
    """
    a, b = muscle_inner_loop_model(body, controller, muscles)
    j = feature_jacobian(body)
    c1 = controller.case1
    q = (
        c1.q_com * np.outer(j[F["COM_x"]], j[F["COM_x"]])
        + c1.q_com_dot * np.outer(j[F["COM_x_dot"]], j[F["COM_x_dot"]])
        + INNER_LOOP_STATE_WEIGHT * np.eye(6)
    )
    k, _ = DiscreteTimeLinearQuadraticRegulator(a, b, q, np.array([[c1.r_contact]]))
    return k @ np.linalg.pinv(j)
