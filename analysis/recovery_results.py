"""What the recoverable-set search returns: one attempt from a lean, and the edge on one side."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RecoveryResult:
    """One trajectory-optimization attempt from a lean; ``row()`` gives its scalars.

    Attributes
    ----------
    com_x0 : float
        COM_x at t = 0 [m].
    found : bool
        True if the trajectory passes the independent checks on the final
        grid: the Hermite-Simpson defect of ``dynamics.forward_dynamics`` is
        below ``defect_tol``, every constraint holds at every knot and
        midpoint, and every re-integrated segment lands within ``replay_tol``.
        The solver's own verdict is in ``status``.
    reason : str
        "recovered", or why not (solver status, a failed check, an initial
        state outside the joint ranges).
    solver : str
        Drake's name of the solver ("SNOPT", "Ipopt"), or "" if none was run.
    status : str
        Drake's SolutionResult name of the last solve, e.g. "kSolutionFound".
    solver_code : int
        SNOPT's info code or Ipopt's status of the last solve (-1 if none).
    guess : str
        Which initial guess started the first solve.
    horizon : float
        Duration [s].
    knots : int
        Number of knots N of the final grid.
    refinements : int
        How many times segments were halved and the program re-solved.
    solve_time : float
        Wall time of all solves [s], not counting the building of the programs.
    max_defect : float
        max |x_k+1 - x_k - h_k (f_k + 4 f_c + f_k+1) / 6| [rad, rad/s], f from
        ``dynamics.forward_dynamics`` at the knots and the Hermite midpoint.
    max_violation : float
        Largest violation of a constraint at the knots and midpoints, in the program's
        scaled units (rad; torque over its bound; force over body weight).
    worst_constraint : str
        Name of that constraint.
    max_replay_error : float
        max over segments of |x(t_k+1) - x_k+1| [rad, rad/s] when each segment
        is re-integrated from x_k (``segment_replay_error``).
    t, x, u : numpy.ndarray
        Knot times (N,) [s], states (N, 6) [rad, rad/s], torques (N, 2) [N m];
        empty if no solver ran. u is a first-order hold between knots.
    """

    com_x0: float
    found: bool
    reason: str
    solver: str
    status: str
    solver_code: int
    guess: str
    horizon: float
    knots: int
    refinements: int
    solve_time: float
    max_defect: float
    max_violation: float
    worst_constraint: str
    max_replay_error: float
    t: np.ndarray = field(repr=False)
    x: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)

    def row(self) -> dict[str, Any]:
        """The scalar fields, plus peak |tau| [N m] and the lowest foot angle [rad], as a dict."""
        out = {k: v for k, v in self.__dict__.items() if k not in ("t", "x", "u")}
        solved = self.u.size > 0
        out["peak_tau1"] = float(np.max(np.abs(self.u[:, 0]))) if solved else math.nan
        out["peak_tau2"] = float(np.max(np.abs(self.u[:, 1]))) if solved else math.nan
        out["min_theta"] = float(np.min(self.x[:, 0])) if solved else math.nan
        return out


@dataclass(frozen=True)
class EdgeResult:
    """The edge of the recoverable leans on one side, by bisection on COM_x(0).

    Attributes
    ----------
    side : str
        "negative" (leaning back, COM_x < 0) or "positive" (leaning forward).
    recovered : float
        The largest |COM_x(0)| [m] (signed) from which a trajectory was found;
        nan if not even the inner point was recovered.
    not_found : float
        The smallest |COM_x(0)| [m] (signed) beyond ``recovered`` from which
        no guess found one; nan if the outer point was recovered. Not found
        is no proof of impossibility: the edge lies at or beyond
        ``recovered``, and ``not_found`` is where the search stopped finding.
    tol : float
        Bisection tolerance [m]: |not_found - recovered| <= tol at the end.
    attempts : tuple of RecoveryResult
        Every solve in order, failures included.
    best : RecoveryResult or None
        The trajectory from ``recovered``.
    """

    side: str
    recovered: float
    not_found: float
    tol: float
    attempts: tuple[RecoveryResult, ...] = field(repr=False)
    best: RecoveryResult | None = field(repr=False)

    def rows(self) -> list[dict[str, Any]]:
        """One row per solve (``RecoveryResult.row``) with the side, for a DataFrame."""
        return [{"side": self.side, **a.row()} for a in self.attempts]

    def row(self) -> dict[str, Any]:
        """One summary row: the bracket, the solver effort and the edge trajectory's peaks."""
        best = self.best.row() if self.best else {}
        return {
            "side": self.side,
            "recovered": self.recovered,
            "not_found": self.not_found,
            "tol": self.tol,
            "solves": len(self.attempts),
            "solve_time": float(sum(a.solve_time for a in self.attempts)),
            **{k: best.get(k, math.nan) for k in ("knots", "max_replay_error", "peak_tau1", "peak_tau2")},
        }
