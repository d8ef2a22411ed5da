"""The muscle controller (issue #6): its layers, its closed loop and its place in BatchSimulator."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from logbalance.analysis.muscle_loop_stability import muscle_loop_stability
from logbalance.plants import dynamics
from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.muscle_actuators import muscle_forces
from logbalance.plants.muscle_params import MuscleParams
from logbalance.systems.loop.fall_monitor import FALL_REASONS
from logbalance.systems.loop.simulation import MUSCLE_COLUMNS, TRAJECTORY_COLUMNS, BatchSimulator
from logbalance.systems.muscle_controller.muscle_controller_params import (
    MuscleAnkleParams,
    MuscleControl,
    MuscleHipParams,
)
from logbalance.systems.muscle_controller.muscle_filters import lqr_filter, split_ankle_force
from logbalance.systems.muscle_controller.muscle_hip_lqr import hip_design_model, hip_lqr_gain
from logbalance.systems.muscle_controller.muscle_torque_map import torque_to_activation

P = BodyParams()
M = MuscleParams()
ON = MuscleControl(enabled=True)
EQ = dynamics.equilibrium(P)


# -- parameters ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: MuscleControl(layers="case4"), "MuscleControl.layers"),
        (lambda: MuscleControl(enabled=1), "MuscleControl.enabled"),
        (lambda: MuscleControl(map_sharpness=0.0), "MuscleControl.map_sharpness"),
        (lambda: MuscleControl(actuators="strong"), "MuscleControl.actuators"),
        (lambda: MuscleHipParams(r_force=-1.0), "MuscleHipParams.r_force"),
        (lambda: MuscleHipParams(sharpness=float("nan")), "MuscleHipParams.sharpness"),
        (lambda: MuscleAnkleParams(kp=0.0), "MuscleAnkleParams.kp"),
        (lambda: MuscleAnkleParams(smoothing_time=-0.01), "MuscleAnkleParams.smoothing_time"),
        (lambda: MuscleAnkleParams(contact_floor=-1.0), "MuscleAnkleParams.contact_floor"),
    ],
)
def test_bad_fields_raise_naming_the_field(make, field):
    with pytest.raises((ValueError, TypeError), match=field.replace(".", r"\.")):
        make()


# -- layers --------------------------------------------------------------------


def test_hip_design_model_is_the_linearized_torso_on_its_muscles():
    a, b = hip_design_model(P, M)
    # eta'' = k eta + b3 F3 + b4 F4: the torso falls under gravity (k > 0); muscle 3 (h3 < 0, so it
    # raises tau2) pushes eta up, muscle 4 down, in the ratio of their levers 0.100 : 0.173.
    assert a[0] == pytest.approx([0.0, 1.0])
    assert a[1, 0] == pytest.approx(40.35, abs=0.01)
    assert b[1, 0] > 0 > b[1, 1]
    assert b[1, 1] / b[1, 0] == pytest.approx(-np.sqrt(3.0), rel=1e-6)
    k = hip_lqr_gain(P, M, MuscleHipParams())
    assert np.all(np.linalg.eigvals(a - b @ k).real < 0)
    # Stiffness of the pair in hip torque [N m/rad], the half each muscle carries: near the torque PD's 1500.
    tau_stiffness = -mg.lever_arms(EQ.q, P, M)[3] * -k[1, 0]
    assert 1000 < tau_stiffness < 3000


def test_filters_use_min_and_keep_activations_in_range():
    f_max = np.array([800.0, 800.0])
    a = lqr_filter(np.array([[0.0, -500.0], [400.0, 1e6]]), f_max, 1.0)
    assert a[0, 0] == pytest.approx(np.log(2.0) / 800.0)  # softplus(0) = ln 2 N
    assert a[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert a[1, 0] == pytest.approx(0.5, abs=1e-9)
    assert a[1, 1] == 1.0  # min{., 1}; the text's max{., 1} would give >= 1 everywhere
    f1, f2 = split_ankle_force(np.array([30.0, -20.0, 0.0]))
    assert list(f1) == [30.0, 0.0, 0.0] and list(f2) == [0.0, 20.0, 0.0]


def test_torque_map_reproduces_unsaturated_torques():
    rng = np.random.default_rng(20261213)
    q = EQ.q + rng.uniform(-0.15, 0.15, (50, 3))
    tau = EQ.tau + rng.uniform(-30.0, 30.0, (50, 2))
    a = torque_to_activation(tau, q, P, M, sharpness=1.0)
    assert np.all((a >= 0) & (a <= 1))
    forces = muscle_forces(a, np.array(M.F_max), mg.equilibrium_forces(P, M))
    achieved = mg.joint_torques(forces, mg.moment_arms(q, P, M))
    # Exact up to the antagonist's softplus(<0) and the agonist's ln 2 / k corner: well under 0.2 N m.
    assert np.max(np.abs(achieved - tau)) < 0.2


# -- closed loop ---------------------------------------------------------------


@pytest.mark.parametrize("dynamics_on", [False, True])
def test_sampled_data_muscle_loop_is_stable_at_equilibrium(dynamics_on):
    muscles = dataclasses.replace(ON, actuators=MuscleParams(activation_dynamics=dynamics_on))
    s = muscle_loop_stability(P, muscles=muscles)
    assert s.stable and s.spectral_radius < 0.9999
    finite = s.continuous_equivalent[np.isfinite(s.continuous_equivalent.real)]
    # The slowest mode is real, about -0.18 1/s (the ankle PID's integral); the next about -3.2 1/s.
    assert np.all(finite.real < -0.15)
    assert np.sort(finite.real)[-2] < -3.0
    # No slow oscillation: every complex mode decays faster than 5 1/s.
    assert np.all(finite[np.abs(finite.imag) > 1e-6].real < -5.0)


@pytest.fixture(scope="module")
def leans():
    sim = BatchSimulator(body=P, batch_size=2, horizon=10.0, muscles=ON)
    x0 = np.array([rigid_lean(0.01, P), rigid_lean(0.08, P)])
    return sim.run(x0, record=[0, 1], record_period=0.01)


def test_small_lean_returns_with_activations_in_range(leans):
    m = leans.metrics.iloc[0]
    tr = leans.trajectories[0]
    assert not m["fallen"] and m["stabilized"]
    # More oscillatory than the torque loop (as the paper finds), but back: |COM_x| < 1.5 mm
    # over the last second.
    assert tr.loc[tr["t"] >= 9.0, "COM_x"].abs().max() < 1.5e-3
    assert abs(m["final_COM_x"]) < 1e-3
    assert abs(m["final_beta"] - EQ.state[2]) < 0.01
    a = tr[["a1", "a2", "a3", "a4"]].to_numpy()
    assert a.min() >= 0.0 and a.max() <= 1.0
    assert tr[["F1", "F2", "F3", "F4"]].to_numpy().min() >= 0.0
    assert set(tr["case"]) == {1}
    assert list(tr.columns) == list(TRAJECTORY_COLUMNS) + list(MUSCLE_COLUMNS)


def test_large_lean_falls_with_a_named_reason(leans):
    m = leans.metrics.iloc[1]
    assert m["fallen"] and m["fall_reason"] in FALL_REASONS[1:]
    assert not m["stabilized"]


def test_batch_equals_singles_switched_with_kicks():
    muscles = dataclasses.replace(ON, layers="switched")
    x0 = np.array([rigid_lean(0.01, P), rigid_lean(-0.005, P)])
    kicks = np.array([[[0.2, 0.1, 40.0, 0.0]], [[0.1, 0.1, -60.0, 0.0]]])
    together = BatchSimulator(body=P, batch_size=2, horizon=0.6, max_kicks=1, muscles=muscles).run(x0, kicks)
    alone = BatchSimulator(body=P, batch_size=1, horizon=0.6, max_kicks=1, muscles=muscles).run(
        x0[1:], kicks[1:]
    )
    cols = [c for c in alone.metrics.columns if c not in ("fall_reason", "first_violation")]
    np.testing.assert_array_equal(
        together.metrics[cols].iloc[1:].to_numpy(float), alone.metrics[cols].to_numpy(float)
    )
    assert not together.metrics["fallen"].any()


def test_activation_dynamics_run_in_the_closed_loop():
    muscles = dataclasses.replace(ON, actuators=MuscleParams(activation_dynamics=True))
    sim = BatchSimulator(body=P, horizon=0.5, muscles=muscles)
    tr = sim.run(rigid_lean(0.01, P)[None], record=[0], record_period=0.01).trajectories[0]
    # The force lags the command: at t = 0 both start at zero activation though a2 is asked for at once.
    f2_active = tr["F2"].to_numpy() - mg.equilibrium_forces(P, M)[1]
    assert f2_active[0] == pytest.approx(0.0, abs=1e-9) and tr["a2"].iloc[0] > 0.05
    assert tr[["F1", "F2", "F3", "F4"]].to_numpy().min() >= 0.0
    assert np.isfinite(tr["COM_x"]).all()


def test_default_simulator_is_the_torque_loop_unchanged():
    x0 = rigid_lean(0.01, P)[None]
    default = BatchSimulator(body=P, horizon=0.3)
    off = BatchSimulator(body=P, horizon=0.3, muscles=MuscleControl(enabled=False, layers="switched"))
    assert not default.diagram.HasSubsystemNamed("actuators")
    a = default.run(x0, record=[0]).trajectories[0]
    b = off.run(x0, record=[0]).trajectories[0]
    assert list(a.columns) == list(TRAJECTORY_COLUMNS)
    np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())


def test_muscle_figure_writes_png_and_svg(tmp_path):
    """The comparison writes both trajectories from one start; the figure is drawn from the files alone."""
    import pandas as pd

    from logbalance.reports.muscle_figure import main as draw
    from logbalance.studies.muscle_comparison import main as compare

    compare(["--com-x", "0.01", "--horizon", "0.2", "--out", str(tmp_path)])
    muscle = pd.read_parquet(tmp_path / "muscle.parquet")
    torque = pd.read_parquet(tmp_path / "torque.parquet")
    assert muscle["COM_x"].iloc[0] == pytest.approx(0.01, abs=1e-9)
    assert torque["COM_x"].iloc[0] == pytest.approx(muscle["COM_x"].iloc[0], abs=1e-12)
    assert {"F1", "a4"} <= set(muscle.columns) and "F1" not in torque.columns
    assert muscle["t"].iloc[-1] == pytest.approx(0.2, abs=0.011)
    draw([str(tmp_path / "muscle.parquet"), str(tmp_path / "torque.parquet")])
    png, svg = tmp_path / "muscle_figure.png", tmp_path / "muscle_figure.svg"
    assert png.stat().st_size > 10_000 and svg.read_text().lstrip().startswith("<?xml")


def test_muscle_controller_settles_by_6_s_as_the_torque_controller_does():
    """Issue 22: back within 2 mm by 6 s (the paper's "about 5 seconds"), no longer oscillating."""
    from logbalance.systems.loop.fall_monitor import SETTLE_BAND

    x0 = np.array([rigid_lean(0.01, P), rigid_lean(0.25, P)])
    torque = BatchSimulator(body=P, batch_size=2, horizon=4.0).run(x0).metrics
    muscle = BatchSimulator(body=P, batch_size=2, horizon=7.0, muscles=ON).run(x0).metrics
    assert torque["stabilized"][0] and muscle["stabilized"][0]
    assert 0.1 < torque["settle_time"][0] < 3.0 and torque["com_x_crossings"][0] <= 3
    assert 0.1 < muscle["settle_time"][0] < 3.0
    assert muscle["com_x_crossings"][0] <= 3
    # After settle_time the run never leaves the band again (checked on the final state).
    assert abs(muscle["final_COM_x"][0]) < SETTLE_BAND
    # A fall has no settling time.
    assert torque["fallen"][1] and np.isnan(torque["settle_time"][1])
