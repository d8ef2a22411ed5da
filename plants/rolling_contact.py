"""The rolling contact between the flat, massless foot and the fixed log.

The foot rolls without slipping on a log of radius r centred at the origin.
When the foot is tilted by theta (counter-clockwise from the x axis) it touches
the log at the point M = r n(theta) of the paper's Eq. (eom_muscle), with the
contact frame

    t(theta) = ( cos theta, sin theta)   along the foot, ankle to toe
    n(theta) = (-sin theta, cos theta)   the log's outward normal at M

No slip means the arc rolled on the log equals the length rolled on the foot,
so the contact sits d = l0 - r theta ahead of the ankle along the foot, and the
ankle is a function of theta alone (the constraint is holonomic):

    p0(theta) = r n - d t          (the paper's x0, y0 of Eq. (1))
    dp0/dtheta = -d n
    d^2 p0/dtheta^2 = r n + d t

The material point of the foot at the contact has zero velocity; that is the
rolling constraint, checked by the tests from these functions.

Every function works elementwise on floats, numpy arrays with any leading batch
shape, and object arrays of pydrake AutoDiffXd or symbolic Expression; 2-D
vectors are returned as (x, y) tuples.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from logbalance.plants.body_params import BodyParams

Vec2 = tuple[Any, Any]


def contact_frame(theta: Any) -> tuple[Vec2, Vec2]:
    """Unit tangent t (along the foot) and outward normal n at the contact.

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    """
    s, c = np.sin(theta), np.cos(theta)
    return (c, s), (-s, c)


def contact_distance(theta: Any, p: BodyParams) -> Any:
    """d = l0 - r theta [m]: the contact's position along the foot, from the ankle.

    Positive toward the toe. The foot's heel is at -p.heel, its toe at p.toe.

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    p : BodyParams
        The body.
    """
    return p.l0 - p.r * theta


def contact_point(theta: Any, p: BodyParams) -> Vec2:
    """World position [m] of the contact point M = r n(theta) on the log.

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    p : BodyParams
        The body.
    """
    return -p.r * np.sin(theta), p.r * np.cos(theta)


def ankle_position(theta: Any, p: BodyParams) -> Vec2:
    """World position [m] of the ankle (mass m0): p0 = r n - d t.

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    p : BodyParams
        The body.
    """
    (tx, ty), (nx, ny) = contact_frame(theta)
    d = contact_distance(theta, p)
    return p.r * nx - d * tx, p.r * ny - d * ty


def ankle_jacobian(theta: Any, p: BodyParams) -> Vec2:
    """dp0/dtheta = -d n [m/rad].

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    p : BodyParams
        The body.
    """
    _, (nx, ny) = contact_frame(theta)
    d = contact_distance(theta, p)
    return -d * nx, -d * ny


def ankle_curvature(theta: Any, p: BodyParams) -> Vec2:
    """d^2 p0 / dtheta^2 = r n + d t [m/rad^2].

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    p : BodyParams
        The body.
    """
    (tx, ty), (nx, ny) = contact_frame(theta)
    d = contact_distance(theta, p)
    return p.r * nx + d * tx, p.r * ny + d * ty


def foot_point(theta: Any, s: Any, p: BodyParams) -> Vec2:
    """World position [m] of the material point of the foot s metres ahead of the ankle.

    Parameters
    ----------
    theta : float or array
        The foot's tilt [rad].
    s : float or array
        Distance [m] along the foot from the ankle, toe-side positive.
    p : BodyParams
        The body.
    """
    (tx, ty), _ = contact_frame(theta)
    ax, ay = ankle_position(theta, p)
    return ax + s * tx, ay + s * ty


def split_contact_force(force: Vec2, theta: Any) -> tuple[Any, Any]:
    """The log's force on the foot as (F_n, F_t) [N] in the contact frame.

    F_n > 0 presses the foot onto the log; F_t is positive toward the toe.

    Parameters
    ----------
    force : (F_x, F_y)
        World force [N] of the log on the foot.
    theta : float or array
        The foot's tilt [rad].
    """
    (tx, ty), (nx, ny) = contact_frame(theta)
    fx, fy = force
    return fx * nx + fy * ny, fx * tx + fy * ty


def friction_demand(f_n: Any, f_t: Any) -> Any:
    """|F_t| / F_n [1]: the friction coefficient the no-slip assumption needs.

    Meaningful while F_n > 0; negative (or infinite) once the foot pulls on the
    log, which the fall monitor reports as lift-off instead.

    Parameters
    ----------
    f_n : float or array
        Normal force [N].
    f_t : float or array
        Tangential force [N].
    """
    return np.abs(f_t) / f_n
