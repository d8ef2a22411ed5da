"""What a Drake user reaches for first: port accessors, the exported families, a controller of one's own,
studies by name, the bare command's usage, and OpenSim .sto files of recorded trajectories."""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import AffineSystem

import logbalance.plants as plants
from logbalance import cli
from logbalance.plants import (
    BodyParams,
    HumanOnLog,
    dynamics,
    equilibrium,
    initial_conditions,
    linearize_at_equilibrium,
    rigid_lean,
)
from logbalance.results.mcap_log import write_mcap
from logbalance.results.opensim_sto import ANGLE_COLUMNS, RATE_COLUMNS, write_sto
from logbalance.systems.loop.closed_loop import build_closed_loop
from logbalance.systems.loop.fall_monitor import M
from logbalance.systems.loop.simulation import TRAJECTORY_COLUMNS, BatchSimulator
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

BODY = BodyParams()
REPO = Path(__file__).resolve().parents[1]


# -- port accessors -----------------------------------------------------------------------------


@pytest.mark.parametrize("scalar", ["float", "autodiff", "symbolic"])
def test_plant_output_accessors_are_the_named_ports(scalar):
    plant = HumanOnLog(BODY, 3)
    plant = {"float": plant, "autodiff": plant.ToAutoDiffXd(), "symbolic": plant.ToSymbolic()}[scalar]
    for name, width in (("state", 6), ("com", 4), ("contact", 4), ("positions", 8)):
        port = getattr(plant, f"get_{name}_output_port")()
        assert port.get_name() == name and port.size() == 3 * width
        assert port.get_index() == plant.GetOutputPort(name).get_index()
    for name, width in (("tau", 2), ("hip_force", 2), ("frozen", 1)):
        port = getattr(plant, f"get_{name}_input_port")()
        assert port.get_name() == name and port.size() == 3 * width


def test_plant_com_accessor_evaluates_the_com_of_the_state():
    plant = HumanOnLog(BODY)
    context = plant.CreateDefaultContext()
    x = rigid_lean(0.03, BODY)
    context.SetContinuousState(x)
    com = plant.get_com_output_port().Eval(context)
    np.testing.assert_allclose(com, dynamics.com(x[:3], x[3:], BODY), atol=1e-15)
    assert com[0] == pytest.approx(0.03, abs=1e-12)


def test_switched_controller_accessors_are_its_exported_ports():
    controller = build_switched_controller(batch_size=2)
    assert controller.get_state_input_port().get_name() == "state"
    assert controller.get_state_input_port().size() == 12
    for name, width in (("tau", 4), ("case", 2), ("theta_des", 2)):
        port = getattr(controller, f"get_{name}_output_port")()
        assert port.get_name() == name and port.size() == width
    # The accessors reach the Diagram's own ports: wiring through them closes a loop.
    b = DiagramBuilder()
    plant = b.AddNamedSystem("plant", HumanOnLog(BODY, 2))
    ctrl = b.AddNamedSystem("controller", controller)
    b.Connect(plant.get_state_output_port(), ctrl.get_state_input_port())
    b.Connect(ctrl.get_tau_output_port(), plant.get_tau_input_port())
    context = b.Build().CreateDefaultContext()
    assert ctrl.get_tau_output_port().Eval(ctrl.GetMyContextFromRoot(context)).shape == (4,)


def test_initial_condition_families_are_exported_from_plants():
    for name in ("FAMILIES", "rigid_lean", "foot_roll", "initial_state"):
        assert name in plants.__all__
        assert getattr(plants, name) is getattr(initial_conditions, name)
    x = plants.initial_state("foot_roll", -0.01, BODY)
    assert dynamics.com(x[:3], x[3:], BODY)[0] == pytest.approx(-0.01, abs=1e-9)


# -- a controller with only a tau output -------------------------------------------------------


def lqr_diagram(n: int):
    """An LQR on Drake's linearization, for n instances: input ``state``, output ``tau`` only."""
    linear = linearize_at_equilibrium(BODY)
    K, _ = LinearQuadraticRegulator(
        linear.A(), linear.B(), np.diag([10, 1e3, 1e3, 1, 1, 1]), 1e-3 * np.eye(2)
    )
    eq = equilibrium(BODY)
    D = np.kron(np.eye(n), -K)
    y0 = np.tile(eq.tau + K @ eq.state, n)
    gain = AffineSystem(np.zeros((0, 0)), np.zeros((0, 6 * n)), np.zeros(0), np.zeros((2 * n, 0)), D, y0)
    b = DiagramBuilder()
    b.AddNamedSystem("lqr", gain)
    b.ExportInput(gain.get_input_port(), "state")
    b.ExportOutput(gain.get_output_port(), "tau")
    return b.Build()


