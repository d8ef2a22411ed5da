"""The bad inputs of issues 16 and 17 that are spec values or command-line arguments, each refused before
anything runs: exit 2, the expected number of lines on stderr (one per problem), each naming the file,
the key or the path, no traceback, nothing written into --out, and within a few seconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

import logbalance.studies.spec  # noqa: F401  (Drake imported here, not inside the timed calls)
from logbalance.cli import main

#: A study that passes every check and runs in a moment; each case changes one thing.
GOOD = "seed = 1\nhorizon = 0.05\n[stabilization]\nwindow = 0.01\n"
#: The quickstart study's grid and kicks, at its size (7 x 4 scenarios, 5 s).
QUICK = (
    "seed = 20241002\nruns = 4\nhorizon = 5.0\n"
    '[initial]\nfamily = "rigid_lean"\ncom_x = {start = -0.04, stop = 0.08, step = 0.02}\n'
    "[kicks]\ncount = 1\nwindow = 2.0\nduration = 0.1\nmean = 50.0\nstd = 80.0\n"
)
#: Seconds a refusal may take (nothing runs; Drake is already imported).
QUICKLY = 5.0


@dataclass(frozen=True)
class Case:
    """One bad input: the spec's text, the --out to give, further arguments, and what must be named.

    Attributes
    ----------
    spec : str or bytes
        The spec file's content.
    names : tuple of str
        Key paths or options the error lines must name, each in at least one line.
    lines : int
        Lines expected on stderr.
    out : callable
        --out from the test's directory (default: a fresh DIR that must not appear).
    args : tuple of str
        Further arguments to ``logbalance run``.
    per_line : str
        What every line must name: "spec" (the spec file) or "out" (the --out path).
    """

    spec: str | bytes
    names: tuple[str, ...]
    lines: int = 1
    out: Callable[[Path], str] = lambda tmp: str(tmp / "out")
    args: tuple[str, ...] = ()
    per_line: str = "spec"


def _existing_file(tmp: Path) -> str:
    (tmp / "results.txt").write_text("keep me")
    return str(tmp / "results.txt")


def _inside_a_file(tmp: Path) -> str:
    (tmp / "a_file").write_text("")
    return str(tmp / "a_file" / "sub" / "dir")


CASES = {
    "grid_of_1.2e11_points": Case(
        GOOD + '[initial]\nfamily = "rigid_lean"\ncom_x = {start = -0.04, stop = 0.08, step = 1e-12}\n',
        ("initial.com_x",),
    ),
    "horizon_1e12": Case("seed = 1\nhorizon = 1e12\n", ("control periods",)),
    "control_period_1e-9": Case(QUICK + "[controller]\ncontrol_period = 1e-9\n", ("control periods",)),
    "runs_10000000": Case("seed = 1\nruns = 10000000\n", ("scenarios",)),
    "grid_100x100x1000": Case(
        'seed = 1\n[initial]\nfamily = "rigid_lean"\ncom_x = {start = -0.01, stop = 0.01, num = 1000}\n'
        "[kicks]\nmean = {start = 0.0, stop = 99.0, num = 100}\n"
        "std = {start = 1.0, stop = 100.0, num = 100}\n",
        ("scenarios",),
    ),
    "control_period_not_dividing_horizon": Case(
        GOOD + "[controller]\ncontrol_period = 0.003\n", ("controller.control_period",)
    ),
    "window_longer_than_horizon": Case("seed = 1\nhorizon = 0.05\n", ("stabilization.window",)),
    "seed_beyond_64_bits": Case(GOOD.replace("seed = 1", "seed = 18446744073709551616"), ("seed",)),
    "negative_seed": Case(GOOD.replace("seed = 1", "seed = -1"), ("seed",)),
    "out_empty": Case(GOOD, ("--out",), out=lambda tmp: "", per_line="out"),
    "out_an_existing_file": Case(GOOD, ("--out", "is a file"), out=_existing_file, per_line="out"),
    "out_inside_a_file": Case(GOOD, ("--out", "lies inside the file"), out=_inside_a_file, per_line="out"),
    "record_-1": Case(GOOD, ("--record",), args=("--record", "-1"), per_line="none"),
    "stop_nan": Case(
        GOOD + '[initial]\nfamily = "rigid_lean"\ncom_x = {start = 0.0, stop = nan, step = 0.01}\n',
        ("initial.com_x.stop",),
    ),
    "non_utf8_byte": Case(GOOD.encode() + b'[initial]\nfamily = "rigid\xff_lean"\n', ("line 6", "0xff")),
    "drake_body_r_1e9": Case(GOOD + "[body]\nr = 1e9\n", ("body.r",)),
    "drake_body_r_1e-12": Case(GOOD + "[body]\nr = 1e-12\n", ("body.r",)),
    "drake_ankle_kp_1e300": Case(GOOD + "[controller.ankle]\nkp = 1e300\n", ("controller.ankle.kp",)),
    "drake_control_period_10": Case(
        "seed = 1\nhorizon = 20.0\n[controller]\ncontrol_period = 10.0\n", ("controller.control_period",)
    ),
    "misspelt_table_wrong_key_bad_value": Case(
        GOOD + "[bdy]\nr = 0.1\n[controller]\ncontrol_perod = 0.001\n[body]\nm1 = -35.0\n",
        ("bdy", "controller.control_perod", "body.m1"),
        lines=3,
    ),
    "unknown_kind": Case('kind = "simulaton"\n' + GOOD, ("kind = 'simulaton'",)),
    "initial_conditions_outside_the_ranges": Case(
        GOOD + "[initial]\nd_beta = 2.0\n", ("initial.d_beta", "criteria.joint_ranges")
    ),
    "kicks_after_the_horizon": Case(GOOD + "[kicks]\ncount = 1\nwindow = 1.0\n", ("kicks.window",)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_a_bad_input_is_one_line_per_problem_before_anything_runs(name, tmp_path, capsys):
    case = CASES[name]
    spec = tmp_path / "bad.toml"
    if isinstance(case.spec, bytes):
        spec.write_bytes(case.spec)
    else:
        spec.write_text(case.spec)
    out = case.out(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    kept = Path(out).read_bytes() if out and Path(out).is_file() else None
    start = time.perf_counter()
    code = main(["run", str(spec), "--out", out, "--quiet", *case.args])
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == case.lines, lines
    assert lines[0].startswith("logbalance run: error: ")
    if case.per_line == "spec":
        assert all(str(spec) in line for line in lines), lines
    elif case.per_line == "out":
        assert all("--out" in line for line in lines), lines
    for key in case.names:
        assert key in err, (key, lines)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written, no --out made
    if kept is not None:
        assert Path(out).read_bytes() == kept
    assert elapsed < QUICKLY, f"{elapsed:.1f} s: something ran"
