"""The recoverable set by trajectory optimization, and the human limits it uses."""

from __future__ import annotations

import importlib
import inspect
import math
import re

import numpy as np
import pandas as pd
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from logbalance.analysis.edge_search import EdgeSearch
from logbalance.analysis.recoverable_set import (
    collocation_defect,
    find_edge,
    find_recovery,
    segment_replay_error,
)
from logbalance.analysis.recovery import find_recovery_from_state
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import (
    HUMAN,
    HUMAN_PER_LEG,
    JointRanges,
    TorqueLimits,
    joint_range_violation,
)
from logbalance.plants.human_on_log import HumanOnLog
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.validity import ValidityLimits

BODY = BodyParams()
RANGES = JointRanges()


@pytest.fixture(scope="module")
def small_lean():
    """A 1 cm forward lean, solved once at the human limits (a few seconds)."""
    return find_recovery(0.01, body=BODY, limits=HUMAN, ranges=RANGES, horizon=3.0, knots=41)


def drake_segment_replay(r, body: BodyParams) -> np.ndarray:
    """|x(t_k+1) - x_k+1| with each segment simulated from x_k on the HumanOnLog LeafSystem.

    Independent of the module's own check: Drake's Simulator with error-controlled
    RK5 at 1e-12, the knot torques as a first-order-hold TrajectorySource.
    """
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(body))
    torques = builder.AddNamedSystem("tau", TrajectorySource(PiecewisePolynomial.FirstOrderHold(r.t, r.u.T)))
    builder.Connect(torques.get_output_port(), plant.GetInputPort("tau"))
    simulator = Simulator(builder.Build())
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 1e-2)
    simulator.get_mutable_integrator().set_target_accuracy(1e-12)
    root = simulator.get_mutable_context()
    context = plant.GetMyMutableContextFromRoot(root)
    errors = []
    for k in range(len(r.t) - 1):
        root.SetTime(r.t[k])
        context.SetContinuousState(r.x[k])
        simulator.Initialize()
        simulator.AdvanceTo(r.t[k + 1])
        errors.append(np.abs(context.get_continuous_state_vector().CopyToVector() - r.x[k + 1]))
    return np.array(errors)


# ------------------------------------------------------------------ limits


def test_human_limits_hold_the_equilibrium_and_lump_two_legs():
    eq = dynamics.equilibrium(BODY)
    assert HUMAN.admits(eq.tau)
    assert HUMAN.tau1_max == pytest.approx(2 * HUMAN_PER_LEG.tau1_max)
    assert 110.0 <= HUMAN_PER_LEG.tau1_max <= 145.0  # young adults' plantarflexion MVC
    np.testing.assert_allclose(HUMAN.lower, [-80.0, -240.0])
    np.testing.assert_allclose(HUMAN.upper, [260.0, 300.0])
    assert not HUMAN.admits([261.0, 0.0]) and not HUMAN.admits([0.0, -241.0])


@pytest.mark.parametrize(
    ("kwargs", "error", "field"),
    [
        ({"tau1_max": -1.0, "tau2_max": 10.0}, ValueError, "tau1_max"),
        ({"tau1_max": 10.0, "tau2_max": 0.0}, ValueError, "tau2_max"),
        ({"tau1_max": math.nan, "tau2_max": 10.0}, ValueError, "tau1_max"),
        ({"tau1_max": True, "tau2_max": 10.0}, TypeError, "tau1_max"),
        ({"tau1_max": 10.0, "tau2_max": 10.0, "tau2_min": 5.0}, ValueError, "tau2_min"),
        ({"tau1_max": 10.0, "tau2_max": 10.0, "tau1_rate_max": 0.0}, ValueError, "tau1_rate_max"),
        ({"tau1_max": 10.0, "tau2_max": "big"}, TypeError, "tau2_max"),
    ],
)
def test_torque_limits_reject_bad_values_by_name(kwargs, error, field):
    with pytest.raises(error, match=rf"TorqueLimits\.{field}\b"):
        TorqueLimits(**kwargs)


def test_scaled_limits_scale_every_bound_and_refuse_a_bad_factor():
    limits = TorqueLimits(tau1_max=10.0, tau2_max=20.0, tau2_min=-5.0, tau1_rate_max=100.0)
    doubled = limits.scaled(2.0)
    np.testing.assert_allclose(doubled.lower, [-20.0, -10.0])
    np.testing.assert_allclose(doubled.rate_max, [200.0, np.inf])
    with pytest.raises(ValueError, match="factor"):
        limits.scaled(-1.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [("hip_flexion_max", 4.0), ("foot_tilt_max", 0.0), ("ankle_dorsiflexion_max", math.inf)],
)
def test_joint_ranges_reject_bad_values_by_name(field, value):
    with pytest.raises(ValueError, match=rf"JointRanges\.{field}\b"):
        JointRanges(**{field: value})


