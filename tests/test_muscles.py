"""The muscle actuators checked against geometry, virtual work, the paper's numbers and Drake."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.symbolic import Expression, Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from logbalance.plants import dynamics as dyn
from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import HumanOnLog
from logbalance.plants.muscle_actuators import (
    MuscleActuators,
    activation_rate,
    clip_activation,
    muscle_forces,
    out_of_range,
)
from logbalance.plants.muscle_params import MuscleParams

BODY = BodyParams()
MUSCLE = MuscleParams()
EQ = dyn.equilibrium(BODY)
RNG_SEED = 20261214
#: Eq. (1)'s map of [tau1, tau2] onto (theta, alpha, beta), as the paper writes it (B tau).
B = np.array([[-1.0, 0.0], [1.0, -1.0], [0.0, 1.0]])


def random_q(n: int, seed: int = RNG_SEED) -> np.ndarray:
    """Postures around the upright one, joints well inside +-pi/2 (the muscles' side of each joint)."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-1.0, 0.3, n)])


def random_state(n: int, seed: int = RNG_SEED) -> np.ndarray:
    rng = np.random.default_rng(seed + 1)
    return np.column_stack([random_q(n, seed), rng.normal(0.0, 1.0, (n, 3))])


def outputs(system, state: np.ndarray, activation: np.ndarray | None = None) -> dict[str, np.ndarray]:
    context = system.CreateDefaultContext()
    system.get_state_input_port().FixValue(context, state.reshape(-1))
    if activation is not None:
        system.get_activation_input_port().FixValue(context, activation.reshape(-1))
    names = ("tau", "muscle_force", "moment_arm", "activation_excess")
    return {name: system.GetOutputPort(name).Eval(context) for name in names}


# -- geometry ----------------------------------------------------------------


def test_insertion_points_at_equilibrium():
    pts = mg.insertion_points(EQ.q, BODY, MUSCLE)
    expected = {
        "B": (-0.1, 0.1),
        "C": (-0.1, 0.9),
        "D": (0.05, 0.1),
        "E": (-0.25, 0.1),  # NOTES.md: E_y = B_y - l4 sin(theta), not l4 sin(theta) = 0
        "G": (-0.1, 0.3),
        "P": (-0.1, 0.7),
        "Q": (-0.1, 1.1),
        "R": (-0.1 + 0.2 * math.cos(math.pi / 6), 0.9 - 0.1),
    }
    for name, xy in expected.items():
        np.testing.assert_allclose(getattr(pts, name), xy, atol=1e-15, err_msg=name)


def test_points_ride_on_the_plant_kinematics():
    q = random_q(50)
    pts = mg.insertion_points(q, BODY, MUSCLE)
    ankle, hip, head = dyn.positions(q, BODY)
    np.testing.assert_array_equal(pts.B, ankle)
    np.testing.assert_array_equal(pts.C, hip)
    theta, alpha, beta = q.T
    # E mirrors D through the ankle along the foot; G, P, Q on the leg; R on the torso's normal.
    np.testing.assert_allclose(np.add(pts.D, pts.E) / 2, ankle, atol=1e-15)
    np.testing.assert_allclose(
        pts.G, (ankle[0] - 0.2 * np.sin(alpha), ankle[1] + 0.2 * np.cos(alpha)), atol=1e-15
    )
    np.testing.assert_allclose(pts.Q[1] - pts.P[1], 0.4 * np.cos(alpha), atol=1e-15)
    rc = np.subtract(pts.R, hip)
    torso = np.subtract(head, hip)
    np.testing.assert_allclose(np.hypot(*rc), MUSCLE.l7, atol=1e-15)
    np.testing.assert_allclose(rc[0] * torso[0] + rc[1] * torso[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(rc, (0.2 * np.cos(beta), 0.2 * np.sin(beta)), atol=1e-15)
    np.testing.assert_allclose(pts.D[1] - ankle[1], 0.15 * np.sin(theta), atol=1e-15)


def test_geometric_ankle_moment_arms_equal_the_paper_formula():
    q = random_q(200)
    h = mg.moment_arms(q, BODY, MUSCLE)
    literal = mg.paper_ankle_moment_arms(q, BODY, MUSCLE)
    assert np.max(np.abs(h[:, :2] - literal)) < 1e-12
    assert np.all(h[:, :2] > 0.05)  # a real lever everywhere in this range, not a trivial zero


def test_hip_moment_arm_is_0100_geometric_and_0058_literal_at_equilibrium():
    h = mg.moment_arms(EQ.q, BODY, MUSCLE)
    literal = mg.paper_hip_moment_arms(EQ.q, BODY, MUSCLE)
    np.testing.assert_allclose(h, [0.12, 0.12, -0.100, -math.sqrt(3) / 10], atol=1e-12)
    # Signed as in the paper's tau2 = F4 h4 - F3 h3; NOTES.md quotes the magnitudes.
    assert abs(h[2]) == pytest.approx(0.100, abs=1e-12)
    assert abs(literal[0]) == pytest.approx(0.05774, abs=1e-5)
    assert literal[0] < 0  # the paper's s_h = l6 l7 sin(7 pi / 6) has the geometric sign ...
    assert abs(h[2] - literal[0]) > 0.04  # ... but not its size
    # Away from the upright posture the literal formula is off by more than the ankle's 1e-12.
    q = random_q(200)
    err = np.abs(mg.moment_arms(q, BODY, MUSCLE)[:, 2:] - mg.paper_hip_moment_arms(q, BODY, MUSCLE))
    assert np.median(err) > 0.01


def test_moment_arms_are_the_virtual_work_of_the_muscle_lengths():
    """Unit tension in muscle i does generalized work -d(length_i)/dq, which must equal B tau_i."""
    q = random_q(40, seed=7)
    h = mg.moment_arms(q, BODY, MUSCLE)
    step = 1e-6
    grad = np.zeros((len(q), 4, 3))
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = step
        grad[:, :, k] = (
            mg.muscle_lengths(q + dq, BODY, MUSCLE) - mg.muscle_lengths(q - dq, BODY, MUSCLE)
        ) / (2 * step)
    for i in range(4):
        tau = mg.joint_torques(np.broadcast_to(np.eye(4)[i], h.shape), h)  # the paper's lines, F_i = 1 N
        np.testing.assert_allclose(-grad[:, i, :], tau @ B.T, atol=1e-8, err_msg=f"muscle {i + 1}")


def test_joint_torques_follow_the_paper_lines():
    rng = np.random.default_rng(RNG_SEED)
    forces, h = rng.uniform(0, 1000, (30, 4)), rng.normal(0, 0.1, (30, 4))
    tau = mg.joint_torques(forces, h)
    np.testing.assert_allclose(tau[:, 0], forces[:, 1] * h[:, 1] - forces[:, 0] * h[:, 0], rtol=1e-14)
    np.testing.assert_allclose(tau[:, 1], forces[:, 3] * h[:, 3] - forces[:, 2] * h[:, 2], rtol=1e-14)


# -- equilibrium forces ------------------------------------------------------------


def test_equilibrium_forces_hold_the_equilibrium_torques():
    f0 = mg.equilibrium_forces(BODY, MUSCLE)
    print(f"derived F0 = {np.round(f0, 3)} N (paper: 0, 572, 602, 0 N)")
    assert f0[1] == pytest.approx(572.25, abs=0.01)  # 68.67 N m / 0.12 m, the paper's 572 N
    assert f0[2] == pytest.approx(686.70, abs=0.01)  # 68.67 N m / 0.100 m, not the paper's 602 N
    assert f0[0] == 0.0 and f0[3] == 0.0
    tau = mg.joint_torques(f0, mg.moment_arms(EQ.q, BODY, MUSCLE))
    np.testing.assert_allclose(tau, EQ.tau, atol=1e-10)


def test_equilibrium_forces_with_one_given_balance_with_the_other():
    f0 = mg.equilibrium_forces(BODY, MuscleParams(F3_0=800.0))
    # tau2 = F3 * 0.1 - F4 * 0.1732 = 68.67 N m  ->  F4 = (80 - 68.67) / 0.1732
    assert f0[3] == pytest.approx((80.0 - 68.67) / (math.sqrt(3) / 10), rel=1e-9)
    with pytest.raises(ValueError, match="F4_0 = None.*push"):
        mg.equilibrium_forces(BODY, MuscleParams(F3_0=100.0))
    f0 = mg.equilibrium_forces(BODY, MuscleParams(F1_0=1.0, F2_0=2.0, F3_0=3.0, F4_0=4.0))
    np.testing.assert_array_equal(f0, [1, 2, 3, 4])


def test_muscles_hold_the_plant_at_equilibrium_and_linearize():
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", HumanOnLog(BODY))
    muscles = builder.AddNamedSystem("muscles", MuscleActuators(BODY, MUSCLE))
    builder.Connect(plant.GetOutputPort("state"), muscles.get_state_input_port())
    builder.Connect(muscles.GetOutputPort("tau"), plant.get_tau_input_port())
    builder.ExportInput(muscles.get_activation_input_port(), "activation")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetContinuousState(EQ.state)
    diagram.get_input_port(0).FixValue(context, np.zeros(4))
    np.testing.assert_allclose(diagram.EvalTimeDerivatives(context).CopyToVector(), 0.0, atol=1e-10)
    lin = Linearize(diagram, context)
    # Ankle activations move only the ankle torque: columns of B M^-1 times F_max h.
    m_inv = np.linalg.inv(dyn.mass_matrix(EQ.q, BODY))
    d_tau = 800.0 * np.array([[-0.12, 0.12, 0, 0], [0, 0, 0.100, -math.sqrt(3) / 10]])  # -F^max h3, F^max h4
    expected = m_inv @ B @ d_tau
    np.testing.assert_allclose(lin.B()[3:], expected, rtol=1e-9, atol=1e-9)


# -- force law and activation policy -----------------------------------------


def test_activations_outside_unit_interval_are_clipped_counted_and_never_push():
    rng = np.random.default_rng(RNG_SEED)
    n = 20
    a = rng.normal(0.5, 1.0, (n, 4))
    system = MuscleActuators(BODY, MuscleParams(F1_0=0.0, F4_0=0.0), batch_size=n)
    y = outputs(system, random_state(n), a)
    mask = out_of_range(a)
    assert 20 < mask.sum() < 60  # the draw puts about half the inputs out of range
    excess = y["activation_excess"].reshape(n, 4)
    assert np.count_nonzero(excess) == mask.sum()
    np.testing.assert_allclose(excess[mask], (a - np.clip(a, 0, 1))[mask])
    forces = y["muscle_force"].reshape(n, 4)
    f0 = system.f0
    assert np.all(forces >= 0.0)
    np.testing.assert_allclose(forces, np.clip(a, 0, 1) * 800.0 + f0)
    assert np.all(forces[a < 0] == np.broadcast_to(f0, (n, 4))[a < 0])  # F1 = 0 at a1 < 0: no push
    assert np.all(forces[a > 1] == (800.0 + np.broadcast_to(f0, (n, 4)))[a > 1])
    assert np.isnan(clip_activation(np.array([np.nan]))[0]) and out_of_range(np.array([np.nan]))[0]


def test_raise_policy_names_instance_and_muscle():
    system = MuscleActuators(BODY, MuscleParams(activation_policy="raise"), batch_size=2)
    state = np.tile(EQ.state, 2)
    ok = outputs(system, state, np.array([0.0, 1.0, 0.5, 0.2, 0.1, 0.0, 0.0, 1.0]))
    assert ok["muscle_force"][1] == pytest.approx(800.0 + 572.25)
    with pytest.raises(ValueError, match="instance 1: activation a3 = 1.2"):
        outputs(system, state, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.2, 0.0]))["tau"]


def test_batch_of_20_equals_20_singles():
    n = 20
    rng = np.random.default_rng(RNG_SEED + 5)
    state, a = random_state(n), rng.uniform(-0.2, 1.2, (n, 4))
    batch = outputs(MuscleActuators(BODY, MUSCLE, batch_size=n), state, a)
    single = MuscleActuators(BODY, MUSCLE)
    for k in range(n):
        one = outputs(single, state[k], a[k])
        for name, value in one.items():
            width = value.size
            np.testing.assert_array_equal(batch[name][k * width : (k + 1) * width], value, err_msg=name)
    # With activation dynamics the derivatives too.
    params = MuscleParams(activation_dynamics=True)
    e = rng.uniform(0, 1, (n, 4))
    dyn_batch = MuscleActuators(BODY, params, batch_size=n)
    context = dyn_batch.CreateDefaultContext()
    context.SetContinuousState(e.reshape(-1))
    dyn_batch.get_state_input_port().FixValue(context, state.reshape(-1))
    dyn_batch.get_activation_input_port().FixValue(context, a.reshape(-1))
    edot = dyn_batch.EvalTimeDerivatives(context).CopyToVector().reshape(n, 4)
    np.testing.assert_array_equal(edot, activation_rate(np.clip(a, 0, 1), e, params))


# -- scalar conversion -------------------------------------------------------


def test_converts_to_autodiff_with_exact_gradients():
    system = MuscleActuators(BODY, MUSCLE).ToAutoDiffXd()
    context = system.CreateDefaultContext()
    a = InitializeAutoDiff(np.array([0.0, 0.3, 1.0, 0.7]))  # 0 and 1 on the range's edges keep F^max
    system.get_state_input_port().FixValue(context, EQ.state)
    system.get_activation_input_port().FixValue(context, a[:, 0])
    tau = system.GetOutputPort("tau").Eval(context)
    h = mg.moment_arms(EQ.q, BODY, MUSCLE)
    expected = 800.0 * np.array([[-h[0], h[1], 0, 0], [0, 0, -h[2], h[3]]])
    np.testing.assert_allclose(ExtractGradient(tau), expected, atol=1e-12)
    # Moment arms by AutoDiff of the geometry match the virtual-work identity exactly.
    q = InitializeAutoDiff(EQ.q)[:, 0]
    dlen = ExtractGradient(mg.muscle_lengths(q, BODY, MUSCLE))
    np.testing.assert_allclose(-dlen[1], [-h[1], h[1], 0.0], atol=1e-14)  # d(length2)/d(theta, alpha)


def test_converts_to_symbolic_and_agrees_with_double():
    system = MuscleActuators(BODY, MUSCLE)
    symbolic = system.ToSymbolic()
    x = [Variable(n) for n in ("theta", "alpha", "beta", "theta_dot", "alpha_dot", "beta_dot")]
    u = [Variable(f"a{i}") for i in range(1, 5)]
    context = symbolic.CreateDefaultContext()
    symbolic.get_state_input_port().FixValue(context, np.array([Expression(v) for v in x]))
    symbolic.get_activation_input_port().FixValue(context, np.array([Expression(v) for v in u]))
    # Under pytest numpy reports a stale floating-point "invalid" flag after object-array
    # ufuncs (a bare np.sin of an Expression array in an empty test does it too); not ours.
    with np.errstate(invalid="ignore"):
        tau = symbolic.GetOutputPort("tau").Eval(context)
    state, a = random_state(1)[0], np.array([0.1, 0.9, 0.4, 1.3])
    env = dict(zip(x + u, np.concatenate([state, a]), strict=True))
    got = [t.Evaluate(env) for t in tau]
    np.testing.assert_allclose(got, outputs(system, state, a)["tau"], rtol=1e-13)
    smooth = MuscleActuators(BODY, MuscleParams(activation_dynamics=True, activation_smoothing=0.01))
    assert smooth.ToSymbolic().num_continuous_states() == 4


# -- activation dynamics -----------------------------------------------------


def step_response(params: MuscleParams, e0: float, u: float, t: float) -> float:
    builder = DiagramBuilder()
    muscles = builder.AddNamedSystem("muscles", MuscleActuators(BODY, params))
    state = builder.AddNamedSystem("state", ConstantVectorSource(EQ.state))
    drive = builder.AddNamedSystem("drive", ConstantVectorSource(np.full(4, u)))
    builder.Connect(state.get_output_port(), muscles.get_state_input_port())
    builder.Connect(drive.get_output_port(), muscles.get_activation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    context = simulator.get_mutable_context()
    context.SetContinuousState(np.full(4, e0))
    simulator.AdvanceTo(t)
    forces = muscles.GetOutputPort("muscle_force").Eval(muscles.GetMyContextFromRoot(context))
    e = (forces - muscles.f0) / 800.0
    assert np.ptp(e) < 1e-12
    return float(e[0])


def test_step_response_reaches_63_percent_at_the_time_constants():
    params = MuscleParams(activation_dynamics=True)
    rise = step_response(params, 0.0, 1.0, params.tau_act)
    assert rise == pytest.approx(1.0 - math.exp(-1.0), abs=1e-6)  # 0.632
    fall = step_response(params, 1.0, 0.0, params.tau_deact)
    assert fall == pytest.approx(math.exp(-1.0), abs=1e-6)  # 63 % of the way down
    # Deactivation is slower: a quarter of tau_deact takes it only 22 % down.
    assert step_response(params, 1.0, 0.0, params.tau_act) == pytest.approx(math.exp(-0.25), abs=1e-6)


def test_linearized_activation_dynamics_at_rest():
    """At u = e the sharp switch takes the deactivation branch; the tanh blend averages the rates."""
    for params, rate in [
        (MuscleParams(activation_dynamics=True), 1 / 0.04),
        (MuscleParams(activation_dynamics=True, activation_smoothing=0.01), 0.5 * (1 / 0.01 + 1 / 0.04)),
    ]:
        system = MuscleActuators(BODY, params)
        context = system.CreateDefaultContext()
        system.get_state_input_port().FixValue(context, EQ.state)
        system.get_activation_input_port().FixValue(context, np.zeros(4))
        lin = Linearize(
            system,
            context,
            input_port_index=system.get_activation_input_port().get_index(),
            output_port_index=system.get_tau_output_port().get_index(),
        )
        np.testing.assert_allclose(lin.A(), -rate * np.eye(4), rtol=1e-12)
        np.testing.assert_allclose(lin.B(), rate * np.eye(4), rtol=1e-12)
        np.testing.assert_allclose(lin.C()[0, :2], [-800 * 0.12, 800 * 0.12], rtol=1e-12)
        np.testing.assert_allclose(lin.D(), 0.0)


def test_without_dynamics_forces_feed_through_and_with_dynamics_they_do_not():
    plain = MuscleActuators(BODY, MUSCLE)
    lagged = MuscleActuators(BODY, MuscleParams(activation_dynamics=True))
    a_in = plain.get_activation_input_port().get_index()
    for name in ("tau", "muscle_force"):
        out = plain.GetOutputPort(name).get_index()
        assert plain.HasDirectFeedthrough(a_in, out)
        assert not lagged.HasDirectFeedthrough(a_in, lagged.GetOutputPort(name).get_index())
    assert plain.num_continuous_states() == 0 and lagged.num_continuous_states() == 4
    np.testing.assert_allclose(muscle_forces(np.array([0.5, 2.0]), [800, 600], [10, 0]), [410, 600])


# -- parameters --------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"F2_max": 0.0}, ValueError, "MuscleParams.F2_max = 0.0: must be > 0"),
        ({"l6": -0.2}, ValueError, "MuscleParams.l6 = -0.2: must be > 0"),
        ({"F3_0": -1.0}, ValueError, "MuscleParams.F3_0 = -1.0: must be >= 0"),
        ({"F1_0": math.nan}, ValueError, "MuscleParams.F1_0 = nan: must be finite"),
        ({"tau_act": 0}, ValueError, "MuscleParams.tau_act = 0: must be > 0"),
        ({"l4": "0.15"}, TypeError, "MuscleParams.l4 = '0.15': must be a real number"),
        ({"F4_max": True}, TypeError, "MuscleParams.F4_max = True"),
        ({"activation_dynamics": 1}, TypeError, "MuscleParams.activation_dynamics = 1"),
        ({"activation_policy": "wrap"}, ValueError, "MuscleParams.activation_policy = 'wrap'"),
        ({"activation_smoothing": -0.1}, ValueError, "MuscleParams.activation_smoothing = -0.1"),
    ],
)
def test_bad_muscle_params_name_the_field(kwargs, error, message):
    with pytest.raises(error, match=message.replace("(", r"\(").replace(")", r"\)")):
        MuscleParams(**kwargs)


