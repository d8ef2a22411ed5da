"""The switched multi-layer controller: its design constants, its layers and the closed loop."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from logbalance.analysis.closed_loop_stability import sampled_data_stability
from logbalance.plants import BodyParams, dynamics, equilibrium
from logbalance.plants.human_limits import JointRanges, joint_range_violation
from logbalance.plants.initial_conditions import foot_roll, initial_state, rigid_lean
from logbalance.systems.body_features import FEATURES, F
from logbalance.systems.loop.fall_monitor import TRANSITIONS
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.torque_controller.case2 import Case2Planner
from logbalance.systems.torque_controller.controller_params import (
    AnklePIDParams,
    CaptureFilterParams,
    Case1Params,
    Case2Params,
    Case3Params,
    ContactFilterParams,
    ControllerParams,
    RangeFilterParams,
    SupervisorParams,
)
from logbalance.systems.torque_controller.design_models import (
    linearized_constants,
    lqr_gains,
    paper_constants,
)
from logbalance.systems.torque_controller.flat_ground_baseline import build_flat_ground_controller
from logbalance.systems.torque_controller.foot_angle import (
    ankle_range_bounds,
    com_to_foot_angle,
    contact_to_foot_angle,
    limit_to_ankle_range,
)
from logbalance.systems.torque_controller.supervisor import next_case
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

P = BodyParams()


# -- design constants and gains ------------------------------------------------


def test_case2_constant_matches_the_papers_equations():
    k = paper_constants(P)
    assert k.C1 == pytest.approx(0.017857, abs=1e-6)  # NOTES.md: 0.01786 (m/s^2)/(N m)
    alpha_per_tau2 = -(P.l1 + P.l2) / (P.l1**2 * P.l2 * P.m1)
    assert alpha_per_tau2 == pytest.approx(-0.09566, abs=1e-5)
    assert k.C3 / alpha_per_tau2 == pytest.approx(-2.2095, abs=1e-4)


def test_linearized_plant_gives_the_same_c1():
    """Drake's Linearize of the full plant agrees with the paper's reduced model on C1."""
    assert linearized_constants(P).C1 == pytest.approx(paper_constants(P).C1, rel=1e-6)


def test_pendulum_length_is_the_com_height_above_the_contact():
    com_y = dynamics.com(equilibrium(P).q, np.zeros(3), P)[1]
    assert paper_constants(P).g_over_L == pytest.approx(P.g / (com_y - P.r))


def test_lqr_gain_matches_closed_form_for_double_integrator():
    """x'' = b u, Q = diag(q1, q2), R = r: K = [sqrt(q1/r), sqrt(q2/r + 2 sqrt(q1/r)/b)]."""
    b, q1, q2, r = 0.017857, 1e8, 1e6, 1.0
    k, _ = LinearQuadraticRegulator(
        np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [b]]), np.diag([q1, q2]), np.array([[r]])
    )
    np.testing.assert_allclose(
        k[0], [math.sqrt(q1 / r), math.sqrt(q2 / r + 2 * math.sqrt(q1 / r) / b)], rtol=1e-9
    )


def test_each_case_model_is_stabilized_by_its_gain():
    from logbalance.systems.torque_controller.design_models import case1_model, case2_model, case3_model

    g = lqr_gains(P, ControllerParams(case1=Case1Params(design="pendulum")))
    for model, k in ((case1_model, g.case1), (case2_model, g.case2), (case3_model, g.case3)):
        a, b = model(g.constants)
        assert np.max(np.linalg.eigvals(a - b @ k).real) < 0


def test_inner_loop_gain_is_drakes_discrete_lqr_and_stabilizes_its_model():
    from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator

    from logbalance.systems.torque_controller.design_models import (
        INNER_LOOP_STATE_WEIGHT,
        case1_inner_loop_model,
        feature_jacobian,
    )

    params = ControllerParams()
    assert params.case1.design == "inner_loop"
    with pytest.raises(ValueError, match="Case1Params.design = 'magic'"):
        Case1Params(design="magic")
    k_f = lqr_gains(P, params).case1
    assert k_f.shape == (1, 8)
    a, b = case1_inner_loop_model(P, params)
    j = feature_jacobian(P)
    q = params.case1.q_com * np.outer(j[0], j[0]) + params.case1.q_com_dot * np.outer(j[1], j[1])
    k, _ = DiscreteTimeLinearQuadraticRegulator(a, b, q + INNER_LOOP_STATE_WEIGHT * np.eye(6), np.eye(1))
    np.testing.assert_allclose(k_f @ j, k, rtol=1e-9, atol=1e-12)  # the features carry the state gain exactly
    assert np.max(np.abs(np.linalg.eigvals(a - b @ k))) < 1.0
    # The features' COM rows are the plant's own COM Jacobian: check one against finite differences.
    eq = equilibrium(P).state
    d = np.zeros(6)
    d[1] = 1e-7
    com = dynamics.com(np.array([eq[:3] + d[:3], eq[:3] - d[:3]]), np.zeros((2, 3)), P)[:, 0]
    assert j[0, 1] == pytest.approx((com[0] - com[1]) / 2e-7, rel=1e-6)


def test_inner_loop_model_matches_the_diagrams_own_sampled_loop():
    """The hand-built Case 1 model (no integral) has the eigenvalues of the Diagram's loop at ki = 0."""
    from logbalance.systems.torque_controller.design_models import case1_inner_loop_model, feature_jacobian

    params = ControllerParams(ankle=AnklePIDParams(kp=300.0, ki=0.0, kd=35.0))
    a, b = case1_inner_loop_model(P, params)
    k = lqr_gains(P, params).case1 @ feature_jacobian(P)
    ours = np.sort_complex(np.append(np.linalg.eigvals(a - b @ k), 1.0))  # the unused integral stays put
    diagram = np.sort_complex(sampled_data_stability(P, params, case=1).eigenvalues)
    np.testing.assert_allclose(diagram, ours, atol=1e-6)


