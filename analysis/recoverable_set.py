"""The physically recoverable set of leans, by trajectory optimization.

For a start state x0 (a rigid lean about the ankle at rest,
``plants.initial_conditions.rigid_lean``, the family of the IC sweep) the
question is whether SOME torque history within human limits brings the body
back to the equilibrium of ``plants.dynamics`` at rest. It is answered by
direct collocation: a MathematicalProgram over knots and segment midpoints,
solved by SNOPT (or Ipopt), both shipped with pydrake.

Transcription (Hermite-Simpson, separated form; the physics is
``plants.dynamics`` and nothing else). At every knot and midpoint j the
variables are the state x_j = (q_j, v_j) [rad, rad/s] and the accelerations
a_j [rad/s^2]; the torques u [N m] are variables at the knots and a
first-order hold between them. They are tied by the equations of motion in
inverse form,

    M(q_j) a_j + c(q_j, v_j) + g(q_j) - B u_j = 0,

so no 3x3 inverse enters the gradients. With f = (v, a) and h_k the length of
segment k -> k+1 with midpoint c, the linear defects are

    x_c = (x_k + x_k+1) / 2 + h_k (f_k - f_k+1) / 8
    x_k+1 - x_k = h_k (f_k + 4 f_c + f_k+1) / 6,   with u_c = (u_k + u_k+1) / 2.

At every point: the log's normal force F_n >= 0 and |F_t| <= mu F_n (from
``dynamics.contact_force``), the torque limits, the foot tilt and the joint
ranges (``plants.human_limits``). The first knot is x0; the last is the
equilibrium at rest (angles, rates and accelerations within a small box).

The nonlinear constraints are numeric: one small Python constraint per point,
evaluated by Drake with AutoDiffXd, whose gradients are exact. Symbolic
expressions per knot would take minutes to build (shared/paper/NOTES.md).

Near the edge of the recoverable set the optimizer drives the body hard and,
on a coarse grid, exploits the transcription's error: a 31-knot solution at
the edge re-simulated segment by segment missed its next knot by 0.2 rad and
4 rad/s, and put the forward edge at 12.7 cm instead of 11.6. So a solution
counts only once every segment, re-integrated from its knot, lands on the
next knot within ``replay_tol``; until then the segments that miss are
halved and the program re-solved from the previous solution (mesh
refinement; Hermite-Simpson's local error falls like h^5).

A lean for which the solver finds no trajectory is reported "not found",
which is not a proof that none exists: the program is non-convex.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import HUMAN, JointRanges, TorqueLimits, joint_range_violation
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.validity import ValidityLimits

_NO_HIP_FORCE = np.zeros(2)
#: Unit of the program's acceleration variables [rad/s^2]: near-edge recoveries reach tens.
ACCEL_SCALE = 10.0
#: Initial guesses ``find_edge`` tries, in order: the nearest recovered point's
#: trajectory first (it recovers leans near the edge that the straight-line
#: guesses miss), then states interpolated linearly to the equilibrium with the
#: equilibrium torques, then with zero torques.
GUESSES = ("neighbour", "linear_equilibrium_torque", "linear_zero_torque")


# --------------------------------------------------------------- results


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
        Wall time of all solves [s] (building each program adds ~0.1 s).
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


# --------------------------------------------------------------- transcription


def _scales(body: BodyParams, limits: TorqueLimits) -> tuple[float, float, np.ndarray]:
    """Scales: torque residual [N m], force [N], torque variables (2,) [N m]."""
    weight = body.total_mass * body.g
    return weight * body.l1, weight, np.maximum(np.abs(limits.lower), limits.upper)


def _point_constraint(body: BodyParams, limits: TorqueLimits, mu: float):
    """The equations of motion and contact conditions at a knot, and at a midpoint.

    z = [q (3), v (3), w (2), b (3)] with torques u = w * u_scale and
    accelerations q'' = b * ACCEL_SCALE, so that every variable is of order
    one, as SNOPT's relative tolerances assume; a midpoint has no torque
    variables of its own (the first-order hold makes them the knots' mean, and
    separate bounded variables would make active bounds linearly dependent
    whenever a torque saturates). Each returns
    the scaled inverse-dynamics residual (3, == 0) and F_n, mu F_n - F_t,
    mu F_n + F_t over the body weight (3, >= 0). Works on floats and on
    AutoDiffXd, which gives the solver exact gradients.
    """
    torque_scale, force_scale, u_scale = _scales(body, limits)

    def physics(q: np.ndarray, v: np.ndarray, u: np.ndarray, a: np.ndarray) -> np.ndarray:
        residual = (
            dynamics.mass_matrix(q, body).dot(a)
            + dynamics.bias(q, v, body)
            - dynamics.generalized_force(q, u, _NO_HIP_FORCE, body)
        )
        f_n, f_t = rc.split_contact_force(dynamics.contact_force(q, v, a, _NO_HIP_FORCE, body), q[0])
        return np.array(
            [
                *(residual / torque_scale),
                f_n / force_scale,
                (mu * f_n - f_t) / force_scale,
                (mu * f_n + f_t) / force_scale,
            ]
        )

    def evaluate(z: np.ndarray) -> np.ndarray:
        q, v, u, a = z[0:3], z[3:6], z[6:8] * u_scale, z[8:11] * ACCEL_SCALE
        return physics(q, v, u, a)

    def evaluate_midpoint(z: np.ndarray) -> np.ndarray:
        # z = [q, v, w_k, w_k+1, b]: the held torque at a midpoint is the knots' mean.
        q, v, u, a = z[0:3], z[3:6], 0.5 * (z[6:8] + z[8:10]) * u_scale, z[10:13] * ACCEL_SCALE
        return physics(q, v, u, a)

    return evaluate, evaluate_midpoint


def _hermite_simpson_matrices(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear defects over one segment's blocks [x_k, a_k, x_c, a_c, x_k+1, a_k+1] (27 vars).

    Returns (interpolation rows (6, 27), quadrature rows (6, 27)), both == 0.
    """
    pick_x = np.hstack([np.eye(6), np.zeros((6, 3))])  # block (x, a) -> x
    pick_f = np.hstack([np.zeros((6, 3)), np.diag([1.0] * 3 + [ACCEL_SCALE] * 3)])  # (x, b) -> (v, a)
    interp = np.hstack([-pick_x / 2 - h / 8 * pick_f, pick_x, -pick_x / 2 + h / 8 * pick_f])
    quad = np.hstack([-pick_x - h / 6 * pick_f, -4 * h / 6 * pick_f, pick_x - h / 6 * pick_f])
    return interp, quad


