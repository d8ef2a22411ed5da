"""The nonlinear maps ('NL' in the paper's Figure 2) from a desired point to theta_des.

The contact of the foot on the log lies at x = -r sin(theta) (the point M of
Eq. (eom_muscle)), so the foot angle that puts it at x_des is
theta = -asin(x_des / r). The paper's Eq. (case13_theta_xcontact) drops the
minus sign; with it Cases 1 and 3 push the contact the wrong way (NOTES.md),
so the literal sign is an option, off by default. The clip of theta_des to
[-limit, limit] that the paper states for Case 2 is applied in every case.

``FootAngleLimits`` (optional, after the case selector) further bounds
theta_des so that the ankle angle it implies with the present leg angle alpha
stays inside the anatomical range minus a margin (``ankle_range_bounds``):
the ankle's dorsiflexion theta - alpha allows only ~20 deg, less than the
pi/6 of the foot's clip.
"""

from __future__ import annotations

import numpy as np

from logbalance.plants.human_limits import JointRanges
from logbalance.systems.batched import BatchedSystem, interleave


def contact_to_foot_angle(x_contact_des: np.ndarray, r: float, limit: float, literal_sign: bool = False):
    """theta_des [rad] = clip(-asin(clip(x_des / r, -1, 1)), -limit, limit).

    Parameters
    ----------
    x_contact_des : array
        Desired contact point x [m].
    r : float
        The log's radius [m].
    limit : float
        Bound on |theta_des| [rad].
    literal_sign : bool
        Use the text's +asin (ControllerParams.literal_asin_sign).
    """
    sign = 1.0 if literal_sign else -1.0
    theta = sign * np.arcsin(np.clip(x_contact_des / r, -1.0, 1.0))
    return np.clip(theta, -limit, limit)


def com_to_foot_angle(com_x_des: np.ndarray, r: float, c2: float, limit: float):
    """The paper's Eq. (ankle_nl): gamma = -asin(COM_x_des / r) - C2 sign; theta_des = clip(gamma).

    The offset is -C2 where COM_x_des > 0 and +C2 where COM_x_des <= 0, as written.

    Parameters
    ----------
    com_x_des : array
        COM_x_des [m].
    r : float
        The log's radius [m].
    c2 : float
        Eq. (ankle_nl)'s C2 [rad].
    limit : float
        Bound on |theta_des| [rad].
    """
    gamma = -np.arcsin(np.clip(com_x_des / r, -1.0, 1.0)) + np.where(com_x_des > 0, -c2, c2)
    return np.clip(gamma, -limit, limit)


class ContactToFootAngle(BatchedSystem):
    """x_contact_des [m] -> theta_des [rad] (Cases 1 and 3). Ports ``x_contact_des``, ``theta_des``."""

    def __init__(self, r: float, limit: float, literal_sign: bool = False, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("x_contact_des", 1)
        self.declare_direct_output(
            "theta_des",
            1,
            lambda c: contact_to_foot_angle(self.read(c, "x_contact_des"), r, limit, literal_sign),
            ("x_contact_des",),
        )


class ComToFootAngle(BatchedSystem):
    """COM_x_des [m] -> theta_des [rad] (Case 2). Ports ``com_x_des``, ``theta_des``."""

    def __init__(self, r: float, c2: float, limit: float, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("com_x_des", 1)
        self.declare_direct_output(
            "theta_des",
            1,
            lambda c: com_to_foot_angle(self.read(c, "com_x_des"), r, c2, limit),
            ("com_x_des",),
        )


def ankle_range_bounds(alpha: np.ndarray, ranges: JointRanges, margin: float):
    """(lo, hi) [rad] on theta for which the ankle stays ``margin`` inside its range at leg angle alpha.

    Dorsiflexion theta - alpha <= ankle_dorsiflexion_max - margin and
    plantarflexion alpha - theta <= ankle_plantarflexion_max - margin
    (``JointRanges.linear_bounds``).

    Parameters
    ----------
    alpha : array
        The leg angle [rad].
    ranges : JointRanges
        The ankle's anatomical range.
    margin : float
        How far inside it [rad].
    """
    alpha = np.asarray(alpha, dtype=float)
    return (
        alpha - (ranges.ankle_plantarflexion_max - margin),
        alpha + (ranges.ankle_dorsiflexion_max - margin),
    )


def limit_to_ankle_range(theta_des: np.ndarray, alpha: np.ndarray, ranges: JointRanges, margin: float):
    """theta_des [rad] clipped to ``ankle_range_bounds(alpha, ranges, margin)``.

    This bound is applied after (and takes precedence over) the foot's clip to
    +-theta_des_limit: leaving the ankle's range is a fall, the foot's clip is not.

    Parameters
    ----------
    theta_des : array
        The wanted foot angle [rad].
    alpha : array
        The leg angle [rad].
    ranges : JointRanges
        The ankle's anatomical range.
    margin : float
        How far inside it [rad].
    """
    lo, hi = ankle_range_bounds(alpha, ranges, margin)
    return np.clip(theta_des, lo, hi)


class FootAngleLimits(BatchedSystem):
    """Bound theta_des by the ankle's range at the present alpha.

    Inputs ``theta_des`` [rad] and ``state`` (the sampled [theta, alpha, beta,
    rates]); output ``theta_des`` [rad], ``limit_to_ankle_range`` of the input.

    Parameters
    ----------
    ranges : JointRanges
        The ankle's anatomical range.
    margin : float
        How far inside the range [rad], >= 0.
    batch_size : int
        Instances N.
    """

    def __init__(self, ranges: JointRanges, margin: float, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("theta_des", 1)
        self.declare_input("state", 6)

        def law(context):
            wanted = self.read(context, "theta_des")[:, 0]
            return interleave(limit_to_ankle_range(wanted, self.read(context, "state")[:, 1], ranges, margin))

        self.declare_direct_output("theta_des", 1, law, ("theta_des", "state"))
