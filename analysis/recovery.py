"""Trajectory optimization from one lean: is there a torque history that brings it back to rest?

``find_recovery`` transcribes the problem (``analysis.collocation``), solves it
with SNOPT or Ipopt from an initial guess (``analysis.recovery_guesses``), and
accepts a solution only by the independent checks of
``analysis.trajectory_checks``. Near the edge of the recoverable set the
optimizer drives the body hard and, on a coarse grid, exploits the
transcription's error; so a solution counts only once every segment,
re-integrated from its knot, lands on the next knot within ``replay_tol``.
Until then the segments that miss are halved and the program re-solved from
the previous solution (mesh refinement; Hermite-Simpson's local error falls
like h^5).
"""

from __future__ import annotations

import math
import time
from typing import Any, Literal

import numpy as np
from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

from logbalance.analysis.collocation import ACCEL_SCALE, hermite_midpoints, interleave, transcribe
from logbalance.analysis.edge_search import EdgeSearch
from logbalance.analysis.recovery_guesses import guess_knots
from logbalance.analysis.recovery_results import RecoveryResult
from logbalance.analysis.trajectory_checks import (
    collocation_defect,
    constraint_violations,
    segment_replay_error,
)
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges, TorqueLimits, joint_range_violation
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.validity import ValidityLimits


def _solver(name: str):
    solvers = {"snopt": SnoptSolver, "ipopt": IpoptSolver}
    if name not in solvers:
        raise ValueError(f"solver = {name!r}: must be one of {sorted(solvers)}")
    solver = solvers[name]()
    if not solver.available() or not solver.enabled():
        raise RuntimeError(f"solver {name!r} is not available in this pydrake build")
    return solver


def _options(name: str, iterations: int, extra: dict[str, float | int | str]) -> SolverOptions:
    options = SolverOptions()
    sid = SnoptSolver.id() if name == "snopt" else IpoptSolver.id()
    defaults: dict[str, float | int | str] = (
        {
            "Major iterations limit": iterations,
            "Iterations limit": 100 * iterations,
            # Relative to |x| ~ 1 (the torques are scaled).
            "Major feasibility tolerance": 1e-10,
            "Major optimality tolerance": 1e-5,
        }
        if name == "snopt"
        else {"max_iter": iterations, "tol": 1e-8, "constr_viol_tol": 1e-10, "print_level": 0}
    )
    for key, value in (defaults | extra).items():
        options.SetOption(sid, key, value)
    return options


#: Options of the proximal re-solves after refinement: their cost only picks the nearest
#: feasible point, so its optimality need not be tight (feasibility stays at 1e-10).
_RESOLVE: dict[str, dict[str, float | int | str]] = {
    "snopt": {"Major optimality tolerance": 1e-3},
    "ipopt": {"warm_start_init_point": "yes", "tol": 1e-4, "acceptable_tol": 1e-3},
}


def _not_run(common: dict[str, Any], reason: str, worst: str) -> RecoveryResult:
    """A result for a lean rejected before any solve (no trajectory)."""
    return RecoveryResult(
        **common, found=False, reason=reason, solver="", status="", solver_code=-1, guess="",
        knots=0, refinements=0, solve_time=0.0, max_defect=math.nan, max_violation=math.nan,
        worst_constraint=worst, max_replay_error=math.nan, t=np.empty(0), x=np.empty((0, 6)),
        u=np.empty((0, 2)),
    )  # fmt: skip


def find_recovery(
    com_x0: float,
    *,
    body: BodyParams = BodyParams(),
    **options: Any,
) -> RecoveryResult:
    """Search for a torque history that brings a rigid lean back to the equilibrium at rest.

    The lean is ``plants.initial_conditions.rigid_lean(com_x0, body)``; everything else is
    ``find_recovery_from_state``'s.

    Parameters
    ----------
    com_x0 : float
        COM_x at t = 0 [m] of the lean.
    body : BodyParams
        The body.
    **options
        ``find_recovery_from_state``'s keyword arguments (limits, ranges, mu, horizon, knots, ...).
    """
    return find_recovery_from_state(rigid_lean(com_x0, body), body=body, com_x0=com_x0, **options)


