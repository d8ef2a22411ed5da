"""The physically recoverable set of leans, by trajectory optimization: its edge on each side.

For a start state x0 (a rigid lean about the ankle at rest,
``plants.initial_conditions.rigid_lean``, the family of the IC sweep) the
question is whether SOME torque history within human limits brings the body
back to the equilibrium of ``plants.dynamics`` at rest. ``find_recovery``
(``analysis.recovery``) answers it for one lean by direct collocation
(``analysis.collocation``), solved by SNOPT or Ipopt, both shipped with
pydrake, and checked independently of the solver
(``analysis.trajectory_checks``). ``find_edge`` bisects on COM_x(0) for the
edge on one side, as one ``analysis.edge_search.EdgeSearch`` states it.

A lean for which the solver finds no trajectory is reported "not found",
which is not a proof that none exists: the program is non-convex.

The names a user of the recoverable set needs are importable from here.
"""

from __future__ import annotations

import math
from typing import Any

from logbalance.analysis.edge_search import EdgeSearch
from logbalance.analysis.recovery import find_recovery
from logbalance.analysis.recovery_guesses import GUESSES
from logbalance.analysis.recovery_results import EdgeResult, RecoveryResult
from logbalance.analysis.trajectory_checks import (
    collocation_defect,
    constraint_violations,
    segment_replay_error,
)
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges
from logbalance.plants.validity import ValidityLimits

__all__ = [
    "GUESSES",
    "EdgeResult",
    "EdgeSearch",
    "RecoveryResult",
    "collocation_defect",
    "constraint_violations",
    "find_edge",
    "find_recovery",
    "segment_replay_error",
]


def find_edge(
    search: EdgeSearch,
    *,
    body: BodyParams = BodyParams(),
    ranges: JointRanges = JointRanges(),
    mu: float = ValidityLimits.mu,
    guesses: tuple[str, ...] = GUESSES,
    **solve: Any,
) -> EdgeResult:
    """Bisect |COM_x(0)| between a recovered inner and an unrecovered outer lean.

    Every point is tried with each of ``guesses`` in turn until one is
    recovered (see ``GUESSES``; "neighbour" is the trajectory of the nearest
    recovered point, skipped while there is none). Bisection assumes that
    the recovered leans on one side form an interval.

    Parameters
    ----------
    search : EdgeSearch
        The side, the torque limits, the recovery time (``find_recovery``'s
        horizon), the first grid, the bracket [m], its final width [m], the
        solver and its iteration limit.
    body, ranges
        The body and the joint ranges, as for ``find_recovery``.
    mu : float
        Friction coefficient [1] of the cone |F_t| <= mu F_n.
    guesses : tuple of str
        Names from ``GUESSES``, in the order tried.
    **solve
        Further keywords for ``find_recovery`` (terminal_tol, replay_tol, max_refinements, ...).

    Returns
    -------
    EdgeResult
    """
    if not guesses or set(guesses) - set(GUESSES):
        raise ValueError(f"guesses = {guesses!r}: choose from {GUESSES}")
    side, tol = search.side, search.tol
    sign = -1.0 if side == "negative" else 1.0
    attempts: list[RecoveryResult] = []

    def attempt(magnitude: float, neighbour: RecoveryResult | None) -> RecoveryResult | None:
        for name in guesses:
            seed = neighbour if name == "neighbour" else name
            if seed is None:
                continue
            r = find_recovery(
                sign * magnitude, body=body, limits=search.limits, ranges=ranges, mu=mu,
                horizon=search.recovery_time, knots=search.knots, guess=seed, solver=search.solver,
                iterations=search.iterations, **solve,
            )  # fmt: skip
            attempts.append(r)
            if r.found:
                return r
            if not r.solver:  # rejected before solving (e.g. joint ranges): no guess can help
                return None
        return None

    def done(recovered: float, not_found: float, best: RecoveryResult | None) -> EdgeResult:
        return EdgeResult(side, sign * recovered, sign * not_found, tol, tuple(attempts), best)

    best = attempt(search.inner, None)
    if best is None:
        return done(math.nan, search.inner, None)
    far = attempt(search.outer, best)
    if far is not None:
        return done(search.outer, math.nan, far)
    lo, hi = search.inner, search.outer
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        r = attempt(mid, best)
        if r is not None:
            lo, best = mid, r
        else:
            hi = mid
    return done(lo, hi, best)