@dataclass
class _Transcription:
    prog: MathematicalProgram
    x: np.ndarray  # (P, 6) variables at the P = 2N - 1 points; knots at even rows
    w: np.ndarray  # (N, 2) torques at the knots over their scale
    a: np.ndarray  # (P, 3) accelerations over ACCEL_SCALE
    u_scale: np.ndarray  # (2,) [N m]


def _transcribe(
    x0: np.ndarray,
    t: np.ndarray,
    body: BodyParams,
    limits: TorqueLimits,
    ranges: JointRanges,
    terminal_tol: float,
    mu: float,
) -> _Transcription:
    n_pts = 2 * len(t) - 1
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n_pts, 6, "x")
    w = prog.NewContinuousVariables(len(t), 2, "w")
    a = prog.NewContinuousVariables(n_pts, 3, "a")
    eq = dynamics.equilibrium(body)
    _, _, u_scale = _scales(body, limits)
    point, midpoint = _point_constraint(body, limits, mu)
    point_ub = np.array([0.0, 0.0, 0.0, np.inf, np.inf, np.inf])
    range_a, range_ub = ranges.linear_bounds()
    step = np.hstack([-np.eye(2), np.eye(2)])

    for j in range(n_pts):
        k = j // 2
        if j % 2 == 0:
            prog.AddConstraint(point, np.zeros(6), point_ub, np.concatenate([x[j], w[k], a[j]]), f"knot[{k}]")
            prog.AddBoundingBoxConstraint(limits.lower / u_scale, limits.upper / u_scale, w[k])
        else:
            z = np.concatenate([x[j], w[k], w[k + 1], a[j]])
            prog.AddConstraint(midpoint, np.zeros(6), point_ub, z, f"midpoint[{k}]")
        prog.AddLinearConstraint(range_a, np.full(6, -np.inf), range_ub, x[j, :3])
    for k, h in enumerate(np.diff(t)):
        j = 2 * k
        interp, quad = _hermite_simpson_matrices(h)
        blocks = np.concatenate([x[j], a[j], x[j + 1], a[j + 1], x[j + 2], a[j + 2]])
        prog.AddLinearEqualityConstraint(interp, np.zeros(6), blocks)
        prog.AddLinearEqualityConstraint(quad, np.zeros(6), blocks)
        rate = limits.rate_max * h / u_scale
        if np.any(np.isfinite(rate)):
            prog.AddLinearConstraint(step, -rate, rate, np.concatenate([w[k], w[k + 1]]))
    prog.AddBoundingBoxConstraint(x0, x0, x[0])
    box = np.full(6, terminal_tol)
    prog.AddBoundingBoxConstraint(eq.state - box, eq.state + box, x[-1])
    prog.AddBoundingBoxConstraint(-box[:3] / ACCEL_SCALE, box[:3] / ACCEL_SCALE, a[-1])
    return _Transcription(prog=prog, x=x, w=w, a=a, u_scale=u_scale)


