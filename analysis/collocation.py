"""The recoverable-set program's transcription: Hermite-Simpson direct collocation of ``plants.dynamics``.

Separated form. At every knot and midpoint j the variables are the state
x_j = (q_j, v_j) [rad, rad/s] and the accelerations a_j [rad/s^2]; the
torques u [N m] are variables at the knots and a first-order hold between
them. They are tied by the equations of motion in inverse form,

    M(q_j) a_j + c(q_j, v_j) + g(q_j) - B u_j = 0,

so no 3x3 inverse enters the gradients. With f = (v, a) and h_k the length of
segment k -> k+1 with midpoint c, the linear defects are

    x_c = (x_k + x_k+1) / 2 + h_k (f_k - f_k+1) / 8
    x_k+1 - x_k = h_k (f_k + 4 f_c + f_k+1) / 6,   with u_c = (u_k + u_k+1) / 2.

At every point: the log's normal force F_n >= 0 and |F_t| <= mu F_n (from
``dynamics.contact_force``), the torque limits, the foot tilt and the joint
ranges (``plants.human_limits``). The first knot is x0; the last is the
equilibrium at rest (angles, rates and accelerations within a small box).

The nonlinear constraints are numeric: one small Python constraint per point,
evaluated by Drake with AutoDiffXd, whose gradients are exact (symbolic
expressions per knot are far slower to build).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges, TorqueLimits

_NO_HIP_FORCE = np.zeros(2)
#: Unit of the program's acceleration variables [rad/s^2]: near-edge recoveries reach tens.
ACCEL_SCALE = 10.0


def scales(body: BodyParams, limits: TorqueLimits) -> tuple[float, float, np.ndarray]:
    """The program's units: (torque residual [N m], force [N], torque variables (2,) [N m]).

    Parameters
    ----------
    body : BodyParams
        The body: its weight sets the force unit, times l1 the residual's.
    limits : TorqueLimits
        The torque bounds: the larger magnitude of each joint's is its torque unit.
    """
    weight = body.total_mass * body.g
    return weight * body.l1, weight, np.maximum(np.abs(limits.lower), limits.upper)


def _point_constraint(body: BodyParams, limits: TorqueLimits, mu: float):
    """The equations of motion and contact conditions at a knot, and at a midpoint.

    z = [q (3), v (3), w (2), b (3)] with torques u = w * u_scale and
    accelerations q'' = b * ACCEL_SCALE, so that every variable is of order
    one, as SNOPT's relative tolerances assume; a midpoint has no torque
    variables of its own (the first-order hold makes them the knots' mean, and
    separate bounded variables would make active bounds linearly dependent
    whenever a torque saturates). Each returns
    the scaled inverse-dynamics residual (3, == 0) and F_n, mu F_n - F_t,
    mu F_n + F_t over the body weight (3, >= 0). Works on floats and on
    AutoDiffXd, which gives the solver exact gradients.
    """
    torque_scale, force_scale, u_scale = scales(body, limits)

    def physics(q: np.ndarray, v: np.ndarray, u: np.ndarray, a: np.ndarray) -> np.ndarray:
        residual = (
            dynamics.mass_matrix(q, body).dot(a)
            + dynamics.bias(q, v, body)
            - dynamics.generalized_force(q, u, _NO_HIP_FORCE, body)
        )
        f_n, f_t = rc.split_contact_force(dynamics.contact_force(q, v, a, _NO_HIP_FORCE, body), q[0])
        return np.array(
            [
                *(residual / torque_scale),
                f_n / force_scale,
                (mu * f_n - f_t) / force_scale,
                (mu * f_n + f_t) / force_scale,
            ]
        )

    def evaluate(z: np.ndarray) -> np.ndarray:
        q, v, u, a = z[0:3], z[3:6], z[6:8] * u_scale, z[8:11] * ACCEL_SCALE
        return physics(q, v, u, a)

    def evaluate_midpoint(z: np.ndarray) -> np.ndarray:
        # z = [q, v, w_k, w_k+1, b]: the held torque at a midpoint is the knots' mean.
        q, v, u, a = z[0:3], z[3:6], 0.5 * (z[6:8] + z[8:10]) * u_scale, z[10:13] * ACCEL_SCALE
        return physics(q, v, u, a)

    return evaluate, evaluate_midpoint


def _hermite_simpson_matrices(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear defects over one segment's blocks [x_k, a_k, x_c, a_c, x_k+1, a_k+1] (27 vars).

    Returns (interpolation rows (6, 27), quadrature rows (6, 27)), both == 0.
    """
    pick_x = np.hstack([np.eye(6), np.zeros((6, 3))])  # block (x, a) -> x
    pick_f = np.hstack([np.zeros((6, 3)), np.diag([1.0] * 3 + [ACCEL_SCALE] * 3)])  # (x, b) -> (v, a)
    interp = np.hstack([-pick_x / 2 - h / 8 * pick_f, pick_x, -pick_x / 2 + h / 8 * pick_f])
    quad = np.hstack([-pick_x - h / 6 * pick_f, -4 * h / 6 * pick_f, pick_x - h / 6 * pick_f])
    return interp, quad


