"""The MultibodyPlant twin (plants.multibody_twin, plants.twin_adapter) against the reduced model.

Tolerances, and why they are physical:

- COM drift at the equilibrium below 0.1 mm over 2 s, the sole's
  equilibrium penetration (0.098 mm): the twin's equilibrium differs from the
  reduced model's by that compliance and by the foot's own 0.1 kg, which the
  controller, designed for the reduced model, holds as a small offset.
- COM_x within 1 mm and theta within 0.03 rad of the reduced model over 2 s
  (leans of +-1 cm, kicks of +-50 N) at mu = 1. The twin differs from the
  reduced model by the foot's 0.1 kg and 5.6e-4 kg m^2, which the ankle
  torque now has to accelerate (the reduced model's foot follows the torque
  instantly), the sole's 0.1 mm compliance and SAP's creep under friction,
  and SAP's first-order implicit step against the reduced model's RK3. These
  act on theta, the light foot's tilt, first; COM_x follows the body's
  70 kg. The tolerances are a tenth of the lean (1 mm) and under a tenth of
  theta's excursion (0.22-0.44 rad), about twice the largest differences
  measured on Drake 1.51.1 (0.42 mm, 0.014 rad, both under the +50 N kick).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import HumanOnLog
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.multibody_twin import static_penetration
from logbalance.plants.twin_adapter import TwinPlant
from logbalance.plants.twin_params import TwinParams
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.loop.closed_loop import build_closed_loop
from logbalance.systems.loop.fall_monitor import EVENT_METRICS, ContactEvents, FallCriteria, FallMonitor, M
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

BODY = BodyParams()
EQ = dynamics.equilibrium(BODY)
HORIZON = 2.0
SAMPLE = 0.01


def _run_twin(x0, kicks=None, *, twin=TwinParams(), horizon=HORIZON, validity=None):
    """Closed loop on the twin from paper states x0 (n, 6); (COM_x, theta) every SAMPLE s, metrics, events."""
    n = len(x0)
    extra = {}
    if validity is not None:  # the controller keeps its default limits; the monitor judges by these
        extra = dict(validity=validity, controller_diagram=build_switched_controller(body=BODY, batch_size=n))
    diagram = build_closed_loop(body=BODY, batch_size=n, twin=twin, **extra)
    context = diagram.CreateDefaultContext()
    plant = diagram.GetSubsystemByName("plant")
    plant.set_paper_state(plant.GetMyMutableContextFromRoot(context), x0)
    hold = diagram.GetSubsystemByName("controller").GetSubsystemByName("sample")
    hold.GetMyMutableContextFromRoot(context).SetDiscreteState(np.asarray(x0).reshape(-1))
    if kicks is not None:
        schedule = diagram.GetSubsystemByName("hip_kicks")
        schedule.set_schedule(schedule.GetMyMutableContextFromRoot(context), kicks)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    com, theta = [], []
    for t in np.arange(0.0, horizon + 1e-9, SAMPLE):
        simulator.AdvanceTo(float(t))
        com.append(diagram.GetOutputPort("com").Eval(context).reshape(n, 4)[:, 0])
        theta.append(diagram.GetOutputPort("state").Eval(context).reshape(n, 6)[:, 0])
    monitor = diagram.GetSubsystemByName("monitor")
    monitor_context = monitor.GetMyContextFromRoot(context)
    return np.array(com), np.array(theta), monitor.metrics(monitor_context), monitor.events(monitor_context)


# Scenarios of the comparison: equilibrium, leans of +-1 cm, kicks of +-50 N at the hip for 0.1 s.
STARTS = np.array([EQ.state, rigid_lean(0.01, BODY), rigid_lean(-0.01, BODY), EQ.state, EQ.state])
KICKS = np.zeros((5, 1, 4))
KICKS[3, 0] = [0.2, 0.3, 50.0, 0.0]
KICKS[4, 0] = [0.2, 0.3, -50.0, 0.0]


@pytest.fixture(scope="module")
def twin_runs():
    return _run_twin(STARTS, KICKS, twin=TwinParams(mu_static=1.0, mu_dynamic=1.0))


@pytest.fixture(scope="module")
def reduced_runs():
    result = BatchSimulator(body=BODY, batch_size=len(STARTS), horizon=HORIZON).run(
        STARTS, KICKS, record=range(len(STARTS)), record_period=SAMPLE
    )
    steps = round(HORIZON / SAMPLE) + 1
    com = np.stack([result.trajectories[i]["COM_x"].to_numpy()[:steps] for i in range(len(STARTS))], 1)
    theta = np.stack([result.trajectories[i]["theta"].to_numpy()[:steps] for i in range(len(STARTS))], 1)
    return com, theta


def test_twin_at_rest_carries_the_weight_at_the_predicted_penetration():
    plant = TwinPlant(BODY, batch_size=2)
    context = plant.CreateDefaultContext()
    plant.set_paper_state(context, np.tile(EQ.state, (2, 1)))
    plant.GetInputPort("tau").FixValue(context, np.tile(EQ.tau, 2))
    plant.GetInputPort("hip_force").FixValue(context, np.zeros(4))
    Simulator(plant, context).AdvanceTo(0.05)
    contact = plant.GetOutputPort("contact").Eval(context).reshape(2, 4)
    gap = plant.GetOutputPort("lift").Eval(context).reshape(2, 2)[:, 0]
    weight = BODY.total_mass * BODY.g
    # Each copy on its own log carries its own weight (copies never share a contact).
    np.testing.assert_allclose(contact[:, 0], weight, rtol=0.01)
    predicted = static_penetration(weight, TwinParams())
    assert 0 < predicted < 2e-4
    np.testing.assert_allclose(-gap, predicted, rtol=0.02)


def test_negative_ankle_torque_lifts_the_foot():
    plant = TwinPlant(BODY, batch_size=2)
    context = plant.CreateDefaultContext()
    plant.set_paper_state(context, np.tile(EQ.state, (2, 1)))
    # Copy 0 at the equilibrium torques, copy 1 with the ankle pulling the forefoot up (tau1 = -5 N m).
    plant.GetInputPort("tau").FixValue(context, np.array([EQ.tau[0], EQ.tau[1], -5.0, EQ.tau[1]]))
    plant.GetInputPort("hip_force").FixValue(context, np.zeros(4))
    Simulator(plant, context).AdvanceTo(0.02)
    lift = plant.GetOutputPort("lift").Eval(context).reshape(2, 2)
    f_n = plant.GetOutputPort("contact").Eval(context).reshape(2, 4)[:, 0]
    assert lift[0, 1] == 1.0 and f_n[0] > 600.0
    assert lift[1, 1] == 0.0 and f_n[1] == 0.0 and lift[1, 0] > 5e-3


def test_default_loop_has_no_twin_ports():
    diagram = build_closed_loop(body=BODY)
    monitor = diagram.GetSubsystemByName("monitor")
    assert not monitor.HasInputPort("slip") and not monitor.HasInputPort("lift")
    assert isinstance(diagram.GetSubsystemByName("plant"), HumanOnLog)
    with pytest.raises(ValueError, match="no contact events"):
        monitor.events(monitor.CreateDefaultContext())


def test_monitor_measures_slip_and_lift_off_events():
    period = 1e-3
    monitor = FallMonitor(BODY, FallCriteria(), period, 1.0, batch_size=2, events=ContactEvents())
    context = monitor.CreateDefaultContext()
    inputs = {
        "state": np.tile(EQ.state, 2),
        "contact": np.tile([686.7, 0.0, 0.0, BODY.l0], 2),
        "com": np.zeros(8),
        "tau": np.tile(EQ.tau, 2),
        "case": np.ones(2),
        "theta_des": np.zeros(2),
        "hip_force": np.zeros(4),
        "slip": np.array([0.0, 0.0, 6e-3, 0.0]),  # copy 1 has slid 6 mm
        "lift": np.array([-1e-4, 1.0, 1e-3, 0.0]),  # copy 1 has no contact
    }
    for name, value in inputs.items():
        monitor.GetInputPort(name).FixValue(context, value)
    simulator = Simulator(monitor, context)
    simulator.AdvanceTo(0.015)
    events = monitor.events(context)
    col = {name: j for j, name in enumerate(EVENT_METRICS)}
    assert events[0, col["max_slip"]] == 0.0 and np.isnan(events[0, col["slip_time"]])
    assert events[1, col["max_slip"]] == pytest.approx(6e-3) and events[1, col["slip_time"]] == 0.0
    # 15 samples without contact (t = 0 ... 14 ms) are not yet longer than 20 ms: no lift-off, no fall.
    assert events[1, col["time_without_contact"]] == pytest.approx(15 * period)
    assert np.isnan(events[1, col["lift_off_time"]]) and monitor.metrics(context)[1, M["fallen"]] == 0
    simulator.AdvanceTo(0.03)
    events = monitor.events(context)
    assert events[1, col["lift_off_time"]] == pytest.approx(0.020)
    assert monitor.metrics(context)[1, M["fall_reason"]] == 1  # lift_off
    assert monitor.metrics(context)[0, M["fallen"]] == 0


@pytest.mark.slow  # two 0.6 s closed loops on each plant
def test_friction_the_verdict_flags_slips_on_the_twin_and_friction_it_passes_does_not():
    # At mu = 0.3 the verdict flags a 100 N kick from the equilibrium for friction (the reduced model
    # needs |F_t| / F_n up to 0.52 under a controller that keeps 0.6) and passes a 1 cm lean (0.25).
    starts = np.array([EQ.state, rigid_lean(0.01, BODY)])
    kicks = np.zeros((2, 1, 4))
    kicks[0, 0] = [0.2, 0.3, 100.0, 0.0]
    limits = ValidityLimits(mu=0.3)
    reduced = BatchSimulator(
        body=BODY,
        batch_size=2,
        horizon=0.6,
        validity=limits,
        controller_diagram=build_switched_controller(body=BODY, batch_size=2),
    ).run(starts, kicks)
    assert list(reduced.metrics["first_violation"]) == ["friction", ""]
    twin = TwinParams(mu_static=0.3, mu_dynamic=0.3)
    _, _, _, events = _run_twin(starts, kicks, twin=twin, horizon=0.6, validity=limits)
    col = {name: j for j, name in enumerate(EVENT_METRICS)}
    slip = ContactEvents().slip_distance
    assert events[0, col["max_slip"]] > slip and events[0, col["slip_time"]] > 0.2
    assert events[1, col["max_slip"]] < 0.01 * slip and np.isnan(events[1, col["slip_time"]])


@pytest.mark.slow  # twin_runs: five copies for 2 s, sampled every 10 ms
def test_twin_holds_the_equilibrium(twin_runs):
    com, _, metrics, events = twin_runs
    assert np.max(np.abs(com[:, 0])) < 1e-4
    assert metrics[0, M["fallen"]] == 0 and events[0, EVENT_METRICS.index("time_without_contact")] == 0


@pytest.mark.slow  # twin_runs and reduced_runs
@pytest.mark.parametrize("row", [1, 2, 3, 4], ids=["lean+1cm", "lean-1cm", "kick+50N", "kick-50N"])
def test_small_leans_and_kicks_follow_the_reduced_model(twin_runs, reduced_runs, row):
    com, theta, metrics, _ = twin_runs
    com_r, theta_r = reduced_runs
    steps = min(len(com), len(com_r))
    assert metrics[row, M["fallen"]] == 0
    assert np.max(np.abs(com[:steps, row] - com_r[:steps, row])) < 1e-3
    assert np.max(np.abs(theta[:steps, row] - theta_r[:steps, row])) < 0.03
    # Not trivially: the lean or kick moves theta by far more than the tolerance.
    assert np.max(np.abs(theta_r[:steps, row])) > 0.2