def test_case2_gain_is_the_closed_form_lqr_of_the_double_integrator():
    """lqr_gains' Case 2 on COM_x'' = C1 tau2, Q = diag(q1, q2), R = r:
    K = [sqrt(q1 / r), sqrt((q2 + 2 sqrt(q1 r) / C1) / r)]."""
    c2 = Case2Params(q_com=1e4, q_com_dot=1e2, r_tau2=0.5)
    g = lqr_gains(P, ControllerParams(case2=c2))
    c1 = g.constants.C1
    expected = [
        math.sqrt(c2.q_com / c2.r_tau2),
        math.sqrt((c2.q_com_dot + 2 * math.sqrt(c2.q_com * c2.r_tau2) / c1) / c2.r_tau2),
    ]
    assert g.case2.shape == (1, 2)
    np.testing.assert_allclose(g.case2[0], expected, rtol=1e-9)


def test_case2_forward_gain_is_the_lqr_with_its_own_rate_weight():
    """q_com_dot_forward designs a second Case 2 gain, the same LQR with that COM_x_dot weight."""
    base = lqr_gains(P, ControllerParams(case2=Case2Params(q_com_dot_forward=None)))
    assert base.case2_forward is None
    c2 = Case2Params(q_com=1e4, q_com_dot=1e2, r_tau2=0.5, q_com_dot_forward=4e2)
    g = lqr_gains(P, ControllerParams(case2=c2))
    c1 = g.constants.C1
    expected = math.sqrt((4e2 + 2 * math.sqrt(c2.q_com * c2.r_tau2) / c1) / c2.r_tau2)
    np.testing.assert_allclose(g.case2_forward[0], [math.sqrt(c2.q_com / c2.r_tau2), expected], rtol=1e-9)
    assert g.case2_forward[0, 1] > g.case2[0, 1]  # more damping than the gain behind the log


def test_case2_planner_uses_the_forward_gain_only_ahead_of_the_log():
    """COM_x > 0: tau2 from the forward gain; COM_x <= 0: from the other; None: one gain everywhere."""
    k, kf, tau2_eq = np.array([[1e4, 2e3]]), np.array([[1e4, 5e3]]), 68.0
    features = np.zeros((3, len(FEATURES)))
    features[:, F["COM_x"]] = [0.03, -0.03, 0.0]
    features[:, F["COM_x_dot"]] = [-0.2, 0.2, 0.1]
    s = features[:, [F["COM_x"], F["COM_x_dot"]]]

    def tau2(forward_gain):
        planner = Case2Planner(k, tau2_eq, 3, forward_gain=forward_gain)
        ctx = planner.CreateDefaultContext()
        planner.GetInputPort("features").FixValue(ctx, features.reshape(-1))
        return planner.GetOutputPort("tau2").Eval(ctx)

    behind = tau2_eq - s @ k[0]
    ahead = tau2_eq - s @ kf[0]
    np.testing.assert_allclose(tau2(kf), [ahead[0], behind[1], behind[2]], rtol=1e-12)
    np.testing.assert_allclose(tau2(None), behind, rtol=1e-12)
    with pytest.raises(ValueError, match="expected 2"):
        Case2Planner(k, tau2_eq, 1, forward_gain=np.ones(3))


