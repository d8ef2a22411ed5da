"""A certified region of attraction of Case 1's sampled-data loop: V(z) = z' P z <= rho.

The loop is ``analysis.roa_model``'s: z the scaled deviation (plant state and
the ankle PID's integral) on the unit box B, z' = F(z) + G(z) du with du the
zero-order hold's change of the held inputs u = (tau1, tau2, e). F and G are
Taylor models (``analysis.roa_taylor``): polynomials of degree N plus
remainders bounded by e m^(N+1), m = max_i |z_i|. The certificate is:

1. V from the linearization: A' P + P A = -I, A = dF/dz at 0 (Drake's
   RealContinuousLyapunovEquation).
2. The hold. Within a period, |du_j(t)| <= eta_j m(z(t)) with
   eta = beta / (1 - delta), beta = h (I - h Gamma)^-1 c and
   delta = h (a + g . beta): c_j bounds u_j's rate along F per unit m, Gamma
   its change per unit du, a bounds |F| per unit m, g bounds |G|, all over B
   (``zoh_bounds``). The set must then lie in {m <= 1 - delta}, so that a
   period started in it stays in B.
3. Decrease, by sums of squares in (z, w), w standing for du: with the
   polynomial parts F_P and G(0),

       -(2 z'P F_P(z) + 2 z'P G(0) diag(eta) w) - C_F (z'z)^2 - C_G m_S z'z - eps z'z
           - lambda(z, w) (rho - z'P z) - sum_j mu_j(z, w) (z'z - w_j^2)   is SOS,

   lambda, mu_j SOS, w the hold's change in units of eta (|w_j| <= m <= |z|).
   C_F = 2 sum_i e_i |P_i|_1 bounds 2 z'P (F - F_P) by
   C_F m^(N+2) <= C_F (z'z)^2 (N >= 2, m <= 1); C_G = 2 sum_ij |P_i|_1 g1_ij eta_j
   bounds 2 z'P (G - G(0)) w by C_G m^3 <= C_G m_S z'z, with m_S the set's
   largest |z_i|. So dV/dt <= -eps z'z on the set for every admissible hold,
   the set is invariant and V decays at least at rate eps / lambda_max(P).
4. The limits. Every quantity of ``roa_model.constraint_models`` is bounded
   below on the ellipsoid: its value at 0, minus sqrt(rho L'P^-1 L) for its
   linear part L, minus |c_a| m_S^|a| for each higher term and e m_S^(N+1);
   the verdict's margins with the held input lose sup|d/du_j| eta_j m_S more.
   rho is the largest level (by bisection) at which the SOS program is
   feasible and every bound is >= 0.

What this covers and what it does not is in docs/roa_certificate.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RealContinuousLyapunovEquation
from pydrake.solvers import ClarabelSolver, MathematicalProgram, ScsSolver, SolverInterface
from pydrake.symbolic import Monomial, Polynomial, Variables

from logbalance.analysis.roa_model import N_INPUTS, N_STATES, Case1Models, case1_models
from logbalance.analysis.roa_taylor import TaylorModel
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: Default half-widths of the box B: theta, alpha, beta [rad], rates [rad/s], integral [rad s].
DEFAULT_SCALES = (0.25, 0.04, 0.05, 2.0, 0.4, 0.5, 0.08)


@dataclass(frozen=True)
class ZohBounds:
    """The hold's constants of step 2 (module docstring), in the scaled coordinates.

    Attributes
    ----------
    flow_slope : float
        a: |F(z)|_inf <= a m(z) on B [1/s].
    input_gain : array (3,)
        g_l = max_i sup_B |G_il|.
    rate_slope : array (3,)
        c_j: |du_j/dt along F| <= c_j m(z).
    rate_map : array (3, 3)
        Gamma_jl = sup_B |d(du_j/dt)/d du_l| [1/s].
    delta : float
        The relative motion of m over a period, < 1.
    eta : array (3,)
        |du_j| <= eta_j m(z(t)) [units of u].
    """

    flow_slope: float
    input_gain: np.ndarray
    rate_slope: np.ndarray
    rate_map: np.ndarray
    delta: float
    eta: np.ndarray


@dataclass(frozen=True)
class Certificate:
    """V(x, I) = z' P z <= rho with (x - x_eq, I) = T z, and how it was proved.

    Attributes
    ----------
    P : array (7, 7)
        V's matrix in the scaled coordinates.
    rho : float
        The certified level; 0 if none was found.
    transform : array (7, 7)
        T [rad, rad/s, rad s per unit z]; the Taylor models hold on |z_i| <= 1.
    equilibrium : array (6,)
        x_eq [rad, rad/s].
    decay_rate : float
        dV/dt <= -decay_rate V on the set [1/s].
    degree : int
        The Taylor models' degree N.
    zoh : ZohBounds
        The hold's bounds.
    limiting : str
        What set rho: "sos", "box" or the name of the binding limit.
    margins : dict of str to float
        Each limit's certified lower bound on the set at rho.
    solver : str
        The SOS solver's name.
    solve_time : float
        Wall time of the certification [s].
    attempts : list of tuple
        (rho, SOS feasible, solver status) of every level tried.
    covers : tuple of str
        What the certificate covers (docs/roa_certificate.md).
    hold : bool
        Whether it covers the zero-order hold (the sampled-data loop) or only the continuous loop.
    """

    P: np.ndarray
    rho: float
    transform: np.ndarray
    equilibrium: np.ndarray
    decay_rate: float
    degree: int
    zoh: ZohBounds
    limiting: str
    margins: dict
    solver: str
    solve_time: float
    attempts: list = field(default_factory=list)
    covers: tuple = ()
    hold: bool = True

    def scaled(self, x: np.ndarray, integral: np.ndarray | float = 0.0) -> np.ndarray:
        """z (N, 7) of plant states and integrals.

        Parameters
        ----------
        x : array (N, 6)
            Plant states [rad, rad/s].
        integral : array (N,) or float
            The ankle PID's integral [rad s].
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        i = np.broadcast_to(np.asarray(integral, dtype=float), (len(x),))
        return np.linalg.solve(self.transform, np.column_stack([x - self.equilibrium, i]).T).T

    def value(self, x: np.ndarray, integral: np.ndarray | float = 0.0) -> np.ndarray:
        """V (N,) at plant states and integrals.

        Parameters
        ----------
        x : array (N, 6)
            Plant states [rad, rad/s].
        integral : array (N,) or float
            The ankle PID's integral [rad s].
        """
        z = self.scaled(x, integral)
        return np.einsum("ni,ij,nj->n", z, self.P, z)

    def value_without_integral(self, x: np.ndarray) -> np.ndarray:
        """min over I of V(x, I) (N,): a lower bound of V when the integral is not known.

        Parameters
        ----------
        x : array (N, 6)
            Plant states [rad, rad/s].
        """
        y = np.column_stack([np.atleast_2d(x) - self.equilibrium, np.zeros(len(np.atleast_2d(x)))])
        t_inv = np.linalg.inv(self.transform)
        p = t_inv.T @ self.P @ t_inv  # V in the physical coordinates
        schur = p[:6, :6] - np.outer(p[:6, 6], p[6, :6]) / p[6, 6]
        return np.einsum("ni,ij,nj->n", y[:, :6], schur, y[:, :6])

    @property
    def set_extent(self) -> np.ndarray:
        """(7,) the largest |z_i| on the set: sqrt(rho (P^-1)_ii)."""
        return np.sqrt(self.rho * np.diag(np.linalg.inv(self.P)))


