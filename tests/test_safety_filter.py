"""The safety filter: its contact and joint-range rows, its prioritized program, its effect in the loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram, Solve

from logbalance.plants import BodyParams, dynamics, equilibrium
from logbalance.plants import rolling_contact as rc
from logbalance.plants.human_limits import HUMAN, JointRanges
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.torque_controller.controller_params import (
    ContactFilterParams,
    ControllerParams,
    RangeFilterParams,
)
from logbalance.systems.torque_controller.range_filter import barrier_rows, nearest_feasible
from logbalance.systems.torque_controller.safety_filter import SafetyFilter, contact_rows
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

P = BodyParams()
RANGES = JointRanges()
NO_CONTACT = ContactFilterParams(enabled=False)


def _filter(
    n, range_params=RangeFilterParams(), contact=NO_CONTACT, lower=(5.0, -np.inf), upper=(np.inf,) * 2
):
    """A SafetyFilter for n instances with the default verdict's limits and these bounds [N m]."""
    bounds = np.array(lower), np.array(upper)
    return SafetyFilter(P, RANGES, range_params, contact, ValidityLimits(), *bounds, n)


def _evaluate(f, x, tau):
    ctx = f.CreateDefaultContext()
    f.GetInputPort("tau1").FixValue(ctx, tau[:, 0])
    f.GetInputPort("tau2").FixValue(ctx, tau[:, 1])
    f.GetInputPort("state").FixValue(ctx, x.reshape(-1))
    return np.column_stack([f.GetOutputPort(k).Eval(ctx) for k in ("tau1", "tau2")])


def _states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.tile(equilibrium(P).state, (n, 1)) + rng.normal(0, [0.1, 0.1, 0.3, 1.0, 1.0, 2.0], (n, 6))


def test_barrier_rows_are_the_barrier_condition_of_the_equations_of_motion():
    """G tau - b = -(h'' + 2 lam h' + lam^2 h), with h'' from plants.dynamics at that tau."""
    x = _states(20, 1)
    rng = np.random.default_rng(2)
    tau = rng.normal(70.0, 200.0, (20, 2))
    lam, margin = 15.0, 0.02
    g, b = barrier_rows(x, P, RANGES, lam, margin)
    qdd = dynamics.forward_dynamics(x[:, :3], x[:, 3:], tau, np.zeros((20, 2)), P)
    a, ub = RANGES.linear_bounds()
    for i, row in enumerate(a[2:6]):
        h = ub[2 + i] - margin - x[:, :3] @ row
        h_dot = -x[:, 3:] @ row
        h_ddot = -qdd @ row
        lhs = g[:, i, 0] * tau[:, 0] + g[:, i, 1] * tau[:, 1] - b[:, i]
        np.testing.assert_allclose(lhs, -(h_ddot + 2 * lam * h_dot + lam**2 * h), rtol=1e-9, atol=1e-6)


def _drake_nearest(command, g, b, lower, upper) -> float:
    """The program's optimal cost from Drake's own QP solver."""
    prog = MathematicalProgram()
    t = prog.NewContinuousVariables(2, "tau")
    w = 2.0 * np.eye(2)
    prog.AddQuadraticCost(w, -w @ command, t)
    prog.AddLinearConstraint(g, np.full(len(b), -np.inf), b, t)
    prog.AddBoundingBoxConstraint(lower, upper, t)
    result = Solve(prog)
    assert result.is_success()
    return float(np.sum((result.GetSolution(t) - command) ** 2))


def test_nearest_feasible_solves_the_quadratic_program():
    """Against Drake's QP solver on random feasible programs: feasible, and no farther from the command."""
    rng = np.random.default_rng(3)
    n, m = 40, 4
    lower, upper = np.array([5.0, -300.0]), np.array([260.0, 300.0])
    command = rng.uniform([5.0, -300.0], [260.0, 300.0], (n, 2))
    g = rng.normal(0.0, 1.0, (n, m, 2))
    anchor = rng.uniform([20.0, -200.0], [240.0, 200.0], (n, 2))  # a point every row admits
    b = np.einsum("nmk,nk->nm", g, anchor) + rng.uniform(0.0, 50.0, (n, m))
    out = nearest_feasible(command, [(g, b)], lower, upper)
    assert np.all(np.einsum("nmk,nk->nm", g, out) <= b + 1e-6)
    assert np.all(out >= lower - 1e-9) and np.all(out <= upper + 1e-9)
    cost = np.sum((out - command) ** 2, axis=1)
    active = 0
    for i in range(n):
        assert cost[i] <= _drake_nearest(command[i], g[i], b[i], lower, upper) * (1 + 1e-6) + 1e-6
        active += cost[i] > 0
    assert active > n // 2  # the programs do bind: the check is not on commands already feasible