def test_closed_loop_takes_a_controller_with_only_tau():
    n, h, duration = 2, 1e-3, 1.0
    loop = build_closed_loop(batch_size=n, controller_diagram=lqr_diagram(n))
    assert loop.HasSubsystemNamed("fixed_case") and loop.HasSubsystemNamed("fixed_theta_des")
    context = loop.CreateDefaultContext()
    x0 = np.concatenate([rigid_lean(0.01, BODY), rigid_lean(-0.01, BODY)])
    loop.GetSubsystemByName("plant").GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    Simulator(loop, context).AdvanceTo(duration)
    np.testing.assert_array_equal(loop.GetOutputPort("case").Eval(context), [1.0, 1.0])
    theta_eq = equilibrium(BODY).state[0]
    np.testing.assert_array_equal(loop.GetOutputPort("theta_des").Eval(context), [theta_eq, theta_eq])
    monitor = loop.GetSubsystemByName("monitor")
    m = monitor.metrics(monitor.GetMyContextFromRoot(context))
    assert np.all(m[:, M["fallen"]] == 0)
    # Every sample counted in Case 1 and no switch: the fixed case reached the monitor.
    np.testing.assert_allclose(m[:, M["time_case1"]], m[:, M["samples"]] * h)
    assert m[0, M["samples"]] >= duration / h
    assert np.all(m[:, M["switches"]] == 0)
    # The tracking error is the foot's tilt from the equilibrium's: nonzero, as the foot rolls.
    assert np.all(m[:, M["tracking_sq"]] > 0)
    com_x = loop.GetOutputPort("com").Eval(context).reshape(n, 4)[:, 0]
    assert np.all(np.abs(com_x) < 0.01)  # both leans came back towards the log's axis


def test_batch_simulator_runs_a_controller_with_only_tau():
    # 1 s, as in the plain Simulator above, where the same leans are back inside 1 cm by then.
    sim = BatchSimulator(body=BODY, batch_size=2, horizon=1.0, controller_diagram=lqr_diagram(2))
    assert sim.sample is None
    x0 = np.stack([rigid_lean(0.01, BODY), rigid_lean(-0.01, BODY)])
    table = sim.run(x0).metrics
    assert not table["fallen"].any() and (table["final_case"] == 1).all()
    assert (table["final_COM_x"].abs() < 0.01).all()


def test_closed_loop_with_the_switched_controller_adds_no_fixed_sources():
    loop = build_closed_loop()
    assert not loop.HasSubsystemNamed("fixed_case") and not loop.HasSubsystemNamed("fixed_theta_des")
    assert loop.GetOutputPort("case").size() == 1


# -- the command line ----------------------------------------------------------------------------


def test_no_verb_exits_2_with_the_usage(capsys):
    assert cli.main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: logbalance")
    assert "name a verb" in err


def test_a_packaged_study_is_found_by_name_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no studies/ here
    path = cli.resolve_spec("quickstart")
    assert path.read_text() == (REPO / "studies" / "quickstart.toml").read_text()
    assert path == Path(str(files("logbalance.studies") / "quickstart.toml"))
    assert cli.resolve_spec("quickstart.toml") == path
    assert set(cli.packaged_studies()) >= {"quickstart", "ci_kicks", "paper_kicks"}


def test_a_spec_file_wins_over_a_packaged_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "quickstart").write_text("seed = 1\n")
    assert cli.resolve_spec("quickstart") == Path("quickstart")


def test_run_by_name_loads_the_packaged_spec(tmp_path, monkeypatch, capsys):
    import logbalance.studies.runner as runner

    seen = {}

    class Outcome:
        counts = {"errors": 0}

        def summary(self):
            return "stub"

    def fake_run_study(spec, out, **kwargs):
        seen["spec"], seen["out"] = spec, out
        return Outcome()

    monkeypatch.setattr(runner, "run_study", fake_run_study)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "quickstart", "--out", "q", "--executor", "serial", "--quiet"]) == 0
    assert seen["spec"].settings.name == "quickstart" and seen["spec"].n_scenarios == 28
    assert seen["out"] == "q"


