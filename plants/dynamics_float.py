"""Eq. (1) on float batches, fused: the same arithmetic as ``plants.dynamics``, computed once.

``plants.dynamics`` is written once for floats, AutoDiffXd and symbolic
Expression, and pays for it on float batches: each of M(q), c + g and the
generalized force recomputes the Jacobians (three sines and cosines each),
and every result is stacked with broadcasting. Here the trigonometry and the
Jacobian columns are computed once per call on (N,) float arrays and the
3x3 solve works on the columns directly. Every floating-point operation is
the generic path's, in the same order, so the results are equal bit for bit
(``tests/test_dynamics_float.py`` checks it on random states of both signs);
``plants.dynamics`` dispatches here for float arrays of shape (N, 3).

Frames and units as in ``plants.dynamics``: q = (theta, alpha, beta) [rad],
v = q' [rad/s], tau = [tau1, tau2] [N m], hip_force = [F_x, F_y] [N] in the
world frame, on m1.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from logbalance.plants.body_params import BodyParams
from logbalance.plants.symmetric3 import adjugate_solve


class Terms(NamedTuple):
    """The Jacobian columns of one float batch, (N,) arrays each (``dynamics._Jacobians``'s fields).

    Attributes
    ----------
    s, c : array
        sin(theta), cos(theta).
    d : array
        The contact's distance along the foot, l0 - r theta [m].
    e0, e1 : array
        dp0/dtheta = -d n [m/rad].
    k0, k1 : array
        d^2 p0/dtheta^2 = r n + d t [m/rad^2].
    ua0, ua1, wa0, wa1 : array
        The leg's unit vector u(alpha) and its derivative.
    ub0, ub1, wb0, wb1 : array
        The torso's unit vector u(beta) and its derivative.
    """

    s: np.ndarray
    c: np.ndarray
    d: np.ndarray
    e0: np.ndarray
    e1: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    ua0: np.ndarray
    ua1: np.ndarray
    wa0: np.ndarray
    wa1: np.ndarray
    ub0: np.ndarray
    ub1: np.ndarray
    wb0: np.ndarray
    wb1: np.ndarray


def terms(q: np.ndarray, p: BodyParams) -> Terms:
    """The Jacobian columns at the float batch q (N, 3).

    Parameters
    ----------
    q : array (N, 3)
        Generalized coordinates [rad].
    p : BodyParams
        The body.
    """
    theta, alpha, beta = q[:, 0], q[:, 1], q[:, 2]
    s, c = np.sin(theta), np.cos(theta)
    d = p.l0 - p.r * theta
    nx, ny = -s, c
    sa, ca = np.sin(alpha), np.cos(alpha)
    sb, cb = np.sin(beta), np.cos(beta)
    return Terms(
        s=s,
        c=c,
        d=d,
        e0=-d * nx,
        e1=-d * ny,
        k0=p.r * nx + d * c,
        k1=p.r * ny + d * s,
        ua0=-sa,
        ua1=ca,
        wa0=-ca,
        wa1=-sa,
        ub0=-sb,
        ub1=cb,
        wb0=-cb,
        wb1=-sb,
    )


def _mass_matrix(j: Terms, p: BodyParams) -> tuple[np.ndarray, ...]:
    """M's six entries (tt, ta, tb, aa, ab, bb) as ``dynamics.mass_matrix`` computes them."""
    m12 = p.m1 + p.m2
    tt = p.total_mass * (j.e0 * j.e0 + j.e1 * j.e1)
    ta = m12 * p.l1 * (j.e0 * j.wa0 + j.e1 * j.wa1)
    tb = p.m2 * p.l2 * (j.e0 * j.wb0 + j.e1 * j.wb1)
    aa = np.broadcast_to(m12 * p.l1**2, tt.shape)
    ab = p.m2 * p.l1 * p.l2 * (j.wa0 * j.wb0 + j.wa1 * j.wb1)
    bb = np.broadcast_to(p.m2 * p.l2**2, tt.shape)
    return tt, ta, tb, aa, ab, bb


def _bias(j: Terms, v: np.ndarray, p: BodyParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """c + g's three rows as ``dynamics.bias`` computes them (the accelerations at q'' = 0)."""
    td, ad, bd = v[:, 0], v[:, 1], v[:, 2]
    zero = np.zeros_like(td)
    a0 = (j.e0 * zero + j.k0 * (td * td), j.e1 * zero + j.k1 * (td * td))
    a1 = (
        a0[0] + p.l1 * (j.wa0 * zero - j.ua0 * (ad * ad)),
        a0[1] + p.l1 * (j.wa1 * zero - j.ua1 * (ad * ad)),
    )
    a2 = (
        a1[0] + p.l2 * (j.wb0 * zero - j.ub0 * (bd * bd)),
        a1[1] + p.l2 * (j.wb1 * zero - j.ub1 * (bd * bd)),
    )
    f0 = (p.m0 * a0[0], p.m0 * (a0[1] + p.g))
    f1 = (p.m1 * a1[0], p.m1 * (a1[1] + p.g))
    f2 = (p.m2 * a2[0], p.m2 * (a2[1] + p.g))
    f12 = (f1[0] + f2[0], f1[1] + f2[1])
    f012 = (f0[0] + f12[0], f0[1] + f12[1])
    return (
        j.e0 * f012[0] + j.e1 * f012[1],
        p.l1 * (j.wa0 * f12[0] + j.wa1 * f12[1]),
        p.l2 * (j.wb0 * f2[0] + j.wb1 * f2[1]),
    )


def _generalized_force(
    j: Terms, tau: np.ndarray, hip_force: np.ndarray, p: BodyParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """B tau + J1^T F_hip's rows as ``dynamics.generalized_force`` computes them."""
    t1, t2 = tau[..., 0], tau[..., 1]
    fx, fy = hip_force[..., 0], hip_force[..., 1]
    return (
        -t1 + (j.e0 * fx + j.e1 * fy),
        t1 - t2 + p.l1 * (j.wa0 * fx + j.wa1 * fy),
        np.broadcast_to(t2, j.e0.shape),
    )


def _solve(m: tuple[np.ndarray, ...], r: tuple[np.ndarray, ...]) -> np.ndarray:
    """x (N, 3) with M x = r by the adjugate, as ``dynamics.solve_symmetric3``."""
    x0, x1, x2 = adjugate_solve(m, r)
    out = np.empty((len(m[0]), 3))
    out[:, 0], out[:, 1], out[:, 2] = x0, x1, x2
    return out


def forward_dynamics(
    q: np.ndarray, v: np.ndarray, tau: np.ndarray, hip_force: np.ndarray, p: BodyParams
) -> np.ndarray:
    """q'' [rad/s^2] (N, 3) from Eq. (1) for float batches; ``dynamics.forward_dynamics`` bit for bit.

    Parameters
    ----------
    q, v : array (N, 3)
        Coordinates [rad] and rates [rad/s].
    tau : array (N, 2) or (2,)
        [tau1, tau2] [N m].
    hip_force : array (N, 2) or (2,)
        [F_x, F_y] [N] on m1, world frame.
    p : BodyParams
        The body.
    """
    return _vdot(terms(q, p), v, tau, hip_force, p)


def _vdot(j: Terms, v: np.ndarray, tau: np.ndarray, hip_force: np.ndarray, p: BodyParams) -> np.ndarray:
    """q'' (N, 3) at the Jacobian columns ``j``, as ``dynamics.generic_forward_dynamics``."""
    g = _generalized_force(j, tau, hip_force, p)
    b = _bias(j, v, p)
    return _solve(_mass_matrix(j, p), (g[0] - b[0], g[1] - b[1], g[2] - b[2]))


def affine_in_torques(q: np.ndarray, v: np.ndarray, p: BodyParams) -> tuple[np.ndarray, ...]:
    """(a0, a1, a2) with q'' = a0 + a1 tau1 + a2 tau2, each (N, 3); ``dynamics.affine_in_torques``.

    Parameters
    ----------
    q, v : array (N, 3)
        Coordinates [rad] and rates [rad/s].
    p : BodyParams
        The body.
    """
    j = terms(q, p)
    m = _mass_matrix(j, p)
    n = len(q)
    no_force = np.zeros((n, 2))
    b = _bias(j, v, p)
    a0 = _solve(m, (-b[0], -b[1], -b[2]))
    per_unit = []
    for k in range(2):
        unit = np.broadcast_to(np.eye(2)[k], (n, 2))
        per_unit.append(_solve(m, _generalized_force(j, unit, no_force, p)))
    return a0, per_unit[0], per_unit[1]


def contact_outputs(
    q: np.ndarray, v: np.ndarray, tau: np.ndarray, hip_force: np.ndarray, p: BodyParams
) -> np.ndarray:
    """[F_n, F_t, friction demand, contact position] (N, 4) [N, N, 1, m]; ``dynamics.contact_outputs``.

    Parameters
    ----------
    q, v : array (N, 3)
        Coordinates [rad] and rates [rad/s].
    tau : array (N, 2) or (2,)
        [tau1, tau2] [N m].
    hip_force : array (N, 2) or (2,)
        [F_x, F_y] [N] on m1, world frame.
    p : BodyParams
        The body.
    """
    j = terms(q, p)
    vdot = _vdot(j, v, tau, hip_force, p)
    td, ad, bd = v[:, 0], v[:, 1], v[:, 2]
    tdd, add, bdd = vdot[:, 0], vdot[:, 1], vdot[:, 2]
    a0 = (j.e0 * tdd + j.k0 * (td * td), j.e1 * tdd + j.k1 * (td * td))
    a1 = (
        a0[0] + p.l1 * (j.wa0 * add - j.ua0 * (ad * ad)),
        a0[1] + p.l1 * (j.wa1 * add - j.ua1 * (ad * ad)),
    )
    a2 = (
        a1[0] + p.l2 * (j.wb0 * bdd - j.ub0 * (bd * bd)),
        a1[1] + p.l2 * (j.wb1 * bdd - j.ub1 * (bd * bd)),
    )
    fx = p.m0 * a0[0] + p.m1 * a1[0] + p.m2 * a2[0] - hip_force[..., 0]
    fy = p.m0 * (a0[1] + p.g) + p.m1 * (a1[1] + p.g) + p.m2 * (a2[1] + p.g) - hip_force[..., 1]
    nx, ny = -j.s, j.c
    f_n, f_t = fx * nx + fy * ny, fx * j.c + fy * j.s
    out = np.empty((len(q), 4))
    out[:, 0] = f_n
    out[:, 1] = f_t
    out[:, 2] = np.abs(f_t) / f_n
    out[:, 3] = j.d
    return out
