"""The study harness: specs refused with their reason, scenarios reproducible, runs that survive a kill.

Studies here are tiny (horizons of 0.05-0.2 s, tens of scenarios) so the
file runs in a few minutes; the shipped studies are only parsed, except the
quickstart, which runs end to end under --runslow.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from study_texts import STUDY_24, TINY

from logbalance.cli import main
from logbalance.results.chunks import chunk_records
from logbalance.results.directory import StudyDirectoryError
from logbalance.results.schema import comparable
from logbalance.studies.executors import DaskExecutor, LocalExecutor, SerialExecutor
from logbalance.studies.runner import plan_chunks, run_study
from logbalance.studies.scenarios import KickProtocol, kick_schedule, scenario_rng
from logbalance.studies.simulation_metrics import reentry_case1_after_last_kick
from logbalance.studies.simulation_study import run_chunk
from logbalance.studies.spec import SpecError, load_spec, parse_spec

STUDIES = Path(__file__).resolve().parents[1] / "studies"

#: 64 scenarios over two parameter sets (log radii), drawn initial leans and two random kicks each.
STUDY_64 = """\
name = "t64"
seed = 11
runs = 32
horizon = 0.1
chunk_size = 64

[stabilization]  # inside the short horizon
window = 0.05

[body]
r = [0.1, 0.12]

[initial]
family = "rigid_lean"
com_x = {dist = "uniform", low = -0.02, high = 0.03}

[kicks]
count = 2
window = 0.1
duration = 0.025
mean = 50.0
std = 120.0

