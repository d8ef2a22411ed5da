"""The human-on-log plant checked against physics and against the paper's Eq. (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.symbolic import Expression, Variable
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import OutputPortSelection
from pydrake.systems.primitives import Linearize

from logbalance.plants import BodyParams, HumanOnLog, SingularFootError, equilibrium
from logbalance.plants import dynamics as dyn
from logbalance.plants import rolling_contact as rc

P = BodyParams()
RNG_SEED = 20261213


def random_states(n: int, seed: int = RNG_SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-1.0, 0.3, n)])
    v = rng.normal(0.0, 1.0, (n, 3))
    tau = rng.normal(60.0, 40.0, (n, 2))
    hip = rng.normal(0.0, 50.0, (n, 2))
    return q, v, tau, hip


def derivatives(plant, x: np.ndarray, tau: np.ndarray, hip: np.ndarray | None = None) -> np.ndarray:
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_tau_input_port().FixValue(context, tau)
    if hip is not None:
        plant.get_hip_force_input_port().FixValue(context, hip)
    return plant.EvalTimeDerivatives(context).CopyToVector()


# -- statics -----------------------------------------------------------------


def test_upright_posture_is_an_equilibrium():
    eq = equilibrium(P)
    np.testing.assert_allclose(eq.state, [0, 0, -math.pi / 6, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(eq.tau, [68.67, 68.67], atol=1e-9)
    xdot = derivatives(HumanOnLog(P), eq.state, eq.tau)
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)
    assert dyn.com(eq.q, np.zeros(3), P)[0] == pytest.approx(0.0, abs=1e-15)


def test_text_beta0_needs_a_leg_angle_and_is_then_an_equilibrium():
    p = BodyParams(beta0=-0.5)
    eq = equilibrium(p)
    assert eq.state[0] == 0.0 and eq.state[2] == -0.5
    assert eq.state[1] == pytest.approx(-6.546e-3, abs=1e-6)
    np.testing.assert_allclose(eq.tau, [68.67, 65.8443], atol=1e-4)
    np.testing.assert_allclose(derivatives(HumanOnLog(p), eq.state, eq.tau), 0.0, atol=1e-12)
    # With alpha = 0 instead, the COM sits 4.1 mm behind the contact (NOTES.md).
    q = np.array([0.0, 0.0, -0.5])
    assert dyn.com(q, np.zeros(3), p)[0] == pytest.approx(-4.1e-3, abs=5e-5)


def test_mass_matrix_at_equilibrium():
    m = dyn.mass_matrix(equilibrium(P).q, P)
    assert m[0, 0] == pytest.approx((P.m0 + P.m1 + P.m2) * P.l0**2)  # 0.7 kg m^2
    assert m[0, 0] == pytest.approx(0.7)
    np.testing.assert_allclose(m, m.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_contact_force_at_equilibrium_is_the_weight_and_normal():
    eq = equilibrium(P)
    f_n, f_t, demand, s = dyn.contact_outputs(eq.q, np.zeros(3), eq.tau, np.zeros(2), P)
    assert f_n == pytest.approx(P.total_mass * P.g, rel=1e-12)
    assert abs(f_t) < 1e-9 and abs(demand) < 1e-12
    assert s == pytest.approx(P.l0)


# -- the paper's equations as residuals ---------------------------------------


def test_paper_torque_lines_hold_at_random_states():
    q, v, tau, hip = random_states(200)
    hip[:, :] = 0.0  # Eq. (1) has no external force
    vdot = dyn.forward_dynamics(q, v, tau, hip, P)
    (x1, y1), (x2, y2) = dyn.positions(q, P)[1:]
    _, a1, a2 = dyn.accelerations(q, v, vdot, P)
    alpha, beta = q[:, 1], q[:, 2]
    m1, m2, l1, l2, g = P.m1, P.m2, P.l1, P.l2, P.g
    tau1_paper = (
        -a2[0] * m2 * (l2 * np.cos(beta) + l1 * np.cos(alpha))
        - m2 * (a2[1] + g) * (l2 * np.sin(beta) + l1 * np.sin(alpha))
        - a1[0] * l1 * m1 * np.cos(alpha)
        - (a1[1] + g) * l1 * m1 * np.sin(alpha)
    )
    tau2_paper = -a2[0] * l2 * m2 * np.cos(beta) - (a2[1] + g) * l2 * m2 * np.sin(beta)
    assert np.max(np.abs(tau1_paper - tau[:, 0])) < 1e-9
    assert np.max(np.abs(tau2_paper - tau[:, 1])) < 1e-9


def test_massless_foot_balances_moments_about_the_ankle():
    q, v, tau, hip = random_states(200)
    vdot = dyn.forward_dynamics(q, v, tau, hip, P)
    fx, fy = dyn.contact_force(q, v, vdot, hip, P)
    cx, cy = rc.contact_point(q[:, 0], P)
    (ax, ay), _, _ = dyn.positions(q, P)
    moment = (cx - ax) * fy - (cy - ay) * fx
    assert np.max(np.abs(moment - tau[:, 0])) < 1e-9
    # The paper's N = tau1 / (l0 - r theta) along the normal is the normal component.
    f_n, _ = rc.split_contact_force((fx, fy), q[:, 0])
    assert np.max(np.abs(f_n - tau[:, 0] / rc.contact_distance(q[:, 0], P))) < 1e-9


def test_lagrange_equations_hold_by_finite_differences_of_energy():
    """d/dt dL/dq' - dL/dq = Q, with the Lagrangian from energy() alone."""
    q, v, tau, hip = random_states(20)
    h_q = 1e-5
    DT = 1e-4
    h_v = 1.0  # L is quadratic in q', so a central difference in q' is exact at any step

    def lagrangian(qq, vv):
        kin, pot = dyn.energy(qq, vv, P)
        return kin - pot

    vdot = dyn.forward_dynamics(q, v, tau, hip, P)
    generalized = dyn.generalized_force(q, tau, hip, P)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1.0
        dl_dq = (lagrangian(q + h_q * e, v) - lagrangian(q - h_q * e, v)) / (2 * h_q)

        def dl_dv(qq_, vv_, e=e):
            return (lagrangian(qq_, vv_ + h_v * e) - lagrangian(qq_, vv_ - h_v * e)) / (2 * h_v)

        # d/dt of dL/dq' along (q', q''): a fourth-order central difference in time.
        def at(k, dl_dv=dl_dv, dt=DT):
            return dl_dv(q + v * k * dt + 0.5 * vdot * (k * dt) ** 2, v + vdot * k * dt)

        ddt = (-at(2) + 8 * at(1) - 8 * at(-1) + at(-2)) / (12 * DT)
        np.testing.assert_allclose(ddt - dl_dq, generalized[:, j], rtol=1e-6, atol=1e-6)