# --------------------------------------------------------------- guesses and checks


def _xdot(x: np.ndarray, u: np.ndarray, body: BodyParams) -> np.ndarray:
    """x' = (v, q'') [rad/s, rad/s^2] for batches x (..., 6), u (..., 2)."""
    return np.concatenate([x[..., 3:], dynamics.forward_dynamics(x[..., :3], x[..., 3:], u, 0 * u, body)], -1)


def _hermite_midpoints(
    t: np.ndarray, x: np.ndarray, u: np.ndarray, body: BodyParams
) -> tuple[np.ndarray, ...]:
    """(x_c, u_c, f): Hermite midpoint states and held torques of each segment, and x' at the knots."""
    h = np.diff(t)[:, None]
    with np.errstate(all="ignore"):  # a poor guess may hold non-finite values; the solver copes
        f = _xdot(x, u, body)
    return 0.5 * (x[:-1] + x[1:]) + h / 8 * (f[:-1] - f[1:]), 0.5 * (u[:-1] + u[1:]), f


def _interleave(knots: np.ndarray, mids: np.ndarray) -> np.ndarray:
    out = np.empty((2 * len(knots) - 1, *knots.shape[1:]))
    out[0::2], out[1::2] = knots, mids
    return out


def _guess_knots(
    guess: str | RecoveryResult, x0: np.ndarray, body: BodyParams, horizon: float, knots: int
) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(name, t (N,), x (N, 6), u (N, 2)) of an initial guess."""
    eq = dynamics.equilibrium(body)
    if isinstance(guess, RecoveryResult):
        if guess.x.size == 0:
            raise ValueError("guess: a RecoveryResult without a trajectory cannot seed a solve")
        # Keep the neighbour's (refined) grid when it spans the same horizon; else resample.
        t = guess.t if guess.horizon == horizon else np.linspace(0.0, horizon, knots)
        s, s_old = t / horizon, guess.t / guess.horizon
        x = np.array([np.interp(s, s_old, guess.x[:, i]) for i in range(6)]).T
        u = np.array([np.interp(s, s_old, guess.u[:, i]) for i in range(2)]).T
        x[0] = x0
        return f"neighbour({guess.com_x0:+.5f})", t, x, u
    if guess not in GUESSES[1:]:
        raise ValueError(f"guess = {guess!r}: must be one of {GUESSES[1:]} or a RecoveryResult")
    t = np.linspace(0.0, horizon, knots)
    s = (t / horizon)[:, None]
    u = np.tile(eq.tau if guess == "linear_equilibrium_torque" else np.zeros(2), (knots, 1))
    return guess, t, (1 - s) * x0 + s * eq.state, u


def collocation_defect(t: np.ndarray, x: np.ndarray, u: np.ndarray, body: BodyParams) -> np.ndarray:
    """Hermite-Simpson defects of a knot trajectory under ``dynamics.forward_dynamics``, (N - 1, 6).

    Segment k's defect is x_k+1 - x_k - h_k (f_k + 4 f_c + f_k+1) / 6 [rad, rad/s]
    with f = (v, q'') at the knots and at the Hermite midpoint state under the
    held torque (u_k + u_k+1) / 2. It is zero, to the solver's tolerance, for a
    solution of the program, and so checks the program's acceleration
    variables against the explicit forward dynamics. It does not measure the
    discretization error; ``segment_replay_error`` does.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Knot times [s], increasing.
    x, u : numpy.ndarray, shapes (N, 6) and (N, 2)
        Knot states [rad, rad/s] and torques [N m].
    body : BodyParams
        The body.
    """
    xc, uc, f = _hermite_midpoints(t, x, u, body)
    return x[1:] - x[:-1] - np.diff(t)[:, None] / 6 * (f[:-1] + 4 * _xdot(xc, uc, body) + f[1:])


def segment_replay_error(
    t: np.ndarray, x: np.ndarray, u: np.ndarray, body: BodyParams, max_step: float = 5e-4
) -> np.ndarray:
    """|x(t_k+1) - x_k+1| [rad, rad/s] with each segment re-integrated from x_k, shape (N - 1, 6).

    Classical RK4 on ``dynamics.forward_dynamics`` under the first-order-hold
    torques, all segments at once as a batch, with steps of at most max_step
    [s] (its own error is then below 1e-9 here). What remains is the
    transcription's local error.

    Parameters
    ----------
    t, x, u : numpy.ndarray
        Knot times (N,) [s], states (N, 6) [rad, rad/s] and torques (N, 2) [N m].
    body : BodyParams
        The body.
    max_step : float
        Largest RK4 step [s].
    """
    h = np.diff(t)
    n = max(1, math.ceil(h.max() / max_step))
    dt = (h / n)[:, None]
    u0, du = u[:-1], u[1:] - u[:-1]
    y = x[:-1].copy()
    with np.errstate(all="ignore"):
        for i in range(n):
            s0, s1 = i / n, (i + 0.5) / n
            k1 = _xdot(y, u0 + s0 * du, body)
            k2 = _xdot(y + 0.5 * dt * k1, u0 + s1 * du, body)
            k3 = _xdot(y + 0.5 * dt * k2, u0 + s1 * du, body)
            k4 = _xdot(y + dt * k3, u0 + (i + 1) / n * du, body)
            y += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.nan_to_num(np.abs(y - x[1:]), nan=np.inf)


def constraint_violations(
    x: np.ndarray,
    u: np.ndarray,
    body: BodyParams,
    limits: TorqueLimits,
    ranges: JointRanges,
    terminal_tol: float,
    mu: float = ValidityLimits.mu,
) -> dict[str, float]:
    """Largest violation of each constraint over the given points (0 if none), in scaled units.

    Angles in rad, torques over their scale, forces over the body weight;
    contact forces from ``dynamics.contact_outputs`` (the explicit dynamics).

    Parameters
    ----------
    x, u : numpy.ndarray
        States (P, 6) [rad, rad/s] and torques (P, 2) [N m]; the last row is
        the terminal state.
    body, limits, ranges
        The body, the torque limits and the joint ranges.
    terminal_tol : float
        Half-width [rad, rad/s] of the terminal box about the equilibrium.
    mu : float
        Friction coefficient [1] of the cone |F_t| <= mu F_n.
    """
    _, force_scale, u_scale = _scales(body, limits)
    range_a, range_ub = ranges.linear_bounds()
    contact = dynamics.contact_outputs(x[:, :3], x[:, 3:], u, np.zeros_like(u), body)
    f_n, f_t = contact[:, 0], contact[:, 1]
    eq = dynamics.equilibrium(body)
    out = {
        "torque": np.max(np.maximum(u - limits.upper, limits.lower - u) / u_scale),
        "joint_range": np.max(x[:, :3] @ range_a.T - range_ub),
        "normal_force": np.max(-f_n) / force_scale,
        "friction": np.max(np.abs(f_t) - mu * f_n) / force_scale,
        "terminal_state": np.max(np.abs(x[-1] - eq.state)) - terminal_tol,
    }
    return {k: max(float(np.nan_to_num(v, nan=np.inf)), 0.0) for k, v in out.items()}


# --------------------------------------------------------------- the solve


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
            # Relative to |x| ~ 1 (the torques are scaled): 1e-8 left defects of 1e-5 rad/s.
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
    limits: TorqueLimits = HUMAN,
    ranges: JointRanges = JointRanges(),
    mu: float = ValidityLimits.mu,
    horizon: float = 3.0,
    knots: int = 121,
    guess: str | RecoveryResult = "linear_equilibrium_torque",
    solver: Literal["snopt", "ipopt"] = "snopt",
    terminal_tol: float = 1e-3,
    iterations: int = 300,
    defect_tol: float = 1e-5,
    violation_tol: float = 1e-6,
    replay_tol: float = 1e-4,
    max_refinements: int = 4,
    solver_options: dict[str, float | int | str] | None = None,
) -> RecoveryResult:
    """Search for a torque history that brings a rigid lean back to the equilibrium at rest.

    Parameters
    ----------
    com_x0 : float
        COM_x at t = 0 [m] of the lean (``plants.initial_conditions.rigid_lean``).
    body, limits, ranges
        The body, the torque limits and the joint ranges (with the foot tilt).
    mu : float
        Friction coefficient [1]: every knot and midpoint keeps |F_t| <= mu F_n.
    horizon : float
        Duration T [s] by which the body must be at rest at the equilibrium.
    knots : int
        Knots N >= 3 of the first, uniform grid; refinement adds more. The
        default, h = 25 ms over 3 s, mostly meets ``replay_tol`` at once:
        with h = 100 ms, edge trajectories missed their next knot by 4 rad/s.
    guess : str or RecoveryResult
        "linear_equilibrium_torque" or "linear_zero_torque" (states
        interpolated linearly from x0 to the equilibrium, torques at their
        equilibrium value or zero), or a previous result (a neighbour),
        whose grid is then the first grid.
    solver : {"snopt", "ipopt"}
        Which of pydrake's nonlinear solvers. The program is a pure
        feasibility problem (no cost): SNOPT stops at the first feasible point.
    terminal_tol : float
        Half-width of the terminal box on angles [rad], rates [rad/s] and
        accelerations [rad/s^2] about the equilibrium at rest.
    iterations : int
        Major iteration limit (SNOPT) or iteration limit (Ipopt), per solve.
    defect_tol, violation_tol, replay_tol : float
        Bounds the independent checks (``collocation_defect``,
        ``constraint_violations``, ``segment_replay_error``) must meet for
        ``found``; [rad, rad/s], scaled units, [rad, rad/s]. SNOPT sometimes
        stalls (info 3 or 41) at scaled violations near 1e-7, which leaves
        defects near 1e-6: physically nil, and below the replay tolerance.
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
    x0 = rigid_lean(com_x0, body)
    common = dict(com_x0=float(com_x0), horizon=float(horizon))
    eq = dynamics.equilibrium(body)
    if not limits.admits(eq.tau):
        return _not_run(common, f"equilibrium torques {eq.tau} N m exceed the limits", "torque")
    outside = str(joint_range_violation(x0[:3], ranges))
    if outside:
        return _not_run(common, f"initial state outside joint ranges: {outside}", outside)

    guess_name, t, x, u = _guess_knots(guess, x0, body, horizon, knots)
    options = _options(solver, iterations, solver_options or {})
    resolve_options = _options(solver, iterations, (solver_options or {}) | _RESOLVE[solver])
    solve_time, refinements = 0.0, 0
    while True:
        tr = _transcribe(x0, t, body, limits, ranges, terminal_tol, mu)
        xc, uc, _ = _hermite_midpoints(t, x, u, body)
        xs, us = np.nan_to_num(_interleave(x, xc)), _interleave(u, uc)
        with np.errstate(all="ignore"):
            accel = np.nan_to_num(dynamics.forward_dynamics(xs[:, :3], xs[:, 3:], us, 0 * us, body))
        initial = np.zeros(tr.prog.num_vars())
        for var, val in ((tr.x, xs), (tr.w, u / tr.u_scale), (tr.a, accel / ACCEL_SCALE)):
            initial[tr.prog.FindDecisionVariableIndices(var.reshape(-1))] = val.reshape(-1)
        if refinements:
            # Re-solve for the refined program's point nearest the previous solution. As a pure
            # feasibility problem, SNOPT warm-started this close stops with info 41, and Ipopt
            # wanders off to another solution (measured: 1.9 rad away) that is coarse again.
            z = np.concatenate([tr.x.reshape(-1), tr.w.reshape(-1)])
            z0 = initial[tr.prog.FindDecisionVariableIndices(z)]
            tr.prog.AddQuadraticErrorCost(np.eye(z.size), z0, z)
        start = time.perf_counter()
        result = _solver(solver).Solve(tr.prog, initial, resolve_options if refinements else options)
        solve_time += time.perf_counter() - start
        xs, u = result.GetSolution(tr.x), result.GetSolution(tr.w) * tr.u_scale
        x, us = xs[0::2], _interleave(u, 0.5 * (u[:-1] + u[1:]))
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