def test_joint_range_violation_names_the_limit_for_each_posture_of_a_batch():
    beta0 = BODY.beta0
    q = np.array(
        [
            [0.0, 0.0, beta0],  # the equilibrium: 30 deg hip flexion
            [0.6, 0.0, beta0],  # foot tilted past pi/6
            [0.0, -0.4, -0.4 + beta0],  # shank 23 deg over the toes
            [0.0, 0.9, 0.9 + beta0],  # 52 deg plantarflexion
            [0.0, 0.0, 0.6],  # torso 34 deg behind the leg
            [0.0, 0.0, -2.2],  # 126 deg hip flexion
        ]
    )
    reasons = joint_range_violation(q, RANGES)
    assert reasons.tolist() == [
        "",
        "foot_tilt_max",
        "ankle_dorsiflexion_max",
        "ankle_plantarflexion_max",
        "hip_extension_max",
        "hip_flexion_max",
    ]
    np.testing.assert_array_equal(reasons != "", [False, True, True, True, True, True])


# ------------------------------------------------------------------ the edge search's parameters


def test_edge_search_owns_the_defaults_of_one_recovery():
    search = EdgeSearch()
    # find_recovery(com_x0, ...) passes its options on to find_recovery_from_state, which holds them.
    defaults = {k: v.default for k, v in inspect.signature(find_recovery_from_state).parameters.items()}
    assert defaults["horizon"] == search.recovery_time == 3.0
    assert defaults["knots"] == search.knots == 121
    assert defaults["solver"] == search.solver == "snopt"
    assert defaults["iterations"] == search.iterations == 300
    assert defaults["limits"] is search.limits is HUMAN
    assert (search.side, search.tol, search.inner, search.outer) == ("positive", 1e-3, 0.01, 0.30)


@pytest.mark.parametrize(
    ("kwargs", "error", "field"),
    [
        ({"side": "up"}, ValueError, "side"),
        ({"solver": "gurobi"}, ValueError, "solver"),
        ({"limits": "human"}, TypeError, "limits"),
        ({"recovery_time": 0.0}, ValueError, "recovery_time"),
        ({"tol": math.nan}, ValueError, "tol"),
        ({"knots": 2}, ValueError, "knots"),
        ({"knots": 40.5}, TypeError, "knots"),
        ({"iterations": 0}, ValueError, "iterations"),
        ({"inner": 0.3, "outer": 0.2}, ValueError, "inner"),
    ],
)
def test_edge_search_rejects_bad_values_by_name(kwargs, error, field):
    with pytest.raises(error, match=rf"EdgeSearch\.{field}\b"):
        EdgeSearch(**kwargs)


# ------------------------------------------------------------------ initial states


@pytest.mark.parametrize("com_x", [-0.08, 0.0, 0.01, 0.2])
def test_rigid_lean_has_the_requested_com_and_the_equilibrium_hip_angle(com_x):
    eq = dynamics.equilibrium(BODY)
    x0 = rigid_lean(com_x, BODY)
    assert dynamics.com(x0[:3], x0[3:], BODY)[0] == pytest.approx(com_x, abs=1e-12)
    assert x0[0] == 0.0 and np.all(x0[3:] == 0.0)
    assert x0[2] - x0[1] == pytest.approx(eq.state[2] - eq.state[1], abs=1e-12)
    if com_x == 0.0:
        np.testing.assert_allclose(x0, eq.state, atol=1e-12)


# ------------------------------------------------------------------ recovery


def test_small_lean_is_recovered_at_human_limits(small_lean):
    r = small_lean
    eq = dynamics.equilibrium(BODY)
    assert r.found, r.reason
    assert r.solver == "SNOPT"
    np.testing.assert_allclose(r.x[0], rigid_lean(0.01, BODY), atol=1e-9)
    np.testing.assert_allclose(r.x[-1], eq.state, atol=1e-3 + 1e-8)
    assert np.all(HUMAN.admits(r.u, tol=1e-6))
    assert np.all(joint_range_violation(r.x[:, :3], RANGES, tol=1e-8) == "")
    contact = dynamics.contact_outputs(r.x[:, :3], r.x[:, 3:], r.u, np.zeros_like(r.u), BODY)
    assert np.all(contact[:, 0] > 0.0)  # F_n: the foot presses on the log
    assert np.all(contact[:, 2] <= ValidityLimits().mu + 1e-6)  # |F_t| / F_n
    row = pd.DataFrame([r.row()])
    assert row.loc[0, "found"] and row.loc[0, "peak_tau2"] <= HUMAN.tau2_max + 1e-6


def test_recovered_trajectory_satisfies_the_dynamics_when_resimulated(small_lean):
    r = small_lean
    # The program's equations, re-evaluated with the explicit forward dynamics:
    assert np.max(np.abs(collocation_defect(r.t, r.x, r.u, BODY))) < 1e-6
    # Each segment re-simulated from its knot on the HumanOnLog LeafSystem lands on
    # the next knot: what is left is Hermite-Simpson's local error, O(h^5).
    drake = drake_segment_replay(r, BODY)
    assert drake.max() < 1e-4  # rad, rad/s: the module's replay_tol
    # ... and the module's own batched RK4 check agrees with Drake's integrator.
    np.testing.assert_allclose(segment_replay_error(r.t, r.x, r.u, BODY), drake, atol=1e-8)
    assert r.max_replay_error == pytest.approx(drake.max(), abs=1e-8)