def test_case2_planner_applies_its_gain_and_maps_the_present_com():
    params = ControllerParams(contact_filter=ContactFilterParams(enabled=False))
    g = lqr_gains(P, params)
    eq = equilibrium(P)
    x = eq.state + np.array([-0.1, 0.02, -0.05, 0.3, 0.2, -0.4])
    diagram = build_switched_controller(body=P, params=params)
    ctx = diagram.CreateDefaultContext()
    diagram.GetSubsystemByName("sample").GetMyMutableContextFromRoot(ctx).SetDiscreteState(x)
    diagram.GetSubsystemByName("supervisor").GetMyMutableContextFromRoot(ctx).SetDiscreteState(0, [2.0])
    diagram.get_input_port(0).FixValue(ctx, x)
    com = dynamics.com(x[None, :3], x[None, 3:], P)[0]
    tau2 = diagram.GetOutputPort("tau").Eval(ctx)[1]
    assert tau2 == pytest.approx(eq.tau[1] - g.case2[0] @ [com[0], com[2]], rel=1e-12)
    theta_des = diagram.GetOutputPort("theta_des").Eval(ctx)[0]
    wanted = com_to_foot_angle(np.array([com[0]]), P.r, params.case2.c2, params.theta_des_limit)[0]
    alpha_bounds = ankle_range_bounds(x[1], params.joint_ranges, params.ankle_range_margin)
    assert theta_des == pytest.approx(np.clip(wanted, *alpha_bounds), abs=1e-15)


# -- the nonlinear maps and the supervisor -------------------------------------


def test_contact_map_puts_the_contact_where_asked():
    x_des = np.array([-0.03, 0.0, 0.02])
    theta = contact_to_foot_angle(x_des, P.r, math.pi / 6)
    np.testing.assert_allclose(-P.r * np.sin(theta), x_des, atol=1e-15)  # contact x = -r sin(theta)
    literal = contact_to_foot_angle(x_des, P.r, math.pi / 6, literal_sign=True)
    np.testing.assert_allclose(literal, -theta)
    assert contact_to_foot_angle(np.array([0.5]), P.r, math.pi / 6)[0] == pytest.approx(-math.pi / 6)


def test_ankle_nl_offsets_and_clips_as_written():
    c2 = 0.05
    theta = com_to_foot_angle(np.array([0.01, -0.01, 0.0, 0.2]), P.r, c2, math.pi / 6)
    np.testing.assert_allclose(theta[:3], [-math.asin(0.1) - c2, math.asin(0.1) + c2, c2])
    assert theta[3] == pytest.approx(-math.pi / 6)


@pytest.mark.parametrize("margin", [0.0, 0.05, 0.1])
def test_ankle_range_bound_keeps_the_implied_ankle_angle_inside_the_range(margin):
    """theta_des never asks for an ankle angle theta - alpha outside the range minus the margin."""
    ranges = JointRanges()
    rng = np.random.default_rng(3)
    alpha = rng.uniform(-0.6, 0.6, 500)
    theta_des = rng.uniform(-math.pi / 6, math.pi / 6, 500)
    bounded = limit_to_ankle_range(theta_des, alpha, ranges, margin)
    q = np.column_stack([bounded, alpha, np.full_like(alpha, P.beta0)])
    a, ub = ranges.linear_bounds()
    ankle = q @ a[2:4].T - ub[2:4]  # dorsiflexion, plantarflexion excess
    assert np.all(ankle <= -margin + 1e-12)
    inside = (ankle_range_bounds(alpha, ranges, margin)[0] <= theta_des) & (
        theta_des <= ankle_range_bounds(alpha, ranges, margin)[1]
    )
    assert inside.any() and not inside.all()
    np.testing.assert_array_equal(bounded[inside], theta_des[inside])  # a bound, not a map
    # With the fall monitor's own check: no ankle violation left.
    assert not np.isin(
        joint_range_violation(q, ranges), ["ankle_dorsiflexion_max", "ankle_plantarflexion_max"]
    ).any()


BAND = CaptureFilterParams().band  # the supervisor's hand-over band (ControllerParams.com_handover_case3)


def test_supervisor_transition_table():
    s = SupervisorParams()
    big, mid, small = (
        s.com_enter_case2 * 1.5,
        (s.com_enter_case2 + s.com_exit_case2) / 2,
        s.com_exit_case2 / 2,
    )
    bent, half, straight = s.beta_enter_case3 * 1.5, (s.beta_enter_case3 + s.beta_exit_case3) / 2, 0.0
    cases = np.array([1, 1, 1, 2, 2, 2, 3, 3, 3, 1, 3])
    com = np.array([big, small, mid, small, small, mid, big, small, mid, small, small])
    beta = np.array([straight, bent, half, straight, bent, straight, straight, straight, half, half, half])
    expected = [2, 3, 1, 1, 3, 2, 2, 1, 3, 1, 3]
    np.testing.assert_array_equal(next_case(cases.astype(float), com, beta, s, BAND), expected)