# --------------------------------------------------------------- the edge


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


def find_edge(
    *,
    side: Literal["negative", "positive"],
    body: BodyParams = BodyParams(),
    limits: TorqueLimits = HUMAN,
    ranges: JointRanges = JointRanges(),
    horizon: float = 3.0,
    knots: int = 121,
    tol: float = 1e-3,
    inner: float = 0.01,
    outer: float = 0.30,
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
    side : {"negative", "positive"}
        Leaning back (COM_x < 0) or forward (COM_x > 0).
    body, limits, ranges, horizon, knots
        As for ``find_recovery``.
    tol : float
        Width [m] of the final bracket, > 0.
    inner, outer : float
        |COM_x(0)| [m] of the bracket's ends, 0 < inner < outer.
    guesses : tuple of str
        Names from ``GUESSES``, in the order tried.
    **solve
        Further keywords for ``find_recovery`` (solver, iterations, replay_tol, ...).

    Returns
    -------
    EdgeResult
    """
    if side not in ("negative", "positive"):
        raise ValueError(f"side = {side!r}: must be 'negative' or 'positive'")
    if not 0 < inner < outer:
        raise ValueError(f"inner = {inner!r}, outer = {outer!r}: need 0 < inner < outer")
    if not tol > 0:
        raise ValueError(f"tol = {tol!r} m: must be > 0")
    if not guesses or set(guesses) - set(GUESSES):
        raise ValueError(f"guesses = {guesses!r}: choose from {GUESSES}")
    sign = -1.0 if side == "negative" else 1.0
    attempts: list[RecoveryResult] = []

    def attempt(magnitude: float, neighbour: RecoveryResult | None) -> RecoveryResult | None:
        for name in guesses:
            seed = neighbour if name == "neighbour" else name
            if seed is None:
                continue
            r = find_recovery(
                sign * magnitude, body=body, limits=limits, ranges=ranges, horizon=horizon,
                knots=knots, guess=seed, **solve,
            )  # fmt: skip
            attempts.append(r)
            if r.found:
                return r
            if not r.solver:  # rejected before solving (e.g. joint ranges): no guess can help
                return None
        return None

    def done(recovered: float, not_found: float, best: RecoveryResult | None) -> EdgeResult:
        return EdgeResult(side, sign * recovered, sign * not_found, tol, tuple(attempts), best)

    best = attempt(inner, None)
    if best is None:
        return done(math.nan, inner, None)
    far = attempt(outer, best)
    if far is not None:
        return done(outer, math.nan, far)
    lo, hi = inner, outer
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        r = attempt(mid, best)
        if r is not None:
            lo, best = mid, r
        else:
            hi = mid
    return done(lo, hi, best)
