"""Case 3's capture filter: its XCoM rate against the equations of motion, its bound, and the loop."""

from __future__ import annotations

import numpy as np
import pytest

from logbalance.plants import BodyParams, dynamics, equilibrium
from logbalance.systems.torque_controller.capture_filter import CaptureFilter, capture_tau2, xcom_rate_affine
from logbalance.systems.torque_controller.controller_params import CaptureFilterParams
from logbalance.systems.torque_controller.design_models import paper_constants

P = BodyParams()
OMEGA0 = paper_constants(P).omega0


def _states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.tile(equilibrium(P).state, (n, 1)) + rng.normal(0, [0.05, 0.05, 0.2, 0.5, 0.5, 1.0], (n, 6))


def _xcom(x: np.ndarray) -> np.ndarray:
    c = dynamics.com(x[:, :3], x[:, 3:], P)
    return c[:, 0] + c[:, 2] / OMEGA0


def test_xcom_rate_is_the_time_derivative_along_the_equations_of_motion():
    """d0 + d1 tau2 against a central difference of XCoM along q' = v, v' = forward_dynamics(tau)."""
    x = _states(12, 4)
    rng = np.random.default_rng(5)
    tau = rng.normal(70.0, 150.0, (12, 2))
    xcom, d0, d1 = xcom_rate_affine(x, tau[:, 0], P, OMEGA0)
    np.testing.assert_allclose(xcom, _xcom(x), rtol=0, atol=1e-15)
    qdd = dynamics.forward_dynamics(x[:, :3], x[:, 3:], tau, np.zeros((12, 2)), P)
    dt = 1e-6
    step = np.hstack([x[:, 3:], qdd])
    numeric = (_xcom(x + dt * step) - _xcom(x - dt * step)) / (2 * dt)
    np.testing.assert_allclose(d0 + d1 * tau[:, 1], numeric, rtol=1e-6, atol=1e-7)
    assert np.all(np.abs(d1) > 1e-5)  # tau2 moves the XCoM at once: relative degree one


def test_capture_bound_meets_both_edges_or_splits_a_conflict():
    band, rate = 0.015, 5.0
    rng = np.random.default_rng(6)
    n = 200
    xcom = rng.uniform(-0.014, 0.014, n)
    d0, d1 = rng.normal(0.0, 0.2, n), rng.choice([-1.0, 1.0], n) * rng.uniform(1e-4, 3e-4, n)
    tau2 = rng.normal(0.0, 500.0, n)
    out = capture_tau2(tau2, xcom, d0, d1, band, rate)
    rate_out = d0 + d1 * out
    assert np.all(rate_out <= rate * (band - xcom) + 1e-9)
    assert np.all(rate_out >= -rate * (band + xcom) - 1e-9)
    already = (d0 + d1 * tau2 <= rate * (band - xcom)) & (d0 + d1 * tau2 >= -rate * (band + xcom))
    np.testing.assert_array_equal(out[already], tau2[already])
    assert (~already).sum() > n // 4  # the bound does bind
    # Outside the band the two edges conflict (the interval is empty): the result lies between their ends.
    x_out = np.array([0.03, -0.03])
    d0_out, d1_out = np.zeros(2), np.array([2e-4, 2e-4])
    out = capture_tau2(np.array([1e4, 1e4]), x_out, d0_out, d1_out, band, rate)
    ends = np.sort(np.column_stack([rate * (band - x_out), -rate * (band + x_out)]) / d1_out[:, None], axis=1)
    np.testing.assert_allclose(out, ends[:, 1])


def _filtered(
    case: float, x: np.ndarray, tau: np.ndarray, params: CaptureFilterParams, max_xcom: float = np.inf
) -> np.ndarray:
    f = CaptureFilter(P, params, OMEGA0, max_xcom, batch_size=len(x))
    ctx = f.CreateDefaultContext()
    for name, value in (
        ("tau1", tau[:, 0]),
        ("tau2", tau[:, 1]),
        ("state", x.reshape(-1)),
        ("case", np.full(len(x), case)),
    ):
        f.GetInputPort(name).FixValue(ctx, value)
    return f.GetOutputPort("tau2").Eval(ctx)


@pytest.mark.parametrize("case", [1.0, 2.0])
def test_filter_passes_tau2_outside_case3(case):
    x, tau = _states(5, 7), np.column_stack([np.full(5, 300.0), np.full(5, 900.0)])
    np.testing.assert_array_equal(_filtered(case, x, tau, CaptureFilterParams(enabled=True)), tau[:, 1])


def test_filter_bounds_tau2_in_case3_instance_by_instance():
    """A batch gives the same torques as each instance alone, and the bound is the one capture_tau2 gives."""
    x, tau = _states(6, 8), np.column_stack([np.full(6, 300.0), np.linspace(-900.0, 900.0, 6)])
    params = CaptureFilterParams(enabled=True)
    batch = _filtered(3.0, x, tau, params)
    single = [_filtered(3.0, x[i : i + 1], tau[i : i + 1], params)[0] for i in range(6)]
    np.testing.assert_array_equal(batch, single)
    xcom, d0, d1 = xcom_rate_affine(x, tau[:, 0], P, OMEGA0)
    np.testing.assert_allclose(batch, capture_tau2(tau[:, 1], xcom, d0, d1, params.band, params.rate))
    assert np.any(batch != tau[:, 1])


def test_filter_leaves_an_xcom_beyond_max_xcom_to_case3():
    """Inside max_xcom the bound of capture_tau2; beyond it (a falling COM, Case 2's) the command."""
    x, tau = _states(40, 10), np.column_stack([np.full(40, 300.0), np.linspace(-900.0, 900.0, 40)])
    xcom, d0, d1 = xcom_rate_affine(x, tau[:, 0], P, OMEGA0)
    beyond = np.abs(xcom) >= 0.02
    assert 5 < beyond.sum() < 35  # both kinds are in the sample
    out = _filtered(3.0, x, tau, CaptureFilterParams(enabled=True), max_xcom=0.02)
    np.testing.assert_array_equal(out[beyond], tau[beyond, 1])
    bound = capture_tau2(tau[:, 1], xcom, d0, d1, 0.015, 5.0)
    np.testing.assert_allclose(out[~beyond], bound[~beyond], rtol=1e-12)
    assert np.any(out[~beyond] != tau[~beyond, 1])


def test_capture_filter_is_on_by_default_and_leaves_the_diagram_when_off():
    from logbalance.systems.torque_controller.controller_params import ControllerParams
    from logbalance.systems.torque_controller.switched_controller import build_switched_controller

    def names(params):
        return {s.get_name() for s in build_switched_controller(body=P, params=params).GetSystems()}

    assert ControllerParams().capture_max_xcom == ControllerParams().supervisor.com_enter_case2 == 0.02
    assert "case3_capture" in names(ControllerParams())
    assert "case3_capture" not in names(ControllerParams(capture=CaptureFilterParams(enabled=False)))


@pytest.mark.parametrize(
    "field,value",
    [("band", 0.0), ("rate", -1.0), ("band", "wide"), ("band", float("nan"))],
)
def test_bad_capture_parameters_are_refused(field, value):
    with pytest.raises((TypeError, ValueError), match=f"CaptureFilterParams.{field}"):
        CaptureFilterParams(**{field: value})