def test_insertions_must_lie_on_the_leg():
    with pytest.raises(ValueError, match="MuscleParams.l5 = 0.9: must be < BodyParams.l1 = 0.8"):
        MuscleActuators(BODY, MuscleParams(l5=0.9))
    with pytest.raises(TypeError, match="muscle must be a MuscleParams"):
        MuscleActuators(BODY, BODY)


def test_torque_capacity_spans_zero_to_full_activation_at_the_upright_levers():
    """tau1 = F2 h2 - F1 h1 with h1 = h2 = 0.12 m; tau2 = F4 h4 - F3 h3 with h3 = -0.100, h4 = -0.173 m."""
    from logbalance.plants.human_limits import TorqueLimits
    from logbalance.studies.spec import PRESETS

    cap = mg.torque_capacity(BodyParams(), MuscleParams())
    h4 = -0.2 * math.sqrt(3) / 2  # l7 cos(30 deg) at the equilibrium
    np.testing.assert_allclose(cap.upper, [0.12 * (572.25 + 800.0), 0.100 * (686.70 + 800.0)], atol=0.01)
    np.testing.assert_allclose(
        cap.lower, [0.12 * 572.25 - 0.12 * 800.0, 0.100 * 686.70 + h4 * 800.0], atol=0.01
    )
    assert cap.admits(dyn.equilibrium(BodyParams()).tau)  # the muscles hold the equilibrium
    assert PRESETS[TorqueLimits]["muscles"] == cap
