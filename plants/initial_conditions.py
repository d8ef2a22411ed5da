"""Initial conditions with a given COM_x: the families a study can name.

The paper says which initial COM_x it stabilizes but not how a posture with a
given COM_x is made; each family here is one documented answer.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams


def rigid_lean(com_x: float, p: BodyParams) -> np.ndarray:
    """The body leaning rigidly about the ankle until COM_x [m] has the given value.

    Foot level (theta = 0), hip angle eta = beta - alpha at its equilibrium
    value, zero velocity; the leg angle alpha solves
    m_t (COM_x + l0) = -(m1 + m2) l1 sin(alpha) - m2 l2 sin(alpha + eta)
    in closed form. Returns the plant state [theta, alpha, beta, rates].

    Parameters
    ----------
    com_x : float
        The wanted COM_x [m].
    p : BodyParams
        The body.
    """
    eq = dynamics.equilibrium(p)
    eta = eq.state[2] - eq.state[1]
    a = (p.m1 + p.m2) * p.l1 + p.m2 * p.l2 * np.cos(eta)
    b = p.m2 * p.l2 * np.sin(eta)
    c = p.total_mass * (com_x + p.l0)
    ratio = -c / np.hypot(a, b)
    if abs(ratio) > 1:
        raise ValueError(f"rigid_lean: COM_x = {com_x} m cannot be reached by leaning about the ankle")
    alpha = float(np.arcsin(ratio) - np.arctan2(b, a))
    return np.array([0.0, alpha, alpha + eta, 0.0, 0.0, 0.0])


def foot_roll(com_x: float, p: BodyParams) -> np.ndarray:
    """The equilibrium posture rolled rigidly with the foot on the log until COM_x [m] has the given value.

    The whole body turns with the foot: theta, alpha and beta (absolute
    angles) all change by the same roll angle phi from the equilibrium, and
    the foot rolls without slipping, so the contact moves to x = -r sin(phi).
    Zero velocity. COM_x falls monotonically with phi (by about L - r per
    radian, L the COM's height), so phi is found by bisection on
    [-pi/6, pi/6], the foot's tilt bound.

    (Rolling the foot alone under a fixed leg and torso would not do: the
    ankle then rises on both sides and COM_x >= 0 for every theta.)

    Parameters
    ----------
    com_x : float
        The wanted COM_x [m].
    p : BodyParams
        The body.
    """
    eq = dynamics.equilibrium(p)

    def com_of(phi: float) -> float:
        return float(dynamics.com(eq.state[:3] + phi, np.zeros(3), p)[0])

    lo, hi = -np.pi / 6, np.pi / 6
    if not com_of(hi) <= com_x <= com_of(lo):
        raise ValueError(
            f"foot_roll: COM_x = {com_x} m is not reached by rolling with |theta| <= pi/6 "
            f"(reachable: [{com_of(hi):.3f}, {com_of(lo):.3f}] m)"
        )
    for _ in range(80):  # COM_x decreases with phi
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if com_of(mid) > com_x else (lo, mid)
    phi = 0.5 * (lo + hi)
    return np.array([*(eq.state[:3] + phi), 0.0, 0.0, 0.0])


#: The named families a study spec can select.
FAMILIES: dict[str, Callable[[float, BodyParams], np.ndarray]] = {
    "rigid_lean": rigid_lean,
    "foot_roll": foot_roll,
}


def initial_state(family: str, com_x: float, p: BodyParams) -> np.ndarray:
    """The state of the named family with the given COM_x [m].

    Parameters
    ----------
    family : str
        A name in FAMILIES.
    com_x : float
        The wanted COM_x [m].
    p : BodyParams
        The body.
    """
    try:
        make = FAMILIES[family]
    except KeyError:
        known = ", ".join(sorted(FAMILIES))
        raise ValueError(f"unknown initial-condition family {family!r}; choose one of {known}") from None
    return make(com_x, p)