def test_an_unknown_study_name_is_one_line_listing_the_packaged_ones(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "quickstrat", "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("logbalance run: error: quickstrat: neither a spec file nor a packaged study")
    assert "quickstart" in lines[0] and "paper_kicks" in lines[0]
    assert not (tmp_path / "o").exists()


# -- OpenSim .sto --------------------------------------------------------------------------------


def read_sto(path: Path) -> tuple[list[str], pd.DataFrame]:
    """The header lines up to endheader, and the table below it (tab-separated, labels first)."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    labels = lines[end + 1].split("\t")
    rows = [[float(v) for v in line.split("\t")] for line in lines[end + 2 :]]
    return lines[: end + 1], pd.DataFrame(rows, columns=labels)


@pytest.fixture(scope="module")
def recorded() -> list[pd.DataFrame]:
    """Two real trajectories from the batch simulator, 0.3 s sampled every 10 ms."""
    sim = BatchSimulator(batch_size=2, horizon=0.3)
    x0 = np.stack([rigid_lean(0.02, BODY), rigid_lean(-0.01, BODY)])
    result = sim.run(x0, record=[0, 1], record_period=0.01)
    frames = [result.trajectories[i] for i in (0, 1)]
    for sid, frame in zip((3, 7), frames, strict=True):
        frame.attrs["scenario"] = sid
    return frames


def test_sto_header_units_and_rows(recorded, tmp_path):
    df = recorded[0]
    path = write_sto(df, tmp_path / "run.sto", name="logbalance_run")
    header, table = read_sto(path)
    assert header == [
        "logbalance_run",
        "version=1",
        f"nRows={len(df)}",
        f"nColumns={len(TRAJECTORY_COLUMNS)}",
        "inDegrees=yes",
        "endheader",
    ]
    assert list(table.columns) == ["time", *TRAJECTORY_COLUMNS[1:]]
    assert len(table) == len(df) == 31
    np.testing.assert_array_equal(table["time"], df["t"])
    for name in (*ANGLE_COLUMNS, *RATE_COLUMNS):
        np.testing.assert_allclose(table[name], np.degrees(df[name]), rtol=1e-15, atol=0)
    # The lean's leg angle is a few degrees, not a few hundredths of a radian.
    assert 1.0 < abs(table["alpha"].iloc[0]) < 10.0
    for name in ("COM_x", "F_n", "tau1", "hip_force_x", "case"):
        np.testing.assert_array_equal(table[name], df[name].astype(float))
    assert table["COM_x"].iloc[0] == pytest.approx(0.02, abs=1e-12)
    assert oct(path.stat().st_mode & 0o777) == "0o644"
    assert [p.name for p in tmp_path.iterdir()] == ["run.sto"]  # no temporary file left


def test_sto_refuses_a_table_without_the_trajectory_columns(tmp_path):
    from logbalance.plants.validation import InputError

    with pytest.raises(InputError, match="theta_des"):
        write_sto(pd.DataFrame({"t": [0.0], "theta": [0.0]}), tmp_path / "x.sto")
    assert list(tmp_path.iterdir()) == []


def test_replay_writes_one_sto_per_scenario(recorded, tmp_path, capsys):
    log = write_mcap(tmp_path / "run.mcap", recorded, BODY)
    code = cli.main(["replay", str(log), "--out", str(tmp_path / "fig.png"), "--sto", str(tmp_path / "sto")])
    assert code == 0, capsys.readouterr().err
    written = sorted(os.listdir(tmp_path / "sto"))
    assert written == ["scenario_3.sto", "scenario_7.sto"]
    for sid, df in zip((3, 7), recorded, strict=True):
        header, table = read_sto(tmp_path / "sto" / f"scenario_{sid}.sto")
        assert header[0] == f"scenario_{sid}" and header[2] == f"nRows={len(df)}"
        np.testing.assert_allclose(table["beta"], np.degrees(df["beta"]), rtol=1e-12, atol=1e-12)
    assert "wrote 2 OpenSim .sto files" in capsys.readouterr().out
    # --scenario narrows the export to that scenario.
    assert cli.main(["replay", str(log), "--scenario", "7", "--sto", str(tmp_path / "one")]) == 0
    assert os.listdir(tmp_path / "one") == ["scenario_7.sto"]
