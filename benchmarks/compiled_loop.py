"""A compiled C loop of the plant under a sampled LQR: the yardstick the study harness is measured by.

The C source is generated from ``logbalance.plants.dynamics`` itself: M(q)
and the right-hand side B tau + J1^T F_hip - c - g of Eq. (1) are evaluated
on symbolic Expressions and printed as C, so the yardstick integrates the
same equations as the harness. The C program then runs, per scenario, on one
core:

- a zero-order-held full-state LQR, tau = tau_eq - K (x - x_eq), updated
  every control period h [s] (K from Drake's LinearQuadraticRegulator on the
  plant linearized at the equilibrium, Q = I, R = 1e-2 I);
- the scenario's hip kicks [t_start, t_end [s], F_x, F_y [N]] on m1;
- one explicit third-order Runge-Kutta step (Kutta's) per period;
- the 3x3 solve for q'' by the adjugate, as ``dynamics.solve_symmetric3``.

It is a yardstick, not a dependency: it needs the machine's C compiler
(``cc``), builds into a temporary folder and is loaded with ctypes. It has no
switched controller, no filters and no fall monitor, so it bounds from below
what any implementation of the study's closed loop could cost.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.symbolic import Expression, Variable

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams

_SOURCE = r"""
#include <math.h>

static void eom(const double* x, const double* u, double* m, double* r) {
    const double x0 = x[0], x1 = x[1], x2 = x[2], x3 = x[3], x4 = x[4], x5 = x[5];
    const double u0 = u[0], u1 = u[1], f0 = u[2], f1 = u[3];
    (void)x0; (void)x1; (void)x2; (void)x3; (void)x4; (void)x5;
    (void)u0; (void)u1; (void)f0; (void)f1;
@EOM@
}

/* xdot = [v, M^-1 r] for state x (6) and input u = [tau1, tau2, F_x, F_y]. */
void derivative(const double* x, const double* u, double* xdot) {
    double m[6], r[3];
    eom(x, u, m, r);
    const double a = m[0], b = m[1], c = m[2], d = m[3], e = m[4], f = m[5];
    const double ca = d * f - e * e, cb = c * e - b * f, cc = b * e - c * d;
    const double cd = a * f - c * c, ce = b * c - a * e, cf = a * d - b * b;
    const double det = a * ca + b * cb + c * cc;
    xdot[0] = x[3]; xdot[1] = x[4]; xdot[2] = x[5];
    xdot[3] = (ca * r[0] + cb * r[1] + cc * r[2]) / det;
    xdot[4] = (cb * r[0] + cd * r[1] + ce * r[2]) / det;
    xdot[5] = (cc * r[0] + ce * r[1] + cf * r[2]) / det;
}

/* n derivatives of a batch (n, 6) of states and (n, 4) of inputs. */
void derivatives(int n, const double* x, const double* u, double* xdot) {
    for (int i = 0; i < n; ++i) derivative(x + 6 * i, u + 4 * i, xdot + 6 * i);
}