#: What the certificate covers, for the Certificate and the report.
COVERS = (
    "Case 1's nonlinear plant (plants.dynamics) and law on the set, enclosed by Taylor models "
    "with remainders",
    "the 1 kHz zero-order hold of the torques and of the ankle PID's discrete integral, by a bound "
    "on the held inputs' change within a period",
    "the ankle PID's integral as a state",
    "the clip of theta_des, the ankle-range bound, the contact floor, the integral limit, the "
    "safety filter's contact and joint rows and the torque bounds: each shown inactive on the set",
    "the supervisor's Case 1 band (never left) and the verdict's friction, normal force, torque, "
    "joint-range and contact-on-foot limits at every sample, with the held torque",
)
#: What a certificate of the continuous-time loop (hold=False) covers: not the hold.
CONTINUOUS_COVERS = (
    "Case 1's nonlinear plant (plants.dynamics) and law on the set, enclosed by Taylor models "
    "with remainders, with the law applied continuously (no zero-order hold: NOT the 1 kHz loop)",
    "the ankle PID's integral as a continuous state",
    "the clip of theta_des, the ankle-range bound, the contact floor, the integral limit, the "
    "safety filter's contact and joint rows and the torque bounds: each shown inactive on the set",
    "the supervisor's Case 1 band and the verdict's friction, normal force, torque, joint-range "
    "and contact-on-foot limits, at the present state and torque",
)


