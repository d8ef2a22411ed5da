"""The physical-validity verdict: margins, the first violation, and success = stabilized and valid."""

from __future__ import annotations

import numpy as np
import pytest

from logbalance.plants import BodyParams, dynamics, equilibrium
from logbalance.plants import validity as vl
from logbalance.plants.human_limits import HUMAN, JointRanges
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.loop.stabilization import StabilizationCriterion
from logbalance.systems.torque_controller.controller_params import ContactFilterParams, ControllerParams

P = BodyParams()
#: The controller before the contact entered its safety filter: unlimited torques, no cone.
OLD = ControllerParams(contact_filter=ContactFilterParams(enabled=False))


def test_margins_at_the_equilibrium_are_the_textbook_values():
    """Standing still: F_n = m g, F_t = 0, the contact under the foot's midpoint, tau = the statics."""
    eq = equilibrium(P)
    x = eq.state[None]
    contact = dynamics.contact_outputs(x[:, :3], x[:, 3:], eq.tau[None], np.zeros((1, 2)), P)
    m = vl.margins(x[:, :3], contact, eq.tau[None], P, vl.ValidityLimits())[0]
    weight = P.total_mass * P.g
    np.testing.assert_allclose(m[0], 0.6 * weight, rtol=1e-12)  # mu F_n - |F_t|
    np.testing.assert_allclose(m[1], weight, rtol=1e-12)  # F_n - 0
    np.testing.assert_allclose(m[2], min(P.l0 + P.heel, P.toe - P.l0), rtol=1e-12)
    np.testing.assert_allclose(m[3], min(eq.tau[0] - HUMAN.lower[0], HUMAN.upper[0] - eq.tau[0]))
    np.testing.assert_allclose(m[4], min(eq.tau[1] - HUMAN.lower[1], HUMAN.upper[1] - eq.tau[1]))
    np.testing.assert_allclose(m[5], JointRanges().ankle_dorsiflexion_max)  # theta - alpha = 0: 20 deg left


def test_margins_are_negative_exactly_where_a_limit_is_crossed():
    q = np.zeros((4, 3))
    contact = np.array(
        [
            [100.0, 59.0, 0.59, 0.1],  # inside the cone (mu 0.6)
            [100.0, -61.0, 0.61, 0.1],  # slips
            [-1.0, 0.0, 0.0, 0.1],  # the log would pull
            [100.0, 0.0, 0.0, 0.25],  # past the toe (0.20 m)
        ]
    )
    tau = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 301.0], [-81.0, 0.0]])
    m = vl.margins(q, contact, tau, P, vl.ValidityLimits())
    assert m[0, 0] == pytest.approx(1.0) and m[1, 0] == pytest.approx(-1.0)
    assert m[2, 1] == -1.0 and m[3, 2] == pytest.approx(-0.05)
    assert m[2, 4] == pytest.approx(-1.0) and m[3, 3] == pytest.approx(-1.0)
    assert list(vl.is_valid(m)) == [True, False, False, False]
    unchecked = vl.margins(q, contact, tau, P, vl.ValidityLimits(torque_limits=None, joint_ranges=None))
    assert np.all(np.isinf(unchecked[:, 3:]))


def test_first_violation_names_the_earliest_limit():
    times = np.full((3, len(vl.LIMIT_NAMES)), np.nan)
    times[1, vl.LIMIT_NAMES.index("tau2")] = 0.3
    times[1, vl.LIMIT_NAMES.index("friction")] = 0.5
    times[2, vl.LIMIT_NAMES.index("normal_force")] = 0.2
    names, when = vl.first_violation(times)
    assert list(names) == ["", "tau2", "normal_force"]
    assert np.isnan(when[0]) and list(when[1:]) == [0.3, 0.2]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: vl.ValidityLimits(mu=0.0), "ValidityLimits.mu = 0.0: must be > 0"),
        (lambda: vl.ValidityLimits(min_normal_force=-1.0), "ValidityLimits.min_normal_force = -1.0"),
        (lambda: vl.ValidityLimits(torque_limits="human"), "ValidityLimits.torque_limits must be"),
    ],
)
def test_bad_limits_are_refused(make, message):
    with pytest.raises((ValueError, TypeError)) as err:
        make()
    assert message in str(err.value)


def _first_50_ms(params: ControllerParams, com_x: float):
    sim = BatchSimulator(
        body=P, controller=params, horizon=0.05, stabilization=StabilizationCriterion(window=0.02)
    )
    return sim.run(rigid_lean(com_x, P)[None]).metrics.iloc[0]


def test_the_old_controller_slips_within_10_ms_of_a_5_cm_lean_back_and_the_filtered_one_does_not():
    """Without the contact in its filter, the hip torque at t = 0 asks for |F_t| / F_n of about 14."""
    old = _first_50_ms(OLD, -0.05)
    assert not old.valid and old.first_violation == "friction" and old.first_violation_time <= 0.01
    assert old.peak_friction_demand > 10.0 and old.margin_friction < -600.0
    new = _first_50_ms(ControllerParams(), -0.05)
    assert new.valid and new.margin_friction > 0 and new.margin_tau2 >= 0, new


def test_a_run_that_slips_is_stabilized_by_the_papers_criterion_but_not_a_success():
    """The old controller recovers a 1 cm lean back (the paper's criterion) by slipping the foot."""
    sim = BatchSimulator(body=P, controller=OLD, horizon=3.0)
    row = sim.run(rigid_lean(-0.01, P)[None]).metrics.iloc[0]
    assert row.stabilized and not row.valid and not row.success
    assert row.first_violation == "friction"


def test_every_limit_has_a_margin_column_and_a_unit():
    assert set(vl.MARGIN_UNITS) == set(vl.LIMIT_NAMES)
    assert vl.MARGIN_COLUMNS == tuple(f"margin_{name}" for name in vl.LIMIT_NAMES)