# -- the rolling contact -------------------------------------------------------


def test_ankle_jacobian_matches_finite_differences():
    theta = np.linspace(-0.6, 0.6, 13)
    h = 1e-6
    xp, yp = rc.ankle_position(theta + h, P)
    xm, ym = rc.ankle_position(theta - h, P)
    jx, jy = rc.ankle_jacobian(theta, P)
    np.testing.assert_allclose((xp - xm) / (2 * h), jx, atol=1e-8)
    np.testing.assert_allclose((yp - ym) / (2 * h), jy, atol=1e-8)
    kx, ky = rc.ankle_curvature(theta, P)
    jxp, jyp = rc.ankle_jacobian(theta + h, P)
    jxm, jym = rc.ankle_jacobian(theta - h, P)
    np.testing.assert_allclose((jxp - jxm) / (2 * h), kx, atol=1e-8)
    np.testing.assert_allclose((jyp - jym) / (2 * h), ky, atol=1e-8)


def test_contact_point_does_not_slip():
    """The material point of the foot at the contact has zero velocity."""
    theta = np.linspace(-0.5, 0.5, 11)
    s = rc.contact_distance(theta, P)  # the material point under the contact now
    h = 1e-6
    xp, yp = rc.foot_point(theta + h, s, P)
    xm, ym = rc.foot_point(theta - h, s, P)
    np.testing.assert_allclose((xp - xm) / (2 * h), 0.0, atol=1e-8)
    np.testing.assert_allclose((yp - ym) / (2 * h), 0.0, atol=1e-8)
    # ... while a point away from the contact does move.
    xp, yp = rc.foot_point(theta + h, s + 0.05, P)
    xm, ym = rc.foot_point(theta - h, s + 0.05, P)
    np.testing.assert_allclose(np.hypot(xp - xm, yp - ym) / (2 * h), 0.05, rtol=1e-6)
    # The contact point lies on the log and on the foot.
    cx, cy = rc.contact_point(theta, P)
    fx, fy = rc.foot_point(theta, s, P)
    np.testing.assert_allclose(np.hypot(cx, cy), P.r, atol=1e-15)
    np.testing.assert_allclose([fx, fy], [cx, cy], atol=1e-15)