def test_supervisor_switches_on_the_extrapolated_com():
    """com_signal = "xcom": a COM inside the band but moving out leaves Case 1, a COM back inside
    0.5 cm but still moving keeps Case 2, and Case 3 returns to Case 2 on the XCoM; "com_x" ignores it."""
    s = SupervisorParams()
    assert s.com_signal == "xcom"
    cases = np.array([1.0, 2.0, 2.0, 3.0])
    com = np.array([0.01, 0.002, 0.002, 0.005])
    xcom = np.array([0.025, 0.01, 0.002, 0.03])
    beta = np.array([0.0, 0.0, 0.0, 0.12])
    np.testing.assert_array_equal(next_case(cases, com, beta, s, BAND, xcom=xcom), [2, 2, 1, 2])
    com_x_table = SupervisorParams(com_signal="com_x")
    np.testing.assert_array_equal(next_case(cases, com, beta, com_x_table, BAND, xcom=xcom), [1, 1, 1, 3])
    # Case 3 returns to Case 2 only with COM_x outside the band in which Case 2 hands over to
    # Case 3, else the two would alternate sample by sample.
    three = np.array([3.0, 3.0])
    bent = np.array([0.12, 0.12])
    np.testing.assert_array_equal(
        next_case(three, np.array([0.002, 0.006]), bent, s, BAND, xcom=np.full(2, 0.03)), [3, 2]
    )
    # omega0 of the extrapolation: the inverted pendulum of the COM's height above the contact.
    assert math.sqrt(paper_constants(P).g_over_L) == pytest.approx(3.498, abs=1e-3)