def test_a_feasible_command_passes_unchanged_and_conflicts_keep_the_bounds():
    lower, upper = np.array([5.0, -np.inf]), np.array([np.inf, np.inf])
    command = np.array([[60.0, 70.0]])
    g = np.array([[[1.0, 0.0], [0.0, 1.0]]])
    b = np.array([[100.0, 100.0]])
    np.testing.assert_array_equal(nearest_feasible(command, [(g, b)], lower, upper), command)
    # tau1 <= 0 conflicts with the contact floor tau1 >= 5: the floor holds, the row is violated least.
    out = nearest_feasible(command, [(np.array([[[1.0, 0.0]]]), np.array([[0.0]]))], lower, upper)
    np.testing.assert_allclose(out, [[5.0, 70.0]], atol=1e-9)


def test_filter_gives_the_same_torques_in_any_batch():
    x = _states(9, 4)
    rng = np.random.default_rng(5)
    tau = rng.normal(70.0, 400.0, (9, 2))

    def run(xs, ts):
        return _evaluate(_filter(len(xs), contact=ContactFilterParams()), xs, ts)

    whole = run(x, tau)
    assert not np.array_equal(whole, tau)  # some instances are filtered
    for i in range(9):
        np.testing.assert_array_equal(run(x[i : i + 1], tau[i : i + 1]), whole[i : i + 1])


def test_filter_solves_its_program_once_for_both_outputs(monkeypatch):
    """tau1 and tau2 slice one cached solve (BatchedSystem.declare_direct_outputs): reading both
    ports solves once, reading again solves nothing, and a new input solves again."""
    import logbalance.systems.torque_controller.safety_filter as sf

    calls = []
    real = sf.nearest_feasible
    monkeypatch.setattr(sf, "nearest_feasible", lambda *a: calls.append(1) or real(*a))
    f = _filter(3)
    ctx = f.CreateDefaultContext()
    x, tau = _states(3, 6), np.random.default_rng(7).normal(70.0, 400.0, (3, 2))
    f.GetInputPort("tau1").FixValue(ctx, tau[:, 0])
    f.GetInputPort("tau2").FixValue(ctx, tau[:, 1])
    f.GetInputPort("state").FixValue(ctx, x.reshape(-1))
    both = [f.GetOutputPort(k).Eval(ctx) for k in ("tau1", "tau2", "tau1", "tau2")]
    assert len(calls) == 1
    np.testing.assert_array_equal(both[0], both[2])
    lower, upper = np.array([5.0, -np.inf]), np.full(2, np.inf)
    command = np.clip(tau, lower, upper)  # the filter's bounds are hard
    expected = real(command, [barrier_rows(x, P, RANGES, 40.0, 0.0)], lower, upper)
    np.testing.assert_array_equal(np.column_stack(both[:2]), expected)
    f.GetInputPort("tau2").FixValue(ctx, tau[:, 1] + 1.0)
    f.GetOutputPort("tau1").Eval(ctx)
    assert len(calls) == 2


def test_filter_is_on_by_default_and_can_be_turned_off():
    names = {s.get_name() for s in build_switched_controller(body=P).GetSystems()}
    assert "safety_filter" in names
    off = ControllerParams(range_filter=RangeFilterParams(enabled=False), contact_filter=NO_CONTACT)
    names = {s.get_name() for s in build_switched_controller(body=P, params=off).GetSystems()}
    assert "safety_filter" not in names


def test_filter_keeps_the_ankle_in_range_where_the_controller_alone_leaves_it():
    """A 4.8 cm lean back: unfiltered, the ankle passes its dorsiflexion range within 0.3 s;
    filtered (the default), it holds that range's edge and the lean is recovered."""
    x0 = rigid_lean(-0.048, P)[None]
    kicks = np.zeros((1, 3, 4))
    ankle_max = RANGES.ankle_dorsiflexion_max

    def run(params, horizon):
        sim = BatchSimulator(body=P, controller=params, batch_size=1, horizon=horizon)
        r = sim.run(x0, kicks, record=[0])
        tr = r.trajectories[0]
        return r.metrics.iloc[0], float((tr.theta - tr.alpha).max())

    unfiltered = ControllerParams(range_filter=RangeFilterParams(enabled=False), contact_filter=NO_CONTACT)
    plain, _ = run(unfiltered, 0.5)
    assert plain.fall_reason == "ankle_dorsiflexion" and plain.fall_time < 0.3
    # 3 s hold it all: run for 10 s, the ankle peaks at 0.34 s and COM_x leaves the 2 mm band last at 2.15 s.
    filtered, peak = run(ControllerParams(contact_filter=NO_CONTACT), 3.0)
    assert filtered.stabilized, filtered
    assert peak <= ankle_max + 1e-3


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: RangeFilterParams(rate=0.0), "RangeFilterParams.rate = 0.0: must be > 0"),
        (lambda: RangeFilterParams(margin=-0.1), "RangeFilterParams.margin = -0.1: must be >= 0"),
        (
            lambda: replace(ControllerParams(), range_filter="on"),
            "ControllerParams.range_filter must be a RangeFilterParams",
        ),
    ],
)
def test_bad_filter_parameters_are_refused(make, message):
    with pytest.raises((ValueError, TypeError)) as err:
        make()
    assert message in str(err.value)


