"""The study spec refuses bad input before anything runs: every problem of a file in one report.

Each bad spec goes through the real command line (``logbalance.cli.main``)
and must give exit status 2, one line per problem on stderr naming the file
and the key path, no traceback, and no output directory. The spec's own
pieces (its size computed without building a grid, the seed's range, the
control period against the horizon) are checked on numbers that could fail.
"""

from __future__ import annotations

import time
import tomllib
from pathlib import Path

import pytest

from logbalance.cli import main
from logbalance.plants.validation import InputError
from logbalance.studies.spec import SpecError, load_spec, parse_spec
from logbalance.studies.spec_bounds import MAX_CONTROL_PERIODS, MAX_SCENARIOS, range_size

#: A study that passes every check: 0.05 s, its stabilization window inside it.
GOOD = "seed = 1\nhorizon = 0.05\n[stabilization]\nwindow = 0.01\n"


def write(tmp_path: Path, text: str | bytes, name: str = "x.toml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _toml(text: str) -> dict:
    return tomllib.loads(text)


def refused(tmp_path: Path, capsys, text: str | bytes, *extra: str) -> list[str]:
    """Run the spec through the command line; assert it is refused cleanly; return stderr's lines."""
    spec = write(tmp_path, text)
    out = tmp_path / "out"
    code = main(["run", str(spec), "--out", str(out), "--executor", "serial", "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert not out.exists(), "a refused study wrote its directory"
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"logbalance run: error: {spec}: ")
    assert all(str(spec) in line for line in lines), lines
    return lines


# ------------------------------------------------------------------ every problem in one report


def test_a_misspelt_table_a_wrong_key_and_a_bad_value_are_named_in_one_report(tmp_path, capsys):
    text = "seed = 1\n[bodyy]\nr = 0.1\n[body]\nmass = 70.0\nm1 = -35.0\n"
    lines = refused(tmp_path, capsys, text)
    assert len(lines) == 3
    assert ": bodyy: unknown key; the top level takes" in lines[0]
    assert ": body.mass: unknown key; body (BodyParams) takes r, l0" in lines[1]
    assert lines[2].endswith(": body.m1 = -35.0: must be > 0")


def test_two_bad_fields_of_one_table_and_one_of_another_are_all_named(tmp_path):
    text = "seed = 1\n[body]\nm1 = -35.0\nr = 0.0\n[controller]\ncontrol_period = -1.0\n"
    with pytest.raises(SpecError) as err:
        load_spec(write(tmp_path, text))
    lines = str(err.value).splitlines()
    assert len(lines) == 3, lines
    assert {line.split(": ", 2)[1].split(" =")[0] for line in lines} == {
        "body.m1",
        "body.r",
        "controller.control_period",
    }


def test_spec_error_is_an_input_error():
    assert issubclass(SpecError, InputError) and issubclass(SpecError, ValueError)


# ------------------------------------------------------------------ size bounds


def test_a_grid_of_a_hundred_billion_points_is_refused_at_once_with_its_size(tmp_path, capsys):
    text = GOOD + "[initial]\ncom_x = {start = -0.04, stop = 0.08, step = 1e-12}\n"
    start = time.perf_counter()
    (line,) = refused(tmp_path, capsys, text)
    assert time.perf_counter() - start < 5.0  # building 1.2e11 points would take hours
    assert ": initial.com_x = " in line and "1.2e+11 points" in line and "--allow-large" in line


def test_a_study_over_the_scenario_limit_is_refused_with_its_size(tmp_path, capsys):
    # Two axes of 1001 points, each within the limit, times 2 runs: 2.004e6 scenarios.
    text = (
        GOOD.replace("seed = 1\n", "seed = 1\nruns = 2\n")
        + "[initial]\ncom_x = {start = 0.0, stop = 0.01, num = 1001}\n"
        + "[kicks]\nmean = {start = 0.0, stop = 100.0, num = 1001}\n"
    )
    (line,) = refused(tmp_path, capsys, text)
    assert "2e+06 scenarios (1001 x 1001 x 2 runs)" in line and f"{MAX_SCENARIOS:,}" in line


def test_a_study_over_the_control_period_limit_is_refused_with_its_cost(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, "seed = 1\nhorizon = 1e12\n")
    # 1e15 periods at CORE_SECONDS_PER_PERIOD = 2.8e-5 s: 7.78e6 core-hours.
    assert "1e+15 control periods (1 scenarios x 1e+12 s / 0.001 s, about 7.78e+06 core-hours)" in line
    assert f"{MAX_CONTROL_PERIODS:,}" in line


def test_allow_large_lifts_the_limit(tmp_path):
    text = GOOD.replace("seed = 1\n", "seed = 1\nruns = 1000001\n")
    with pytest.raises(SpecError, match=r"1e\+06 scenarios \(1000001 runs\)"):
        parse_spec(_toml(text), "x.toml")
    assert parse_spec(_toml(text), "x.toml", allow_large=True).n_scenarios == 1_000_001


@pytest.mark.parametrize(
    ("start", "stop", "step"), [(-0.08, 0.14, 0.001), (0.0, 100.0, 25.0), (0.08, 0.12, 0.02), (0.0, 0.3, 0.1)]
)
def test_the_size_computed_without_the_grid_is_the_grid_built(tmp_path, start, stop, step):
    text = GOOD + f"[kicks]\ncount = 0\nmean = {{start = {start}, stop = {stop}, step = {step}}}\n"
    (grid,) = load_spec(write(tmp_path, text)).grids
    assert len(grid.values) == range_size(start, stop, step)
    assert grid.values[-1] == pytest.approx(stop)


def test_paper_ic_sweep_has_221_points_by_its_size_alone():
    assert range_size(-0.08, 0.14, 0.001) == 221


# ------------------------------------------------------------------ values named by file and key


def test_nan_in_a_range_names_the_key(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, GOOD + "[initial]\ncom_x = {start = 0.0, stop = nan, step = 0.01}\n")
    assert line.endswith(": initial.com_x.stop = nan: must be a finite real number")


def test_infinity_as_a_value_names_the_key(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, GOOD + "[body]\nr = inf\n")
    assert line.endswith(": body.r = inf: must be a finite real number")


def test_a_non_utf8_byte_is_named_by_file_line_and_column(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, b'seed = 1\nname = "caf\xff"\n')
    assert line.endswith(": line 2, column 12: byte 0xff is not UTF-8")


@pytest.mark.parametrize("seed", [-1, 2**64, 2**70])
def test_a_seed_outside_64_bits_is_refused(tmp_path, capsys, seed):
    (line,) = refused(tmp_path, capsys, GOOD.replace("seed = 1", f"seed = {seed}"))
    assert line.endswith(f": seed = {seed}: must be in [0, 2^64)")


def test_the_largest_64_bit_seed_is_accepted():
    assert parse_spec(_toml(GOOD.replace("seed = 1", f"seed = {2**64 - 1}"))).settings.seed == 2**64 - 1


def test_a_control_period_that_does_not_divide_the_horizon_is_refused(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, GOOD.replace("horizon = 0.05", "horizon = 0.0505"))
    assert ": controller.control_period = 0.001: must divide horizon = 0.0505" in line
    assert "50.5" in line


@pytest.mark.parametrize("horizon", [0.05, 10.0, 0.7, 7.0])
def test_horizons_of_whole_periods_pass_despite_rounding(horizon):
    # 0.7 / 1e-3 = 699.9999999999999 in floating point: within the relative tolerance.
    assert 0.7 / 1e-3 != 700.0
    text = GOOD.replace("horizon = 0.05", f"horizon = {horizon}")
    assert parse_spec(_toml(text)).settings.horizon == horizon


def test_a_stabilization_window_longer_than_the_horizon_is_refused(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, "seed = 1\nhorizon = 0.5\n")
    assert ": stabilization.window = 1.0: must be <= horizon = 0.5 (the final window" in line


def test_a_bad_dataclass_value_is_named_by_its_key_path(tmp_path, capsys):
    (line,) = refused(tmp_path, capsys, GOOD + "[criteria]\nmax_rate = -1.0\n")
    assert line.endswith(": criteria.max_rate = -1.0: must be > 0")


def test_a_bad_recoverable_value_and_a_bad_body_value_are_named_together(tmp_path):
    text = 'kind = "recoverable_set"\nseed = 0\n[body]\nm1 = -35.0\n[recoverable]\nknots = 2\n'
    with pytest.raises(SpecError) as err:
        load_spec(write(tmp_path, text))
    lines = str(err.value).splitlines()
    assert len(lines) == 2, lines
    assert lines[0].endswith(": body.m1 = -35.0: must be > 0")
    assert lines[1].endswith(": recoverable.knots = 2: must be >= 3")
