"""Torque saturation and the torque-rate limit of the switched controller."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from logbalance.plants import BodyParams, equilibrium
from logbalance.plants.human_limits import HUMAN, TorqueLimits
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.torque_controller.controller_params import ContactFilterParams, ControllerParams
from logbalance.systems.torque_controller.joint_torques import JointTorques

P = BodyParams()
EQ_TAU = equilibrium(P).tau
#: A kick that asks for fast torque changes.
HARD_KICK = np.array([[[0.5, 0.6, 180.0, 0.0]]])
#: A lean from which the unlimited controller asks for far more than a human hip gives (about
#: 720 N m; with Case 3's capture filter even a 240 N kick stays within the human limits).
HARD_LEAN = 0.06  # [m], COM_x(0)


def run_with(limits: TorqueLimits | None, x0: np.ndarray, kicks: np.ndarray | None, horizon: float = 1.0):
    """The controller's actuators saturated at ``limits``, the contact left out of its safety filter
    (which would otherwise keep the verdict's HUMAN limits whatever ``limits`` says). The horizon
    holds every sample at which a test's limit binds (the last at 0.73 s)."""
    params = ControllerParams(torque_limits=limits, contact_filter=ContactFilterParams(enabled=False))
    sim = BatchSimulator(body=P, controller=params, horizon=horizon)
    return sim.run(x0[None], kicks, record=[0]).trajectories[0]


def test_unlimited_controller_exceeds_the_human_limits_from_a_hard_lean():
    """Else the saturation tests below would pass without ever saturating."""
    traj = run_with(None, rigid_lean(HARD_LEAN, P), None)
    tau = traj[["tau1", "tau2"]].to_numpy()
    assert not HUMAN.admits(tau).all()


def test_saturated_controller_never_commands_beyond_its_limits():
    traj = run_with(HUMAN, rigid_lean(HARD_LEAN, P), None)
    tau = traj[["tau1", "tau2"]].to_numpy()
    assert HUMAN.admits(tau).all(), (tau.min(axis=0), tau.max(axis=0))
    # ... and it does saturate: the bound is reached, so the limit acted.
    assert np.isclose(tau, HUMAN.lower).any() or np.isclose(tau, HUMAN.upper).any()


def test_rate_limit_bounds_every_step_from_the_held_equilibrium_torque():
    limits = TorqueLimits(
        tau1_max=260.0,
        tau2_max=300.0,
        tau1_min=-80.0,
        tau2_min=-240.0,
        tau1_rate_max=800.0,
        tau2_rate_max=900.0,
    )
    h = ControllerParams().control_period
    traj = run_with(limits, rigid_lean(0.02, P), HARD_KICK)
    tau = traj[["tau1", "tau2"]].to_numpy()
    steps = np.abs(np.diff(np.vstack([EQ_TAU, tau]), axis=0))
    assert np.all(steps <= limits.rate_max * h + 1e-9), steps.max(axis=0)
    assert limits.admits(tau).all()
    # The limit binds (the kick asks for faster changes), so the test could fail.
    assert np.isclose(steps, limits.rate_max * h).any()


def test_rate_limited_torques_follow_a_constant_command_in_steps():
    """A unit check of the law: a 100 N m jump at 1 kN m/s and h = 1 ms takes 100 periods."""
    limits = TorqueLimits(tau1_max=500.0, tau2_max=500.0, tau1_rate_max=1000.0)
    b = DiagramBuilder()
    torques = b.AddSystem(JointTorques(limits, 1, period=1e-3, tau_eq=np.array([50.0, 50.0])))
    b.Connect(b.AddSystem(ConstantVectorSource([150.0])).get_output_port(), torques.GetInputPort("tau1"))
    b.Connect(b.AddSystem(ConstantVectorSource([20.0])).get_output_port(), torques.GetInputPort("tau2"))
    diagram = b.Build()
    from pydrake.systems.analysis import Simulator

    sim = Simulator(diagram)
    context = torques.GetMyContextFromRoot(sim.get_context())
    out = []
    for k in range(120):
        sim.AdvanceTo(k * 1e-3 + 1e-4)
        out.append(torques.GetOutputPort("tau").Eval(context).copy())
    out = np.array(out)
    np.testing.assert_allclose(out[:5, 0], [51.0, 52.0, 53.0, 54.0, 55.0])
    assert out[99, 0] == pytest.approx(150.0) and out[98, 0] == pytest.approx(149.0)
    np.testing.assert_allclose(out[:, 1], 20.0)  # no rate bound on tau2: it jumps


def test_rate_limit_needs_the_period_and_the_held_torque():
    limits = TorqueLimits(tau1_max=100.0, tau2_max=100.0, tau2_rate_max=50.0)
    with pytest.raises(ValueError, match="control period"):
        JointTorques(limits, 1)
    with pytest.raises(ValueError, match="tau_eq"):
        JointTorques(limits, 1, period=1e-3)