def test_coarse_solutions_are_refined_until_they_replay():
    # On a 11-knot grid (h = 0.3 s) the first solution misses its knots by far;
    # halving the segments that miss and re-solving must bring it within replay_tol.
    r = find_recovery(0.01, body=BODY, limits=HUMAN, ranges=RANGES, knots=11, max_refinements=6)
    assert r.found, r.reason
    assert r.refinements >= 1 and r.knots > 11
    assert r.max_replay_error <= 1e-4


def test_ipopt_recovers_the_small_lean_too():
    r = find_recovery(0.01, body=BODY, limits=HUMAN, ranges=RANGES, knots=61, solver="ipopt", iterations=1000)
    assert r.found, r.reason
    assert r.solver == "Ipopt"


def test_lean_far_past_the_edge_is_not_recovered():
    back = find_recovery(-0.30, body=BODY, limits=HUMAN, ranges=RANGES, knots=41)
    assert not back.found and back.solver == "SNOPT"
    assert back.reason.startswith("solver:")
    forward = find_recovery(0.30, body=BODY, limits=HUMAN, ranges=RANGES, knots=41)
    # 30 cm forward needs 23 deg of ankle dorsiflexion before anything moves.
    assert not forward.found and forward.solver == ""
    assert forward.reason == "initial state outside joint ranges: ankle_dorsiflexion_max"


def test_limits_that_cannot_hold_the_equilibrium_recover_nothing():
    weak = TorqueLimits(tau1_max=50.0, tau2_max=300.0)  # the equilibrium needs tau1 = 68.67 N m
    r = find_recovery(0.01, body=BODY, limits=weak, ranges=RANGES, knots=11)
    assert not r.found and "equilibrium torques" in r.reason


@pytest.mark.slow  # about 4 minutes: bisection with several solves per point
def test_edge_search_brackets_the_edge_and_records_every_solve():
    # A coarse bracket around the backward edge (-5.8 cm at the human limits): 0.02 is
    # recovered, 0.08 is not, so one bisection step leaves a bracket of 3 cm.
    search = EdgeSearch(side="negative", limits=HUMAN, knots=41, tol=0.035, inner=0.02, outer=0.08)
    edge = find_edge(search, body=BODY, ranges=RANGES, guesses=("neighbour", "linear_equilibrium_torque"))
    assert edge.recovered == pytest.approx(-0.05) and edge.not_found == pytest.approx(-0.08)
    assert edge.best is not None and edge.best.found and edge.best.com_x0 == edge.recovered
    rows = pd.DataFrame(edge.rows())
    assert len(rows) == len(edge.attempts) == edge.row()["solves"]
    assert rows.loc[rows["com_x0"] == edge.not_found, "found"].eq(False).all()
    assert rows.loc[rows["com_x0"] == edge.not_found, "guess"].tolist() == [
        "neighbour(-0.02000)",
        "linear_equilibrium_torque",
    ]


@pytest.mark.parametrize(
    "module",
    [
        "logbalance.analysis.recoverable_set",
        "logbalance.analysis.recovery",
        "logbalance.analysis.collocation",
        "logbalance.analysis.trajectory_checks",
        "logbalance.analysis.recovery_guesses",
        "logbalance.plants.human_limits",
    ],
)
def test_every_public_argument_is_documented(module):
    mod = importlib.import_module(module)
    for name, fn in inspect.getmembers(mod, inspect.isfunction):
        if name.startswith("_") or fn.__module__ != mod.__name__:
            continue
        doc = inspect.getdoc(fn) or ""
        assert doc, f"{name} has no docstring"
        for arg in inspect.signature(fn).parameters:
            assert re.search(rf"\b{arg}\b", doc), f"{name}: argument {arg!r} undocumented"


def test_a_recovery_from_a_state_is_the_lean_s_recovery_from_that_state(small_lean):
    # The same program from the same state: the same torque history, to the last bit, and the
    # state's own COM_x recorded where no lean names it.
    x0 = rigid_lean(0.01, BODY)
    r = find_recovery_from_state(x0, body=BODY, limits=HUMAN, ranges=RANGES, horizon=3.0, knots=41)
    assert r.found and small_lean.found
    np.testing.assert_array_equal(r.u, small_lean.u)
    com_x = float(dynamics.com(x0[:3], x0[3:], BODY)[0])
    assert r.com_x0 == com_x and abs(com_x - 0.01) < 1e-9
    with pytest.raises(ValueError, match="shape"):
        find_recovery_from_state(x0[:3], body=BODY)