/* Simulate n scenarios for `periods` control periods of h seconds each. */
void simulate(int n, int periods, double h, const double* gain, const double* x_eq,
              const double* tau_eq, int kicks, const double* schedule, double* x) {
    for (int s = 0; s < n; ++s) {
        double* xs = x + 6 * s;
        const double* ks = schedule + 4 * kicks * s;
        for (int k = 0; k < periods; ++k) {
            const double t = k * h;
            double u[4] = {tau_eq[0], tau_eq[1], 0.0, 0.0};
            for (int i = 0; i < 2; ++i)
                for (int j = 0; j < 6; ++j) u[i] -= gain[6 * i + j] * (xs[j] - x_eq[j]);
            for (int j = 0; j < kicks; ++j)
                if (t >= ks[4 * j] && t < ks[4 * j + 1]) { u[2] += ks[4 * j + 2]; u[3] += ks[4 * j + 3]; }
            double k1[6], k2[6], k3[6], y[6];
            derivative(xs, u, k1);
            for (int j = 0; j < 6; ++j) y[j] = xs[j] + 0.5 * h * k1[j];
            derivative(y, u, k2);
            for (int j = 0; j < 6; ++j) y[j] = xs[j] + h * (2.0 * k2[j] - k1[j]);
            derivative(y, u, k3);
            for (int j = 0; j < 6; ++j) xs[j] += h * (k1[j] + 4.0 * k2[j] + k3[j]) / 6.0;
        }
    }
}
"""

_STATE = ("x0", "x1", "x2", "x3", "x4", "x5")
_INPUT = ("u0", "u1", "f0", "f1")


def c_source(body: BodyParams) -> str:
    """The C program, with M(q) (upper triangle) and the right-hand side of Eq. (1) for ``body``."""
    x = np.array([Expression(Variable(n)) for n in _STATE])
    u = np.array([Expression(Variable(n)) for n in _INPUT])
    q, v = x[:3], x[3:]
    m = dynamics.mass_matrix(q, body)
    rhs = dynamics.generalized_force(q, u[:2], u[2:], body) - dynamics.bias(q, v, body)
    upper = [m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]]
    lines = [f"    m[{i}] = {e};" for i, e in enumerate(upper)]
    lines += [f"    r[{i}] = {e};" for i, e in enumerate(rhs)]
    return _SOURCE.replace("@EOM@", "\n".join(lines).replace("abs(", "fabs("))


@dataclass(frozen=True)
class CompiledLoop:
    """The compiled yardstick: the library's path and its two entry points."""

    library: ctypes.CDLL
    body: BodyParams

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State derivatives [rad/s, rad/s^2] of n states x (n, 6) under inputs u (n, 4) = [tau, F_hip]."""
        x, u = np.ascontiguousarray(x, float), np.ascontiguousarray(u, float)
        out = np.empty_like(x)
        self.library.derivatives(len(x), _ptr(x), _ptr(u), _ptr(out))
        return out

    def simulate(
        self,
        x0: np.ndarray,
        kicks: np.ndarray,
        horizon: float,
        period: float,
        gain: np.ndarray,
        x_eq: np.ndarray,
        tau_eq: np.ndarray,
    ) -> np.ndarray:
        """Final states (n, 6) of n scenarios from x0 (n, 6) with kicks (n, K, 4), ``horizon`` [s] each.

        ``gain`` (2, 6) is the LQR's K, held every ``period`` [s] about x_eq and tau_eq [N m].
        """
        x = np.array(x0, float, order="C", copy=True)
        schedule = np.ascontiguousarray(kicks, float)
        periods = round(horizon / period)
        k = np.ascontiguousarray(gain, float)
        xe, te = np.ascontiguousarray(x_eq, float), np.ascontiguousarray(tau_eq, float)
        self.library.simulate(
            len(x), periods, period, _ptr(k), _ptr(xe), _ptr(te), schedule.shape[1], _ptr(schedule), _ptr(x)
        )
        return x


def _ptr(a: np.ndarray) -> ctypes.c_void_p:
    return a.ctypes.data_as(ctypes.c_void_p)


def compile_loop(body: BodyParams = BodyParams(), workdir: Path | None = None) -> CompiledLoop:
    """Generate, compile (``cc -O2 -shared``) and load the yardstick; a RuntimeError without a compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("compiled_loop needs a C compiler (cc or gcc) on PATH")
    folder = Path(workdir or tempfile.mkdtemp(prefix="logbalance_yardstick_"))
    source, library = folder / "loop.c", folder / "loop.so"
    source.write_text(c_source(body))
    subprocess.run(
        [compiler, "-O2", "-fPIC", "-shared", "-o", str(library), str(source), "-lm"],
        check=True,
        capture_output=True,
    )
    lib = ctypes.CDLL(str(library))
    for name in ("derivatives", "simulate"):
        getattr(lib, name).restype = None
    lib.derivatives.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 3
    lib.simulate.argtypes = (
        [ctypes.c_int, ctypes.c_int, ctypes.c_double]
        + [ctypes.c_void_p] * 3
        + [
            ctypes.c_int,
            ctypes.c_void_p,
            ctypes.c_void_p,
        ]
    )
    return CompiledLoop(lib, body)


def lqr_gain(body: BodyParams = BodyParams()) -> np.ndarray:
    """K (2, 6) of Drake's LinearQuadraticRegulator on the plant linearized at the equilibrium."""
    from pydrake.systems.controllers import LinearQuadraticRegulator

    from logbalance.plants.human_on_log import linearize_at_equilibrium

    linear = linearize_at_equilibrium(body)
    k, _ = LinearQuadraticRegulator(linear.A(), linear.B(), np.eye(6), 1e-2 * np.eye(2))
    return k
