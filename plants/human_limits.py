"""What a human body can do: anatomical joint ranges and joint-torque limits.

The plant (``plants.dynamics``) has no joint limits and accepts any torque;
these dataclasses say where a human stops. Angles are the paper's global
angles q = (theta, alpha, beta) [rad], counter-clockwise positive, with the
body facing +x (toes toward +x). The joint angles follow from them:

    ankle dorsiflexion    theta - alpha      (shank tilted toward the toes)
    ankle plantarflexion  alpha - theta
    hip extension         beta - alpha       (torso behind the leg's line)
    hip flexion           alpha - beta       (torso ahead; beta0 = -pi/6 is 30 deg)

Torques follow ``plants.dynamics``: tau1 > 0 presses the forefoot onto the log
(plantarflexion; the equilibrium needs tau1 = m g l0 = 68.67 N m), tau2 > 0
turns the torso counter-clockwise, i.e. backward (hip extension; the
equilibrium needs tau2 = 68.67 N m to hold the forward-leaning torso).

The model is planar and lumps both legs into one: a person on a log stands
with both feet side by side across it, so the model's ankle and hip torques
are the sums over two legs acting in parallel. ``HUMAN`` is therefore twice
the per-leg strength ``HUMAN_PER_LEG``; both are exported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import ArrayLike

from logbalance.plants.validation import check_real

#: Names of the joint-range limits, in the order ``joint_range_violation`` checks them.
JOINT_LIMIT_NAMES = (
    "foot_tilt_max",
    "ankle_dorsiflexion_max",
    "ankle_plantarflexion_max",
    "hip_extension_max",
    "hip_flexion_max",
)


#: The rows of ``JointRanges.linear_bounds`` that bound the body's joints (dorsiflexion,
#: plantarflexion, hip extension, hip flexion); rows 0-1 bound the foot tilt, the controller's.
JOINT_ROWS = slice(2, 6)


@dataclass(frozen=True)
class JointRanges:
    """Anatomical ranges of motion, as bounds on the paper's global angles [rad].

    Defaults are the American Academy of Orthopaedic Surgeons' average adult
    ranges (AAOS 1965, "Joint Motion: Method of Measuring and Recording",
    as tabulated in Norkin & White, "Measurement of Joint Motion: A Guide to
    Goniometry", F. A. Davis): ankle dorsiflexion 20 deg, plantarflexion
    50 deg, hip flexion 120 deg, hip extension 30 deg. Measured ranges in
    healthy adults scatter around these by some 5-10 deg (e.g. Soucie et al.
    2011, Haemophilia 17:500-507); the ankle's dorsiflexion with a straight
    knee, as here, is at the low end.

    Attributes
    ----------
    foot_tilt_max : float
        |theta| <= foot_tilt_max [rad], in (0, pi/2). Default pi/6: the bound
        the paper puts on the desired foot angle, used by the controllers.
    ankle_dorsiflexion_max : float
        theta - alpha <= this [rad], in (0, pi/2). Default 20 deg.
    ankle_plantarflexion_max : float
        alpha - theta <= this [rad], in (0, pi/2). Default 50 deg.
    hip_extension_max : float
        beta - alpha <= this [rad], in (0, pi). Default 30 deg.
    hip_flexion_max : float
        alpha - beta <= this [rad], in (0, pi). Default 120 deg.
    """

    foot_tilt_max: float = math.pi / 6
    ankle_dorsiflexion_max: float = math.radians(20.0)
    ankle_plantarflexion_max: float = math.radians(50.0)
    hip_extension_max: float = math.radians(30.0)
    hip_flexion_max: float = math.radians(120.0)

    def __post_init__(self) -> None:
        upper = {"hip_extension_max": math.pi, "hip_flexion_max": math.pi}
        for f in fields(self):
            value = check_real("JointRanges", f.name, getattr(self, f.name))
            top = upper.get(f.name, math.pi / 2)
            if not 0.0 < value < top:
                raise ValueError(f"JointRanges.{f.name} = {value!r}: must lie in (0, {top:.6g}) rad")

    def linear_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, ub) with the ranges as A @ q <= ub; rows in ``JOINT_LIMIT_NAMES`` order.

        The foot's bound takes two rows (theta <= max and -theta <= max), so
        A has shape (6, 3) and ub (6,).
        """
        a = np.array(
            [
                [1.0, 0.0, 0.0],
                [-1.0, 0.0, 0.0],
                [1.0, -1.0, 0.0],  # dorsiflexion theta - alpha
                [-1.0, 1.0, 0.0],  # plantarflexion alpha - theta
                [0.0, -1.0, 1.0],  # hip extension beta - alpha
                [0.0, 1.0, -1.0],  # hip flexion alpha - beta
            ]
        )
        ub = np.array(
            [
                self.foot_tilt_max,
                self.foot_tilt_max,
                self.ankle_dorsiflexion_max,
                self.ankle_plantarflexion_max,
                self.hip_extension_max,
                self.hip_flexion_max,
            ]
        )
        return a, ub


def joint_range_violation(q: ArrayLike, ranges: JointRanges, tol: float = 0.0) -> np.ndarray:
    """Which range each posture violates, as reasons: "" where none is.

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Postures (theta, alpha, beta) [rad]; a batch of N is (N, 3).
    ranges : JointRanges
        The ranges to check.
    tol : float
        Slack [rad] allowed beyond each bound (e.g. a solver's feasibility
        tolerance), >= 0.

    Returns
    -------
    numpy.ndarray of str, shape q.shape[:-1]
        The first violated limit's name from ``JOINT_LIMIT_NAMES`` (e.g.
        "ankle_dorsiflexion_max"), or "" if the posture is within all ranges;
        ``joint_range_violation(q, r) != ""`` is the mask of violations.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (3,):
        raise ValueError(f"q has shape {q.shape}: the last axis must hold (theta, alpha, beta)")
    a, ub = ranges.linear_bounds()
    excess = q @ a.T - ub  # (..., 6): > 0 where a bound is exceeded
    names = np.array(["foot_tilt_max", "foot_tilt_max", *JOINT_LIMIT_NAMES[1:]])
    bad = excess > tol
    first = np.argmax(bad, axis=-1)
    return np.where(bad.any(axis=-1), names[first], "")


@dataclass(frozen=True)
class TorqueLimits:
    """Bounds on the joint torques of ``plants.dynamics`` [N m], and their rates.

    tau1 (ankle) must lie in [tau1_min, tau1_max] and tau2 (hip) in
    [tau2_min, tau2_max]; a missing minimum means the symmetric bound
    -max. Positive tau1 is plantarflexion, positive tau2 hip extension.

    Attributes
    ----------
    tau1_max : float
        Largest ankle (plantarflexion) torque [N m], > 0.
    tau2_max : float
        Largest hip (extension) torque [N m], > 0.
    tau1_min : float or None
        Most negative ankle (dorsiflexion) torque [N m], < 0; None: -tau1_max.
    tau2_min : float or None
        Most negative hip (flexion) torque [N m], < 0; None: -tau2_max.
    tau1_rate_max : float or None
        Bound on |d tau1/dt| [N m/s], > 0; None: unbounded.
    tau2_rate_max : float or None
        Bound on |d tau2/dt| [N m/s], > 0; None: unbounded.
    """

    tau1_max: float
    tau2_max: float
    tau1_min: float | None = None
    tau2_min: float | None = None
    tau1_rate_max: float | None = None
    tau2_rate_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("tau1_max", "tau2_max"):
            if check_real("TorqueLimits", name, getattr(self, name)) <= 0:
                raise ValueError(f"TorqueLimits.{name} = {getattr(self, name)!r}: must be > 0")
        for name in ("tau1_min", "tau2_min"):
            value = getattr(self, name)
            if value is not None and check_real("TorqueLimits", name, value) >= 0:
                raise ValueError(f"TorqueLimits.{name} = {value!r}: must be < 0 (or None for -max)")
        for name in ("tau1_rate_max", "tau2_rate_max"):
            value = getattr(self, name)
            if value is not None and check_real("TorqueLimits", name, value) <= 0:
                raise ValueError(f"TorqueLimits.{name} = {value!r}: must be > 0 (or None for unbounded)")

    @property
    def lower(self) -> np.ndarray:
        """[tau1_min, tau2_min] [N m], the symmetric -max where a minimum is None."""
        return np.array(
            [
                -self.tau1_max if self.tau1_min is None else self.tau1_min,
                -self.tau2_max if self.tau2_min is None else self.tau2_min,
            ]
        )

    @property
    def upper(self) -> np.ndarray:
        """[tau1_max, tau2_max] [N m]."""
        return np.array([self.tau1_max, self.tau2_max])

    @property
    def rate_max(self) -> np.ndarray:
        """[|tau1'|, |tau2'|] bounds [N m/s], inf where unbounded."""
        return np.array([np.inf if r is None else r for r in (self.tau1_rate_max, self.tau2_rate_max)])

    def admits(self, tau: ArrayLike, tol: float = 0.0) -> np.ndarray:
        """Mask of torques [tau1, tau2] (shape (..., 2)) within the bounds, to tol [N m].

        Parameters
        ----------
        tau : array (..., 2)
            Torques [tau1, tau2] [N m].
        tol : float
            Slack [N m].
        """
        tau = np.asarray(tau, dtype=float)
        return np.all((tau >= self.lower - tol) & (tau <= self.upper + tol), axis=-1)

    def scaled(self, factor: float) -> TorqueLimits:
        """The same limits with every torque and rate bound multiplied by factor > 0."""
        if check_real("TorqueLimits.scaled", "factor", factor) <= 0:
            raise ValueError(f"TorqueLimits.scaled: factor = {factor!r}: must be > 0")
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return replace(self, **{k: None if v is None else v * factor for k, v in values.items()})


#: One leg of a young adult, isometric maximal voluntary torques near the
#: standing posture [N m]; round numbers chosen within the published ranges:
#:
#: - Ankle plantarflexion 130 N m: young adults reach roughly 110-145 N m
#:   (Anderson, Madigan & Nussbaum 2007, J Biomech 40:3105-3113, "Maximum
#:   voluntary joint torque as a function of joint angle and angular velocity:
#:   model development and application to the lower limb"; Moraux et al. 2013,
#:   BMC Musculoskelet Disord 14:104; Hussain & Frey-Law 2016, J Foot Ankle
#:   Res 9:43). The middle of that range, for a 70 kg body.
#: - Ankle dorsiflexion 40 N m: about a third of plantarflexion in the same
#:   studies. It never binds here: the massless foot's moment balance gives
#:   tau1 = (l0 - r theta) F_n, so tau1 < 0 would need the log to pull.
#: - Hip extension 150 N m and hip flexion 120 N m: isometric hip MVC of
#:   young adults is of the order of 2 N m/kg for extension and 1.5-2 N m/kg
#:   for flexion, lower near the standing posture than at the flexed angles
#:   where it peaks (Anderson et al. 2007, above; Harbo, Brincks & Andersen
#:   2012, Eur J Appl Physiol 112:267-275, "Maximal isokinetic and isometric
#:   muscle strength of major muscle groups related to age, body mass, height,
#:   and sex in 178 healthy subjects"). For 70 kg: 140 and 105-140 N m.
#:
#: Maximal voluntary torque falls with shortening speed (Anderson et al.
#: 2007) and builds up over some 0.1-0.3 s; neither is modelled, so these are
#: generous bounds for fast recoveries. No rate limit by default.
HUMAN_PER_LEG = TorqueLimits(tau1_max=130.0, tau2_max=150.0, tau1_min=-40.0, tau2_min=-120.0)

#: Both legs in parallel, as the planar model lumps them: twice ``HUMAN_PER_LEG``,
#: tau1 in [-80, 260] N m, tau2 in [-240, 300] N m.
HUMAN = HUMAN_PER_LEG.scaled(2.0)
