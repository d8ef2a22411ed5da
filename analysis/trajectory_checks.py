"""Checks of a recoverable-set trajectory that do not trust the solver.

The collocation defect under the explicit forward dynamics, the largest
violation of each constraint, and the error of each segment re-integrated
from its knot (the transcription's local error).
"""

from __future__ import annotations

import math

import numpy as np

from logbalance.analysis.collocation import hermite_midpoints, scales, xdot
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges, TorqueLimits
from logbalance.plants.validity import ValidityLimits


def collocation_defect(t: np.ndarray, x: np.ndarray, u: np.ndarray, body: BodyParams) -> np.ndarray:
    """Hermite-Simpson defects of a knot trajectory under ``dynamics.forward_dynamics``, (N - 1, 6).

    Segment k's defect is x_k+1 - x_k - h_k (f_k + 4 f_c + f_k+1) / 6 [rad, rad/s]
    with f = (v, q'') at the knots and at the Hermite midpoint state under the
    held torque (u_k + u_k+1) / 2. It is zero, to the solver's tolerance, for a
    solution of the program, and so checks the program's acceleration
    variables against the explicit forward dynamics. It does not measure the
    discretization error; ``segment_replay_error`` does.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Knot times [s], increasing.
    x, u : numpy.ndarray, shapes (N, 6) and (N, 2)
        Knot states [rad, rad/s] and torques [N m].
    body : BodyParams
        The body.
    """
    xc, uc, f = hermite_midpoints(t, x, u, body)
    return x[1:] - x[:-1] - np.diff(t)[:, None] / 6 * (f[:-1] + 4 * xdot(xc, uc, body) + f[1:])


def segment_replay_error(
    t: np.ndarray, x: np.ndarray, u: np.ndarray, body: BodyParams, max_step: float = 5e-4
) -> np.ndarray:
    """|x(t_k+1) - x_k+1| [rad, rad/s] with each segment re-integrated from x_k, shape (N - 1, 6).

    Classical RK4 on ``dynamics.forward_dynamics`` under the first-order-hold
    torques, all segments at once as a batch, with steps of at most max_step
    [s] (its own error then far below the replay tolerance). What remains is the
    transcription's local error.

    Parameters
    ----------
    t, x, u : numpy.ndarray
        Knot times (N,) [s], states (N, 6) [rad, rad/s] and torques (N, 2) [N m].
    body : BodyParams
        The body.
    max_step : float
        Largest RK4 step [s].
    """
    h = np.diff(t)
    n = max(1, math.ceil(h.max() / max_step))
    dt = (h / n)[:, None]
    u0, du = u[:-1], u[1:] - u[:-1]
    y = x[:-1].copy()
    with np.errstate(all="ignore"):
        for i in range(n):
            s0, s1 = i / n, (i + 0.5) / n
            k1 = xdot(y, u0 + s0 * du, body)
            k2 = xdot(y + 0.5 * dt * k1, u0 + s1 * du, body)
            k3 = xdot(y + 0.5 * dt * k2, u0 + s1 * du, body)
            k4 = xdot(y + dt * k3, u0 + (i + 1) / n * du, body)
            y += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.nan_to_num(np.abs(y - x[1:]), nan=np.inf)


def constraint_violations(
    x: np.ndarray,
    u: np.ndarray,
    body: BodyParams,
    limits: TorqueLimits,
    ranges: JointRanges,
    terminal_tol: float,
    mu: float = ValidityLimits.mu,
) -> dict[str, float]:
    """Largest violation of each constraint over the given points (0 if none), in scaled units.

    Angles in rad, torques over their scale, forces over the body weight;
    contact forces from ``dynamics.contact_outputs`` (the explicit dynamics).

    Parameters
    ----------
    x, u : numpy.ndarray
        States (P, 6) [rad, rad/s] and torques (P, 2) [N m]; the last row is
        the terminal state.
    body, limits, ranges
        The body, the torque limits and the joint ranges.
    terminal_tol : float
        Half-width [rad, rad/s] of the terminal box about the equilibrium.
    mu : float
        Friction coefficient [1] of the cone |F_t| <= mu F_n.
    """
    _, force_scale, u_scale = scales(body, limits)
    range_a, range_ub = ranges.linear_bounds()
    contact = dynamics.contact_outputs(x[:, :3], x[:, 3:], u, np.zeros_like(u), body)
    f_n, f_t = contact[:, 0], contact[:, 1]
    eq = dynamics.equilibrium(body)
    out = {
        "torque": np.max(np.maximum(u - limits.upper, limits.lower - u) / u_scale),
        "joint_range": np.max(x[:, :3] @ range_a.T - range_ub),
        "normal_force": np.max(-f_n) / force_scale,
        "friction": np.max(np.abs(f_t) - mu * f_n) / force_scale,
        "terminal_state": np.max(np.abs(x[-1] - eq.state)) - terminal_tol,
    }
    return {k: max(float(np.nan_to_num(v, nan=np.inf)), 0.0) for k, v in out.items()}
