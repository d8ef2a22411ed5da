"""The nervous system in the loop: delays shift by whole periods, noise streams do not depend on the
batch, the predictor recovers the undelayed loop, and the critical delay of the linearized loop is the
one the simulation finds."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from logbalance.analysis.closed_loop_stability import linear_loop
from logbalance.analysis.delay_margin import (
    critical_delay,
    delayed_map,
    oscillation_growth,
    spectral_radius,
)
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.validation import InputError
from logbalance.systems.loop.closed_loop import build_closed_loop
from logbalance.systems.sensorimotor.motor_delay import MotorDelay
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.sensorimotor.sensory_delay import SensoryDelay
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

BODY, PARAMS = BodyParams(), ControllerParams()
H = PARAMS.control_period
EQ = dynamics.equilibrium(BODY)


def _controller_taus(sensorimotor, samples=40, step_at=10):
    """The controller's tau at each sample, its input the equilibrium stepped by 1 mrad of leg tilt."""
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    stepped = EQ.state.copy()
    stepped[1] += 1e-3
    t_step = (step_at + 0.5) * H
    knots = np.array([0.0, t_step, 10.0])
    values = np.column_stack([EQ.state, stepped, stepped])
    b = DiagramBuilder()
    source = b.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(knots, values)))
    ctrl = b.AddSystem(build_switched_controller(body=BODY, params=PARAMS, sensorimotor=sensorimotor))
    b.Connect(source.get_output_port(), ctrl.GetInputPort("state"))
    diagram = b.Build()
    context = diagram.CreateDefaultContext()
    ctrl.GetSubsystemByName("sample").GetMyMutableContextFromRoot(context).SetDiscreteState(EQ.state)
    sim = Simulator(diagram, context)
    sim.Initialize()
    out = []
    for k in range(samples):
        sim.AdvanceTo(k * H + H / 2)
        out.append(ctrl.GetOutputPort("tau").Eval(ctrl.GetMyContextFromRoot(context)).copy())
    return np.array(out)


def test_delay_of_k_periods_shifts_the_step_response_by_k_periods():
    base = _controller_taus(None)
    delayed = _controller_taus(SensorimotorParams(sensory_delay=3 * H, motor_delay=2 * H))
    assert np.abs(base[11] - base[10]).max() > 1.0  # the step moves the torques
    np.testing.assert_array_equal(delayed[5:], base[:-5])
    np.testing.assert_allclose(
        delayed[:16], np.tile(EQ.tau, (16, 1)), rtol=0, atol=1e-9
    )  # the torque held before


def test_zero_delay_adds_no_block():
    plain = build_switched_controller(body=BODY, params=PARAMS)
    with_zero = build_switched_controller(body=BODY, params=PARAMS, sensorimotor=SensorimotorParams())
    names = lambda d: [s.get_name() for s in d.GetSystems()]  # noqa: E731
    assert names(plain) == names(with_zero)


def test_a_delay_off_the_period_grid_is_refused_naming_the_field():
    with pytest.raises(InputError, match="SensorimotorParams.motor_delay"):
        SensorimotorParams(motor_delay=0.0105).delay_steps(H)


def _noise_run(keys, samples=1500):
    params = SensorimotorParams(sensory_noise=True, sensory_noise_tau=0.05, motor_noise=True, motor_delay=H)
    n = len(keys)
    b = DiagramBuilder()
    state = b.AddSystem(ConstantVectorSource(np.tile(EQ.state, n)))
    tau = b.AddSystem(ConstantVectorSource(np.tile([10.0, -20.0], n)))
    sensory = b.AddSystem(SensoryDelay(params, H, n))
    motor = b.AddSystem(MotorDelay(params, H, EQ.tau, n))
    b.Connect(state.get_output_port(), sensory.GetInputPort("state"))
    b.Connect(tau.get_output_port(), motor.GetInputPort("tau"))
    diagram = b.Build()
    context = diagram.CreateDefaultContext()
    sensory.set_noise_keys(sensory.GetMyMutableContextFromRoot(context), keys)
    motor.set_noise_keys(motor.GetMyMutableContextFromRoot(context), keys)
    sim = Simulator(diagram, context)
    sim.Initialize()
    rows = []
    for k in range(samples):
        sim.AdvanceTo(k * H + H / 2)
        y = sensory.GetOutputPort("measurement").Eval(sensory.GetMyContextFromRoot(context))
        u = motor.GetOutputPort("tau").Eval(motor.GetMyContextFromRoot(context))
        rows.append(np.concatenate([y.reshape(n, 6), u.reshape(n, 2)], axis=1))
    return np.array(rows)  # (samples, n, 8)


