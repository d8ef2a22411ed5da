"""The hip-force observer: a push on the hip recovered from two samples under the held torque."""

from __future__ import annotations

import numpy as np
import pytest

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.torque_controller.hip_force_observer import hip_force_from_samples

BODY = BodyParams()


def _rk4_period(x: np.ndarray, tau: np.ndarray, force: np.ndarray, h: float, steps: int = 50) -> np.ndarray:
    """The state one period h later under held torques and hip force (fine fixed-step RK4)."""

    def f(y: np.ndarray) -> np.ndarray:
        return np.column_stack([y[:, 3:], dynamics.forward_dynamics(y[:, :3], y[:, 3:], tau, force, BODY)])

    dt = h / steps
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("seed", [0, 1])
def test_a_held_push_is_recovered_to_within_a_twentieth_of_a_newton(seed: int) -> None:
    rng = np.random.default_rng(seed)
    eq = dynamics.equilibrium(BODY)
    n = 20
    x = np.tile(np.concatenate([eq.q, np.zeros(3)]), (n, 1)) + rng.normal(0.0, 0.05, (n, 6))
    tau = np.tile(eq.tau, (n, 1)) + rng.normal(0.0, 20.0, (n, 2))
    force = rng.normal(0.0, 150.0, (n, 2))
    h = 1e-3
    estimate = hip_force_from_samples(x, _rk4_period(x, tau, force, h), tau, h, BODY)
    # The midpoint rule errs by order h^2 times the third derivative: under 0.05 N against ~150 N.
    assert np.max(np.abs(estimate - force)) < 5e-2
    # No push, no estimate (beyond that error).
    still = hip_force_from_samples(x, _rk4_period(x, tau, np.zeros_like(force), h), tau, h, BODY)
    assert np.max(np.abs(still)) < 5e-2


def test_with_the_observer_a_double_push_no_longer_breaks_the_friction_cone() -> None:
    # ci_kicks' scenario 12 up to its violation, 0.7 s earlier (it rests at the equilibrium until
    # its first push): two pushes back to back, 98.7 N over [0.1, 0.2) s and 167.4 N over
    # [0.2, 0.3) s. Without the observer the filter keeps the cone for no push and the contact
    # slips in the second push (friction demand above mu = 0.6).
    from logbalance.systems.loop.simulation import BatchSimulator
    from logbalance.systems.torque_controller.controller_params import (
        ControllerParams,
        HipForceObserverParams,
    )

    eq = dynamics.equilibrium(BODY)
    x0 = np.concatenate([eq.q, np.zeros(3)])[None]
    kicks = np.array([[[0.1, 0.2, 98.67579617158353, 0.0], [0.2, 0.3, 167.42507313417596, 0.0]]])
    verdicts = {}
    for enabled in (False, True):
        controller = ControllerParams(hip_force_observer=HipForceObserverParams(enabled=enabled))
        sim = BatchSimulator(body=BODY, controller=controller, batch_size=1, horizon=0.4, max_kicks=2)
        verdicts[enabled] = sim.run(x0, kicks).metrics.iloc[0]
    without, with_observer = verdicts[False], verdicts[True]
    assert without.first_violation == "friction"
    assert 0.2 < without.first_violation_time < 0.3
    assert bool(with_observer.valid) and with_observer.first_violation == ""
    assert with_observer.peak_friction_demand <= 0.6
