"""The command line refuses bad arguments in one line, exit 2, before anything runs or is written.

And only bad input: an exception that is not the project's own InputError
(or the command line's UsageError) is a bug and keeps its traceback.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from logbalance.cli import main

#: A study that passes every check and runs in a moment.
GOOD = "seed = 1\nhorizon = 0.05\n[stabilization]\nwindow = 0.01\n"


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / "ok.toml"
    path.write_text(GOOD)
    return path


@pytest.fixture
def read_only_dir(tmp_path: Path):
    """A directory this process cannot write into, even as root (immutable where chattr works)."""
    folder = tmp_path / "locked"
    folder.mkdir()
    immutable = os.geteuid() == 0 and shutil.which("chattr") is not None
    if immutable and subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        immutable = False
    if not immutable:
        folder.chmod(0o555)
    if os.access(folder, os.W_OK):
        pytest.skip("cannot make a read-only directory here")
    yield folder
    if immutable:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    folder.chmod(0o755)


def refused(capsys, argv: list[str], *, verb: str = "run") -> str:
    """Run the command line; assert exit 2 and one line on stderr, no traceback; return the line."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"logbalance {verb}: error: ")
    return lines[0]


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# ------------------------------------------------------------------ run --out


def test_out_that_is_an_existing_file_is_refused(tmp_path, spec, capsys):
    out = tmp_path / "results.txt"
    out.write_text("keep me")
    line = refused(capsys, ["run", str(spec), "--out", str(out), "--quiet"])
    assert line.endswith(f"--out {out}: is a file, not a directory")
    assert out.read_text() == "keep me"


def test_out_inside_a_file_is_refused(tmp_path, spec, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    before = listing(tmp_path)
    line = refused(capsys, ["run", str(spec), "--out", str(blocker / "sub" / "dir"), "--quiet"])
    assert f"lies inside the file {blocker}" in line
    assert listing(tmp_path) == before


@pytest.mark.parametrize("out", ["", "   "])
def test_an_empty_out_is_refused(tmp_path, spec, capsys, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    line = refused(capsys, ["run", str(spec), "--out", out, "--quiet"])
    assert line.endswith(f"--out {out!r}: an empty path; name a directory")
    assert listing(tmp_path) == before


@pytest.mark.parametrize("below", ["", "new/study"])
def test_out_in_a_read_only_directory_is_refused(read_only_dir, spec, capsys, below):
    out = read_only_dir / below if below else read_only_dir
    line = refused(capsys, ["run", str(spec), "--out", str(out), "--quiet"])
    assert f"--out {out}: " in line and "not writable" in line
    if below:
        assert f"its parent {read_only_dir} is not writable" in line
    assert listing(read_only_dir) == []


# ------------------------------------------------------------------ run's counts


@pytest.mark.parametrize(
    ("option", "value", "least"), [("--record", "-1", 0), ("--workers", "0", 1), ("--chunk-size", "0", 1)]
)
def test_a_count_below_its_least_is_refused_before_the_study_runs(
    tmp_path, spec, capsys, option, value, least
):
    out = tmp_path / "out"
    line = refused(
        capsys, ["run", str(spec), "--out", str(out), "--quiet", "--executor", "local", option, value]
    )
    assert line.endswith(f"{option} {value}: must be >= {least}")
    assert not out.exists()


# ------------------------------------------------------------------ report


def test_report_into_a_read_only_directory_is_refused(tmp_path, read_only_dir, capsys):
    study = tmp_path / "study"
    study.mkdir()
    line = refused(capsys, ["report", str(study), "--out", str(read_only_dir)], verb="report")
    assert line.endswith(f"--out {read_only_dir}: not writable")
    assert listing(study) == [] and listing(read_only_dir) == []


def test_report_of_a_missing_directory_is_refused(tmp_path, capsys):
    line = refused(capsys, ["report", str(tmp_path / "nowhere")], verb="report")
    assert f"{tmp_path / 'nowhere'}: no such study directory" in line


# ------------------------------------------------------------------ what is not bad input


def test_an_error_that_is_not_bad_input_keeps_its_traceback(monkeypatch, tmp_path, spec):
    def broken(*args, **kwargs):
        raise ValueError("a bug, not bad input")

    monkeypatch.setattr("logbalance.studies.spec.load_spec", broken)
    with pytest.raises(ValueError, match="a bug, not bad input"):
        main(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])


def test_the_real_command_refuses_a_bad_out_in_one_line_without_a_traceback(tmp_path, spec):
    out = tmp_path / "a_file"
    out.write_text("")
    done = subprocess.run(
        [sys.executable, "-m", "logbalance", "run", str(spec), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"logbalance run: error: --out {out}: is a file, not a directory"
    ]
    assert done.stdout == ""


def test_the_real_command_refuses_a_huge_grid_in_one_line(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(GOOD + "[initial]\ncom_x = {start = -0.04, stop = 0.08, step = 1e-12}\n")
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "logbalance", "run", str(path), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"logbalance run: error: {path}: initial.com_x = ") and "1.2e+11 points" in line
    assert not out.exists()