def test_paper_ankle_coordinates():
    theta = np.linspace(-0.5, 0.5, 7)
    x0, y0 = rc.ankle_position(theta, P)
    r, l0 = P.r, P.l0
    np.testing.assert_allclose(x0, -r * np.sin(theta) + theta * r * np.cos(theta) - l0 * np.cos(theta))
    np.testing.assert_allclose(y0, r * np.cos(theta) + theta * r * np.sin(theta) - l0 * np.sin(theta))


# -- the LeafSystem ------------------------------------------------------------


def test_linearization_matches_finite_differences_and_is_unstable():
    plant = HumanOnLog(P)
    eq = equilibrium(P)
    context = plant.CreateDefaultContext()
    context.SetContinuousState(eq.state)
    plant.get_tau_input_port().FixValue(context, eq.tau)
    lin = Linearize(
        plant,
        context,
        input_port_index=plant.get_tau_input_port().get_index(),
        output_port_index=plant.GetOutputPort("state").get_index(),
    )
    h = 1e-6
    a_fd = np.zeros((6, 6))
    b_fd = np.zeros((6, 2))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        a_fd[:, j] = (derivatives(plant, eq.state + e, eq.tau) - derivatives(plant, eq.state - e, eq.tau)) / (
            2 * h
        )
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        b_fd[:, j] = (derivatives(plant, eq.state, eq.tau + e) - derivatives(plant, eq.state, eq.tau - e)) / (
            2 * h
        )
    np.testing.assert_allclose(lin.A(), a_fd, atol=1e-5)
    np.testing.assert_allclose(lin.B(), b_fd, atol=1e-7)
    assert np.max(np.linalg.eigvals(lin.A()).real) > 1.0  # an inverted pendulum, and then some


