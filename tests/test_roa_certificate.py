"""Case 1's region-of-attraction certificate: the Taylor models enclose, the certificate's claims hold."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from logbalance.analysis.closed_loop_stability import _controller_outputs
from logbalance.analysis.roa_certificate import certify_case1
from logbalance.analysis.roa_check import CheckParams, check_certificate, sample_states
from logbalance.analysis.roa_taylor import MonomialBasis, variables
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

BODY = BodyParams()


def _evaluate(tm, z):
    return float(sum(c * np.prod(z**e) for c, e in zip(tm.c, tm.basis.exponents, strict=True)))


def test_taylor_model_encloses_a_composite_function():
    basis = MonomialBasis(3, 2)
    x, y, w = variables(basis, np.diag([0.3, 0.2, 0.5]), [0.1, -0.5, 0.0])
    f = (x * y).sin() / (2 + w.cos()) + (0.4 * x + w * 0.3).arcsin()
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(3000):
        z = rng.uniform(-1, 1, 3) * rng.uniform(0, 1)
        xx, yy, ww = 0.1 + 0.3 * z[0], -0.5 + 0.2 * z[1], 0.5 * z[2]
        true = np.sin(xx * yy) / (2 + np.cos(ww)) + np.arcsin(0.4 * xx + 0.3 * ww)
        worst = max(worst, abs(true - _evaluate(f, z)) / np.abs(z).max() ** 3)
    assert 0 < worst <= f.e


def test_taylor_model_of_the_plant_encloses_its_accelerations():
    basis = MonomialBasis(6, 2)
    eq = dynamics.equilibrium(BODY)
    scales = np.array([0.1, 0.03, 0.03, 1.0, 0.3, 0.3])
    z_vars = variables(basis, np.diag(scales), eq.state)
    q, v = np.array([z_vars[:3]], dtype=object), np.array([z_vars[3:]], dtype=object)
    tau = np.array([[eq.tau[0] + 0 * z_vars[0], eq.tau[1] + 0 * z_vars[0]]], dtype=object)
    qdd = dynamics.generic_forward_dynamics(q, v, tau, np.zeros((1, 2)), BODY)[0]
    rng = np.random.default_rng(4)
    z = rng.uniform(-1, 1, (200, 6))
    x = eq.state + z * scales
    truth = dynamics.forward_dynamics(x[:, :3], x[:, 3:], np.tile(eq.tau, (200, 1)), np.zeros((200, 2)), BODY)
    for i in range(3):
        err = np.array([abs(truth[k, i] - _evaluate(qdd[i], z[k])) for k in range(200)])
        assert (err <= qdd[i].e * np.abs(z).max(axis=1) ** 3 + 1e-9).all()
        assert err.max() > 0.0


@functools.cache
def _certificate():
    return certify_case1(radius=0.002, degree=3, hold=False, bisection_steps=5)


def _loop_rate(controller, x, integral):
    """z' of the continuous loop from the real controller Diagram (its law at the present state)."""
    tau, theta_des = _controller_outputs(controller, x, integral, 1)
    qdd = dynamics.forward_dynamics(x[:3], x[3:], np.asarray(tau), np.zeros(2), BODY)
    return np.concatenate([x[3:], qdd, [theta_des - x[0]]])


def test_certified_set_is_nonempty_and_V_decreases_in_it():
    cert = _certificate()
    assert cert.rho > 0 and not cert.hold
    controller = build_switched_controller(body=BODY)
    t_inv = np.linalg.inv(cert.transform)
    p_phys = t_inv.T @ cert.P @ t_inv
    rng = np.random.default_rng(5)
    for _ in range(40):
        z = rng.standard_normal(7)
        z *= np.sqrt(cert.rho / (z @ cert.P @ z)) * rng.uniform(0.2, 1.0)
        y = cert.transform @ z
        x, integral = cert.equilibrium + y[:6], y[6]
        rate = _loop_rate(controller, x, integral)
        vdot = 2 * y @ p_phys @ rate
        assert vdot <= -cert.decay_rate * (y @ p_phys @ y)


def test_a_wrong_level_is_refuted_by_the_check():
    cert = _certificate()
    far = rigid_lean(0.03, BODY)  # beyond Case 1's XCoM band of 2 cm
    wrong = dataclasses.replace(cert, rho=1.0001 * float(cert.value(far[None])[0]))
    states = sample_states(wrong, 1, 0, level=1.0)
    assert (wrong.value(states) <= wrong.rho).all()
    table = check_certificate(wrong, CheckParams(samples=40, horizon=1.0, chunk=40, level=1.0), body=BODY)
    assert table["counterexample"].any()
    assert table["left_case1"].any() or table["fallen"].any() or not table["valid"].all()


@pytest.mark.slow
def test_ten_thousand_sampled_states_converge_in_the_sampled_loop():
    cert = _certificate()
    table = check_certificate(cert, CheckParams(samples=10_000, horizon=3.0), body=BODY)
    assert len(table) == 10_000
    assert not table["counterexample"].any()