[record]
scenarios = [0, 5]
period = 0.01
"""


def write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def results(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


# ------------------------------------------------------------------ specs


def test_quickstart_spec_parses():
    spec = load_spec(STUDIES / "quickstart.toml")
    assert spec.n_scenarios == 28 and spec.swept_paths == ("initial.com_x",)
    assert spec.settings.seed == 20241002 and spec.max_kicks == 1


def test_paper_ic_sweep_spans_minus_8_to_14_cm_in_1_mm_steps():
    spec = load_spec(STUDIES / "paper_ic_sweep.toml")
    (grid,) = spec.grids
    assert grid.path == "initial.com_x" and len(grid.values) == 221
    assert grid.values[0] == -0.08 and grid.values[-1] == 0.14 and 0.0 in grid.values
    assert np.allclose(np.diff(grid.values), 0.001)
    assert spec.initial_condition(spec.values(0)).family == "rigid_lean" and spec.max_kicks == 0


def test_paper_kicks_is_the_papers_protocol():
    spec = load_spec(STUDIES / "paper_kicks.toml")
    kicks = spec.kick_protocol(spec.values(0))
    assert spec.n_scenarios == 1000 and spec.settings.horizon == 10.0
    assert (kicks.count, kicks.intervals, kicks.duration, kicks.mean, kicks.std) == (3, 80, 0.1, 50.0, 80.0)
    assert spec.initial_condition(spec.values(0)).family == "equilibrium"


def test_radius_vs_kick_mean_sweeps_both_and_groups_by_radius():
    spec = load_spec(STUDIES / "radius_vs_kick_mean.toml")
    assert spec.swept_paths == ("body.r", "kicks.mean")
    assert spec.n_scenarios == 4 * 5 * 100
    plan = plan_chunks(spec)
    radii = [{spec.values(i)["body.r"] for i in c.scenarios} for c in plan]
    assert all(len(r) == 1 for r in radii) and len(plan) == 8  # 500 per radius, chunks of 250


def test_resolved_spec_fills_defaults_and_shows_sweeps(tmp_path):
    spec = load_spec(write(tmp_path, STUDY_64))
    resolved = spec.resolved()
    assert resolved["body"]["r"] == {"grid": [0.1, 0.12]}
    assert resolved["body"]["m1"] == 35.0  # a default, filled in
    assert resolved["initial"]["com_x"] == {"dist": "uniform", "low": -0.02, "high": 0.03}
    assert resolved["controller"]["case1"]["hip_kp"] > 0
    assert spec.identity() == spec.with_chunk_size(7).identity()


BAD_SPECS = [
    ("[body]\nm1 = -35.0\n", "x.toml: body.m1 = -35.0: must be > 0"),
    ("[body]\nmass = 70.0\n", "x.toml: body.mass: unknown key; body (BodyParams) takes r, l0"),
    ("[bodyy]\nr = 0.1\n", "x.toml: bodyy: unknown key; the top level takes"),
    ('[body]\nm1 = "35"\n', "x.toml: body.m1 = '35': must be a real number"),
    ("[controller.case1]\nhip_kp = true\n", "x.toml: controller.case1.hip_kp = True: must be a real number"),
    ("[controller.range_filter]\nrate = 0.0\n", "x.toml: controller.range_filter.rate = 0.0: must be > 0"),
    ("runs = 2.5\n", "x.toml: runs = 2.5: must be an integer"),
    ("[controller]\ncontrol_period = 0.0\n", "x.toml: controller.control_period = 0.0: must be > 0"),
    ("[controller]\ncontrol_period = -1e-3\n", "x.toml: controller.control_period = -0.001: must be > 0"),
    ("[body]\nm1 = [35.0, -1.0]\n", "x.toml: body.m1 = -1.0: must be > 0"),
    (
        "[initial]\nd_theta = 1.0\n",
        "x.toml: initial.d_theta = 1.0: theta = 1 rad puts the contact 0 m from the ankle",
    ),
    ('[initial]\nfamily = "rigid_lean"\ncom_x = 5.0\n', "x.toml: initial.com_x = 5.0: rigid_lean"),
    ('[initial]\nfamily = "sitting"\n', "x.toml: initial.family = 'sitting': must be one of equilibrium"),
    ('[initial]\ncom_x = {dist = "normal", mean = 0.0}\n', "a normal distribution takes exactly mean, std"),
    (
        '[initial]\ncom_x = {dist = "cauchy", x0 = 0.0}\n',
        "x.toml: initial.com_x.dist = 'cauchy': must be one of",
    ),
    ("[kicks]\ncount = 3\nwindow = 8.0\n", "x.toml: kicks.window = 8.0: must be <= horizon = 1.0"),
    ("[kicks]\ncount = 90\nwindow = 1.0\n", "x.toml: kicks.count = 90: must be <= the 10 intervals"),
    ('[kicks]\ncount = {dist = "uniform", low = 1, high = 3}\n', "a distribution needs a real-valued field"),
    (
        '[controller]\ntorque_limits = "superhuman"\n',
        "controller.torque_limits = 'superhuman': must be a table",
    ),
    ("[controller.torque_limits]\ntau1_max = 100.0\n", "x.toml: controller.torque_limits.tau2_max: required"),
    ('[integrator]\nscheme = "euler"\n', "x.toml: integrator.scheme = 'euler': must be one of"),
    ("[stabilization]\nwindow = -1.0\n", "x.toml: stabilization.window = -1.0: must be > 0"),
    ("[record]\nscenarios = [5]\n", "x.toml: record.scenarios = [5]: the study has scenarios 0..0"),
    ("[record]\nperiod = [0.01, 0.02]\n", "x.toml: record.period: cannot be swept"),
    ("body = 3\n", "x.toml: body = 3: must be a table"),
    ("[body\n", "x.toml: not valid TOML"),
]


@pytest.mark.parametrize(
    ("body", "message"), BAD_SPECS, ids=[m.split(": ", 2)[-1][:40] for _, m in BAD_SPECS]
)
def test_bad_spec_is_refused_with_file_key_and_reason(tmp_path, body, message):
    path = write(tmp_path, "seed = 1\nhorizon = 1.0\n" + body)
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert message.replace("x.toml", str(path)) in str(err.value)


def test_a_spec_without_a_seed_is_refused(tmp_path):
    with pytest.raises(SpecError, match=r"x.toml: seed: required"):
        load_spec(write(tmp_path, "runs = 2\n"))


def test_cli_refuses_a_bad_spec_before_running(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", str(write(tmp_path, "seed = 1\n[body]\nm1 = -35.0\n")), "--out", str(out)])
    assert code == 2 and not out.exists()
    assert f"{tmp_path / 'x.toml'}: body.m1 = -35.0: must be > 0" in capsys.readouterr().err


# ------------------------------------------------------------------ scenarios


def test_scenario_draws_depend_only_on_seed_and_index(tmp_path):
    spec = load_spec(write(tmp_path, STUDY_64))
    other = load_spec(write(tmp_path, STUDY_64.replace("chunk_size = 64", "chunk_size = 3"), "y.toml"))
    assert [spec.values(i) for i in range(64)] == [other.values(i) for i in range(64)]
    a = [kick_schedule(spec.kick_protocol(spec.values(i)), 11, i) for i in (5, 6)]
    assert not np.array_equal(a[0], a[1])
    np.testing.assert_array_equal(a[0], kick_schedule(spec.kick_protocol(spec.values(5)), 11, 5))
    assert scenario_rng(11, 5, "kicks").random() != scenario_rng(12, 5, "kicks").random()


def test_kick_protocol_draws_distinct_intervals_with_the_papers_force_distribution():
    protocol = KickProtocol(count=3, window=8.0, duration=0.1, mean=50.0, std=80.0)
    kicks = np.array([kick_schedule(protocol, 867, i) for i in range(2000)])  # (2000, 3, 4)
    starts = kicks[:, :, 0]
    assert np.all(np.diff(starts, axis=1) >= 0.1 - 1e-12)  # distinct, in time order
    assert starts.min() >= 0 and starts.max() <= 7.9 + 1e-12
    np.testing.assert_allclose(starts / 0.1, np.round(starts / 0.1), atol=1e-9)
    np.testing.assert_allclose(kicks[:, :, 1] - starts, 0.1)
    forces = kicks[:, :, 2].ravel()
    assert abs(forces.mean() - 50.0) < 3 * 80.0 / np.sqrt(forces.size)
    assert abs(forces.std() - 80.0) < 3.0 and (forces < 0).mean() > 0.2  # signed as drawn
    assert np.all(kicks[:, :, 3] == 0)  # horizontal


def test_reentry_after_last_kick():
    nan = np.nan
    metrics = pd.DataFrame(
        {  # never left; left after the kick and back; not back; fell; no kick; out at the kick, back after
            "last_entry_case1": [nan, 3.5, 2.0, 2.0, nan, 1.4],
            "last_exit_case1": [nan, 1.2, 2.5, 1.1, nan, 0.9],
            "fallen": [False, False, False, True, False, False],
        }
    )
    last_kick = np.array([1.0, 1.0, 1.0, 1.0, nan, 1.0])
    np.testing.assert_allclose(
        reentry_case1_after_last_kick(metrics, last_kick), [0.0, 2.5, nan, nan, nan, 0.4], equal_nan=True
    )


# ------------------------------------------------------------------ running


@pytest.fixture(scope="module")
def study_64(tmp_path_factory):
    """The 64-run spec and its results, run in this process in chunks of 64 (the reference)."""
    root = tmp_path_factory.mktemp("study64")
    path = write(root, STUDY_64)
    with SerialExecutor() as executor:
        run_study(load_spec(path), root / "reference", executor=executor, progress=False)
    return path, results(root / "reference")


def test_results_hold_one_row_per_scenario_with_values_schedule_and_metrics(study_64):
    _, table = study_64
    assert table["scenario"].tolist() == list(range(64))
    for column in (
        "body.r", "initial.com_x", "kick1_t", "kick1_t_end", "kick1_F_x", "kick1_F_y", "kick2_F_x",
        "stabilized", "fall_reason", "fall_time", "time_case1", "time_case2", "time_case3", "switches",
        "case2_longest", "last_entry_case1", "peak_tau1", "peak_tau2", "peak_friction_demand", "min_F_n",
        "theta_min", "theta_max", "theta_tracking_rms", "final_theta", "final_COM_x",
        "reentry_case1_after_last_kick", "error", "initial_COM_x",
    ):  # fmt: skip
        assert column in table, column
    assert set(table["body.r"]) == {0.1, 0.12} and (table["error"] == "").all()
    np.testing.assert_allclose(table["initial_COM_x"], table["initial.com_x"], atol=1e-12)
    assert table["initial.com_x"].between(-0.02, 0.03).all()
    assert (table["kick2_t"] > table["kick1_t"]).all()


# Each parameter set of STUDY_64 holds 32 scenarios: chunks of 7 end in a chunk of 4 (a padded batch), chunks
# of 31 in a chunk of 1 scenario; chunks of 1 (64 of them, one scenario each) take the longest. Chunks of 7
# run on two worker processes, which must give the in-process reference's numbers (as on Dask, below);
# the other sizes run in this process, where their batches are the same and no worker starts (each costs
# an import of Drake and a design of the controller).
@pytest.mark.parametrize(
    ("chunk_size", "executor"),
    [
        pytest.param(1, SerialExecutor, marks=pytest.mark.slow),
        (7, functools.partial(LocalExecutor, workers=2)),
        (31, SerialExecutor),
        (64, SerialExecutor),
    ],
    ids=["1", "7-local", "31", "64"],
)
def test_results_are_identical_whatever_the_chunk_size(tmp_path, study_64, chunk_size, executor):
    path, reference = study_64
    spec = load_spec(path, chunk_size=chunk_size)
    with executor() as running:
        run_study(spec, tmp_path / "out", executor=running, progress=False)
    table = results(tmp_path / "out")
    pd.testing.assert_frame_equal(comparable(table), comparable(reference), check_exact=True)
    assert len(chunk_records(tmp_path / "out")) == len(plan_chunks(spec))


def test_results_are_identical_on_a_dask_cluster(tmp_path, study_64):
    distributed = pytest.importorskip("distributed")
    path, reference = study_64
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True, dashboard_address=None
        ) as cluster,
        DaskExecutor(cluster.scheduler_address) as executor,
    ):
        assert executor.workers == 2
        outcome = run_study(
            load_spec(path, chunk_size=16), tmp_path / "out", executor=executor, progress=False
        )
    pd.testing.assert_frame_equal(
        comparable(results(tmp_path / "out")), comparable(reference), check_exact=True
    )
    assert outcome.counts["errors"] == 0
    assert len({r["pid"] for r in chunk_records(tmp_path / "out")}) == 2  # both workers took chunks


def test_recorded_trajectories_are_gathered_in_one_log(tmp_path, study_64):
    from logbalance.results.mcap_log import read_mcap

    path, _ = study_64
    with SerialExecutor() as executor:
        run_study(load_spec(path), tmp_path / "out", executor=executor, progress=False)
    logs = read_mcap(tmp_path / "out" / "trajectories.mcap")
    assert [f.attrs["scenario"] for f in logs] == [0, 5]
    assert logs[0]["t"].iloc[-1] == pytest.approx(0.1) and len(logs[0]) == 11


def test_manifest_records_spec_versions_timings_and_counts(tmp_path):
    path = write(tmp_path, TINY)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--executor", "serial", "--quiet"]) == 0
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["spec"]["text"] == TINY and manifest["spec"]["given"]["runs"] == 4
    assert manifest["resolved"]["body"]["m1"] == 35.0 and manifest["seed"] == 1
    assert {"logbalance", "drake", "numpy", "python"} <= set(manifest["versions"])
    assert "commit" in (manifest["git"] or {"commit": None}) and manifest["host"]["name"]
    assert [c["index"] for c in manifest["chunks"]] == [0, 1]
    assert all(c["wall_time"] > 0 and c["status"] == "ok" for c in manifest["chunks"])
    assert manifest["counts"]["scenarios"] == 4 and manifest["counts"]["errors"] == 0
    assert manifest["status"] == "complete" and len(manifest["sessions"]) == 1


#: The manifest's top-level keys in the order written (results.manifest's fixed layout).
MANIFEST_KEYS = [
    "format_version", "name", "spec", "resolved", "identity", "seed", "chunk_size", "sessions",
    "status", "versions", "git", "host", "counts", "chunks", "wall_time",
]  # fmt: skip


def test_manifest_has_its_fixed_layout_and_lookup_reads_the_resolved_spec(tmp_path):
    from logbalance.results.study_files import load_study, lookup

    with SerialExecutor() as executor:
        run_study(load_spec(write(tmp_path, TINY)), tmp_path / "out", executor=executor, progress=False)
    manifest = load_study(tmp_path / "out").manifest
    assert list(manifest) == MANIFEST_KEYS
    assert lookup(manifest, "body.m1") == 35.0 and lookup(manifest, "kicks.window") == 0.05
    assert lookup(manifest, "runs") == 4 and lookup(manifest, "body.no_such_field") is None
    # Only the resolved spec is read: the spec as given, or any other section, is not searched.
    assert lookup({"spec": {"given": {"body": {"r": 0.2}}}, "counts": {"body": {"r": 1}}}, "body.r") is None


def test_an_out_that_is_a_file_or_inside_one_is_refused_and_nothing_written(tmp_path):
    from logbalance.plants.validation import InputError

    spec = load_spec(write(tmp_path, TINY))
    afile = tmp_path / "results.txt"
    afile.write_text("not a study")
    for out, words in ((afile, "is a file"), (afile / "sub", f"is inside the file {afile}")):
        with pytest.raises(StudyDirectoryError, match=words) as err:
            run_study(spec, out, executor=SerialExecutor(), progress=False)
        assert isinstance(err.value, InputError) and "\n" not in str(err.value)
    assert afile.read_text() == "not a study" and sorted(p.name for p in tmp_path.iterdir()) == [
        "results.txt",
        "x.toml",
    ]


def test_a_different_spec_on_the_same_directory_is_refused_unless_forced(tmp_path):
    out = tmp_path / "out"
    with SerialExecutor() as executor:
        run_study(load_spec(write(tmp_path, TINY)), out, executor=executor, progress=False)
        other = load_spec(write(tmp_path, TINY.replace("seed = 1", "seed = 2"), "y.toml"))
        with pytest.raises(StudyDirectoryError, match="holds a different study.*--force"):
            run_study(other, out, executor=executor, progress=False)
        with pytest.raises(StudyDirectoryError, match="in chunks of 2, not 1"):
            run_study(load_spec(tmp_path / "x.toml", chunk_size=1), out, executor=executor, progress=False)
        run_study(other, out, executor=executor, force=True, progress=False)
    assert json.loads((out / "manifest.json").read_text())["seed"] == 2
    assert len(chunk_records(out)) == 2


def test_a_rerun_of_a_finished_study_computes_nothing(tmp_path):
    out = tmp_path / "out"
    with SerialExecutor() as executor:
        run_study(load_spec(write(tmp_path, TINY)), out, executor=executor, progress=False)
        before = {p: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()}
        outcome = run_study(load_spec(tmp_path / "x.toml"), out, executor=executor, progress=False)
    assert outcome.counts["chunks_run"] == 0 and outcome.counts["chunks_resumed"] == 2
    assert {p: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()} == before


def test_resume_after_a_kill_loses_and_repeats_nothing(tmp_path):
    spec_path = write(tmp_path, STUDY_24)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "logbalance", "run", str(spec_path), "--out", str(out), "--workers", "1"]
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 240
        # A chunk is finished once its checksum file is written (after the chunk file).
        while len(list((out / "chunks").glob("chunk_*.parquet.sha256"))) < 3:
            assert process.poll() is None, "the study ended before it could be killed"
            assert time.monotonic() < deadline, "no chunk written in time"
            time.sleep(0.02)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the run and its worker: its own process group
        process.wait()
    # The finished chunks: a chunk file whose checksum file the kill prevented is run again.
    finished = [p.with_suffix("") for p in (out / "chunks").glob("chunk_*.parquet.sha256")]
    survivors = {p.name: p.stat().st_mtime_ns for p in finished}
    first_session = {r["session"] for r in chunk_records(out)}
    assert 3 <= len(survivors) < 12 and len(first_session) == 1

    assert main(["run", str(spec_path), "--out", str(out), "--executor", "serial", "--quiet"]) == 0
    records = chunk_records(out)
    assert [r["index"] for r in records] == list(range(12))  # every chunk, each file once
    for name, mtime in survivors.items():  # the chunks finished before the kill were not recomputed
        assert (out / "chunks" / name).stat().st_mtime_ns == mtime
    second = [r for r in records if r["session"] not in first_session]
    assert len(second) == 12 - len(survivors)
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["sessions"]) == 2 and manifest["sessions"][1]["chunks_run"] == len(second)
    assert not list((out / "chunks").glob(".*"))  # no temp file of the kill left behind

    # The uninterrupted reference in one chunk of 24: a batch costs about as much per step as a chunk
    # of 2, and results do not depend on the chunk (test_results_are_identical_whatever_the_chunk_size).
    with SerialExecutor() as executor:
        reference = load_spec(spec_path, chunk_size=24)
        run_study(reference, tmp_path / "uninterrupted", executor=executor, progress=False)
    pd.testing.assert_frame_equal(
        comparable(results(out)), comparable(results(tmp_path / "uninterrupted")), check_exact=True
    )


# ------------------------------------------------------------------ failures


def crash_in_chunk_one(spec, chunk):
    """A task whose worker dies on chunk 1, every time."""
    if chunk.index == 1:
        os._exit(3)
    return run_chunk(spec, chunk)


def crash_once_in_chunk_one(spec, chunk, *, marker: str):
    """A task whose worker dies on chunk 1 the first time only."""
    if chunk.index == 1 and not os.path.exists(marker):
        Path(marker).touch()
        os._exit(3)
    return run_chunk(spec, chunk)


def raise_in_chunk_one(spec, chunk):
    if chunk.index == 1:
        raise RuntimeError("boom")
    return run_chunk(spec, chunk)


def test_a_chunk_whose_worker_dies_twice_becomes_error_rows(tmp_path):
    # Two chunks: chunk 0 in flight beside the dying one. The pool that chunks still pending after a
    # break get is the next test's (four chunks there); here every pool start costs an import of Drake.
    spec = load_spec(write(tmp_path, TINY))
    with LocalExecutor(workers=2) as executor:
        outcome = run_study(
            spec, tmp_path / "out", executor=executor, progress=False, task=crash_in_chunk_one
        )
    table = results(tmp_path / "out")
    bad = table["chunk"] == 1
    assert bad.sum() == 2 and outcome.counts["errors"] == 2
    assert (table.loc[bad, "fall_reason"] == "error").all() and not table.loc[bad, "stabilized"].any()
    assert table.loc[bad, "error"].str.contains("worker process died").all()
    assert (table.loc[~bad, "error"] == "").all() and table.loc[~bad, "peak_tau1"].notna().all()
    assert table.loc[bad, "kick1_F_x"].notna().all()  # the schedule is still there
    assert table["switches"].dtype == "Int64" and table["fallen"].dtype == "boolean"
    assert table.loc[bad, "fallen"].isna().all() and table.loc[bad, "switches"].isna().all()
    record = next(r for r in chunk_records(tmp_path / "out") if r["index"] == 1)
    assert record["status"] == "error" and record["attempts"] == 2
    assert "2 errors" in outcome.summary()


def test_a_chunk_whose_worker_dies_once_is_retried(tmp_path):
    spec = load_spec(write(tmp_path, TINY.replace("runs = 4", "runs = 8")))
    task = functools.partial(crash_once_in_chunk_one, marker=str(tmp_path / "crashed"))
    with LocalExecutor(workers=2) as executor:
        outcome = run_study(spec, tmp_path / "out", executor=executor, progress=False, task=task)
    assert outcome.counts["errors"] == 0 and (tmp_path / "crashed").exists()
    attempts = {r["index"]: r["attempts"] for r in chunk_records(tmp_path / "out")}
    assert attempts[1] == 2


def test_a_chunk_that_raises_is_retried_then_recorded_and_a_rerun_retries_it(tmp_path):
    spec = load_spec(write(tmp_path, TINY))
    with SerialExecutor() as executor:
        outcome = run_study(
            spec, tmp_path / "out", executor=executor, progress=False, task=raise_in_chunk_one
        )
        assert outcome.counts["errors"] == 2
        assert (
            results(tmp_path / "out").loc[lambda t: t["chunk"] == 1, "error"] == "RuntimeError: boom"
        ).all()
        outcome = run_study(spec, tmp_path / "out", executor=executor, progress=False)
    assert outcome.counts["errors"] == 0 and outcome.counts["chunks_run"] == 1


def test_a_diverging_scenario_falls_and_the_rest_go_on(tmp_path):
    text = TINY.replace("[kicks]", "[kicks]\nmean = [0.0, 1e6]\nstd = 0.0")
    with SerialExecutor() as executor:
        run_study(load_spec(write(tmp_path, text)), tmp_path / "out", executor=executor, progress=False)
    table = results(tmp_path / "out")
    huge = table["kicks.mean"] == 1e6
    assert table.loc[huge, "fallen"].all() and (table.loc[huge, "fall_reason"] != "").all()
    assert not table.loc[~huge, "fallen"].any() and (table["error"] == "").all()


def test_an_unreachable_drawn_lean_is_an_error_row_not_a_crash(tmp_path):
    # rigid_lean reaches COM_x in about [-0.9, 0.7] m: the middle of the range validates, some draws fail.
    text = TINY + '[initial]\nfamily = "rigid_lean"\ncom_x = {dist = "uniform", low = -1.5, high = 1.5}\n'
    spec = parse_spec(tomllib.loads(text), "drawn.toml")
    with SerialExecutor() as executor:
        outcome = run_study(spec, tmp_path / "out", executor=executor, progress=False)
    table = results(tmp_path / "out")
    bad = table["error"] != ""
    assert bad.any() and outcome.counts["errors"] == bad.sum()
    assert table.loc[bad, "error"].str.contains("initial.com_x").all()
    assert table.loc[~bad, "fall_reason"].ne("error").all()


def test_a_design_drake_aborts_on_becomes_error_rows_and_a_finished_manifest(tmp_path, monkeypatch):
    """An ankle gain of 1e300 makes Drake's Riccati solver abort (SystemExit, which `except
    Exception` would not catch). The spec refuses it (tests/test_spec_builds.py); a parameter set
    the spec's design check did not build (it builds at most 100) reaches the runner, where every
    scenario becomes an error row naming the build and the run ends."""
    from logbalance.studies import spec_design

    monkeypatch.setattr(spec_design.DesignCheck, "problems", lambda self, parameter_sets: [])
    text = TINY + "[controller.ankle]\nkp = 1e300\n"
    spec = parse_spec(tomllib.loads(text), "abort.toml")
    with SerialExecutor() as executor:
        outcome = run_study(spec, tmp_path / "out", executor=executor, progress=False)
    table = results(tmp_path / "out")
    assert len(table) == outcome.counts["errors"] > 0
    assert table["error"].str.contains("the closed loop could not be built").all()
    assert json.loads((tmp_path / "out" / "manifest.json").read_text())["status"] == "complete"


# ------------------------------------------------------------------ end to end


@pytest.mark.slow
def test_quickstart_runs_end_to_end(tmp_path):
    out = tmp_path / "quickstart"
    assert main(["run", str(STUDIES / "quickstart.toml"), "--out", str(out), "--quiet"]) == 0
    table = results(out)
    assert len(table) == 28 and (table["error"] == "").all()
    assert (out / "trajectories.mcap").exists()


@pytest.mark.parametrize("path", sorted(STUDIES.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_study_spec_loads(path):
    spec = load_spec(path)
    assert spec.settings.seed is not None