def test_energy_is_conserved_with_conservative_joint_springs():
    """Torsional springs at the ankle and hip do no net work: T + V_gravity + V_springs is constant.

    (With tau = 0 the massless foot carries no normal force, tau1 = (l0 - r theta) F_n, so
    the body falls freely and the foot spins to the singular angle: no test of anything.)
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import AffineSystem

    eq = equilibrium(P)
    k1, k2 = 1500.0, 800.0  # N m/rad
    eta0 = eq.state[2] - eq.state[1]
    # tau1 = tau1_eq - k1 (alpha - theta), tau2 = tau2_eq - k2 (eta - eta0): an AffineSystem of the state.
    d = np.array([[k1, -k1, 0, 0, 0, 0], [0, k2, -k2, 0, 0, 0]], dtype=float)
    y0 = eq.tau + np.array([0.0, -k2 * (-eta0)])
    springs = AffineSystem(
        A=np.zeros((0, 0)), B=np.zeros((0, 6)), f0=np.zeros(0), C=np.zeros((2, 0)), D=d, y0=y0
    )
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(P))
    builder.AddNamedSystem("springs", springs)
    builder.Connect(plant.GetOutputPort("state"), springs.get_input_port())
    builder.Connect(springs.get_output_port(), plant.get_tau_input_port())
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    x0 = eq.state + np.array([0.01, -0.01, 0.02, 0.0, 0.0, 0.0])
    context.SetContinuousState(x0)
    # A tight integrator: fifth-order Runge-Kutta at a fixed 0.2 ms step.
    integrator = ResetIntegratorFromFlags(simulator, "runge_kutta5", 2e-4)
    integrator.set_fixed_step_mode(True)

    def total(x):
        kin, pot = dyn.energy(x[:3], x[3:], P)
        ankle, eta = x[1] - x[0], x[2] - x[1]
        springs_pot = (
            0.5 * k1 * ankle**2 - eq.tau[0] * ankle + 0.5 * k2 * (eta - eta0) ** 2 - eq.tau[1] * (eta - eta0)
        )
        return kin + pot + springs_pot

    e0 = total(x0)
    simulator.AdvanceTo(1.0)
    x1 = context.get_continuous_state_vector().CopyToVector()
    assert np.max(np.abs(x1 - x0)) > 0.01  # it moved
    kin1, _ = dyn.energy(x1[:3], x1[3:], P)
    assert kin1 > 1e-3  # energy really moved between its forms
    assert abs(total(x1) - e0) / abs(e0) < 1e-6


def test_batch_equals_single_instances():
    n = 50
    q, v, tau, hip = random_states(n, seed=7)
    x = np.hstack([q, v])
    batch = HumanOnLog(P, batch_size=n)
    ctx = batch.CreateDefaultContext()
    ctx.SetContinuousState(x.reshape(-1))
    batch.get_tau_input_port().FixValue(ctx, tau.reshape(-1))
    batch.get_hip_force_input_port().FixValue(ctx, hip.reshape(-1))
    xdot = batch.EvalTimeDerivatives(ctx).CopyToVector().reshape(n, 6)
    outputs = {
        name: batch.GetOutputPort(name).Eval(ctx).reshape(n, -1)
        for name in ("state", "com", "contact", "positions")
    }
    single = HumanOnLog(P)
    sctx = single.CreateDefaultContext()
    for i in range(n):
        sctx.SetContinuousState(x[i])
        single.get_tau_input_port().FixValue(sctx, tau[i])
        single.get_hip_force_input_port().FixValue(sctx, hip[i])
        np.testing.assert_array_equal(single.EvalTimeDerivatives(sctx).CopyToVector(), xdot[i])
        for name, out in outputs.items():
            np.testing.assert_array_equal(single.GetOutputPort(name).Eval(sctx), out[i])


def test_unconnected_inputs_read_as_zero():
    plant = HumanOnLog(P)
    eq = equilibrium(P)
    ctx = plant.CreateDefaultContext()
    ctx.SetContinuousState(eq.state)
    xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
    expected = dyn.forward_dynamics(eq.q, np.zeros(3), np.zeros(2), np.zeros(2), P)
    np.testing.assert_allclose(xdot[3:], expected, atol=1e-14)
    assert np.linalg.norm(xdot[3:]) > 1.0


def test_frozen_instances_do_not_move_and_do_not_poison_the_batch():
    plant = HumanOnLog(P, batch_size=2)
    eq = equilibrium(P)
    ctx = plant.CreateDefaultContext()
    x = np.concatenate([eq.state + 0.01, np.full(6, np.nan)])
    ctx.SetContinuousState(x)
    plant.get_tau_input_port().FixValue(ctx, np.concatenate([eq.tau, [np.nan, np.nan]]))
    plant.get_frozen_input_port().FixValue(ctx, [0.0, 1.0])
    xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
    assert np.all(np.isfinite(xdot[:6])) and np.linalg.norm(xdot[:6]) > 0
    np.testing.assert_array_equal(xdot[6:], 0.0)


def test_plant_converts_to_autodiff_and_symbolic():
    plant = HumanOnLog(P)
    eq = equilibrium(P)
    ad = plant.ToAutoDiffXd()
    ctx = ad.CreateDefaultContext()
    ctx.SetContinuousState(InitializeAutoDiff(eq.state).reshape(-1))
    ad.get_tau_input_port().FixValue(ctx, np.array([AutoDiffXd(t) for t in eq.tau]))
    xdot = ad.EvalTimeDerivatives(ctx).CopyToVector()
    jac = np.vstack([d.derivatives() for d in xdot])
    lin = Linearize(
        plant,
        _fixed_context(plant, eq),
        input_port_index=plant.get_tau_input_port().get_index(),
        output_port_index=OutputPortSelection.kNoOutput,
    )
    np.testing.assert_allclose(jac, lin.A(), atol=1e-12)
    sym = plant.ToSymbolic()
    sctx = sym.CreateDefaultContext()
    x = [Variable(name) for name in ("theta", "alpha", "beta", "theta_dot", "alpha_dot", "beta_dot")]
    sctx.SetContinuousState([Expression(xi) for xi in x])
    tau = [Variable("tau1"), Variable("tau2")]
    sym.get_tau_input_port().FixValue(sctx, [Expression(t) for t in tau])
    with np.errstate(invalid="ignore"):  # numpy probes object arrays of Expression
        theta_ddot = sym.EvalTimeDerivatives(sctx).CopyToVector()[3]
    assert {v.get_name() for v in theta_ddot.GetVariables()} >= {"theta", "alpha", "beta", "tau1", "tau2"}
    at_equilibrium = {xi: float(val) for xi, val in zip(x, eq.state, strict=True)}
    at_equilibrium.update(dict(zip(tau, eq.tau, strict=True)))
    assert abs(theta_ddot.Evaluate(at_equilibrium)) < 1e-9
    at_equilibrium[tau[0]] = 0.0  # without ankle torque the foot accelerates
    assert abs(theta_ddot.Evaluate(at_equilibrium)) > 1.0


def _fixed_context(plant, eq):
    ctx = plant.CreateDefaultContext()
    ctx.SetContinuousState(eq.state)
    plant.get_tau_input_port().FixValue(ctx, eq.tau)
    return ctx


def test_linearize_works_on_a_diagram_containing_the_plant():
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    eq = equilibrium(P)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(P))
    torque = builder.AddNamedSystem("torque", ConstantVectorSource(eq.tau))
    builder.Connect(torque.get_output_port(), plant.get_tau_input_port())
    builder.ExportOutput(plant.GetOutputPort("com"), "com")
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    ctx.SetContinuousState(eq.state)
    lin = Linearize(diagram, ctx)
    assert lin.A().shape == (6, 6) and lin.C().shape == (4, 6)
    # COM_x' row of C: d(COM_x_dot)/d(q') at the equilibrium.
    assert abs(lin.C()[2, 3:]).max() > 0


# -- bad input -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("m1", -35.0, "BodyParams.m1 = -35.0: must be > 0"),
        ("r", 0.0, "BodyParams.r = 0.0: must be > 0"),
        ("l2", float("nan"), "BodyParams.l2 = nan: must be finite"),
        ("beta0", 2.0, "BodyParams.beta0 = 2.0: must lie in (-pi/2, pi/2)"),
        ("toe", 0.05, "BodyParams.toe = 0.05: must exceed l0"),
        ("g", "9.81", "BodyParams.g = '9.81': must be a real number"),
    ],
)
def test_bad_parameters_are_refused_with_the_field_named(field, value, message):
    with pytest.raises((ValueError, TypeError)) as err:
        BodyParams(**{field: value})
    assert message in str(err.value)


def test_bad_batch_size_is_refused():
    with pytest.raises(ValueError, match="batch_size = 0: must be a positive integer"):
        HumanOnLog(P, batch_size=0)


def test_state_at_the_singular_foot_angle_is_a_clear_error():
    plant = HumanOnLog(P, batch_size=2)
    eq = equilibrium(P)
    bad = eq.state.copy()
    bad[0] = P.theta_singular
    ctx = plant.CreateDefaultContext()
    ctx.SetContinuousState(np.concatenate([eq.state, bad]))
    with pytest.raises(SingularFootError, match="instance 1: theta = 1.000000 rad"):
        plant.EvalTimeDerivatives(ctx)
    # A frozen instance there is not an error: the batch goes on.
    plant.get_frozen_input_port().FixValue(ctx, [0.0, 1.0])
    assert np.all(plant.EvalTimeDerivatives(ctx).CopyToVector()[6:] == 0.0)


@pytest.mark.parametrize("com_x", [-0.08, -0.01, 0.0, 0.05, 0.14])
def test_foot_roll_turns_the_whole_equilibrium_posture_with_the_foot(com_x):
    from logbalance.plants.initial_conditions import foot_roll

    eq = dyn.equilibrium(P)
    x = foot_roll(com_x, P)
    assert dyn.com(x[:3], x[3:], P)[0] == pytest.approx(com_x, abs=1e-12)
    np.testing.assert_allclose(x[:3] - eq.state[:3], x[0], atol=1e-12)  # one roll angle for all three
    assert np.sign(x[0]) == -np.sign(com_x) or com_x == 0.0  # rolling back moves the COM forward
    np.testing.assert_array_equal(x[3:], 0.0)


def test_foot_roll_refuses_a_com_beyond_the_foot_tilt_bound():
    from logbalance.plants.initial_conditions import foot_roll

    reachable = r"\(reachable: \[-0.406, 0.406\] m\)"
    with pytest.raises(ValueError, match=r"foot_roll: COM_x = 0.5 m is not reached .* " + reachable):
        foot_roll(0.5, P)


def test_accelerations_are_affine_in_the_torques_as_eq_1_says():
    """affine_in_torques' a0 + a1 tau1 + a2 tau2 is forward_dynamics without the hip force."""
    q, v, tau, _ = random_states(15)
    a0, a1, a2 = dyn.affine_in_torques(q, v, P)
    expected = dyn.forward_dynamics(q, v, tau, np.zeros((15, 2)), P)
    np.testing.assert_allclose(a0 + a1 * tau[:, :1] + a2 * tau[:, 1:], expected, rtol=1e-10, atol=1e-9)
    single = dyn.affine_in_torques(q[0], v[0], P)  # one instance, without a batch axis
    np.testing.assert_allclose(single[2], a2[0], rtol=1e-14)
