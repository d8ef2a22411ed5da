"""The ``[sensorimotor]`` table of a study spec: it parses and sweeps like the other tables, per-channel
values are read (and refused naming the key), a table that changes nothing leaves the results as they
are bit for bit, and each scenario's noise is the same whatever the chunk it runs in."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.results.schema import comparable
from logbalance.studies.executors import SerialExecutor
from logbalance.studies.runner import run_study
from logbalance.studies.spec import SpecError, load_spec, parse_spec
from logbalance.studies.spec_build import build
from logbalance.systems.loop.simulation import BatchSimulator
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: A short study from small leans with one kick: every run stands, the sensed state matters.
BASE = """\
seed = 3
runs = {runs}
horizon = {horizon}
chunk_size = {runs}
common_random_numbers = true

[stabilization]  # inside the short horizon
window = 0.05

[initial]
family = "rigid_lean"
com_x = {{dist = "uniform", low = -0.01, high = 0.01}}

[kicks]
count = 1
window = 0.05
duration = 0.025
mean = 50.0
std = 80.0
"""


def _spec(table: str = "", runs: int = 4, horizon: float = 0.1):
    return parse_spec(tomllib.loads(BASE.format(runs=runs, horizon=horizon) + table), "t.toml")


def _run(tmp_path: Path, name: str, table: str = "", runs: int = 4, horizon: float = 0.1, chunk=None):
    path = tmp_path / f"{name}.toml"
    path.write_text(BASE.format(runs=runs, horizon=horizon) + table)
    with SerialExecutor() as executor:
        run_study(load_spec(path, chunk_size=chunk), tmp_path / name, executor=executor, progress=False)
    return pd.read_parquet(tmp_path / name / "results.parquet")


def _params(spec, index: int) -> SensorimotorParams:
    values = {**spec.fixed, **{k: v for k, v in spec.values(index).items() if k != "replicate"}}
    return build(SensorimotorParams, "sensorimotor.", values, set(spec.tables), spec.source)


def test_the_table_parses_and_sweeps_delays_and_compensation():
    spec = _spec(
        "[sensorimotor]\nsensory_delay = {start = 0.0, stop = 0.02, step = 0.01}\npredictor = [false, true]\n"
        "motor_delay = [0.0, 0.002]\nsensory_noise_std = [1e-3, 1e-4, 1e-4, 1e-2, 1e-3, 1e-3]\n"
    )
    assert [g.path for g in spec.grids] == ["sensorimotor.sensory_delay", "sensorimotor.predictor"]
    assert spec.n_scenarios == 3 * 2 * 4
    assert spec.fixed["sensorimotor.motor_delay"] == (0.0, 0.002)  # a list of numbers: one per channel
    points = {(p.sensory_delay, p.predictor) for p in map(lambda i: _params(spec, i), range(24))}
    assert points == {(d, c) for d in (0.0, 0.01, 0.02) for c in (False, True)}
    last = _params(spec, spec.n_scenarios - 1)
    assert last.motor_delay == (0.0, 0.002) and last.sensory_std()[0] == 1e-3


def test_a_list_holding_a_list_sweeps_per_channel_values():
    spec = _spec("[sensorimotor]\nmotor_delay = [0.0, [0.001, 0.002]]\n")
    (grid,) = spec.grids
    assert grid.values == (0.0, (0.001, 0.002)) and grid.labels == ("0.0", "[0.001, 0.002]")
    assert {_params(spec, i).motor_delay for i in range(spec.n_scenarios)} == {0.0, (0.001, 0.002)}


def test_the_parameter_set_carries_the_table_and_keys_the_sweep():
    spec = _spec("[sensorimotor]\nsensory_delay = {start = 0.0, stop = 0.01, step = 0.01}\n")
    first, last = spec.parameter_set(spec.values(0)), spec.parameter_set(spec.values(7))
    assert first.sensorimotor == SensorimotorParams(sensory_delay=0.0)
    assert last.sensorimotor == SensorimotorParams(sensory_delay=0.01)
    assert spec.parameter_set_key(spec.values(0)) != spec.parameter_set_key(spec.values(7))
    assert _spec().parameter_set(_spec().values(0)).sensorimotor is None
    assert "sensorimotor" not in _spec().resolved()  # a study without the table keeps its identity


@pytest.mark.parametrize(
    ("table", "reason"),
    [
        ("sensory_delay = [0.01, 0.01]", "6 numbers"),
        ('sensory_delay = ["a", 0.0, 0.0, 0.0, 0.0, 0.0]', "list of real numbers"),
        ("motor_delay = [0.0, [0.01, true]]", "list of real numbers"),
        ("motor_delay = -0.01", ">= 0"),
        ('motor_delay = "fast"', "real number"),
        ("sensory_delay = []", "empty list"),
        ("motor_delay = [0.0, [0.01, 0.01, 0.01]]", "2 numbers"),
    ],
)
def test_bad_per_channel_input_names_the_key(table, reason):
    with pytest.raises(SpecError) as err:
        _spec("[sensorimotor]\n" + table + "\n")
    key = "sensorimotor." + table.split(" =")[0]
    (line,) = str(err.value).splitlines()
    assert line.startswith(f"t.toml: {key} = ") and reason in line, line


def test_a_table_that_changes_nothing_leaves_the_results_bit_for_bit(tmp_path):
    plain = _run(tmp_path, "plain")
    zero = _run(tmp_path, "zero", "[sensorimotor]\nsensory_delay = 0.0\nmotor_delay = [0.0, 0.0]\n")
    delayed = _run(tmp_path, "delayed", "[sensorimotor]\nsensory_delay = 0.03\n")
    pd.testing.assert_frame_equal(comparable(zero), comparable(plain), check_exact=True)
    # The table reaches the simulator: a delay moves the final states.
    assert np.abs(delayed["final_theta"] - plain["final_theta"]).max() > 1e-6


NOISY = "[sensorimotor]\nsensory_noise = true\nmotor_noise = true\nnoise_scale = 4.0\n"


@pytest.fixture(scope="module")
def noisy_50(tmp_path_factory):
    """50 noisy scenarios in one chunk of 50 (the reference), and the same study without noise."""
    root = tmp_path_factory.mktemp("noisy50")
    noisy = _run(root, "chunk50", NOISY, runs=50, horizon=0.06)
    quiet = _run(root, "quiet", runs=50, horizon=0.06)
    return noisy, quiet


# 50 chunks of one scenario each take the longest (each chunk is written and assembled).
@pytest.mark.parametrize("chunk", [7, pytest.param(1, marks=pytest.mark.slow)])
def test_noise_streams_are_the_same_in_chunks_of_1_7_and_50(tmp_path, noisy_50, chunk):
    reference, quiet = noisy_50
    table = _run(tmp_path, f"chunk{chunk}", NOISY, runs=50, horizon=0.06, chunk=chunk)
    pd.testing.assert_frame_equal(comparable(table), comparable(reference), check_exact=True)
    assert np.abs(reference["final_theta"] - quiet["final_theta"]).min() > 0  # the noise acts on every run


def test_a_scenarios_noise_follows_its_key_not_its_row():
    params = ControllerParams()
    noisy = SensorimotorParams(sensory_noise=True, motor_noise=True, noise_scale=4.0, sensory_delay=0.002)
    x0 = np.tile(dynamics.equilibrium(BodyParams()).state, (3, 1))
    x0[:, 1] += [1e-3, 2e-3, 3e-3]
    keys = np.array([[9, 0], [9, 1], [9, 2]])

    def final(batch: int, rows: list[int]) -> np.ndarray:
        sim = BatchSimulator(controller=params, batch_size=batch, horizon=0.05, sensorimotor=noisy)
        return sim.run(x0[rows], noise_keys=keys[rows]).metrics["final_theta"].to_numpy()

    alone = final(3, [0, 1, 2])
    shuffled = final(5, [2, 0, 1])
    np.testing.assert_array_equal(shuffled, alone[[2, 0, 1]])
    sim = BatchSimulator(controller=params, batch_size=3, horizon=0.05, sensorimotor=noisy)
    other = sim.run(x0, noise_keys=keys + [[1, 0]]).metrics["final_theta"].to_numpy()
    assert np.abs(other - alone).min() > 0  # another seed, other noise


def test_motor_noise_cannot_push_a_torque_past_the_capacity():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from logbalance.plants.human_limits import HUMAN
    from logbalance.systems.sensorimotor.motor_delay import MotorDelay

    h, n = 1e-3, 40
    loud = SensorimotorParams(motor_noise=True, noise_scale=20.0)
    commands = np.tile([HUMAN.upper[0], HUMAN.lower[1]], (n, 1))  # at the limits
    commands[-1] = HUMAN.upper * 1.1  # outside them: passed as it is, noise only inwards
    out = {}
    for limits in (None, HUMAN):
        b = DiagramBuilder()
        source = b.AddSystem(ConstantVectorSource(commands.reshape(-1)))
        motor = b.AddSystem(MotorDelay(loud, h, np.zeros(2), n, limits=limits))
        b.Connect(source.get_output_port(), motor.GetInputPort("tau"))
        diagram = b.Build()
        sim = Simulator(diagram)
        sim.AdvanceTo(h / 2)
        out[limits] = (
            motor.GetOutputPort("tau").Eval(motor.GetMyContextFromRoot(sim.get_context())).reshape(n, 2)
        )
    free, held = out[None], out[HUMAN]
    assert (free[:-1, 0] > HUMAN.upper[0]).sum() > 5  # unbounded noise leaves the capacity
    assert (held[:-1] <= HUMAN.upper + 1e-12).all() and (held[:-1] >= HUMAN.lower - 1e-12).all()
    assert (held[-1] <= commands[-1]).all()
    np.testing.assert_array_equal(
        held[:-1][free[:-1, 0] < HUMAN.upper[0], 0], free[:-1][free[:-1, 0] < HUMAN.upper[0], 0]
    )


def test_the_report_draws_success_against_delay_and_marks_the_critical_delay(tmp_path):
    from logbalance.reports.report import write_report
    from logbalance.studies.delay_margin_record import critical_delays, write_critical_delays

    table = (
        "[sensorimotor]\nsensory_delay = {start = 0.0, stop = 0.02, step = 0.02}\npredictor = [false, true]\n"
    )
    _run(tmp_path, "swept", table, runs=2, horizon=0.1)
    record = critical_delays(tmp_path / "swept.toml", max_delay=0.03)  # the search's cost grows as D^4
    assert (record.uncompensated, record.predictor, record.max_periods) == (15, None, 30)
    write_critical_delays(record, tmp_path / "swept")
    files = write_report(tmp_path / "swept")
    text = files.markdown.read_text()
    assert "## Success against the feedback delay" in text
    assert "uncompensated: 15 ms; predictor: none up to 30 ms" in text
    assert (tmp_path / "swept" / "figures" / "success_vs_delay.png").exists()
    assert text.count("| predictor | delay [ms] |") == 1 and "| True | 20 | " in text