def _gram_sos(prog: MathematicalProgram, basis: np.ndarray):
    """A new SOS quadratic form in the variables ``basis`` (a multiplier)."""
    return prog.NewSosPolynomial(np.array([Monomial(v) for v in basis]))[0]


def _polynomial(tm: TaylorModel, z: np.ndarray):
    expr = 0
    for coef, exps in zip(tm.c, tm.basis.exponents, strict=True):
        if coef != 0.0:
            term = coef
            for var, k in zip(z, exps, strict=True):
                if k:
                    term = term * var**k
            expr = expr + term
    return expr


def zoh_bounds(models: Case1Models, period: float) -> ZohBounds:
    """Step 2's constants for the control period h [s] (module docstring).

    Parameters
    ----------
    models : Case1Models
        The loop on its box.
    period : float
        h [s].
    """
    a = max(f.slope_bound() + abs(f.value) for f in models.flow)
    g = np.array([max(models.input_map[i, j].sup() for i in range(N_STATES)) for j in range(N_INPUTS)])
    c = np.array([r.slope_bound() + abs(r.value) for r in models.law_rate])
    gamma = np.array([[models.law_rate_map[j, k].sup() for k in range(N_INPUTS)] for j in range(N_INPUTS)])
    inner = np.eye(N_INPUTS) - period * gamma
    if np.max(np.abs(np.linalg.eigvals(period * gamma))) >= 1.0:
        raise ValueError("zoh_bounds: h Gamma has spectral radius >= 1; the hold cannot be bounded")
    beta = period * np.linalg.solve(inner, c)
    delta = period * (a + g @ beta)
    if delta >= 1.0:
        raise ValueError(f"zoh_bounds: delta = {delta:.3g} >= 1 on this box")
    return ZohBounds(a, g, c, gamma, float(delta), beta / (1.0 - delta))


def limit_bounds(models: Case1Models, p: np.ndarray, rho: float, eta: np.ndarray) -> dict[str, float]:
    """Each limit's lower bound on {z'P z <= rho} (step 4 of the module docstring).

    Parameters
    ----------
    models : Case1Models
        The loop and its limits.
    p : array (7, 7)
        V's matrix.
    rho : float
        The level.
    eta : array (3,)
        The hold's bound per unit m.
    """
    p_inv = np.linalg.inv(p)
    extent = float(np.sqrt(rho * np.max(np.diag(p_inv))))
    degree = models.basis.degree

    def lower(tm: TaylorModel) -> float:
        lin = tm.linear()
        higher = tm.basis.degrees >= 2
        rest = float((np.abs(tm.c[higher]) * extent ** tm.basis.degrees[higher]).sum())
        return tm.value - float(np.sqrt(rho * lin @ p_inv @ lin)) - rest - tm.e * extent ** (degree + 1)

    out = {name: lower(tm) for name, tm in models.constraints.items()}
    for name, (margin, slopes) in models.held.items():
        loss = sum(s.sup() * eta[j] * extent for j, s in enumerate(slopes))
        out[f"held_{name}"] = lower(margin) - loss
    return out


