"""The certificate checked by simulation: states sampled in {V <= rho}, run in the real sampled loop.

Each state is simulated by the project's batched simulator
(``systems.loop.simulation.BatchSimulator``: the nonlinear plant, the whole
switched controller at 1 kHz with its zero-order hold, the fall monitor and
the validity verdict). The simulator starts every run with the ankle PID's
integral at zero, so the states are drawn uniformly from the slice
{V(x, 0) <= rho} of the certified set. A run is a counterexample when it
falls, leaves Case 1 (any time in Case 2 or 3), breaks the verdict, or ends
with V above the certified decay, V(x(T), .) > V(x(0), 0) exp(-gamma T),
with V(x(T), .) bounded below by its minimum over the (unrecorded) integral.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from logbalance.analysis.roa_certificate import Certificate
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: Relative slack on the decay test for the integrator's error (RK3 at the control period).
DECAY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class CheckParams:
    """How the certificate is checked.

    Attributes
    ----------
    samples : int
        States drawn, >= 1.
    horizon : float
        Simulated time per state [s], > 0.
    seed : int
        Seed of the draw.
    chunk : int
        States per batch, >= 1.
    level : float
        The share of rho sampled, in (0, inf): 1 samples the certified set; above 1 a set
        the certificate does not cover (for a test that the check can fail).
    """

    samples: int = 10_000
    horizon: float = 3.0
    seed: int = 21
    chunk: int = 1000
    level: float = 1.0


def sample_states(cert: Certificate, n: int, seed: int, level: float = 1.0) -> np.ndarray:
    """(n, 6) plant states drawn uniformly from {V(x, 0) <= level rho} [rad, rad/s].

    Parameters
    ----------
    cert : Certificate
        The certificate.
    n : int
        How many.
    seed : int
        The draw's seed.
    level : float
        The share of rho.
    """
    rng = np.random.default_rng(seed)
    t_inv = np.linalg.inv(cert.transform)
    p = (t_inv.T @ cert.P @ t_inv)[:6, :6]  # V on the slice I = 0, physical coordinates
    chol = np.linalg.cholesky(p)
    direction = rng.standard_normal((n, 6))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = np.sqrt(level * cert.rho) * rng.uniform(size=(n, 1)) ** (1.0 / 6.0)
    # y' p y = |chol' y|^2: y = chol'^-1 (radius direction)
    y = np.linalg.solve(chol.T, (radius * direction).T).T
    return cert.equilibrium + y


def check_certificate(
    cert: Certificate,
    check: CheckParams = CheckParams(),
    *,
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
) -> pd.DataFrame:
    """One row per sampled state: its start, V, the outcome and whether it is a counterexample.

    Parameters
    ----------
    cert : Certificate
        The certificate to check.
    check : CheckParams
        How many states, how long, the seed.
    body : BodyParams
        The body (the certificate's).
    controller : ControllerParams
        The controller (the certificate's).
    """
    x0 = sample_states(cert, check.samples, check.seed, check.level)
    sim = BatchSimulator(
        body=body,
        controller=controller,
        batch_size=min(check.chunk, len(x0)),
        horizon=check.horizon,
        max_kicks=1,
    )
    tables = []
    for start in range(0, len(x0), sim.batch_size):
        tables.append(sim.run(x0[start : start + sim.batch_size]).metrics)
    table = pd.concat(tables, ignore_index=True)
    final = table[[f"final_{n}" for n in ("theta", "alpha", "beta", "theta_dot", "alpha_dot", "beta_dot")]]
    v0 = cert.value(x0, 0.0)
    v_end = cert.value_without_integral(final.to_numpy(float))
    bound = v0 * np.exp(-cert.decay_rate * check.horizon) * (1.0 + DECAY_TOLERANCE)
    out = pd.DataFrame(x0, columns=["theta0", "alpha0", "beta0", "theta_dot0", "alpha_dot0", "beta_dot0"])
    out["COM_x0"] = dynamics.com(x0[:, :3], x0[:, 3:], body)[:, 0]
    out["COM_x_dot0"] = dynamics.com(x0[:, :3], x0[:, 3:], body)[:, 2]
    out["V0_over_rho"] = v0 / cert.rho
    out["V_end_over_rho"] = v_end / cert.rho
    out["fallen"] = table["fallen"].to_numpy()
    out["left_case1"] = (table["time_case2"] + table["time_case3"]).to_numpy() > 0
    out["valid"] = table["valid"].to_numpy()
    out["first_violation"] = table["first_violation"].to_numpy()
    out["decayed"] = v_end <= bound
    out["counterexample"] = out["fallen"] | out["left_case1"] | ~out["valid"] | ~out["decayed"]
    return out