def find_recovery_from_state(
    x0: np.ndarray,
    *,
    body: BodyParams = BodyParams(),
    com_x0: float | None = None,
    limits: TorqueLimits = EdgeSearch.limits,
    ranges: JointRanges = JointRanges(),
    mu: float = ValidityLimits.mu,
    horizon: float = EdgeSearch.recovery_time,
    knots: int = EdgeSearch.knots,
    guess: str | RecoveryResult = "linear_equilibrium_torque",
    solver: Literal["snopt", "ipopt"] = EdgeSearch.solver,
    terminal_tol: float = 1e-3,
    iterations: int = EdgeSearch.iterations,
    defect_tol: float = 1e-5,
    violation_tol: float = 1e-6,
    replay_tol: float = 1e-4,
    max_refinements: int = 4,
    solver_options: dict[str, float | int | str] | None = None,
) -> RecoveryResult:
    """Search for a torque history that brings the body from state x0 to the equilibrium at rest.

    Parameters
    ----------
    x0 : array (6,)
        The state at t = 0 [theta, alpha, beta, rates] [rad, rad/s]: a lean, or the state a
        simulated run reached (e.g. at the end of a kick).
    body : BodyParams
        The body.
    com_x0 : float or None
        The COM_x [m] recorded with the result; None: x0's own COM_x.
    limits, ranges
        The body, the torque limits and the joint ranges (with the foot tilt).
    mu : float
        Friction coefficient [1]: every knot and midpoint keeps |F_t| <= mu F_n.
    horizon : float
        Duration T [s] by which the body must be at rest at the equilibrium
        (default ``EdgeSearch.recovery_time``).
    knots : int
        Knots N >= 3 of the first, uniform grid; refinement adds more
        (default ``EdgeSearch.knots``).
    guess : str or RecoveryResult
        "linear_equilibrium_torque" or "linear_zero_torque" (states
        interpolated linearly from x0 to the equilibrium, torques at their
        equilibrium value or zero), or a previous result (a neighbour),
        whose grid is then the first grid.
    solver : {"snopt", "ipopt"}
        Which of pydrake's nonlinear solvers (default ``EdgeSearch.solver``). The program is a pure
        feasibility problem (no cost): SNOPT stops at the first feasible point.
    terminal_tol : float
        Half-width of the terminal box on angles [rad], rates [rad/s] and
        accelerations [rad/s^2] about the equilibrium at rest.
    iterations : int
        Major iteration limit (SNOPT) or iteration limit (Ipopt), per solve
        (default ``EdgeSearch.iterations``).
    defect_tol, violation_tol, replay_tol : float
        Bounds the independent checks (``collocation_defect``,
        ``constraint_violations``, ``segment_replay_error``) must meet for
        ``found``; [rad, rad/s], scaled units, [rad, rad/s].
    max_refinements : int
        How many times the segments that miss ``replay_tol`` may be halved.
    solver_options : dict, optional
        Extra options for the solver, by the solver's own names.

    Returns
    -------
    RecoveryResult
    """
    if knots < 3:
        raise ValueError(f"knots = {knots!r}: must be >= 3")
    if not horizon > 0:
        raise ValueError(f"horizon = {horizon!r} s: must be > 0")
    if ranges.foot_tilt_max >= min(body.theta_singular, *np.abs(body.theta_contact_range)):
        raise ValueError(
            f"JointRanges.foot_tilt_max = {ranges.foot_tilt_max!r} rad reaches the edge of the foot "
            f"or the singular foot angle l0 / r = {body.theta_singular!r} rad"
        )
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (6,):
        raise ValueError(f"x0 has shape {x0.shape}: expected (6,)")
    if com_x0 is None:
        com_x0 = float(dynamics.com(x0[:3], x0[3:], body)[0])
    common = dict(com_x0=float(com_x0), horizon=float(horizon))
    eq = dynamics.equilibrium(body)
    if not limits.admits(eq.tau):
        return _not_run(common, f"equilibrium torques {eq.tau} N m exceed the limits", "torque")
    outside = str(joint_range_violation(x0[:3], ranges))
    if outside:
        return _not_run(common, f"initial state outside joint ranges: {outside}", outside)

    guess_name, t, x, u = guess_knots(guess, x0, body, horizon, knots)
    options = _options(solver, iterations, solver_options or {})
    resolve_options = _options(solver, iterations, (solver_options or {}) | _RESOLVE[solver])
    solve_time, refinements = 0.0, 0
    while True:
        tr = transcribe(x0, t, body, limits, ranges, terminal_tol, mu)
        xc, uc, _ = hermite_midpoints(t, x, u, body)
        xs, us = np.nan_to_num(interleave(x, xc)), interleave(u, uc)
        with np.errstate(all="ignore"):
            accel = np.nan_to_num(dynamics.forward_dynamics(xs[:, :3], xs[:, 3:], us, 0 * us, body))
        initial = np.zeros(tr.prog.num_vars())
        for var, val in ((tr.x, xs), (tr.w, u / tr.u_scale), (tr.a, accel / ACCEL_SCALE)):
            initial[tr.prog.FindDecisionVariableIndices(var.reshape(-1))] = val.reshape(-1)
        if refinements:
            # Re-solve for the refined program's point nearest the previous solution: as a pure
            # feasibility problem a warm-started solver may stop at once or wander off to
            # another, coarse solution.
            z = np.concatenate([tr.x.reshape(-1), tr.w.reshape(-1)])
            z0 = initial[tr.prog.FindDecisionVariableIndices(z)]
            tr.prog.AddQuadraticErrorCost(np.eye(z.size), z0, z)
        start = time.perf_counter()
        result = _solver(solver).Solve(tr.prog, initial, resolve_options if refinements else options)
        solve_time += time.perf_counter() - start
        xs, u = result.GetSolution(tr.x), result.GetSolution(tr.w) * tr.u_scale
        x, us = xs[0::2], interleave(u, 0.5 * (u[:-1] + u[1:]))
        with np.errstate(all="ignore"):  # a failed solve may leave any values behind
            defect = float(np.nan_to_num(np.max(np.abs(collocation_defect(t, x, u, body))), nan=np.inf))
            # At the knots and the solution's midpoints, which the program constrains too.
            violations = constraint_violations(xs, us, body, limits, ranges, terminal_tol, mu)
            replay = segment_replay_error(t, x, u, body).max(axis=1)
        worst = max(violations, key=violations.get)
        # The trajectory, not the solver's word, decides: a proximal re-solve may stop on
        # its cost's optimality (SNOPT info 41) at a point that meets every check.
        valid = defect <= defect_tol and violations[worst] <= violation_tol
        missing = replay > replay_tol
        if not valid or not missing.any() or refinements == max_refinements:
            break
        # Halve the segments that miss: the new knots are the solution's own midpoints.
        merged = np.concatenate([t, 0.5 * (t[:-1] + t[1:])[missing]])
        order = np.argsort(merged)
        t = merged[order]
        x = np.concatenate([x, xs[1::2][missing]])[order]
        u = np.concatenate([u, us[1::2][missing]])[order]
        refinements += 1

    details = result.get_solver_details()
    code = int(details.info if result.get_solver_id() == SnoptSolver.id() else details.status)
    status = result.get_solution_result().name
    if not valid and not result.is_success():
        reason = f"solver: {status} (code {code})"
    elif not defect <= defect_tol:
        reason = f"collocation defect {defect:.2e} > {defect_tol:.0e}"
    elif not violations[worst] <= violation_tol:
        reason = f"constraint {worst} violated by {violations[worst]:.2e}"
    elif missing.any():
        reason = f"replay error {replay.max():.2e} > {replay_tol:.0e} after {refinements} refinements"
    else:
        reason = "recovered"
    return RecoveryResult(
        **common, found=reason == "recovered", reason=reason, solver=result.get_solver_id().name(),
        status=status, solver_code=code, guess=guess_name, knots=len(t), refinements=refinements,
        solve_time=solve_time, max_defect=defect, max_violation=violations[worst],
        worst_constraint=worst, max_replay_error=float(replay.max()), t=t, x=x, u=u,
    )  # fmt: skip
