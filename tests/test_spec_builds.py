"""What can fail for a whole parameter set is built when the spec is checked: the controllers' designs,
once per distinct design; the kind's attributes decide which checks apply; initial states outside the
joint ranges are refused (all of them) or warned about (some).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges
from logbalance.studies import spec_design
from logbalance.studies.kinds import study_kind
from logbalance.studies.simulation_study import SimulationKind
from logbalance.studies.spec import SpecError, load_spec, parse_spec
from logbalance.studies.spec_ranges import joints_outside

STUDIES = Path(__file__).resolve().parents[1] / "studies"
GOOD = "seed = 1\nhorizon = 0.05\n[stabilization]\nwindow = 0.01\n"


def parse(text: str):
    import tomllib

    return parse_spec(tomllib.loads(text), "x.toml")


def refusal(text: str) -> list[str]:
    with pytest.raises(SpecError) as err:
        parse(text)
    return str(err.value).splitlines()


# ------------------------------------------------------------------ the controllers' designs


@pytest.mark.parametrize(
    "table, key",
    [
        ("[body]\nr = 1e9\n", "body.r = 1000000000.0"),
        ("[body]\nr = 1e-12\n", "body.r = 1e-12"),
        ("[controller.ankle]\nkp = 1e300\n", "controller.ankle.kp = 1e+300"),
    ],
)
def test_a_design_drake_cannot_solve_is_one_line_naming_its_key(table, key):
    lines = refusal(GOOD + table)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"x.toml: {key}: the controller's gains cannot be designed")
    assert "DiscreteAlgebraicRiccatiEquation" in lines[0]
    assert "Failure at" not in lines[0]  # Drake's file and line dropped


def test_a_control_period_the_design_cannot_hold_is_refused():
    lines = refusal("seed = 1\nhorizon = 20.0\n[controller]\ncontrol_period = 10.0\n")
    assert len(lines) == 1 and lines[0].startswith("x.toml: controller.control_period = 10.0: ")


def test_every_key_that_differs_from_the_defaults_is_named_and_no_other():
    lines = refusal(GOOD + "[body]\nr = 1e9\n[controller.case2]\nq_com = 3.0\n[validity]\nmu = 0.5\n")
    assert lines[0].startswith("x.toml: body.r = 1000000000.0, controller.case2.q_com = 3.0: ")
    assert "validity" not in lines[0]  # the design does not read it


def test_only_the_failing_point_of_a_swept_body_is_named():
    lines = refusal(GOOD + "[body]\nr = [0.1, 1e9, 0.12]\n")
    assert len(lines) == 1
    assert lines[0].startswith("x.toml: body.r = 1000000000.0: ")


def test_each_distinct_design_is_built_once(monkeypatch):
    calls = []
    real = spec_design.lqr_gains
    monkeypatch.setattr(spec_design, "lqr_gains", lambda b, c: calls.append((b, c)) or real(b, c))
    parse(GOOD + "[validity]\nmu = [0.4, 0.6, 0.8, 1.0]\n[criteria]\nmax_rate = [40.0, 50.0]\n")
    assert len(calls) == 1  # eight parameter sets, one body and controller
    calls.clear()
    parse(GOOD + "[body]\nr = [0.08, 0.1]\n[validity]\nmu = [0.4, 1.0]\n")
    assert len({c[0].r for c in calls}) == len(calls) == 2


def test_the_muscle_controllers_own_design_is_built(monkeypatch):
    def fails(*args):
        raise SystemExit("Failure at external/x.cc:1 in Solve(): condition 'stabilizable' failed.")

    from logbalance.systems.loop import muscle_closed_loop

    monkeypatch.setattr(muscle_closed_loop, "hip_lqr_gain", fails)
    lines = refusal(GOOD + "[muscles]\nenabled = true\n")  # the default layers, "case1"
    assert lines == [
        "x.toml: muscles.enabled = True: the controller's gains cannot be designed "
        "for this parameter set (named by its keys that differ from the defaults): "
        "SystemExit: Solve(): condition 'stabilizable' failed."
    ]
    parse(GOOD + '[muscles]\nenabled = true\nlayers = "switched"\n')  # the switched layers have no hip LQR


def test_a_gain_that_is_not_finite_is_refused(monkeypatch):
    monkeypatch.setattr(spec_design, "design_gains", lambda p: [np.array([[1.0, np.nan]])])
    lines = refusal(GOOD + "[body]\nr = 0.11\n")
    assert lines == [
        "x.toml: body.r = 0.11: the controller's gains cannot be designed for this parameter set "
        "(named by its keys that differ from the defaults): a gain is not finite"
    ]


def test_a_body_without_an_equilibrium_is_not_also_a_design_problem(monkeypatch):
    monkeypatch.setattr(dynamics, "equilibrium", lambda body: (_ for _ in ()).throw(ValueError("no")))
    lines = refusal(GOOD)
    assert not any("gains" in line for line in lines), lines


@pytest.mark.parametrize(
    "name",
    [
        "paper_kicks_mu",
        "paper_ic_sweep_mu",
        "muscle_case1",
        "recoverable_set",
        "recoverable_set_mu",
        "recoverable_set_muscles",
    ],
)
def test_the_biggest_shipped_specs_load_within_two_seconds(name):
    start = time.perf_counter()
    load_spec(STUDIES / f"{name}.toml")
    assert time.perf_counter() - start < 2.0


# ------------------------------------------------------------------ the kind's attributes


def test_the_kinds_say_whether_they_simulate_and_which_table_is_their_own():
    simulation, recoverable = study_kind("simulation"), study_kind("recoverable_set")
    assert (simulation.simulates, simulation.parameter_table) == (True, None)
    assert (recoverable.simulates, recoverable.parameter_table) == (False, "recoverable")


def test_the_horizon_checks_and_designs_follow_the_kinds_simulates(monkeypatch, tmp_path):
    bad = GOOD + "[controller]\ncontrol_period = 0.003\n[body]\nr = 1e9\n"
    assert len(refusal(bad)) == 2  # the period, the design
    monkeypatch.setattr(SimulationKind, "simulates", False)
    spec = parse(bad)
    assert spec.settings.horizon == 0.05


def test_the_resolved_study_shows_the_kinds_own_table():
    spec = load_spec(STUDIES / "recoverable_set.toml")
    assert spec.resolved()["recoverable"]["knots"] == 121
    assert "recoverable" not in load_spec(STUDIES / "quickstart.toml").resolved()


# ------------------------------------------------------------------ initial states and joint ranges


def test_joints_outside_reads_the_fall_tests_rows():
    ranges = JointRanges()
    q0 = dynamics.equilibrium(BodyParams()).q
    assert joints_outside(q0, ranges) == []
    assert joints_outside(q0 + [0.0, 0.0, 2.0], ranges) == ["hip_extension_max"]
    assert joints_outside(q0 + [0.0, -math.radians(25.0), 0.0], ranges) == ["ankle_dorsiflexion_max"]
    assert joints_outside(q0 + [0.7, 0.7, 0.7], ranges) == []  # the foot's tilt is the controller's bound


def test_a_study_whose_every_scenario_starts_outside_is_refused():
    lines = refusal(GOOD + "[initial]\nd_beta = [2.0, 2.5]\n")
    assert lines == [
        "x.toml: initial.d_beta = 2.0 to 2.5: every scenario starts outside the joint range "
        "criteria.joint_ranges.hip_extension_max = 0.5236 rad (30 deg), so every run falls at t = 0; "
        "change initial.* or criteria.joint_ranges"
    ]


def test_a_study_with_some_scenarios_outside_runs_with_one_warning(tmp_path, capsys):
    path = tmp_path / "some.toml"
    path.write_text(GOOD + "[initial]\nd_beta = [0.0, 2.0, 2.5]\n")
    spec = load_spec(path)
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        err
        == list(spec.warnings)
        == [
            f"{path}: warning: initial.d_beta = 2.0 to 2.5: 2 of the 3 initial states checked start outside "
            "the joint range criteria.joint_ranges.hip_extension_max = 0.5236 rad (30 deg); "
            "those runs fall at t = 0"
        ]
    )


def test_a_distribution_outside_is_a_warning_not_a_refusal():
    spec = parse(GOOD + '[initial]\nd_beta = {dist = "uniform", low = 1.9, high = 2.1}\n')
    assert len(spec.warnings) == 1 and "1 of the 1 initial states checked" in spec.warnings[0]


def test_no_joint_ranges_no_check():
    spec = parse(GOOD + '[initial]\nd_beta = 2.0\n[criteria]\njoint_ranges = "none"\n')
    assert spec.warnings == ()


def test_no_shipped_spec_starts_outside_its_ranges():
    for path in sorted(STUDIES.glob("*.toml")):
        assert load_spec(path).warnings == (), path
