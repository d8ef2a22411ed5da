"""The muscle controller's targets (issue 22): Case 1's range and settling, the share on muscle_kicks.

The fast tests read the committed study tables (``reports/reproduction/muscle_case1`` and
``muscle_kicks``) and check the claims the docs make of them; the slow ones simulate the edges.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logbalance.plants import dynamics
from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.muscle_params import MuscleParams
from logbalance.systems.loop.muscle_closed_loop import case1_planner_gain
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.muscle_controller.muscle_controller_params import (
    MuscleAnkleParams,
    MuscleControl,
    MuscleHipParams,
)
from logbalance.systems.muscle_controller.muscle_hip_lqr import co_contraction_bias
from logbalance.systems.muscle_controller.muscle_planner_design import (
    muscle_inner_loop_gain,
    muscle_inner_loop_model,
    passive_feedforward_gradient,
)
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import feature_jacobian

P = BodyParams()
M = MuscleParams()
REPRODUCTION = Path(__file__).resolve().parents[1] / "reports" / "reproduction"
#: Issue 22's targets: Case 1's contiguous valid range [m], the band whose starts settle [m] by [s].
RANGE_TARGET = (-0.025, 0.025)
SETTLE_BAND, SETTLE_BY = 0.02, 6.0
#: The muscles' valid successes on muscle_kicks' draws, as a share of the joint torques'.
KICK_SHARE_TARGET = 0.8


def test_passive_feedforward_cancels_the_ankle_anti_spring():
    """h1(q) times the feed-forward's gradient is the passive ankle torque's: -33 N m/rad in theta."""
    q0 = dynamics.equilibrium(P).q
    grad = passive_feedforward_gradient(P, MuscleControl(enabled=True))
    f0 = mg.equilibrium_forces(P, M)

    def tau_p(q):
        h = mg.moment_arms(q, P, M)
        return f0[1] * h[1] - f0[0] * h[0]

    step = 1e-5
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = step
        slope = (tau_p(q0 + dq) - tau_p(q0 - dq)) / (2 * step)
        assert grad[j] * mg.moment_arms(q0, P, M)[0] == pytest.approx(slope, abs=1e-3)
    assert grad[0] * 0.12 == pytest.approx(-33.0, abs=0.5)
    off = MuscleControl(enabled=True, ankle=MuscleAnkleParams(passive_feedforward=False))
    assert not passive_feedforward_gradient(P, off).any()


def test_hip_co_contraction_is_torque_neutral_at_the_equilibrium():
    c = co_contraction_bias(P, M, MuscleHipParams(co_contraction=200.0))
    r = mg.lever_arms(dynamics.equilibrium(P).q, P, M)
    assert c[1] == 200.0 and c[0] == pytest.approx(200.0 * 0.173 / 0.100, rel=0.01)
    assert r[2] * c[0] + r[3] * c[1] == pytest.approx(0.0, abs=1e-9)


def test_inner_loop_planner_stabilizes_its_design_model_and_differs_from_the_pendulum():
    muscles = MuscleControl(enabled=True)
    a, b = muscle_inner_loop_model(P, ControllerParams(), muscles)
    assert np.abs(np.linalg.eigvals(a)).max() > 1.0  # open: the body falls
    k = muscle_inner_loop_gain(P, ControllerParams(), muscles) @ feature_jacobian(P)
    assert np.abs(np.linalg.eigvals(a - b @ k)).max() < 1.0
    pendulum = MuscleControl(enabled=True, ankle=MuscleAnkleParams(planner_design="pendulum"))
    assert case1_planner_gain(P, ControllerParams(), pendulum).shape == (1, 2)
    assert case1_planner_gain(P, ControllerParams(), muscles).shape == (1, 8)


def _case1() -> pd.DataFrame:
    return pd.read_parquet(REPRODUCTION / "muscle_case1" / "results.parquet")


def _dynamics_column(table: pd.DataFrame) -> str:
    return next(c for c in table.columns if c.endswith("activation_dynamics"))


def contiguous_range(com_x0: np.ndarray, success: np.ndarray) -> tuple[float, float] | None:
    """The contiguous run of successes around COM_x(0) = 0 [m], or None if 0 itself fails."""
    order = np.argsort(com_x0)
    x, ok = np.asarray(com_x0)[order], np.asarray(success, dtype=bool)[order]
    i = int(np.argmin(np.abs(x)))
    if not ok[i]:
        return None
    lo = hi = i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(x) - 1 and ok[hi + 1]:
        hi += 1
    return float(x[lo]), float(x[hi])


def test_contiguous_range_helper_stops_at_the_first_failure():
    x = np.array([-0.02, -0.01, 0.0, 0.01, 0.02])
    assert contiguous_range(x, np.array([1, 0, 1, 1, 0])) == (0.0, 0.01)
    assert contiguous_range(x, np.array([1, 1, 0, 1, 1])) is None


@pytest.mark.parametrize("dynamics_on", [False, True])
def test_committed_case1_range_covers_case1_and_beyond(dynamics_on):
    t = _case1()
    half = t[t[_dynamics_column(t)] == dynamics_on]
    assert len(half) == 81
    found = contiguous_range(half["initial.com_x"].to_numpy(), half["success"].to_numpy())
    assert found is not None
    assert found[0] <= RANGE_TARGET[0] + 1e-9 and found[1] >= RANGE_TARGET[1] - 1e-9


@pytest.mark.parametrize("dynamics_on", [False, True])
def test_committed_case1_starts_settle_within_2_mm_by_6_s(dynamics_on):
    t = _case1()
    half = t[t[_dynamics_column(t)] == dynamics_on]
    inner = half[half["initial.com_x"].abs() <= SETTLE_BAND + 1e-9]
    assert len(inner) == 41
    assert inner["success"].all()
    assert inner["settle_time"].notna().all() and inner["settle_time"].max() <= SETTLE_BY


@pytest.mark.xfail(
    strict=True,
    reason="not met: 84 of 169 (50 %); the hip extensor's capacity binds (docs/muscle_controller.md)",
)
def test_committed_kicks_share_of_the_torque_controllers_successes():
    t = pd.read_parquet(REPRODUCTION / "muscle_kicks" / "results.parquet")
    muscles = t[t["muscles.enabled"]]
    torques = t[~t["muscles.enabled"]]
    assert len(muscles) == len(torques) == 200
    assert muscles["success"].sum() >= KICK_SHARE_TARGET * torques["success"].sum()


@pytest.fixture(scope="module")
def edges():
    """Case 1's range edges and the settle band's edges, with and without activation dynamics."""
    starts = [RANGE_TARGET[0], -SETTLE_BAND, SETTLE_BAND, RANGE_TARGET[1]]
    x0 = np.array([rigid_lean(c, P) for c in starts])
    out = {}
    for dynamics_on in (False, True):
        muscles = MuscleControl(enabled=True, actuators=MuscleParams(activation_dynamics=dynamics_on))
        sim = BatchSimulator(body=P, batch_size=len(starts), horizon=8.0, muscles=muscles)
        out[dynamics_on] = sim.run(x0, record=[0, 3], record_period=0.01)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("dynamics_on", [False, True])
def test_range_edges_are_valid_successes(edges, dynamics_on):
    m = edges[dynamics_on].metrics
    assert m["success"].all(), m[["fall_reason", "first_violation", "settle_time"]]


@pytest.mark.slow
@pytest.mark.parametrize("dynamics_on", [False, True])
def test_settle_band_edges_settle_by_6_s(edges, dynamics_on):
    m = edges[dynamics_on].metrics
    assert m["settle_time"].iloc[1:3].max() <= SETTLE_BY


@pytest.mark.slow
@pytest.mark.parametrize("dynamics_on", [False, True])
def test_no_activation_outside_0_1_at_the_range_edges(edges, dynamics_on):
    for tr in edges[dynamics_on].trajectories.values():
        a = tr[["a1", "a2", "a3", "a4"]].to_numpy()
        assert np.isfinite(a).all() and a.min() >= 0.0 and a.max() <= 1.0


def test_no_activation_outside_0_1_under_a_hard_kick_through_the_switched_layers():
    """A 300 N kick asks the switched controller for more hip torque than the muscles have."""
    muscles = MuscleControl(enabled=True, layers="switched")
    sim = BatchSimulator(body=P, batch_size=2, horizon=0.6, max_kicks=1, muscles=muscles)
    x0 = np.array([rigid_lean(0.0, P), rigid_lean(-0.02, P)])
    kicks = np.array([[[0.1, 0.2, 300.0, 0.0]], [[0.1, 0.2, -300.0, 0.0]]])
    result = sim.run(x0, kicks, record=[0, 1])
    for tr in result.trajectories.values():
        a = tr[["a1", "a2", "a3", "a4"]].to_numpy()
        assert np.isfinite(a).all() and a.min() >= 0.0 and a.max() <= 1.0
        # Some muscle is driven to its maximum: the request is beyond capacity, and is clipped to it.
        assert a.max() == pytest.approx(1.0)
