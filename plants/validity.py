"""Physical validity: the limits inside which the model's assumptions and a human body hold.

The plant (``plants.dynamics``) assumes a foot that rolls on the log without
slipping or lifting off, and accepts any torque and any posture. A run is
*valid* when, at every sample checked, each of these holds:

    friction         |F_t| <= mu F_n              the foot does not slip
    normal_force     F_n >= min_normal_force      the log pushes (no lift-off)
    contact_on_foot  -heel <= l0 - r theta <= toe  the log touches the sole
    tau1, tau2       within ``torque_limits``      a human's joint torques
    joint_range      within ``joint_ranges``       a human's joint ranges

Each limit has a *margin* in its own unit (N, N, m, N m, N m, rad), positive
inside and negative outside; ``margins`` computes them and is the one
definition of what is valid, used by the fall monitor (at every control
sample, both ends of each period). The torque controller's safety filter
(``systems.safety_filter``) keeps the same limits, read from the same
``ValidityLimits``, with margins of its own on friction and normal force. A
run *succeeds* when it is stabilized (the paper's criterion,
``systems.loop.simulation.StabilizationCriterion``) and valid.

Friction coefficient: static friction of a rubber shoe sole on dry wood is
about 0.5-0.8 (e.g. Grönqvist et al. 1989, Ergonomics 32:979; the
ASTM F1679 slip-resistance threshold of 0.5 for walking surfaces), of a bare
foot on wood about 0.6-0.8 and lower on a smooth or wet log. The default
0.6 is the middle of the shod range; studies sweep 0.4-1.0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import HUMAN, JOINT_ROWS, JointRanges, TorqueLimits
from logbalance.plants.validation import check_fields

#: The limits of the verdict, in the order their margins are stacked.
LIMIT_NAMES = ("friction", "normal_force", "contact_on_foot", "tau1", "tau2", "joint_range")
#: Result columns of the worst margin of each limit over a run.
MARGIN_COLUMNS = tuple(f"margin_{name}" for name in LIMIT_NAMES)
#: The unit of each limit's margin.
MARGIN_UNITS = {
    "friction": "N",
    "normal_force": "N",
    "contact_on_foot": "m",
    "tau1": "N m",
    "tau2": "N m",
    "joint_range": "rad",
}


@dataclass(frozen=True)
class ValidityLimits:
    """The limits a valid run respects at every sample (see the module docstring).

    Attributes
    ----------
    mu : float
        Static friction coefficient between foot and log [1], > 0. Default
        0.6 (rubber sole on dry wood; sources in the module docstring).
    min_normal_force : float
        Smallest normal force of the log on the foot [N], >= 0. Default 0:
        the log can push and never pull; the model's own assumption.
    torque_limits : TorqueLimits or None
        The joint torques a human produces [N m]; default ``HUMAN`` (both
        legs, ``plants.human_limits``). None checks no torque (the paper's
        model).
    joint_ranges : JointRanges or None
        Anatomical ankle and hip ranges; None checks none. The foot-tilt
        bound of ``JointRanges`` is the controller's, not the body's, and is
        not checked.
    """

    mu: float = 0.6
    min_normal_force: float = 0.0
    torque_limits: TorqueLimits | None = HUMAN
    joint_ranges: JointRanges | None = field(default_factory=JointRanges)

    def __post_init__(self) -> None:
        check_fields(self, "mu")
        check_fields(self, "min_normal_force", bound="nonnegative")
        if self.torque_limits is not None and not isinstance(self.torque_limits, TorqueLimits):
            raise TypeError("ValidityLimits.torque_limits must be a TorqueLimits or None")
        if self.joint_ranges is not None and not isinstance(self.joint_ranges, JointRanges):
            raise TypeError("ValidityLimits.joint_ranges must be a JointRanges or None")


def margins(
    q: np.ndarray, contact: np.ndarray, tau: np.ndarray, body: BodyParams, limits: ValidityLimits
) -> np.ndarray:
    """Margin of each limit in ``LIMIT_NAMES`` order, shape (N, 6); < 0 where violated.

    Parameters
    ----------
    q : (N, 3) postures (theta, alpha, beta) [rad].
    contact : (N, 4) the plant's ``contact`` output [F_n, F_t, |F_t|/F_n, s] [N, N, 1, m].
    tau : (N, 2) applied torques [tau1, tau2] [N m].

    Units per column: N, N, m, N m, N m, rad. An unchecked limit has margin +inf.
    body : BodyParams
        The body.
    limits : ValidityLimits
        The verdict's limits.
    """
    f_n, f_t, s = contact[:, 0], contact[:, 1], contact[:, 3]
    n = len(q)
    out = np.full((n, len(LIMIT_NAMES)), np.inf)
    out[:, 0] = limits.mu * f_n - np.abs(f_t)
    out[:, 1] = f_n - limits.min_normal_force
    out[:, 2] = np.minimum(s + body.heel, body.toe - s)
    if limits.torque_limits is not None:
        lo, hi = limits.torque_limits.lower, limits.torque_limits.upper
        out[:, 3] = np.minimum(tau[:, 0] - lo[0], hi[0] - tau[:, 0])
        out[:, 4] = np.minimum(tau[:, 1] - lo[1], hi[1] - tau[:, 1])
    if limits.joint_ranges is not None:
        a, ub = limits.joint_ranges.linear_bounds()
        a, ub = a[JOINT_ROWS], ub[JOINT_ROWS]
        inside = [ub[i] - (a[i, 0] * q[:, 0] + a[i, 1] * q[:, 1] + a[i, 2] * q[:, 2]) for i in range(len(ub))]
        out[:, 5] = np.minimum.reduce(inside)
    # A non-finite state or force is outside every limit it feeds.
    return np.where(np.isnan(out), -np.inf, out)


def first_violation(first_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(name, time) of each run's first violated limit from (N, 6) first-violation times [s].

    ``first_times`` holds NaN for a limit never violated. The name is "" and
    the time NaN for a valid run; ties go to the earlier name in ``LIMIT_NAMES``.
    """
    times = np.where(np.isnan(first_times), np.inf, first_times)
    index = np.argmin(times, axis=1)
    when = times[np.arange(len(times)), index]
    names = np.array(LIMIT_NAMES, dtype=object)[index]
    violated = np.isfinite(when)
    return np.where(violated, names, ""), np.where(violated, when, np.nan)


def is_valid(worst_margins: np.ndarray) -> np.ndarray:
    """The verdict: a run is valid when no margin ever went below zero; (N, 6) -> (N,) bool.

    Parameters
    ----------
    worst_margins : array (N, len(MARGIN_COLUMNS))
        Each run's worst margin of each limit.
    """
    return np.all(worst_margins >= 0.0, axis=1)


def is_success(stabilized: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """A success: stabilized by the paper's criterion and valid; elementwise bool."""
    return np.asarray(stabilized, dtype=bool) & np.asarray(valid, dtype=bool)
