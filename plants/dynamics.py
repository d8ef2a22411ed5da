"""Equations of motion of the human on a log: the one source of physics.

Generalized coordinates q = (theta, alpha, beta) [rad], the paper's global
angles: theta is the foot's tilt from the x axis, alpha and beta the leg's and
torso's tilt from the y axis, all counter-clockwise positive. Three point
masses: m0 at the ankle p0(theta) (see rolling_contact), m1 at the hip and m2
at the head,

    p1 = p0 + l1 u(alpha),   p2 = p1 + l2 u(beta),   u(phi) = (-sin phi, cos phi).

Lagrange's equations in these coordinates (the foot is massless; the rolling
contact is holonomic and does no work) read

    M(q) q'' + c(q, q') + g(q) = B tau + J1(q)^T F_hip           (1)

with M = sum_i m_i J_i^T J_i, J_i = dp_i/dq, the ankle torque tau1 acting on
the leg and, reversed, on the foot, and the hip torque tau2 on the torso and,
reversed, on the leg:

    B = [[-1, 0], [1, -1], [0, 1]].

The alpha and beta rows of (1) are the paper's torque lines of Eq. (1)
(tau1 - tau2 and tau2; their sum is the paper's tau1 line). The force of the
log on the foot follows from Newton on the masses, F_c = sum_i m_i (a_i + g y)
- F_hip, and the theta row of (1) is the massless foot's moment balance
tau1 = (l0 - r theta) F_n. M is singular where l0 = r theta.

Every function works elementwise on floats, on numpy arrays with a leading
batch axis (q of shape (..., 3)), and on object arrays of AutoDiffXd or
symbolic Expression, so the LeafSystem, Drake's Linearize, the controllers'
design models, the reports and the tests all share these lines. No
np.linalg on object arrays: the symmetric 3x3 solve is written in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from logbalance.plants import dynamics_float
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.symmetric3 import adjugate_solve

Vec2 = rc.Vec2


class _Jacobians(NamedTuple):
    """Columns of the mass points' Jacobians, and what their rates need.

    e: dp0/dtheta; k: d^2p0/dtheta^2; w_a, w_b: du/dphi of leg and torso;
    u_a, u_b: the leg's and torso's unit vectors (hip minus ankle, head minus hip).
    """

    e: Vec2
    k: Vec2
    u_a: Vec2
    w_a: Vec2
    u_b: Vec2
    w_b: Vec2


def _jacobians(q: Any, p: BodyParams) -> _Jacobians:
    theta, alpha, beta = q[..., 0], q[..., 1], q[..., 2]
    sa, ca = np.sin(alpha), np.cos(alpha)
    sb, cb = np.sin(beta), np.cos(beta)
    return _Jacobians(
        e=rc.ankle_jacobian(theta, p),
        k=rc.ankle_curvature(theta, p),
        u_a=(-sa, ca),
        w_a=(-ca, -sa),
        u_b=(-sb, cb),
        w_b=(-cb, -sb),
    )


def _dot(a: Vec2, b: Vec2) -> Any:
    return a[0] * b[0] + a[1] * b[1]


def _stack(columns: list[Any]) -> Any:
    """Stack per-component arrays on a new last axis, broadcasting constants."""
    shape = np.broadcast_shapes(*(np.shape(c) for c in columns))
    return np.stack([np.broadcast_to(c, shape) for c in columns], axis=-1)


def positions(q: Any, p: BodyParams) -> tuple[Vec2, Vec2, Vec2]:
    """World positions [m] of the ankle p0, hip p1 and head p2.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    p : BodyParams
        The body.
    """
    theta, alpha, beta = q[..., 0], q[..., 1], q[..., 2]
    x0, y0 = rc.ankle_position(theta, p)
    x1, y1 = x0 - p.l1 * np.sin(alpha), y0 + p.l1 * np.cos(alpha)
    x2, y2 = x1 - p.l2 * np.sin(beta), y1 + p.l2 * np.cos(beta)
    return (x0, y0), (x1, y1), (x2, y2)


def velocities(q: Any, v: Any, p: BodyParams) -> tuple[Vec2, Vec2, Vec2]:
    """World velocities [m/s] of the ankle, hip and head: v_i = J_i(q) q'.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    p : BodyParams
        The body.
    """
    j = _jacobians(q, p)
    td, ad, bd = v[..., 0], v[..., 1], v[..., 2]
    v0 = (j.e[0] * td, j.e[1] * td)
    v1 = (v0[0] + p.l1 * j.w_a[0] * ad, v0[1] + p.l1 * j.w_a[1] * ad)
    v2 = (v1[0] + p.l2 * j.w_b[0] * bd, v1[1] + p.l2 * j.w_b[1] * bd)
    return v0, v1, v2


def accelerations(q: Any, v: Any, vdot: Any, p: BodyParams) -> tuple[Vec2, Vec2, Vec2]:
    """World accelerations [m/s^2] of the ankle, hip and head for q'' = vdot.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    vdot : array (..., 3)
        q'' [rad/s^2].
    p : BodyParams
        The body.
    """
    j = _jacobians(q, p)
    td, ad, bd = v[..., 0], v[..., 1], v[..., 2]
    tdd, add, bdd = vdot[..., 0], vdot[..., 1], vdot[..., 2]
    a0 = (j.e[0] * tdd + j.k[0] * (td * td), j.e[1] * tdd + j.k[1] * (td * td))
    a1 = (
        a0[0] + p.l1 * (j.w_a[0] * add - j.u_a[0] * (ad * ad)),
        a0[1] + p.l1 * (j.w_a[1] * add - j.u_a[1] * (ad * ad)),
    )
    a2 = (
        a1[0] + p.l2 * (j.w_b[0] * bdd - j.u_b[0] * (bd * bd)),
        a1[1] + p.l2 * (j.w_b[1] * bdd - j.u_b[1] * (bd * bd)),
    )
    return a0, a1, a2


def com(q: Any, v: Any, p: BodyParams) -> Any:
    """[COM_x, COM_y, COM_x_dot, COM_y_dot] [m, m/s] on the last axis.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    p : BodyParams
        The body.
    """
    masses = (p.m0, p.m1, p.m2)
    pos, vel = positions(q, p), velocities(q, v, p)
    mt = p.total_mass
    return _stack(
        [
            sum(m * xy[0] for m, xy in zip(masses, pos, strict=True)) / mt,
            sum(m * xy[1] for m, xy in zip(masses, pos, strict=True)) / mt,
            sum(m * xy[0] for m, xy in zip(masses, vel, strict=True)) / mt,
            sum(m * xy[1] for m, xy in zip(masses, vel, strict=True)) / mt,
        ]
    )


def mass_matrix(q: Any, p: BodyParams) -> Any:
    """M(q) = sum_i m_i J_i^T J_i [kg m^2], shape (..., 3, 3), symmetric.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    p : BodyParams
        The body.
    """
    j = _jacobians(q, p)
    m12 = p.m1 + p.m2
    tt = p.total_mass * _dot(j.e, j.e)
    ta = m12 * p.l1 * _dot(j.e, j.w_a)
    tb = p.m2 * p.l2 * _dot(j.e, j.w_b)
    aa = m12 * p.l1**2
    ab = p.m2 * p.l1 * p.l2 * _dot(j.w_a, j.w_b)
    bb = p.m2 * p.l2**2
    return np.stack([_stack([tt, ta, tb]), _stack([ta, aa, ab]), _stack([tb, ab, bb])], axis=-2)


def bias(q: Any, v: Any, p: BodyParams) -> Any:
    """c(q, q') + g(q) [N m]: velocity-product and gravity terms of Eq. (1), shape (..., 3).

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    p : BodyParams
        The body.
    """
    j = _jacobians(q, p)
    zero = np.zeros_like(v)
    # With q'' = 0 the mass accelerations are the velocity-product terms alone.
    a0, a1, a2 = accelerations(q, v, zero, p)
    f0 = (p.m0 * a0[0], p.m0 * (a0[1] + p.g))
    f1 = (p.m1 * a1[0], p.m1 * (a1[1] + p.g))
    f2 = (p.m2 * a2[0], p.m2 * (a2[1] + p.g))
    f12 = (f1[0] + f2[0], f1[1] + f2[1])
    f012 = (f0[0] + f12[0], f0[1] + f12[1])
    return _stack([_dot(j.e, f012), p.l1 * _dot(j.w_a, f12), p.l2 * _dot(j.w_b, f2)])


def generalized_force(q: Any, tau: Any, hip_force: Any, p: BodyParams) -> Any:
    """B tau + J1^T F_hip [N m], shape (..., 3).

    tau = [tau1, tau2] [N m]; hip_force = [F_x, F_y] [N], world frame, on m1.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    tau : array (..., 2)
        Joint torques [tau1, tau2] [N m].
    hip_force : array (..., 2)
        Force on the hip mass m1 [F_x, F_y] [N], world frame.
    p : BodyParams
        The body.
    """
    j = _jacobians(q, p)
    t1, t2 = tau[..., 0], tau[..., 1]
    f = (hip_force[..., 0], hip_force[..., 1])
    return _stack([-t1 + _dot(j.e, f), t1 - t2 + p.l1 * _dot(j.w_a, f), t2])


def solve_symmetric3(m: Any, b: Any) -> Any:
    """x with m x = b for symmetric 3x3 m (..., 3, 3), by the adjugate (works on object arrays).

    Parameters
    ----------
    m : array (..., 3, 3)
        Symmetric matrices.
    b : array (..., 3)
        Right-hand sides.
    """
    entries = (m[..., 0, 0], m[..., 0, 1], m[..., 0, 2], m[..., 1, 1], m[..., 1, 2], m[..., 2, 2])
    return _stack(list(adjugate_solve(entries, (b[..., 0], b[..., 1], b[..., 2]))))


def uses_float_path(*arrays: Any) -> bool:
    """Whether the fused float path (``plants.dynamics_float``) serves these arguments.

    It does for float64 ndarrays whose first argument, q, is a batch (N, 3);
    single instances, AutoDiffXd and Expression take the generic path.

    Parameters
    ----------
    arrays : array-like
        The arguments of the function, q first.
    """
    q = arrays[0]
    return (
        isinstance(q, np.ndarray)
        and q.ndim == 2
        and all(isinstance(a, np.ndarray) and a.dtype == np.float64 for a in arrays)
    )


def forward_dynamics(q: Any, v: Any, tau: Any, hip_force: Any, p: BodyParams) -> Any:
    """q'' [rad/s^2] from Eq. (1): M^-1 (B tau + J1^T F_hip - c - g).

    Float batches take the fused path (bit for bit the same numbers).

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    tau : array (..., 2)
        Joint torques [tau1, tau2] [N m].
    hip_force : array (..., 2)
        Force on the hip mass m1 [F_x, F_y] [N], world frame.
    p : BodyParams
        The body.
    """
    if uses_float_path(q, v, tau, hip_force):
        return dynamics_float.forward_dynamics(q, v, tau, hip_force, p)
    return generic_forward_dynamics(q, v, tau, hip_force, p)


def generic_forward_dynamics(q: Any, v: Any, tau: Any, hip_force: Any, p: BodyParams) -> Any:
    """``forward_dynamics`` for any scalar type (float, AutoDiffXd, Expression).

    q, v, tau, hip_force and p as there.
    """
    rhs = generalized_force(q, tau, hip_force, p) - bias(q, v, p)
    return solve_symmetric3(mass_matrix(q, p), rhs)


def affine_in_torques(q: Any, v: Any, p: BodyParams) -> tuple[Any, Any, Any]:
    """(a0, a1, a2) with q'' = a0 + a1 tau1 + a2 tau2 by Eq. (1) without the hip force, each (..., 3).

    a0 = M^-1 (-c - g) [rad/s^2]; a_k = M^-1 B e_k [rad/(s^2 N m)]. For the
    torque filters, which need q'' as a function of the torques they choose.
    Float batches take the fused path (bit for bit the same numbers).

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    p : BodyParams
        The body.
    """
    if uses_float_path(q, v):
        return dynamics_float.affine_in_torques(q, v, p)
    return generic_affine_in_torques(q, v, p)


def generic_affine_in_torques(q: Any, v: Any, p: BodyParams) -> tuple[Any, Any, Any]:
    """``affine_in_torques`` for any scalar type (float, AutoDiffXd, Expression); q, v and p as there."""
    m = mass_matrix(q, p)
    shape = np.shape(q)[:-1] + (2,)
    no_force = np.zeros(shape)

    def per_unit(k: int) -> Any:
        return solve_symmetric3(m, generalized_force(q, np.broadcast_to(np.eye(2)[k], shape), no_force, p))

    return solve_symmetric3(m, -bias(q, v, p)), per_unit(0), per_unit(1)


def contact_force(q: Any, v: Any, vdot: Any, hip_force: Any, p: BodyParams) -> Vec2:
    """World force [N] of the log on the foot: sum_i m_i (a_i + g y) - F_hip.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    vdot : array (..., 3)
        q'' [rad/s^2].
    hip_force : array (..., 2)
        Force on the hip mass m1 [F_x, F_y] [N], world frame.
    p : BodyParams
        The body.
    """
    a0, a1, a2 = accelerations(q, v, vdot, p)
    fx = p.m0 * a0[0] + p.m1 * a1[0] + p.m2 * a2[0] - hip_force[..., 0]
    fy = p.m0 * (a0[1] + p.g) + p.m1 * (a1[1] + p.g) + p.m2 * (a2[1] + p.g) - hip_force[..., 1]
    return fx, fy


def contact_outputs(q: Any, v: Any, tau: Any, hip_force: Any, p: BodyParams) -> Any:
    """[F_n, F_t, friction demand, contact position on the foot] [N, N, 1, m], shape (..., 4).

    Float batches take the fused path (bit for bit the same numbers).

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    tau : array (..., 2)
        Joint torques [tau1, tau2] [N m].
    hip_force : array (..., 2)
        Force on the hip mass m1 [F_x, F_y] [N], world frame.
    p : BodyParams
        The body.
    """
    if uses_float_path(q, v, tau, hip_force):
        return dynamics_float.contact_outputs(q, v, tau, hip_force, p)
    return generic_contact_outputs(q, v, tau, hip_force, p)


def generic_contact_outputs(q: Any, v: Any, tau: Any, hip_force: Any, p: BodyParams) -> Any:
    """``contact_outputs`` for any scalar type (float, AutoDiffXd, Expression).

    q, v, tau, hip_force and p as there.
    """
    theta = q[..., 0]
    vdot = generic_forward_dynamics(q, v, tau, hip_force, p)
    f_n, f_t = rc.split_contact_force(contact_force(q, v, vdot, hip_force, p), theta)
    return _stack([f_n, f_t, rc.friction_demand(f_n, f_t), rc.contact_distance(theta, p)])


def energy(q: Any, v: Any, p: BodyParams) -> tuple[Any, Any]:
    """(kinetic, potential) energy [J]; potential is zero at y = 0 (the log's axis).

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    v : array (..., 3)
        Their rates q' [rad/s].
    p : BodyParams
        The body.
    """
    masses = (p.m0, p.m1, p.m2)
    kinetic = sum(0.5 * m * _dot(vi, vi) for m, vi in zip(masses, velocities(q, v, p), strict=True))
    potential = sum(m * p.g * pi[1] for m, pi in zip(masses, positions(q, p), strict=True))
    return kinetic, potential


@dataclass(frozen=True)
class Equilibrium:
    """An upright equilibrium: state [theta, alpha, beta, rates] [rad, rad/s] and tau [N m]."""

    state: np.ndarray
    tau: np.ndarray

    @property
    def q(self) -> np.ndarray:
        return self.state[:3]


def equilibrium(p: BodyParams) -> Equilibrium:
    """The equilibrium with the foot level (theta = 0) and the torso at beta0.

    Statics of Eq. (1) with q' = q'' = 0 leave one condition on q, COM_x equal
    to the contact's x: with theta = 0 and beta = beta0 it fixes the leg angle,
    sin(alpha) = -(m_total l0 + m2 l2 sin beta0) / ((m1 + m2) l1). For the
    default beta0 = -pi/6 that is alpha = 0 exactly; for the text's -0.5 it is
    alpha = -6.55 mrad. Torques: tau1 = m_total g l0, tau2 = -m2 g l2 sin beta0.

    Parameters
    ----------
    p : BodyParams
        The body.
    """
    s_alpha = -(p.total_mass * p.l0 + p.m2 * p.l2 * np.sin(p.beta0)) / ((p.m1 + p.m2) * p.l1)
    if abs(s_alpha) > 1:
        raise ValueError(
            f"BodyParams: no upright equilibrium with theta = 0 and beta0 = {p.beta0}: "
            f"the leg would need sin(alpha) = {s_alpha:.3f}"
        )
    alpha = float(np.arcsin(s_alpha))
    state = np.array([0.0, alpha, p.beta0, 0.0, 0.0, 0.0])
    tau = np.array([p.total_mass * p.g * p.l0, -p.m2 * p.g * p.l2 * np.sin(p.beta0)])
    return Equilibrium(state=state, tau=tau)


def singular_instances(theta: np.ndarray, p: BodyParams, tol: float = 1e-6) -> np.ndarray:
    """Indices where |l0 - r theta| <= tol [m]: the foot transmits no moment there.

    Parameters
    ----------
    theta : array (N,)
        Foot tilts [rad].
    p : BodyParams
        The body.
    tol : float
        Distance [m] of the contact from the ankle that counts as singular.
    """
    return np.flatnonzero(np.abs(rc.contact_distance(np.asarray(theta, float), p)) <= tol)