@dataclass
class Transcription:
    """The program of one grid and the decision variables it holds.

    Attributes
    ----------
    prog : MathematicalProgram
        The constraints (no cost).
    x : numpy.ndarray
        (P, 6) state variables at the P = 2N - 1 points, knots at even rows [rad, rad/s].
    w : numpy.ndarray
        (N, 2) torque variables at the knots, over ``u_scale`` [1].
    a : numpy.ndarray
        (P, 3) acceleration variables, over ACCEL_SCALE [1].
    u_scale : numpy.ndarray
        (2,) torque unit [N m] (``scales``).
    """

    prog: MathematicalProgram
    x: np.ndarray
    w: np.ndarray
    a: np.ndarray
    u_scale: np.ndarray


def transcribe(
    x0: np.ndarray,
    t: np.ndarray,
    body: BodyParams,
    limits: TorqueLimits,
    ranges: JointRanges,
    terminal_tol: float,
    mu: float,
) -> Transcription:
    """The Hermite-Simpson program from x0 to the equilibrium at rest over the knot times t.

    Parameters
    ----------
    x0 : numpy.ndarray
        (6,) start state [rad, rad/s], fixed at the first knot.
    t : numpy.ndarray
        (N,) knot times [s], increasing from 0.
    body, limits, ranges
        The body, the torque limits [N m] and the joint ranges [rad] kept at every point.
    terminal_tol : float
        Half-width of the terminal box on angles [rad], rates [rad/s] and
        accelerations [rad/s^2] about the equilibrium at rest.
    mu : float
        Friction coefficient [1] of the cone |F_t| <= mu F_n kept at every point.
    """
    n_pts = 2 * len(t) - 1
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n_pts, 6, "x")
    w = prog.NewContinuousVariables(len(t), 2, "w")
    a = prog.NewContinuousVariables(n_pts, 3, "a")
    eq = dynamics.equilibrium(body)
    _, _, u_scale = scales(body, limits)
    point, midpoint = _point_constraint(body, limits, mu)
    point_ub = np.array([0.0, 0.0, 0.0, np.inf, np.inf, np.inf])
    range_a, range_ub = ranges.linear_bounds()
    step = np.hstack([-np.eye(2), np.eye(2)])

    for j in range(n_pts):
        k = j // 2
        if j % 2 == 0:
            prog.AddConstraint(point, np.zeros(6), point_ub, np.concatenate([x[j], w[k], a[j]]), f"knot[{k}]")
            prog.AddBoundingBoxConstraint(limits.lower / u_scale, limits.upper / u_scale, w[k])
        else:
            z = np.concatenate([x[j], w[k], w[k + 1], a[j]])
            prog.AddConstraint(midpoint, np.zeros(6), point_ub, z, f"midpoint[{k}]")
        prog.AddLinearConstraint(range_a, np.full(6, -np.inf), range_ub, x[j, :3])
    for k, h in enumerate(np.diff(t)):
        j = 2 * k
        interp, quad = _hermite_simpson_matrices(h)
        blocks = np.concatenate([x[j], a[j], x[j + 1], a[j + 1], x[j + 2], a[j + 2]])
        prog.AddLinearEqualityConstraint(interp, np.zeros(6), blocks)
        prog.AddLinearEqualityConstraint(quad, np.zeros(6), blocks)
        rate = limits.rate_max * h / u_scale
        if np.any(np.isfinite(rate)):
            prog.AddLinearConstraint(step, -rate, rate, np.concatenate([w[k], w[k + 1]]))
    prog.AddBoundingBoxConstraint(x0, x0, x[0])
    box = np.full(6, terminal_tol)
    prog.AddBoundingBoxConstraint(eq.state - box, eq.state + box, x[-1])
    prog.AddBoundingBoxConstraint(-box[:3] / ACCEL_SCALE, box[:3] / ACCEL_SCALE, a[-1])
    return Transcription(prog=prog, x=x, w=w, a=a, u_scale=u_scale)


def xdot(x: np.ndarray, u: np.ndarray, body: BodyParams) -> np.ndarray:
    """x' = (v, q'') [rad/s, rad/s^2] under ``dynamics.forward_dynamics``, no hip force.

    Parameters
    ----------
    x : numpy.ndarray
        States (..., 6) [rad, rad/s].
    u : numpy.ndarray
        Torques (..., 2) [N m].
    body : BodyParams
        The body.
    """
    return np.concatenate([x[..., 3:], dynamics.forward_dynamics(x[..., :3], x[..., 3:], u, 0 * u, body)], -1)


def hermite_midpoints(
    t: np.ndarray, x: np.ndarray, u: np.ndarray, body: BodyParams
) -> tuple[np.ndarray, ...]:
    """(x_c, u_c, f): Hermite midpoint states and held torques of each segment, and x' at the knots.

    Parameters
    ----------
    t, x, u : numpy.ndarray
        Knot times (N,) [s], states (N, 6) [rad, rad/s] and torques (N, 2) [N m].
    body : BodyParams
        The body.
    """
    h = np.diff(t)[:, None]
    with np.errstate(all="ignore"):  # a poor guess may hold non-finite values; the solver copes
        f = xdot(x, u, body)
    return 0.5 * (x[:-1] + x[1:]) + h / 8 * (f[:-1] - f[1:]), 0.5 * (u[:-1] + u[1:]), f


def interleave(knots: np.ndarray, mids: np.ndarray) -> np.ndarray:
    """The 2N - 1 points in time order: ``knots`` (N, ...) at even rows, ``mids`` (N - 1, ...) at odd."""
    out = np.empty((2 * len(knots) - 1, *knots.shape[1:]))
    out[0::2], out[1::2] = knots, mids
    return out