def test_contact_rows_are_the_contact_force_of_the_equations_of_motion():
    """G tau - b = [F_min - F_n, F_t - mu F_n, -F_t - mu F_n], with F_n, F_t from plants.dynamics at tau."""
    x = _states(30, 11)
    tau = np.random.default_rng(12).normal(70.0, 300.0, (30, 2))
    mu, f_min = 0.55, 25.0
    g, b = contact_rows(x, P, mu, f_min)
    contact = dynamics.contact_outputs(x[:, :3], x[:, 3:], tau, np.zeros((30, 2)), P)
    f_n, f_t = contact[:, 0], contact[:, 1]
    expected = np.column_stack([f_min - f_n, f_t - mu * f_n, -f_t - mu * f_n])
    np.testing.assert_allclose(np.einsum("nmk,nk->nm", g, tau) - b, expected, rtol=1e-9, atol=1e-6)
    # The massless foot's moment balance: F_n = tau1 / (l0 - r theta) whatever tau2 is.
    np.testing.assert_allclose(-g[:, 0, 0], 1.0 / rc.contact_distance(x[:, 0], P), rtol=1e-9)
    np.testing.assert_allclose(g[:, 0, 1], 0.0, atol=1e-9)


@pytest.mark.parametrize("strength", [1.0, 0.1])
def test_filter_output_keeps_the_cone_and_the_torque_box_at_random_states(strength):
    """Random states of both signs and commands far outside the limits: every output lies in the
    torque box; where some torque in the box meets the contact's rows, the output meets them too;
    the others (no torque meets them: with a tenth of the human torques) are counted and take the
    least violation found on a fine grid of the box."""
    n = 200
    rng = np.random.default_rng(21)
    x = np.tile(equilibrium(P).state, (n, 1)) + rng.normal(0.0, [0.2, 0.15, 0.3, 1.5, 1.5, 3.0], (n, 6))
    command = rng.uniform(-600.0, 600.0, (n, 2))
    contact = ContactFilterParams()
    box = HUMAN.scaled(strength)
    lower, upper = np.maximum(box.lower, [5.0, -np.inf]), box.upper
    f = _filter(n, RangeFilterParams(enabled=False), contact, lower, upper)
    out = _evaluate(f, x, command)
    assert np.all(out >= lower) and np.all(out <= upper)
    mu_c = (1 - contact.friction_margin) * ValidityLimits().mu
    g, b = contact_rows(x, P, mu_c, ValidityLimits().min_normal_force + contact.normal_margin)
    violation = np.clip(np.einsum("nmk,nk->nm", g, out) - b, 0.0, None).sum(axis=1)
    t1, t2 = np.meshgrid(np.linspace(lower[0], upper[0], 161), np.linspace(lower[1], upper[1], 161))
    grid = np.column_stack([t1.ravel(), t2.ravel()])
    best = np.array([np.clip(grid @ g[i].T - b[i], 0.0, None).sum(axis=1).min() for i in range(n)])
    feasible = best <= 0.0
    assert np.all(violation[feasible] <= 1e-6)
    assert np.all(violation[~feasible] <= best[~feasible] + 1e-6)
    changed = np.any(np.abs(out - np.clip(command, lower, upper)) > 1e-9, axis=1)
    assert changed.sum() > n // 4  # the filter does act on many of these commands
    if strength == 1.0:
        assert feasible.all()  # with human torques some torque always keeps this contact
    else:
        assert 0 < (~feasible).sum() < n  # both kinds occur, so both checks above bind
    print(f"strength {strength}: infeasible contact programs {(~feasible).sum()} of {n}")


def test_the_contact_comes_before_the_joint_ranges_and_both_before_the_command():
    """Level 1 asks tau1 <= 10, level 2 tau1 >= 20: level 1 holds; within it the command decides."""
    command = np.array([[50.0, 40.0]])
    first = (np.array([[[1.0, 0.0]]]), np.array([[10.0]]))
    second = (np.array([[[-1.0, 0.0], [0.0, 1.0]]]), np.array([[-20.0, 30.0]]))
    lower, upper = np.array([0.0, -100.0]), np.array([100.0, 100.0])
    out = nearest_feasible(command, [first, second], lower, upper)
    np.testing.assert_allclose(out, [[10.0, 30.0]], atol=1e-9)
    swapped = nearest_feasible(command, [second, first], lower, upper)
    np.testing.assert_allclose(swapped, [[20.0, 30.0]], atol=1e-9)
