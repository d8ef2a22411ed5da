"""Body and log parameters of the three-mass human on a fixed log.

The only place the paper's values live as defaults. Lengths in m, masses in kg,
angles in rad, g in m/s^2. Frames and symbols follow the paper: x to the
right (the body's forward direction), y up, angles counter-clockwise positive,
the log's axis at the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from logbalance.plants.validation import check_fields


@dataclass(frozen=True)
class BodyParams:
    """Geometry, masses and contact properties of the human-on-log model.

    Attributes
    ----------
    r : float
        Radius of the log [m], > 0. Paper: 0.1 m.
    l0 : float
        Distance along the foot from the ankle (mass m0) to the foot's midpoint,
        which touches the top of the log when theta = 0 [m], > 0. Paper: 0.1 m.
    l1 : float
        Ankle-to-hip length (leg, mass m0 to m1) [m], > 0. Paper: 0.8 m.
    l2 : float
        Hip-to-head length (torso, mass m1 to m2) [m], > 0. Paper: 0.7 m.
    m0, m1, m2 : float
        Point masses at the ankle, hip and head [kg], > 0. Paper: 15, 35, 20 kg.
    g : float
        Gravitational acceleration [m/s^2], > 0. Paper: 9.81.
    beta0 : float
        Equilibrium torso angle from the vertical [rad], in (-pi/2, pi/2).
        Default -pi/6, not the text's -0.5: with theta = alpha = 0 only
        beta0 = -pi/6 puts COM_x over the contact point (an exact equilibrium
        with tau1 = tau2 = 68.67 N m), and the paper's muscle force
        F2^0 = 572 N is 68.67 N m over the ankle moment arm 0.12 m
        (shared/paper/NOTES.md). The text's -0.5 stays selectable.
    heel : float
        Extent of the foot behind the ankle, along the foot [m], >= 0.
        Not in the paper; 0.06 m, a typical adult heel behind the ankle axis.
        Used only to detect the contact point leaving the foot.
    toe : float
        Extent of the foot in front of the ankle, along the foot [m], > l0.
        Not in the paper; 0.20 m (foot length 0.26 m, a typical adult foot).
    """

    r: float = 0.1
    l0: float = 0.1
    l1: float = 0.8
    l2: float = 0.7
    m0: float = 15.0
    m1: float = 35.0
    m2: float = 20.0
    g: float = 9.81
    beta0: float = -math.pi / 6
    heel: float = 0.06
    toe: float = 0.20

    def __post_init__(self) -> None:
        check_fields(self, *(f.name for f in fields(self)), bound="any")
        check_fields(self, "r", "l0", "l1", "l2", "m0", "m1", "m2", "g")
        if not -math.pi / 2 < self.beta0 < math.pi / 2:
            raise ValueError(f"BodyParams.beta0 = {self.beta0!r}: must lie in (-pi/2, pi/2)")
        if self.heel < 0:
            raise ValueError(f"BodyParams.heel = {self.heel!r}: must be >= 0")
        if self.toe <= self.l0:
            raise ValueError(
                f"BodyParams.toe = {self.toe!r}: must exceed l0 = {self.l0!r}, "
                "or the foot would not reach the log at theta = 0"
            )

    @property
    def total_mass(self) -> float:
        """m0 + m1 + m2 [kg]."""
        return self.m0 + self.m1 + self.m2

    @property
    def theta_singular(self) -> float:
        """Foot angle l0 / r [rad] at which the contact reaches the ankle.

        There the massless foot transmits no moment about the ankle and the
        mass matrix is singular (its theta row and column vanish).
        """
        return self.l0 / self.r

    @property
    def theta_contact_range(self) -> tuple[float, float]:
        """Foot angles [rad] between which the contact lies on the foot.

        The contact sits l0 - r theta ahead of the ankle, so it is on the foot
        while -heel <= l0 - r theta <= toe.
        """
        return ((self.l0 - self.toe) / self.r, (self.l0 + self.heel) / self.r)