def test_noise_streams_do_not_depend_on_the_batch():
    # 1500 samples cross a block boundary of the streams (noise_streams.BLOCK).
    three = _noise_run(np.array([[867, 4], [867, 5], [867, 6]]))
    two = _noise_run(np.array([[867, 5], [867, 6]]))
    np.testing.assert_array_equal(three[:, 1:], two)
    assert np.abs(three[:, 0] - three[:, 1]).max() > 1e-4  # different scenarios, different noise
    sensed = three[:, :, 2] - EQ.state[2]  # beta: graviceptive noise, std 5e-3 rad
    assert 3e-3 < sensed.std() < 7e-3


def _closed_loop_run(sensorimotor, horizon=0.15, lean=0.01):
    ctrl = build_switched_controller(body=BODY, params=PARAMS, sensorimotor=sensorimotor)
    loop = build_closed_loop(body=BODY, controller=PARAMS, controller_diagram=ctrl)
    context = loop.CreateDefaultContext()
    x0 = EQ.state.copy()
    x0[1] += lean
    loop.GetSubsystemByName("plant").GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    ctrl.GetSubsystemByName("sample").GetMyMutableContextFromRoot(context).SetDiscreteState(x0)
    sim = Simulator(loop, context)
    ResetIntegratorFromFlags(sim, "runge_kutta3", H).set_fixed_step_mode(True)
    sim.Initialize()
    states, estimates, measured = [], [], []
    block = "state_predictor" if ctrl.HasSubsystemNamed("state_predictor") else "kalman_estimator"
    for k in range(round(horizon / H)):
        sim.AdvanceTo(k * H)
        states.append(loop.GetOutputPort("state").Eval(context).copy())
        if ctrl.HasSubsystemNamed(block):
            estimator = ctrl.GetSubsystemByName(block)
            estimates.append(estimator.GetOutputPort("state").Eval(estimator.GetMyContextFromRoot(context)))
        if ctrl.HasSubsystemNamed("sensory_delay"):
            sensory = ctrl.GetSubsystemByName("sensory_delay")
            measured.append(sensory.GetOutputPort("measurement").Eval(sensory.GetMyContextFromRoot(context)))
    if measured:
        return np.array(states), np.array(estimates), np.array(measured)
    return np.array(states), np.array(estimates)


def test_predictor_with_a_perfect_model_recovers_the_undelayed_trajectory():
    undelayed, _ = _closed_loop_run(None)
    predicted, _, _ = _closed_loop_run(SensorimotorParams(sensory_delay=20 * H, predictor=True))
    uncompensated, _, _ = _closed_loop_run(SensorimotorParams(sensory_delay=20 * H))
    assert np.abs(predicted - undelayed).max() < 1e-9
    assert np.abs(uncompensated - undelayed).max() > 1e-3


def test_predictor_predicts_the_state_the_motor_delay_reaches():
    dm = 10
    states, estimates, _ = _closed_loop_run(
        SensorimotorParams(sensory_delay=20 * H, motor_delay=dm * H, predictor=True)
    )
    # Row k is taken at t = k h before that sample's update: x_hat[k - 1], the prediction of x[k - 1 + dm].
    assert np.abs(estimates[1 : len(estimates) - dm + 1] - states[dm:]).max() < 1e-9


def test_kalman_estimator_halves_the_sensory_noise():
    params = SensorimotorParams(sensory_noise=True, estimator=True)
    states, estimates, measured = _closed_loop_run(params, horizon=0.3)
    # Row k (before sample k's update) holds the estimate and the measurement of sample k - 1.
    scale = np.array([5e-3, 5e-3, 5e-3, 5e-2, 5e-2, 5e-2])
    raw = np.sqrt(np.mean(((measured[1:] - states[:-1]) / scale) ** 2))
    filtered = np.sqrt(np.mean(((estimates[1:] - states[:-1]) / scale) ** 2))
    assert filtered < 0.5 * raw


def test_kalman_estimator_without_noise_follows_the_state_exactly():
    states, estimates, _ = _closed_loop_run(SensorimotorParams(estimator=True, sensory_delay=5 * H))
    # With a perfect model and exact measurements the prior is the state, whatever the gain.
    assert np.abs(estimates[6:] - states[:-6]).max() < 1e-9


def test_delay_on_either_side_gives_the_same_spectrum():
    loop = linear_loop(BODY, PARAMS)
    radii = [spectral_radius(delayed_map(loop, ds, 12 - ds)) for ds in (0, 5, 12)]
    assert max(radii) - min(radii) < 1e-12
    perfect = (loop.phi, loop.gamma)
    assert (
        abs(spectral_radius(delayed_map(loop, 30, 20, perfect)) - spectral_radius(delayed_map(loop, 0, 0)))
        < 1e-9
    )


def test_analytical_and_simulated_critical_delays_agree():
    loop = linear_loop(BODY, PARAMS)
    critical = critical_delay(loop, max_periods=100)
    assert critical is not None and critical > 1
    assert oscillation_growth(BODY, PARAMS, critical - 1) < 1.0 < oscillation_growth(BODY, PARAMS, critical)
