"""Each script in examples/ runs as a user runs it (a subprocess, short horizons) and prints true numbers."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pandas as pd
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NUMBER = r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"


def run_example(name: str, *args: str, cwd: Path) -> str:
    """Run examples/<name> with this Python from ``cwd``; its stdout, after checking it exited 0."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def table_rows(out: str, width: int) -> np.ndarray:
    """The printed table's numeric rows of ``width`` columns."""
    rows = [line.split() for line in out.splitlines()]
    numeric = [r for r in rows if len(r) == width and all(re.fullmatch(NUMBER, v) for v in r)]
    return np.array(numeric, dtype=float)


def test_every_example_is_tested():
    tested = {"switched_controller.py", "lqr_controller.py", "meshcat_scene.py", "study_from_python.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_switched_controller_recovers_a_2_cm_lean_in_a_plain_simulator(tmp_path):
    out = run_example("switched_controller.py", "--duration", "2.0", cwd=tmp_path)
    rows = table_rows(out, 4)  # t, COM_x, COM_y, case
    assert rows[0, 0] == 0.0 and rows[0, 1] == pytest.approx(0.02, abs=1e-12)
    assert rows[-1, 0] == pytest.approx(2.0)
    # The lean takes the supervisor out of Case 1 and back; COM_x ends within 1 mm of the log's axis.
    assert set(rows[:, 3].astype(int)) == {1, 2, 3} and rows[-1, 3] == 1
    assert abs(rows[-1, 1]) < 1e-3
    # COM_y is the COM's height [m], near the body's, not a stray unit.
    assert np.all((rows[:, 2] > 0.8) & (rows[:, 2] < 1.0))
    assert "cases visited: [1, 2, 3]" in out


def test_own_lqr_from_linearize_holds_a_1_cm_lean(tmp_path):
    out = run_example("lqr_controller.py", "--duration", "2.0", cwd=tmp_path)
    largest = float(re.search(rf"largest real part: ({NUMBER}) 1/s", out).group(1))
    assert largest < -1.0  # a stable design at the equilibrium
    rows = table_rows(out, 5)  # t, COM_x, F_n, tau1, tau2
    assert rows[0, 1] == pytest.approx(0.01, abs=1e-12)
    assert abs(rows[-1, 1]) < 5e-4  # from 1 cm to under half a millimetre in 2 s
    smallest_f_n = float(re.search(rf"smallest F_n = ({NUMBER}) N", out).group(1))
    assert smallest_f_n > 0  # the log pushes on the foot throughout
    # The torques settle at the equilibrium's (about 68.7 N m each for the default body).
    from logbalance.plants import BodyParams, equilibrium

    np.testing.assert_allclose(rows[-1, 3:], equilibrium(BodyParams()).tau, atol=1.0)


def test_meshcat_scene_is_wired_to_the_plant_and_served_on_localhost_only(tmp_path):
    out = run_example("meshcat_scene.py", "--duration", "0.3", "--meshcat-optional", cwd=tmp_path)
    geometries = re.search(r"SceneGraph geometries: (.*)", out).group(1).split(", ")
    assert geometries == ["foot", "leg", "log", "m0", "m1", "m2", "torso"]
    scene = re.search(r"in the SceneGraph, world \(x, y, z\): \[([^\]]*)\]", out).group(1).split()
    plant = re.search(r"plant's positions, paper \(x, y\): \[([^\]]*)\]", out).group(1).split()
    x, y = (float(v) for v in plant)
    # The paper's point (x, y) is the world point (x, 0, y); the head has moved off its start.
    np.testing.assert_allclose([float(v) for v in scene], [x, 0.0, y], atol=1e-9)
    assert "t = 0.300 s" in out
    served = re.search(r"Meshcat at (\S+)", out)
    if served is None:
        assert "Meshcat could not start" in out
        return
    url = urlparse(served.group(1))
    assert url.hostname == "127.0.0.1"
    # The script's end closed the server: nothing listens on its port any more.
    with socket.socket() as probe, pytest.raises(OSError):
        probe.settimeout(1.0)
        probe.connect(("127.0.0.1", url.port))


def test_study_from_python_writes_results_that_pandas_reads(tmp_path):
    out = run_example(
        "study_from_python.py", "--horizon", "2.0", "--out", str(tmp_path / "kept"), cwd=tmp_path
    )
    results = pd.read_parquet(tmp_path / "kept" / "study" / "results.parquet")
    np.testing.assert_allclose(results["initial.com_x"], [-0.02, 0.0, 0.02, 0.04, 0.06], atol=1e-12)
    assert list(results["scenario"]) == [0, 1, 2, 3, 4]
    assert (results["error"] == "").all()
    assert f"success: {int(results['success'].sum())} of 5" in out
    assert "5 scenarios in 1 chunks" in out