def sos_decrease(
    models: Case1Models,
    p: np.ndarray,
    rho: float,
    eta: np.ndarray,
    eps: float,
    solver: SolverInterface,
) -> tuple[bool, str]:
    """Whether step 3's program is feasible at level rho: (feasible, solver status).

    Parameters
    ----------
    models : Case1Models
        The loop.
    p : array (7, 7)
        V's matrix.
    rho : float
        The level.
    eta : array (3,)
        The hold's bound per unit m.
    eps : float
        The required decrease: dV/dt <= -eps z'z.
    solver : SolverInterface
        An SDP solver.
    """
    prog = MathematicalProgram()
    z = prog.NewIndeterminates(N_STATES, "z")
    held = bool(np.any(eta > 0))  # without the hold's bound the program has no w
    w = prog.NewIndeterminates(N_INPUTS, "w") if held else np.zeros(0, dtype=object)
    zw = np.concatenate([z, w])
    ind = Variables(zw)

    def poly(expr) -> Polynomial:
        return Polynomial(expr, ind)

    zz = poly(z @ z)
    pz = p @ z
    g0 = np.vectorize(lambda tm: tm.value, otypes=[float])(models.input_map)
    # w_j = eta_j w~_j with |w~_j| <= m: the program in w~, whose entries are of order one.
    vdot = poly(2 * pz @ (g0 @ (eta * w))) if held else poly(0 * z[0])
    for i in range(N_STATES):
        vdot += poly(2 * pz[i]) * poly(_polynomial(models.flow[i], z))
    row_l1 = np.abs(p).sum(axis=1)
    c_f = 2.0 * sum(row_l1[i] * models.flow[i].e for i in range(N_STATES))
    g1 = np.vectorize(lambda tm: tm.slope_bound(), otypes=[float])(models.input_map)
    c_g = 2.0 * float(row_l1 @ g1 @ eta)
    extent = float(np.sqrt(rho * np.max(np.diag(np.linalg.inv(p)))))
    lam = _gram_sos(prog, zw)
    with_constant = np.array([Monomial(), *(Monomial(v) for v in zw)])
    # m^(N+2) <= m_S^(N-2) m^4 <= m_S^(N-2) (z'z)^2 on the set (N >= 2).
    c_f *= extent ** (models.basis.degree - 2)
    total = -vdot - c_f * zz * zz - (c_g * extent + eps) * zz - lam * poly(rho - z @ pz)
    for j in range(N_INPUTS if held else 0):
        mu = prog.NewSosPolynomial(with_constant)[0]
        total -= mu * poly(z @ z - w[j] ** 2)
    prog.AddSosConstraint(total)
    result = solver.Solve(prog)
    return bool(result.is_success()), str(result.get_solution_result()).split(".")[-1]


def lyapunov_shape(
    body: BodyParams = BodyParams(),
    params: ControllerParams = ControllerParams(),
    scales: tuple[float, ...] = DEFAULT_SCALES,
) -> tuple[np.ndarray, np.ndarray]:
    """(A_y, P_y): the loop's linearization in y = (x - x_eq, I) / scales, and A_y' P_y + P_y A_y = -I.

    Parameters
    ----------
    body : BodyParams
        The body.
    params : ControllerParams
        The controller.
    scales : tuple of 7 floats
        The normalization of Q = I [rad, rad, rad, rad/s, rad/s, rad/s, rad s].
    """
    tiny = case1_models(1e-3 * np.diag(scales), body, params, 2)
    a = np.array([f.linear() for f in tiny.flow])
    p = RealContinuousLyapunovEquation(a, np.eye(N_STATES))
    return a, 0.5 * (p + p.T)


