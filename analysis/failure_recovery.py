"""Did a valid recovery exist from a state a failed run reached? Trajectory optimization under the verdict.

``explain_state`` asks ``analysis.recovery.find_recovery_from_state`` for a
torque history that brings the body from a state x0 to the equilibrium at
rest within ``FailureRecovery.recovery_time``, under the limits of the
validity verdict (``plants.validity.ValidityLimits``, read through
``search_limits``): the friction cone |F_t| <= mu F_n and F_n >= 0 at every
knot and midpoint, the verdict's torque limits and anatomical joint ranges,
and the contact on the sole as a bound on the foot's tilt. It tries the
initial guesses of ``FailureRecovery.guesses`` in order until one is found.

The verdict is one of ``VERDICTS``:

    recovery_found     a trajectory that passes the independent checks of
                       ``analysis.trajectory_checks`` (a valid recovery exists)
    no_recovery_found  every guess ended with the solver's local infeasibility
                       verdict, or x0 already lies outside the joint ranges;
                       a local NLP's "infeasible" is no proof that none exists
    undecided          some guess stopped for numerical reasons (iteration
                       limit, a solution that fails the checks, a solver error)
                       and none was found

The contact on the sole, -heel <= l0 - r theta <= toe, is a box on theta
(``BodyParams.theta_contact_range``); the program bounds |theta| <= tilt
with tilt = (1 - contact_margin) times the nearer of the box's heel edge and
the singular foot angle l0 / r (where the foot transmits no moment), so a
recovery found keeps the contact on the sole.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from logbalance.analysis.edge_search import SOLVERS, EdgeSearch
from logbalance.analysis.recovery import find_recovery_from_state
from logbalance.analysis.recovery_guesses import GUESSES
from logbalance.analysis.recovery_results import RecoveryResult
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges, TorqueLimits
from logbalance.plants.validation import check_choice, check_fields
from logbalance.plants.validity import ValidityLimits

#: A valid recovery was found.
FOUND = "recovery_found"
#: Every guess ended locally infeasible (or x0 is outside the joint ranges): none found, none proved absent.
NOT_FOUND = "no_recovery_found"
#: No guess found one and at least one stopped for a numerical reason.
UNDECIDED = "undecided"
#: The verdicts, in the order reports list them.
VERDICTS = (NOT_FOUND, FOUND, UNDECIDED)
#: Drake's SolutionResult name of a solve that ended at a locally infeasible point.
INFEASIBLE = "kInfeasibleConstraints"
#: ``RecoveryResult.reason`` of a start outside the joint ranges begins so (``find_recovery_from_state``).
OUTSIDE_RANGES = "initial state outside joint ranges"


@dataclass(frozen=True)
class FailureRecovery:
    """The recovery search run from each failure's state (the ``[explanation]`` table).

    Attributes
    ----------
    recovery_time : float
        Time [s] by which the body must be at rest at the equilibrium, > 0.
    knots : int
        Knots of the first, uniform collocation grid, >= 3 (refinement halves
        the segments whose re-integration misses); 61 knots over 3 s is a step of 50 ms.
    guesses : tuple of str
        Initial guesses tried in order until one is found, each one of
        ``analysis.recovery_guesses.GUESSES`` but "neighbour" (a failure has no
        recovered neighbour of its own).
    solver : str
        "snopt" or "ipopt".
    iterations : int
        Major iteration limit (SNOPT) or iteration limit (Ipopt) per solve, >= 1.
    contact_margin : float
        Fraction in (0, 1) by which the foot-tilt bound stays inside the contact's
        heel edge and the singular foot angle (module docstring).
    """

    recovery_time: float = EdgeSearch.recovery_time
    knots: int = 61
    guesses: tuple[str, ...] = GUESSES[1:]
    solver: str = EdgeSearch.solver
    iterations: int = EdgeSearch.iterations
    contact_margin: float = 0.01

    def __post_init__(self) -> None:
        check_fields(self, "recovery_time")
        check_choice(self, "solver", SOLVERS)
        for name, least in (("knots", 3), ("iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"FailureRecovery.{name} = {value!r}: must be an integer")
            if value < least:
                raise ValueError(f"FailureRecovery.{name} = {value!r}: must be >= {least}")
        if not self.guesses or any(g not in GUESSES[1:] for g in self.guesses):
            raise ValueError(
                f"FailureRecovery.guesses = {list(self.guesses)!r}: must be a non-empty list of {GUESSES[1:]}"
            )
        if not 0.0 < self.contact_margin < 1.0:
            raise ValueError(f"FailureRecovery.contact_margin = {self.contact_margin!r}: must lie in (0, 1)")


@dataclass(frozen=True)
class SearchLimits:
    """The verdict's limits as the recovery program takes them.

    Attributes
    ----------
    torque_limits : TorqueLimits
        The verdict's torque limits [N m].
    joint_ranges : JointRanges
        The verdict's joint ranges, with the foot-tilt bound [rad] that keeps the contact on the sole.
    mu : float
        The verdict's friction coefficient [1].
    """

    torque_limits: TorqueLimits
    joint_ranges: JointRanges
    mu: float


def search_limits(validity: ValidityLimits, body: BodyParams, contact_margin: float) -> SearchLimits:
    """The verdict's limits for the recovery program (module docstring); ValueError if it has none to keep.

    Parameters
    ----------
    validity : ValidityLimits
        The verdict's limits. It must check torques and joint ranges (without them a
        recovery may swing the torso through whole turns) and no normal force above
        zero (the program keeps F_n >= 0).
    body : BodyParams
        The body (its contact box and singular foot angle bound the tilt).
    contact_margin : float
        ``FailureRecovery.contact_margin``.
    """
    if validity.torque_limits is None or validity.joint_ranges is None:
        raise ValueError(
            "validity.torque_limits and validity.joint_ranges: the recovery search needs both "
            "(without them a recovery may swing the torso through whole turns)"
        )
    if validity.min_normal_force != 0.0:
        raise ValueError(
            f"validity.min_normal_force = {validity.min_normal_force!r}: "
            "the recovery search keeps F_n >= 0 only"
        )
    edge = min(body.theta_singular, -body.theta_contact_range[0], body.theta_contact_range[1])
    ranges = dataclasses.replace(validity.joint_ranges, foot_tilt_max=(1.0 - contact_margin) * edge)
    return SearchLimits(torque_limits=validity.torque_limits, joint_ranges=ranges, mu=validity.mu)


@dataclass(frozen=True)
class Explanation:
    """The search from one failure's state: the verdict and every solve.

    Attributes
    ----------
    verdict : str
        One of ``VERDICTS``.
    attempts : tuple of RecoveryResult
        One per guess tried, in order; the last decided the verdict.
    wall_time : float
        Seconds spent, building the programs included.
    """

    verdict: str
    attempts: tuple[RecoveryResult, ...] = field(repr=False)
    wall_time: float

    def row(self) -> dict[str, Any]:
        """The verdict's columns (``recovery_*``): the deciding solve's reason and status, effort, peaks."""
        last = self.attempts[-1].row()
        return {
            "recovery": self.verdict,
            "recovery_reason": last["reason"],
            "recovery_status": last["status"],
            "recovery_guesses": ",".join(a.guess for a in self.attempts),
            "recovery_solves": len(self.attempts),
            "recovery_solve_time": float(sum(a.solve_time for a in self.attempts)),
            "recovery_wall_time": self.wall_time,
            "recovery_knots": int(last["knots"]),
            "recovery_peak_tau1": last["peak_tau1"] if self.verdict == FOUND else math.nan,
            "recovery_peak_tau2": last["peak_tau2"] if self.verdict == FOUND else math.nan,
        }


def attempt_verdict(result: RecoveryResult) -> str:
    """The verdict of one solve: found, locally infeasible (or outside the ranges), or undecided.

    Parameters
    ----------
    result : RecoveryResult
        One solve.
    """
    if result.found:
        return FOUND
    if result.status == INFEASIBLE or result.reason.startswith(OUTSIDE_RANGES):
        return NOT_FOUND
    return UNDECIDED


def explain_state(
    x0: np.ndarray, *, body: BodyParams, validity: ValidityLimits, search: FailureRecovery
) -> Explanation:
    """Search for a valid recovery from x0, guess after guess, and give the verdict (module docstring).

    Parameters
    ----------
    x0 : numpy.ndarray
        (6,) state [theta, alpha, beta, rates] [rad, rad/s] a run reached.
    body : BodyParams
        The body.
    validity : ValidityLimits
        The verdict whose limits the recovery keeps (``search_limits``).
    search : FailureRecovery
        The search's settings.
    """
    limits = search_limits(validity, body, search.contact_margin)
    start = time.perf_counter()
    attempts: list[RecoveryResult] = []
    for guess in search.guesses:
        result = find_recovery_from_state(
            np.asarray(x0, dtype=float),
            body=body,
            limits=limits.torque_limits,
            ranges=limits.joint_ranges,
            mu=limits.mu,
            horizon=search.recovery_time,
            knots=search.knots,
            guess=guess,
            solver=search.solver,  # type: ignore[arg-type]
            iterations=search.iterations,
        )
        attempts.append(result)
        if result.found or result.reason.startswith(OUTSIDE_RANGES):
            break
    verdicts = {attempt_verdict(a) for a in attempts}
    verdict = FOUND if FOUND in verdicts else UNDECIDED if UNDECIDED in verdicts else NOT_FOUND
    return Explanation(verdict=verdict, attempts=tuple(attempts), wall_time=time.perf_counter() - start)