def test_supervisor_hands_over_on_the_torso_rate_and_the_capture_band():
    """Case 2 hands a torso still moving to Case 3, not Case 1; it hands over only with the XCoM
    inside the capture band, or with the torso bent beyond beta_handover_case3; Case 3 ends only with
    the XCoM inside com_exit_case3. None drops a test."""
    s = SupervisorParams()
    assert (ControllerParams().com_handover_case3, s.beta_handover_case3) == (0.015, 0.5)
    assert (s.com_exit_case3, s.beta_rate_exit_case3) == (0.01, 0.2)
    cases = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0])
    com = np.full(8, 0.002)
    xcom = np.array([0.002, 0.002, 0.018, 0.012, 0.018, 0.012, 0.008, 0.008])
    beta = np.array([0.05, 0.05, 0.12, 0.12, 0.6, 0.05, 0.05, 0.05])
    beta_dot = np.array([0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    np.testing.assert_array_equal(
        next_case(cases, com, beta, s, BAND, xcom=xcom, beta_tilde_dot=beta_dot), [3, 1, 2, 3, 3, 3, 1, 3]
    )
    plain = replace(s, beta_handover_case3=None, com_exit_case3=None, beta_rate_exit_case3=None)
    np.testing.assert_array_equal(
        next_case(cases, com, beta, plain, None, xcom=xcom, beta_tilde_dot=beta_dot), [1, 1, 3, 3, 3, 1, 1, 1]
    )
    # No XCoM test: the bent torso changes nothing.
    np.testing.assert_array_equal(
        next_case(cases[2:5], com[2:5], beta[2:5], s, None, xcom=xcom[2:5]), [3, 3, 3]
    )
    assert (
        ControllerParams(supervisor=SupervisorParams(com_handover_in_band=False)).com_handover_case3 is None
    )
    with pytest.raises(ValueError, match="CaptureFilterParams.band = 0.001: must be at least"):
        ControllerParams(capture=CaptureFilterParams(band=0.001))
    ControllerParams(
        capture=CaptureFilterParams(band=0.001), supervisor=replace(s, com_handover_in_band=False)
    )


def test_coupled_thresholds_are_derived_from_their_one_owner():
    """The hand-over band is the capture filter's band; the capture filter's reach is Case 1's band."""
    params = ControllerParams(
        capture=CaptureFilterParams(band=0.012), supervisor=SupervisorParams(com_enter_case2=0.03)
    )
    assert (params.com_handover_case3, params.capture_max_xcom) == (0.012, 0.03)


# -- the controller and the closed loop ----------------------------------------


def test_controller_outputs_for_a_batch_equal_those_for_single_instances():
    rng = np.random.default_rng(11)
    n = 12
    x = np.tile(equilibrium(P).state, (n, 1)) + rng.normal(0, [0.05, 0.03, 0.2, 0.3, 0.3, 0.5], (n, 6))
    cases = rng.integers(1, 4, n).astype(float)

    def outputs(diagram, xs, cs):
        ctx = diagram.CreateDefaultContext()
        diagram.GetSubsystemByName("sample").GetMyMutableContextFromRoot(ctx).SetDiscreteState(xs.reshape(-1))
        diagram.GetSubsystemByName("supervisor").GetMyMutableContextFromRoot(ctx).SetDiscreteState(0, cs)
        diagram.get_input_port(0).FixValue(ctx, xs.reshape(-1))
        return [diagram.GetOutputPort(k).Eval(ctx) for k in ("tau", "case", "theta_des")]

    batch = outputs(build_switched_controller(body=P, batch_size=n), x, cases)
    single = build_switched_controller(body=P)
    for i in range(n):
        for got, whole, width in zip(
            outputs(single, x[i : i + 1], cases[i : i + 1]), batch, (2, 1, 1), strict=True
        ):
            np.testing.assert_array_equal(got, whole[i * width : (i + 1) * width])


def test_ankle_range_bound_keeps_the_controllers_theta_des_in_range_and_can_be_turned_off():
    """ControllerParams.ankle_range_margin: the diagram's theta_des keeps theta_des - alpha in range."""
    rng = np.random.default_rng(5)
    n = 40
    x = np.tile(equilibrium(P).state, (n, 1)) + rng.normal(0, [0.2, 0.2, 0.2, 0.3, 0.3, 0.5], (n, 6))
    cases = rng.integers(1, 4, n).astype(float)

    def theta_des(params):
        diagram = build_switched_controller(body=P, params=params, batch_size=n)
        ctx = diagram.CreateDefaultContext()
        diagram.GetSubsystemByName("sample").GetMyMutableContextFromRoot(ctx).SetDiscreteState(x.reshape(-1))
        diagram.GetSubsystemByName("supervisor").GetMyMutableContextFromRoot(ctx).SetDiscreteState(0, cases)
        diagram.get_input_port(0).FixValue(ctx, x.reshape(-1))
        return diagram.GetOutputPort("theta_des").Eval(ctx), diagram

    assert ControllerParams().ankle_range_margin == 0.0
    free, diagram = theta_des(ControllerParams(ankle_range_margin=None))
    assert not diagram.HasSubsystemNamed("ankle_range")
    for margin in (0.0, 0.05):
        bounded, diagram = theta_des(ControllerParams(ankle_range_margin=margin))
        assert diagram.HasSubsystemNamed("ankle_range")
        lo, hi = ankle_range_bounds(x[:, 1], JointRanges(), margin)
        assert np.all((bounded >= lo - 1e-12) & (bounded <= hi + 1e-12))
        np.testing.assert_array_equal(bounded, np.clip(free, lo, hi))
        assert np.any(bounded != free)
    with pytest.raises(ValueError, match="ankle_range_margin"):
        ControllerParams(ankle_range_margin=0.4)


def test_case1_closed_loop_is_locally_stable_at_the_equilibrium():
    s = sampled_data_stability(P, ControllerParams(), case=1)
    assert s.stable, f"spectral radius {s.spectral_radius}"
    assert np.max(s.continuous_equivalent.real) < 0


STIFF = AnklePIDParams(kp=800.0, ki=400.0, kd=30.0)
PENDULUM = Case1Params(design="pendulum")


def test_stiff_ankle_gains_destabilize_the_pendulum_design_not_the_inner_loop_one():
    """The analysis is not a rubber stamp: with the paper's pendulum model a stiff ankle PID
    destabilizes Case 1; designed on the inner loop it does not."""
    assert not sampled_data_stability(P, ControllerParams(case1=PENDULUM, ankle=STIFF), case=1).stable
    assert sampled_data_stability(P, ControllerParams(ankle=STIFF), case=1).stable
    weak = ControllerParams(case1=PENDULUM, ankle=AnklePIDParams(kp=50.0, ki=30.0, kd=10.0))
    assert sampled_data_stability(P, weak, case=1).stable  # the previous defaults


@pytest.mark.parametrize(("case1", "grows"), [(Case1Params(), False), (PENDULUM, True)])
def test_simulation_confirms_the_linear_stability_verdict(case1, grows):
    """A 0.5 mm lean decays under the default design and grows under the pendulum one with the
    same stiff ankle, as the eigenvalues say."""
    params = ControllerParams(case1=case1, ankle=STIFF)
    assert sampled_data_stability(P, params).stable is not grows
    sim = BatchSimulator(body=P, controller=params, batch_size=1, horizon=3.0)
    traj = sim.run(rigid_lean(0.0005, P)[None], record=[0], record_period=0.01).trajectories[0]
    early = traj.loc[(traj.t > 0.5) & (traj.t < 1.0), "COM_x"].abs().max()
    late = traj.loc[traj.t > 2.5, "COM_x"].abs().max()
    assert (late > 5 * early) if grows else (late < early / 5)


def _visited(case: np.ndarray) -> list[int]:
    """The sequence of cases a run passed through (each stay once)."""
    return [int(c) for c in case[np.r_[True, case[1:] != case[:-1]]]]


#: Case 2 with one gain in both directions (no forward gain): the Case 2 of the controllers below,
#: as their kicks were traced.
ONE_GAIN = Case2Params(q_com_dot_forward=None)
#: The supervisor and Case 3 before the extrapolated-COM rule (the paper's table on COM_x).
#: The defaults with the contact left out of the safety filter (unlimited torques, no friction
#: cone) and one Case 2 gain: the controller whose supervisor and capture filter the tests below
#: trace kick by kick.
NO_CONTACT = ControllerParams(contact_filter=ContactFilterParams(enabled=False), case2=ONE_GAIN)
COM_X_TABLE = ControllerParams(
    contact_filter=ContactFilterParams(enabled=False),
    case2=ONE_GAIN,
    case3=Case3Params(q_beta_dot=75.0),
    supervisor=SupervisorParams(
        com_signal="com_x",
        com_exit_case2=0.01,
        beta_exit_case3=0.05,
        com_handover_in_band=False,
        beta_handover_case3=None,
        com_exit_case3=None,
        beta_rate_exit_case3=None,
    ),
    range_filter=RangeFilterParams(enabled=False),
    capture=CaptureFilterParams(enabled=False),
)

#: The defaults without Case 3's capture filter and its hand-over tests (studies/kicks_sliding.toml):
#: the project's defaults before, whose Cases 2 and 3 alternate on the band's edge.
SLIDING = ControllerParams(
    contact_filter=ContactFilterParams(enabled=False),
    case2=ONE_GAIN,
    capture=CaptureFilterParams(enabled=False),
    supervisor=SupervisorParams(
        com_handover_in_band=False, beta_handover_case3=None, com_exit_case3=None, beta_rate_exit_case3=None
    ),
)

#: The weak-ankle defaults before issue 3: kp 50, the pendulum design of Case 1, no ankle-range bound.
PREVIOUS = replace(
    COM_X_TABLE,
    case1=Case1Params(design="pendulum"),
    ankle=AnklePIDParams(kp=50.0, ki=30.0, kd=10.0),
    ankle_range_margin=None,
)


#: When the kicks of the batches below begin [s]; each lasts 0.1 s. From the equilibrium nothing moves
#: before a kick, so a kick at 0.2 s is followed by what a kick at 1.0 s is (checked on SLIDING's kicks:
#: every metric after the kick equal to 1e-11 with the times shifted by 0.8 s); each batch but
#: ``previous`` ends 5 s after the kick.
KICK_START = 0.2


class Runs:
    """One batch of a controller over ``horizon`` [s]: every lean COM_x(0) [m] and kick F_x [N] (over
    [kick_start, kick_start + 0.1) s, from the equilibrium) that the tests below ask of it, read back
    by lean or by force.

    The simulator costs about as much per step for a batch of 1 as for a dozen, and a scenario's
    numbers do not depend on its batch (test_a_scenario_gives_the_same_numbers_in_any_batch), so
    each controller runs once for the whole module.
    """

    def __init__(
        self,
        params: ControllerParams,
        *,
        leans=(),
        kicks=(),
        record=(),
        kick_start: float = KICK_START,
        horizon: float = KICK_START + 5.0,
    ):
        self._rows = {("lean", c): i for i, c in enumerate(leans)}
        self._rows |= {("kick", f): len(leans) + i for i, f in enumerate(kicks)}
        x0 = [rigid_lean(c, P) for c in leans] + [equilibrium(P).state] * len(kicks)
        # A lean's row holds the no-kick schedule BatchSimulator.run gives when kicks is None.
        schedule = [[[0.0, 0.0, 0.0, 0.0]]] * len(leans) + [
            [[kick_start, kick_start + 0.1, f, 0.0]] for f in kicks
        ]
        sim = BatchSimulator(body=P, controller=params, batch_size=len(x0), horizon=horizon)
        self._result = sim.run(
            np.array(x0), np.array(schedule), record=[self._rows["kick", f] for f in record]
        )

    def leans(self, *com_x: float) -> pd.DataFrame:
        return self._metrics([("lean", c) for c in com_x])

    def kicks(self, *forces: float) -> pd.DataFrame:
        return self._metrics([("kick", f) for f in forces])

    def kick_trajectory(self, force: float) -> pd.DataFrame:
        return self._result.trajectories[self._rows["kick", force]]

    def _metrics(self, keys) -> pd.DataFrame:
        return self._result.metrics.iloc[[self._rows[k] for k in keys]].reset_index(drop=True)


@pytest.fixture(scope="module")
def defaults() -> Runs:
    # The leans begin at t = 0 and are judged on this batch's last second, [4.2, 5.2] s.
    return Runs(
        ControllerParams(),
        leans=(0.005, -0.005, 0.25, -0.2),
        kicks=(40.0, -40.0, -100.0, 150.0),
        record=(-100.0, 150.0),
    )


@pytest.fixture(scope="module")
def no_contact() -> Runs:
    return Runs(NO_CONTACT, kicks=(100.0, -80.0, 220.0, 240.0, -120.0), record=(100.0, -80.0))


@pytest.fixture(scope="module")
def com_x_table() -> Runs:
    return Runs(COM_X_TABLE, kicks=(100.0, -80.0, -120.0, 220.0, 240.0), record=(100.0, -80.0))


@pytest.fixture(scope="module")
def sliding() -> Runs:
    return Runs(SLIDING, kicks=(100.0, -80.0, -120.0, 220.0), record=(100.0, -80.0))


@pytest.fixture(scope="module")
def previous() -> Runs:
    # Both kicks are falls (the test below), 0.64 s and 1.3 s after the kick: a fall's reason is the first
    # limit crossed, fixed at its time, so 2 s after the kick decide it as 5 s would (and ``fallen`` says
    # it came within them).
    return Runs(PREVIOUS, kicks=(-100.0, 150.0), horizon=KICK_START + 2.0)


def test_small_lean_returns_to_the_equilibrium(defaults):
    m = defaults.leans(0.005, -0.005)
    assert m["stabilized"].all(), m[["fall_reason", "final_COM_x"]]
    assert np.all(np.abs(m["final_COM_x"]) < 1e-3)
    assert np.all(np.abs(m["final_beta"] - P.beta0) < 0.01)
    assert (m["final_case"] == 1).all()


def test_large_lean_falls_for_a_physical_reason(defaults):
    m = defaults.leans(0.25, -0.2)
    assert m["fallen"].all()
    assert set(m["fall_reason"]) <= {
        "lift_off",
        "contact_off_foot",
        "ankle_dorsiflexion",
        "ankle_plantarflexion",
        "hip_extension",
        "hip_flexion",
    }
    assert np.all(m["fall_time"] < 3.0)


@pytest.mark.parametrize("force", [100.0, -80.0])
def test_one_kick_passes_through_the_cases_in_order(force, no_contact, com_x_table, sliding):
    """The paper's order after a kick: 1 -> 2 first, Case 3 on the way, back in Case 1 for good;
    every Case 2 episode under 1 s. Exactly 1 -> 2 -> 3 -> 1 with the defaults and on the paper's
    COM_x table; without the capture filter (SLIDING) the extrapolated-COM rule alternates 2 <-> 3
    (and may re-enter 2 from 1) on the way."""
    for runs, exact in ((no_contact, True), (com_x_table, True), (sliding, False)):
        m, traj = runs.kicks(force).iloc[0], runs.kick_trajectory(force)
        assert m["stabilized"], m
        visited = _visited(traj["case"].to_numpy())
        if exact:
            assert visited == [1, 2, 3, 1], visited
            assert (m["switches_12"], m["switches_23"], m["switches_31"], m["switches"]) == (1, 1, 1, 3)
        else:
            assert visited[:2] == [1, 2] and 3 in visited and visited[-1] == 1, visited
            assert m["switches"] <= 15 and m["switches_32"] > 0, visited
        assert m["switches"] == sum(m[f"switches_{a}{b}"] for a, b in TRANSITIONS)
        assert 0 < m["case2_longest"] < 1.0
        assert (traj.loc[traj.t < KICK_START, "case"] == 1).all()  # nothing happens before the kick
        assert (traj.loc[traj.t > KICK_START + 2.0, "case"] == 1).all()  # and it is over within 2 s
    # The kick acts over exactly [KICK_START, KICK_START + 0.1); a row holds what acted over (t - h, t].
    kicked = traj.loc[traj.hip_force_x != 0, "t"]
    assert kicked.min() == pytest.approx(KICK_START + 0.001) and kicked.max() == pytest.approx(
        KICK_START + 0.1
    )
    assert len(kicked) == 100


def test_small_kicks_stay_in_case1(defaults):
    """A 40 N kick either way never leaves Case 1 (the extrapolated COM sends +60 N to Case 2)."""
    m = defaults.kicks(40.0, -40.0)
    assert m["stabilized"].all(), m
    assert (m["time_case2"] == 0).all() and (m["time_case3"] == 0).all()


def test_kicks_are_recovered_by_the_defaults_and_not_by_the_previous_weak_ankle(defaults, previous):
    """Issue 3: the stiff ankle with the inner-loop Case 1 design and theta_des inside the ankle's
    range recovers kicks that the weak-ankle defaults (kp 50, pendulum design, no bound) fell from."""
    forces = [-100.0, 150.0]
    old = previous.kicks(*forces)
    for f in forces:
        m, visited = defaults.kicks(f).iloc[0], _visited(defaults.kick_trajectory(f)["case"].to_numpy())
        assert m["stabilized"], m
        assert visited[:2] == [1, 2] and 3 in visited and visited[-1] == 1, visited
        assert 0 < m["case2_longest"] < 1.0
    assert list(old["fall_reason"]) == ["ankle_dorsiflexion", "hip_flexion"], old


def test_extrapolated_com_rule_recovers_kicks_the_com_x_table_does_not(sliding, com_x_table):
    """-120 N and 220 N kicks: the extrapolated-COM table without the capture filter (SLIDING)
    recovers both; the same controller on the paper's COM_x table (without the range filter) falls
    from both, the ankle past its dorsiflexion range or the torso past the hip's flexion range. (The
    defaults recover 220 N and fall from -120 N, test below.)"""
    new = sliding.kicks(-120.0, 220.0)
    old = com_x_table.kicks(-120.0, 220.0)
    assert new["stabilized"].all(), new
    assert (new["case2_longest"] < 1.0).all()
    assert list(old["fall_reason"]) == ["ankle_dorsiflexion", "hip_flexion"], old


def test_capture_filter_recovers_large_kicks_in_order_where_the_com_x_table_falls(no_contact, com_x_table):
    """220 N and 240 N kicks: the defaults recover both exactly 1 -> 2 -> 3 -> 1; the paper's COM_x
    table returns 3 -> 2 and falls from both, the torso past the hip's flexion range. The price of
    the order: a -120 N kick, which SLIDING recovers after 14 returns 3 -> 2, falls by hip extension."""
    both = no_contact.kicks(220.0, 240.0, -120.0)
    assert both["fall_reason"].iloc[2] == "hip_extension", both
    new = both.iloc[:2]
    old = com_x_table.kicks(220.0, 240.0)
    assert new["stabilized"].all(), new
    assert (new["switches"] == 3).all() and (new["switches_31"] == 1).all()
    assert (new["case2_longest"] < 1.0).all()
    assert list(old["fall_reason"]) == ["hip_flexion", "hip_flexion"], old
    assert (old["switches_32"] > 0).all()


def test_flat_ground_baseline_fails_where_the_switched_controller_does_not(defaults):
    """The paper: a flat-ground posture controller fails even from COM_x(0) = 5 mm."""
    x0 = rigid_lean(0.005, P)[None]
    # It falls at about 0.5 s: the fall and its reason are decided then, so 1 s shows what 5 s would.
    flat = BatchSimulator(
        body=P, batch_size=1, horizon=1.0, controller_diagram=build_flat_ground_controller(body=P)
    ).run(x0)
    assert flat.metrics["fallen"].iloc[0]
    # It falls by lifting off the log, and the sample that shows it is in the extremes.
    assert flat.metrics["fall_reason"].iloc[0] == "lift_off"
    assert flat.metrics["min_F_n"].iloc[0] <= 0
    assert np.isnan(flat.metrics["window_max_com_x"].iloc[0])
    assert defaults.leans(0.005)["stabilized"].iloc[0]


def test_a_scenario_gives_the_same_numbers_in_any_batch():
    x = np.array([rigid_lean(c, P) for c in (0.004, -0.003, 0.03)])
    kicks = np.zeros((3, 1, 4))
    kicks[2, 0] = [0.2, 0.3, 60.0, 0.0]
    # 0.5 s hold the kick and 0.2 s after it, where one row's numbers would show another row's.
    alone = BatchSimulator(body=P, batch_size=1, horizon=0.5).run(x[2:], kicks[2:]).metrics
    together = BatchSimulator(body=P, batch_size=4, horizon=0.5).run(x, kicks).metrics
    numeric = alone.select_dtypes("number").columns
    np.testing.assert_array_equal(alone[numeric].to_numpy(), together[numeric].iloc[2:].to_numpy())


# -- initial conditions and bad input ------------------------------------------


@pytest.mark.parametrize("com_x", [-0.05, 0.0, 0.096])
def test_rigid_lean_has_the_asked_com_and_the_equilibrium_hip_angle(com_x):
    x = rigid_lean(com_x, P)
    eq = equilibrium(P).state
    assert dynamics.com(x[:3], x[3:], P)[0] == pytest.approx(com_x, abs=1e-12)
    assert x[0] == 0 and x[2] - x[1] == pytest.approx(eq[2] - eq[1])
    np.testing.assert_array_equal(x[3:], 0.0)


def test_foot_roll_family_and_unknown_family():
    x = foot_roll(0.01, P)
    assert dynamics.com(x[:3], x[3:], P)[0] == pytest.approx(0.01, abs=1e-9)
    with pytest.raises(ValueError, match="unknown initial-condition family 'tilt'"):
        initial_state("tilt", 0.0, P)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: ControllerParams(control_period=0.0), "ControllerParams.control_period = 0.0: must be > 0"),
        (lambda: ControllerParams(design_model="magic"), "ControllerParams.design_model = 'magic'"),
        (lambda: AnklePIDParams(kp=-1.0), "AnklePIDParams.kp = -1.0: must be > 0"),
        (
            lambda: SupervisorParams(com_exit_case3=-0.1),
            "SupervisorParams.com_exit_case3 = -0.1: must be > 0",
        ),
        (
            lambda: SupervisorParams(com_enter_case2=0.01, com_exit_case2=0.02),
            "SupervisorParams.com_exit_case2 = 0.02: must be below",
        ),
    ],
)
def test_bad_controller_parameters_are_refused(make, message):
    with pytest.raises(ValueError) as err:
        make()
    assert message in str(err.value)