def certify_case1(
    *,
    body: BodyParams = BodyParams(),
    params: ControllerParams = ControllerParams(),
    scales: tuple[float, ...] = DEFAULT_SCALES,
    radius: float = 1.0,
    degree: int = 2,
    eps: float = 0.1,
    bisection_steps: int = 10,
    solver: str = "Clarabel",
    hold: bool = True,
) -> Certificate:
    """The certificate of the module docstring for Case 1.

    V = y' P_y y with y = (x - x_eq, I) / scales and P_y from ``lyapunov_shape``. The
    Taylor models hold on the box |z_i| <= 1 with y = radius P_y^(-1/2) z, so V = radius^2 z'z
    and the box holds the level sets up to V = radius^2.

    Parameters
    ----------
    body : BodyParams
        The body.
    params : ControllerParams
        The controller (Case 1's gains, the PID, the filters' limits).
    scales : tuple of 7 floats
        The normalization of V's Q = I [rad, rad, rad, rad/s, rad/s, rad/s, rad s].
    radius : float
        The box's size in units of sqrt(V), > 0.
    degree : int
        The Taylor models' degree N >= 2.
    eps : float
        The required decrease as a share of the linear loop's, in (0, 1): dV/dt <= -eps
        lambda_min(P_y^-1) V.
    bisection_steps : int
        Bisection steps on rho.
    solver : str
        "Clarabel" or "SCS".
    hold : bool
        Prove the decrease for every admissible hold (the sampled-data loop, step 2); False
        proves it for the continuous-time loop only (eta = 0), which does not cover the hold.
    """
    start = time.perf_counter()
    if degree < 2:
        raise ValueError("certify_case1: degree must be >= 2 (the remainder bound uses m^4 <= (z'z)^2)")
    sdp = {"Clarabel": ClarabelSolver, "SCS": ScsSolver}[solver]()
    _, p_y = lyapunov_shape(body, params, scales)
    w, u = np.linalg.eigh(p_y)
    transform = np.diag(scales) @ (u @ np.diag(w**-0.5) @ u.T) * radius
    p = np.eye(N_STATES)  # V / radius^2 in z: the programs are solved in units of radius^2
    lam_min = 1.0 / float(np.max(w))  # the linear loop's dV/dt <= -lam_min V
    models = case1_models(transform, body, params, degree)
    zoh = zoh_bounds(models, params.control_period)
    eta = zoh.eta if hold else np.zeros(N_INPUTS)
    rho_box = (1.0 - zoh.delta) ** 2 if hold else 1.0
    attempts: list[tuple[float, bool, str]] = []

    def admissible(rho: float) -> tuple[bool, str]:
        margins = limit_bounds(models, p, rho, eta)
        worst = min(margins, key=margins.get)
        if margins[worst] < 0.0:
            attempts.append((rho, False, f"limit {worst}"))
            return False, worst
        ok, status = sos_decrease(models, p, rho, eta, eps * lam_min, sdp)
        attempts.append((rho, ok, status))
        return ok, "sos"

    lo, hi, limiting = 0.0, rho_box, "box"
    ok, why = admissible(hi)
    if ok:
        lo = hi
    else:
        limiting = why
        for _ in range(bisection_steps):
            mid = 0.5 * (lo + hi)
            ok, why = admissible(mid)
            if ok:
                lo = mid
            else:
                hi, limiting = mid, why
    eq = dynamics.equilibrium(body).state
    margins = limit_bounds(models, p, lo, eta) if lo > 0 else {}
    return Certificate(
        P=p * radius**2,
        rho=lo * radius**2,
        transform=transform,
        equilibrium=eq,
        decay_rate=eps * lam_min,
        degree=degree,
        zoh=zoh,
        limiting=limiting,
        margins=margins,
        solver=sdp.solver_id().name(),
        solve_time=time.perf_counter() - start,
        attempts=attempts,
        covers=COVERS if hold else CONTINUOUS_COVERS,
        hold=hold,
    )
