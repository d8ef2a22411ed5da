"""Case 1's closed loop as Taylor models on a box around the equilibrium.

The state is z in [-1, 1]^7, the deviation from the equilibrium in the
coordinates of a linear map T:

    (x - x_eq, I) = T z,  x = (theta, alpha, beta [rad], their rates [rad/s]),
                          I the ankle PID's integral of e [rad s].

Inside the set where none of Case 1's clips and filters acts, the sampled
controller is the smooth law u(z) = (tau1, tau2, e) of the held sample:

    x_c   = -K f(x)                       the planner (Case1Planner, f = body_features)
    theta_des = -asin(x_c / r)            ContactToFootAngle without its clip
    e     = theta_des - theta
    tau1  = tau1_eq - (kp e + ki I - kd theta')       AnklePID without its clamps
    tau2  = tau2_eq - kp_h eta~ - kd_h eta~'          HipPD

and the plant (``plants.dynamics``, run on Taylor models) with the integral
gives z' = F(z) + G(z) du, where F is the loop with the law evaluated at the
present state and du = u(z_k) - u(z(t)) is what the zero-order hold changes:
the torques and the integral's rate are those of the last sample z_k. The
discrete integral I[k+1] = I[k] + h e[k] is the continuous I interpolated
linearly over the period, whose rate is e(z_k) and which equals I[k] at
every sample, so the hold of all three inputs is one hold of u.

``Case1Models`` holds F, G, the rate of u along the loop (for the hold's
bound) and every quantity the certificate must keep inside its limits
(``constraint_models``), each as Taylor models.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from logbalance.analysis.roa_taylor import MonomialBasis, TaylorModel, variables
from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import HUMAN, JOINT_ROWS
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.body_features import F as FEAT
from logbalance.systems.loop.fall_monitor import FallCriteria
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import lqr_gains, paper_constants

#: Number of state variables z: the plant's six and the integral.
N_STATES = 7
#: Number of held inputs u: tau1 [N m], tau2 [N m], the integral's rate e [rad].
N_INPUTS = 3


@dataclass(frozen=True)
class Case1Models:
    """The loop's Taylor models on the box (module docstring).

    Attributes
    ----------
    basis : MonomialBasis
        The variables z (7) and the degree.
    transform : array (7, 7)
        T, physical units per unit z.
    flow : list of TaylorModel (7)
        F(z), z' [1/s] with the law at the present state.
    input_map : array (7, 3) of TaylorModel
        G(z) = dz'/du [1/s per unit of u].
    law : list of TaylorModel (3)
        u(z) = (tau1, tau2, e).
    law_rate : list of TaylorModel (3)
        du/dt along F.
    law_rate_map : array (3, 3) of TaylorModel
        d(du/dt)/d(du): how the hold's change of u changes u's rate.
    constraints : dict of str to TaylorModel
        Each quantity that must be >= 0 on the certified set at the sample (``constraint_models``).
    held : dict of str to (TaylorModel, array (3,) of TaylorModel)
        Validity margins evaluated with the held input: the nominal margin and its
        derivative by u, so margin(z, u + du) = margin + d/du . du exactly (affine in u).
    """

    basis: MonomialBasis
    transform: np.ndarray
    flow: list
    input_map: np.ndarray
    law: list
    law_rate: list
    law_rate_map: np.ndarray
    constraints: dict
    held: dict


def _map(matrix: np.ndarray, models: list) -> np.ndarray:
    """matrix @ models for a float matrix and a list of Taylor models (object array out)."""
    return np.array(
        [sum(m_ij * f for m_ij, f in zip(row, models, strict=True)) for row in matrix], dtype=object
    )


#: |value at z = 0| [units per s] below which a rate counts as the exact zero of the equilibrium.
EQUILIBRIUM_TOLERANCE = 1e-9


def _at_equilibrium(tm: TaylorModel) -> TaylorModel:
    """tm with its constant term set to zero: a rate that vanishes at the (exact) equilibrium.

    The equilibrium of ``dynamics.equilibrium`` is exact (alpha = 0, beta = -pi/6 for the default
    body); what remains at z = 0 is the rounding of its floats, refused above EQUILIBRIUM_TOLERANCE.
    """
    if abs(tm.value) > EQUILIBRIUM_TOLERANCE:
        raise ValueError(f"roa_model: the loop's rate at the equilibrium is {tm.value:.3g}, not zero")
    c = tm.c.copy()
    c[0] = 0.0
    return TaylorModel(tm.basis, c, tm.e)


def _features(q: np.ndarray, v: np.ndarray, body: BodyParams, eq: np.ndarray) -> list:
    com = dynamics.com(q, v, body)[0]
    eta0 = eq[2] - eq[1]
    theta, alpha, beta = q[0]
    td, ad, bd = v[0]
    out = [None] * len(FEAT)
    out[FEAT["COM_x"]], out[FEAT["COM_x_dot"]] = com[0], com[2]
    out[FEAT["beta_tilde"]], out[FEAT["beta_tilde_dot"]] = beta - body.beta0, bd
    out[FEAT["eta_tilde"]], out[FEAT["eta_tilde_dot"]] = beta - alpha - eta0, bd - ad
    out[FEAT["theta"]], out[FEAT["theta_dot"]] = theta, td
    return out


def _feature_rates(q, v, qdot, vdot, body: BodyParams, centripetal: bool) -> list:
    """d f / dt for q' = qdot, v' = vdot; velocity products only when ``centripetal`` (q' = v)."""
    m = (body.m0, body.m1, body.m2)
    com_rate = dynamics.com(q, qdot, body)[0, 2]
    acc = dynamics.accelerations(q, v if centripetal else 0 * v, vdot, body)
    com_acc = sum(mi * a[0][0] for mi, a in zip(m, acc, strict=True)) / body.total_mass
    out = [None] * len(FEAT)
    out[FEAT["COM_x"]], out[FEAT["COM_x_dot"]] = com_rate, com_acc
    out[FEAT["beta_tilde"]], out[FEAT["beta_tilde_dot"]] = qdot[0, 2], vdot[0, 2]
    out[FEAT["eta_tilde"]], out[FEAT["eta_tilde_dot"]] = qdot[0, 2] - qdot[0, 1], vdot[0, 2] - vdot[0, 1]
    out[FEAT["theta"]], out[FEAT["theta_dot"]] = qdot[0, 0], vdot[0, 0]
    return out


def case1_models(
    transform: np.ndarray,
    body: BodyParams = BodyParams(),
    params: ControllerParams = ControllerParams(),
    degree: int = 2,
) -> Case1Models:
    """Taylor models of Case 1's loop on the box (x - x_eq, I) = T z, |z_i| <= 1 (module docstring).

    Parameters
    ----------
    transform : array (7, 7)
        T: physical units [rad, rad/s, rad s] per unit z.
    body : BodyParams
        The body.
    params : ControllerParams
        The controller; Case 1 needs the design "inner_loop" or "pendulum" gain and the
        text's sign of asin off.
    degree : int
        The models' degree N.
    """
    if params.literal_asin_sign:
        raise ValueError(
            "case1_models: the certificate is for the corrected asin sign (literal_asin_sign off)"
        )
    transform = np.asarray(transform, dtype=float)
    inverse = np.linalg.inv(transform)
    basis = MonomialBasis(N_STATES, degree)
    eq = dynamics.equilibrium(body)
    z = variables(basis, transform, [*eq.state, 0.0])
    q, v, integral = np.array([z[:3]], dtype=object), np.array([z[3:6]], dtype=object), z[6]
    gain = np.asarray(lqr_gains(body, params).case1, dtype=float).reshape(-1)
    f = _features(q, v, body, eq.state)
    cols = range(len(FEAT)) if gain.size == len(FEAT) else (FEAT["COM_x"], FEAT["COM_x_dot"])
    x_c = -sum(k * f[c] for k, c in zip(gain, cols, strict=True))
    u = x_c / body.r
    theta_des = -u.arcsin()
    e = theta_des - q[0, 0]
    a, h = params.ankle, params.case1
    tau1 = eq.tau[0] - (a.kp * e + a.ki * integral - a.kd * v[0, 0])
    tau2 = eq.tau[1] - h.hip_kp * f[FEAT["eta_tilde"]] - h.hip_kd * f[FEAT["eta_tilde_dot"]]
    tau = np.array([[tau1, tau2]], dtype=object)
    drift, per1, per2 = dynamics.generic_affine_in_torques(q, v, body)
    qdd = drift + per1 * tau1 + per2 * tau2
    flow_phys = [*v[0], *qdd[0], e]
    flow = [_at_equilibrium(fi) for fi in _map(inverse, flow_phys)]
    zero = TaylorModel.constant(basis, 0.0)
    cols_phys = [
        [zero] * 3 + list(per1[0]) + [zero],
        [zero] * 3 + list(per2[0]) + [zero],
        [zero] * 6 + [TaylorModel.constant(basis, 1.0)],
    ]
    input_map = np.column_stack([_map(inverse, c) for c in cols_phys])

    def law_rate_for(qdot, vdot, idot, centripetal):
        df = _feature_rates(q, v, qdot, vdot, body, centripetal)
        du = -sum(k * df[c] for k, c in zip(gain, cols, strict=True)) / body.r
        de = -u.asin_prime() * du - qdot[0, 0]
        return [
            -(a.kp * de + a.ki * idot - a.kd * vdot[0, 0]),
            -h.hip_kp * df[FEAT["eta_tilde"]] - h.hip_kd * df[FEAT["eta_tilde_dot"]],
            de,
        ]

    law_rate = [_at_equilibrium(r) for r in law_rate_for(v, qdd, e, True)]
    zeros3 = np.array([[zero] * 3], dtype=object)
    columns = [
        law_rate_for(zeros3, per1, zero, False),
        law_rate_for(zeros3, per2, zero, False),
        law_rate_for(zeros3, np.array([[zero] * 3], dtype=object), TaylorModel.constant(basis, 1.0), False),
    ]
    law_rate_map = np.array([[columns[j][i] for j in range(N_INPUTS)] for i in range(N_INPUTS)], dtype=object)
    constraints, held = constraint_models(q, v, qdd, (per1, per2), tau, theta_des, integral, f, body, params)
    return Case1Models(
        basis, transform, flow, input_map, [tau1, tau2, e], law_rate, law_rate_map, constraints, held
    )


def contact_models(q, v, qdd, per_tau, body: BodyParams) -> tuple:
    """(F_n, F_t) [N] at q'' = qdd with no hip force, and their derivatives by tau1, tau2.

    Parameters
    ----------
    q, v, qdd : object arrays (1, 3) of TaylorModel
        Posture [rad], rates [rad/s], accelerations [rad/s^2].
    per_tau : pair of object arrays (1, 3)
        d q'' / d tau1 and d q'' / d tau2 [rad/(s^2 N m)].
    body : BodyParams
        The body.
    """
    theta = q[0, 0]
    no_force = np.zeros((1, 2))
    f_n, f_t = rc.split_contact_force(dynamics.contact_force(q, v, qdd, no_force, body), theta)
    weight = body.total_mass * body.g
    slopes = []
    for per in per_tau:
        fx, fy = dynamics.contact_force(q, 0 * v, per, no_force, body)
        slopes.append(rc.split_contact_force((fx, fy - weight), theta))
    return f_n[0], f_t[0], [(n[0], t[0]) for n, t in slopes]


def constraint_models(q, v, qdd, per_tau, tau, theta_des, integral, f, body, params) -> tuple[dict, dict]:
    """The limits of Case 1's linear regime and of the verdict, as Taylor models >= 0.

    At the sample (the controller's view of z_k, with u(z_k)): theta_des inside its clip and the
    ankle-range bound, tau1 above the contact floor and inside the torque bounds, the integral
    inside its limit, the supervisor's Case 1 band, the safety filter's contact rows
    (mu_c, F_min_c) and joint barrier rows. With the held input (the verdict at the end of a
    period): friction, normal force. Margins that need |.| are given as two one-sided ones.

    Parameters
    ----------
    q, v, qdd : object arrays (1, 3) of TaylorModel
        Posture [rad], rates [rad/s], accelerations [rad/s^2] under the law.
    per_tau : pair of object arrays (1, 3)
        d q'' / d tau1 and d q'' / d tau2 [rad/(s^2 N m)].
    tau : object array (1, 2)
        The law's torques [N m].
    theta_des : TaylorModel
        The law's foot-angle target [rad].
    integral : TaylorModel
        The PID's integral [rad s].
    f : list of TaylorModel
        The features (body_features.FEATURES order).
    body : BodyParams
        The body.
    params : ControllerParams
        The controller.
    """
    validity = ValidityLimits()
    theta, alpha = q[0, 0], q[0, 1]
    ranges = params.joint_ranges
    c = {}
    c["theta_des_clip_hi"] = params.theta_des_limit - theta_des
    c["theta_des_clip_lo"] = params.theta_des_limit + theta_des
    if params.ankle_range_margin is not None:
        mg = params.ankle_range_margin
        c["ankle_range_lo"] = theta_des - (alpha - (ranges.ankle_plantarflexion_max - mg))
        c["ankle_range_hi"] = alpha + (ranges.ankle_dorsiflexion_max - mg) - theta_des
    tau1, tau2 = tau[0, 0], tau[0, 1]
    lower = [max(params.ankle.contact_floor or -np.inf, HUMAN.lower[0]), HUMAN.lower[1]]
    c["tau1_lo"], c["tau1_hi"] = tau1 - lower[0], HUMAN.upper[0] - tau1
    c["tau2_lo"], c["tau2_hi"] = tau2 - lower[1], HUMAN.upper[1] - tau2
    c["integral_lo"] = params.ankle.integral_limit + integral
    c["integral_hi"] = params.ankle.integral_limit - integral
    omega0 = paper_constants(body).omega0
    xcom = f[FEAT["COM_x"]] + f[FEAT["COM_x_dot"]] / omega0
    sup = params.supervisor
    c["case1_xcom_lo"], c["case1_xcom_hi"] = sup.com_enter_case2 + xcom, sup.com_enter_case2 - xcom
    bt = f[FEAT["beta_tilde"]]
    c["case1_beta_lo"], c["case1_beta_hi"] = sup.beta_enter_case3 + bt, sup.beta_enter_case3 - bt
    f_n, f_t, slopes = contact_models(q, v, qdd, per_tau, body)
    cf = params.contact_filter
    if cf.enabled:
        mu_c = (1.0 - cf.friction_margin) * validity.mu
        c["filter_normal"] = f_n - (validity.min_normal_force + cf.normal_margin)
        c["filter_friction_pos"] = mu_c * f_n - f_t
        c["filter_friction_neg"] = mu_c * f_n + f_t
    rf = params.range_filter
    a_rows, ub = ranges.linear_bounds()
    if rf.enabled:
        for i, (row, limit) in enumerate(zip(a_rows[JOINT_ROWS], ub[JOINT_ROWS], strict=True)):
            hq = limit - rf.margin - sum(row[j] * q[0, j] for j in range(3))
            hd = -sum(row[j] * v[0, j] for j in range(3))
            hdd = -sum(row[j] * qdd[0, j] for j in range(3))
            c[f"filter_barrier_{i}"] = hdd + 2.0 * rf.rate * hd + rf.rate**2 * hq
    vr = validity.joint_ranges
    if vr is not None:
        a_v, ub_v = vr.linear_bounds()
        for i, (row, limit) in enumerate(zip(a_v[JOINT_ROWS], ub_v[JOINT_ROWS], strict=True)):
            c[f"joint_range_{i}"] = limit - sum(row[j] * q[0, j] for j in range(3))
    d = rc.contact_distance(theta, body)
    c["contact_on_foot_heel"], c["contact_on_foot_toe"] = d + body.heel, body.toe - d
    fall = FallCriteria()
    c["singular_margin"] = d - fall.singular_margin
    for j, name in enumerate(("theta", "alpha", "beta")):
        c[f"max_rate_{name}_lo"], c[f"max_rate_{name}_hi"] = fall.max_rate + v[0, j], fall.max_rate - v[0, j]
    zero_u = 0.0 * tau1
    held = {
        "friction_pos": (validity.mu * f_n - f_t, [validity.mu * n - t for n, t in slopes] + [zero_u]),
        "friction_neg": (validity.mu * f_n + f_t, [validity.mu * n + t for n, t in slopes] + [zero_u]),
        "normal_force": (f_n - validity.min_normal_force, [n for n, _ in slopes] + [zero_u]),
    }
    return c, held
