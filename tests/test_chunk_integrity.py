"""A study directory's files are trusted only after their checks: damaged chunks, foreign chunks,
damaged manifests and trajectory logs are found, said in one line and run again, and a run that
ends leaves its manifest "complete", "failed" or "interrupted", never "running".

Every study here is TINY: 6 scenarios in 3 chunks of 2, 50 ms each, two recorded trajectories
(chunks 0 and 1), run serially, so each test takes a second or two.
"""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from logbalance.plants.validation import InputError
from logbalance.results import assembly, chunks
from logbalance.results.directory import StudyDirectoryError
from logbalance.results.mcap_log import TrajectoryLogError, read_mcap
from logbalance.results.schema import comparable
from logbalance.results.study_files import MissingStudyFileError, load_study
from logbalance.studies import runner
from logbalance.studies.executors import SerialExecutor
from logbalance.studies.runner import plan_chunks, run_study
from logbalance.studies.spec import load_spec

#: 6 scenarios, 3 chunks of 2; scenarios 0 and 3 recorded (chunks 0 and 1 write trajectory logs).
TINY = """\
seed = 1
runs = 6
horizon = 0.05
chunk_size = 2

[stabilization]  # inside the short horizon
window = 0.05

[initial]
family = "rigid_lean"
com_x = {dist = "uniform", low = -0.02, high = 0.03}

[kicks]
count = 1
window = 0.05
duration = 0.01

[record]
scenarios = [0, 3]
period = 0.01
"""


def run(spec_path: Path, out: Path, **kwargs) -> runner.StudyOutcome:
    with SerialExecutor() as executor:
        return run_study(load_spec(spec_path), out, executor=executor, progress=False, **kwargs)


def results(out: Path) -> pd.DataFrame:
    return comparable(pd.read_parquet(out / "results.parquet"))


def manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def assert_same_results(out: Path, reference: Path) -> None:
    """Every column of ``out``'s results equal, bit for bit, to ``reference``'s."""
    got, want = results(out), results(reference)
    assert list(got.columns) == list(want.columns) and len(got) == len(want) == 6
    for column in want.columns:
        pd.testing.assert_series_equal(got[column], want[column], check_exact=True, obj=column)


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> tuple[Path, Path]:
    """The spec and the directory of one clean run of TINY."""
    root = tmp_path_factory.mktemp("clean")
    spec_path = root / "tiny.toml"
    spec_path.write_text(TINY)
    run(spec_path, root / "out")
    return spec_path, root / "out"


@pytest.fixture
def study(clean, tmp_path) -> tuple[Path, Path]:
    """A copy of the clean run's directory, to damage."""
    spec_path, out = clean
    shutil.copytree(out, tmp_path / "out")
    return spec_path, tmp_path / "out"


def chunk_file(out: Path, index: int) -> Path:
    return out / "chunks" / f"chunk_{index:05d}.parquet"


def data_pages(path: Path) -> tuple[int, int]:
    """The byte range of a Parquet file between its leading magic and its footer."""
    data = path.read_bytes()
    (footer,) = struct.unpack("<i", data[-8:-4])
    return 4, len(data) - 8 - footer


# ------------------------------------------------------------------ chunk files


def overwrite_a_value(path: Path, column: str, row: int) -> None:
    """Overwrite the first copy of a float value's bytes in the file (its data page) with 3.5e20 more."""
    value = pd.read_parquet(path)[column].iloc[row]
    data = bytearray(path.read_bytes())
    at = data.index(struct.pack("<d", value))
    assert at < data_pages(path)[1]
    data[at : at + 8] = struct.pack("<d", value + 3.5e20)
    path.write_bytes(bytes(data))
    assert pd.read_parquet(path)[column].iloc[row] == value + 3.5e20  # silently wrong, without the check


def flip_bytes(path: Path, fraction: float) -> None:
    """XOR 8 bytes at ``fraction`` of the way through the data pages (this file then fails to read)."""
    start, end = data_pages(path)
    data = bytearray(path.read_bytes())
    at = start + int(fraction * (end - start))
    data[at : at + 8] = bytes(b ^ 0x5A for b in data[at : at + 8])
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    "damage",
    [
        lambda p: overwrite_a_value(p, "final_theta", 0),
        lambda p: overwrite_a_value(p, "peak_tau1", 1),
        lambda p: flip_bytes(p, 0.1),
        lambda p: flip_bytes(p, 0.6),
        lambda p: flip_bytes(p, 0.9),
    ],
    ids=["final_theta", "peak_tau1", "bytes_at_10%", "bytes_at_60%", "bytes_at_90%"],
)
def test_bytes_overwritten_in_a_chunks_data_pages_are_found_and_the_chunk_run_again(
    study, clean, capsys, damage
):
    spec_path, out = study
    path = chunk_file(out, 1)
    damage(path)
    assert pq.read_schema(path).metadata  # the footer, and the record in it, still read

    outcome = run(spec_path, out)
    assert "chunk 1: checksum mismatch, re-running" in capsys.readouterr().err.splitlines()
    assert outcome.counts["chunks_run"] == 1 and outcome.counts["chunks_resumed"] == 2
    assert chunks.file_digest(path) == chunks.checksum_path(path).read_text().split()[0]
    assert_same_results(out, clean[1])
    assert manifest(out)["status"] == "complete"


def test_a_chunk_copied_from_a_study_with_another_seed_is_rejected_and_run_again(study, clean, capsys):
    spec_path, out = study
    other_spec = spec_path.parent / "seed2.toml"
    other_spec.write_text(TINY.replace("seed = 1", "seed = 2"))
    other = out.parent / "seed2"
    run(other_spec, other)
    foreign = results(other).loc[lambda t: t["scenario"].isin([2, 3])]
    mine = results(clean[1]).loc[lambda t: t["scenario"].isin([2, 3])]
    assert not foreign["final_theta"].equals(mine["final_theta"])  # the copy would change the numbers
    for name in (
        "chunks/chunk_00001.parquet",
        "chunks/chunk_00001.parquet.sha256",
        "trajectories/chunk_00001.mcap",
    ):
        shutil.copy(other / name, out / name)

    run(spec_path, out)
    identity = json.loads(pq.read_schema(other / "chunks/chunk_00001.parquet").metadata[b"logbalance"])[
        "identity"
    ]
    line = f"chunk 1: from another study (identity {identity[:12]}), re-running"
    assert line in capsys.readouterr().err.splitlines()
    assert_same_results(out, clean[1])


def test_a_chunk_without_its_checksum_file_is_run_again(study, clean, capsys):
    spec_path, out = study
    chunks.checksum_path(chunk_file(out, 2)).unlink()
    outcome = run(spec_path, out)
    err = capsys.readouterr().err.splitlines()
    assert "chunk 2: no checksum file chunk_00002.parquet.sha256, re-running" in err
    assert outcome.counts["chunks_run"] == 1
    assert_same_results(out, clean[1])


def test_an_unreadable_chunk_is_reported_by_assembly_not_raised(study):
    spec_path, out = study
    path = chunk_file(out, 1)
    path.write_bytes(path.read_bytes()[:100])
    plan = plan_chunks(load_spec(spec_path))
    records = {c.index: {"trajectories": []} for c in plan}
    found = assembly.read_study(out, plan, records)
    assert found.results is None and list(found.damaged) == [1]
    assert found.damaged[1].startswith("unreadable (")


# ------------------------------------------------------------------ manifest


def test_a_truncated_manifest_is_rebuilt_and_every_valid_chunk_kept(study, clean, capsys):
    spec_path, out = study
    text = (out / "manifest.json").read_text()
    (out / "manifest.json").write_text(text[: len(text) // 3])
    before = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()}

    outcome = run(spec_path, out)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"{out / 'manifest.json'}: the manifest was damaged (not valid JSON"
    )
    assert err[0].endswith(f"rebuilt from {spec_path} and the 3 chunks of this study in {out}")
    assert outcome.counts["chunks_run"] == 0 and outcome.counts["chunks_resumed"] == 3
    assert {p.name: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()} == before
    rebuilt, original = manifest(out), manifest(clean[1])
    assert rebuilt["identity"] == original["identity"] and rebuilt["status"] == "complete"
    assert [c["index"] for c in rebuilt["chunks"]] == [0, 1, 2]
    assert_same_results(out, clean[1])


def test_a_manifest_without_its_required_keys_is_rebuilt(study, clean, capsys):
    spec_path, out = study
    (out / "manifest.json").write_text(json.dumps({"name": "x", "seed": 1}))
    outcome = run(spec_path, out)
    assert "lacks the keys format_version, spec, resolved, identity, chunk_size, sessions" in (
        capsys.readouterr().err
    )
    assert outcome.counts["chunks_run"] == 0 and manifest(out)["identity"] == manifest(clean[1])["identity"]
    assert_same_results(out, clean[1])


def test_a_damaged_manifest_beside_another_studys_chunks_is_refused_as_damaged(study, clean):
    spec_path, out = study
    (out / "manifest.json").write_text("{")
    other_spec = spec_path.parent / "seed3.toml"
    other_spec.write_text(TINY.replace("seed = 1", "seed = 3"))
    with pytest.raises(StudyDirectoryError) as err:
        run(other_spec, out)
    message = str(err.value)
    assert message.startswith(f"{out / 'manifest.json'}: the manifest is damaged (not valid JSON")
    assert "none of the 3 chunks" in message and "different study" not in message and "\n" not in message
    assert (out / "manifest.json").read_text() == "{" and len(chunks.chunk_records(out)) == 3

    run(other_spec, out, force=True)  # --force discards them
    assert manifest(out)["seed"] == 3 and not results(out)["final_theta"].equals(
        results(clean[1])["final_theta"]
    )


# ------------------------------------------------------------------ trajectory logs


def test_a_truncated_chunk_trajectory_log_is_found_and_its_chunk_run_again(study, clean, capsys):
    spec_path, out = study
    log = out / "trajectories" / "chunk_00000.mcap"
    log.write_bytes(log.read_bytes()[: log.stat().st_size // 2])

    outcome = run(spec_path, out)
    err = capsys.readouterr().err.splitlines()
    assert err == ["chunk 0: checksum mismatch in trajectories/chunk_00000.mcap, re-running"]
    assert outcome.counts["chunks_run"] == 1 and manifest(out)["status"] == "complete"
    assert_same_results(out, clean[1])
    got, want = read_mcap(out / "trajectories.mcap"), read_mcap(clean[1] / "trajectories.mcap")
    assert [f.attrs["scenario"] for f in got] == [0, 3]
    for a, b in zip(got, want, strict=True):
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_a_trajectory_log_that_cannot_be_read_is_a_damaged_chunk_at_assembly(study):
    spec_path, out = study
    log = out / "trajectories" / "chunk_00001.mcap"
    log.write_bytes(log.read_bytes()[:-40])
    plan = plan_chunks(load_spec(spec_path))
    records = {r["index"]: r for r in chunks.chunk_records(out)}
    found = assembly.read_study(out, plan, records)
    assert list(found.damaged) == [1] and "TrajectoryLogError" in found.damaged[1]
    assert str(log) in found.damaged[1]


@pytest.mark.parametrize(
    ("content", "words"),
    [(b"", "truncated"), (b"not an mcap log at all", "not an MCAP file"), (None, "truncated or corrupt")],
)
def test_read_mcap_names_a_file_that_is_not_a_whole_log(clean, tmp_path, content, words):
    path = tmp_path / "bad.mcap"
    whole = (clean[1] / "trajectories.mcap").read_bytes()
    path.write_bytes(content if content is not None else whole[: len(whole) // 2])
    with pytest.raises(TrajectoryLogError) as err:
        read_mcap(path)
    message = str(err.value)
    assert isinstance(err.value, InputError) and "\n" not in message
    assert message.startswith(f"{path}: not a readable trajectory log, ") and words in message


# ------------------------------------------------------------------ the manifest after a failure


def test_a_failure_after_the_session_began_leaves_the_manifest_failed(clean, tmp_path, monkeypatch):
    spec_path, reference = clean
    out = tmp_path / "out"

    def fail(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(runner, "write_study", fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        run(spec_path, out)
    left = manifest(out)
    assert left["status"] == "failed" and left["sessions"][-1]["reason"] == "RuntimeError: disk on fire"
    assert left["sessions"][-1]["finished"] is not None and not (out / "results.parquet").exists()

    monkeypatch.undo()
    outcome = run(spec_path, out)  # the chunks it wrote are kept
    assert outcome.counts["chunks_run"] == 0 and manifest(out)["status"] == "complete"
    assert_same_results(out, reference)


def test_an_interrupted_run_leaves_the_manifest_interrupted(clean, tmp_path, monkeypatch):
    spec_path, _ = clean

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "read_study", interrupt)
    with pytest.raises(KeyboardInterrupt):
        run(spec_path, tmp_path / "out")
    assert manifest(tmp_path / "out")["status"] == "interrupted"
    assert manifest(tmp_path / "out")["sessions"][-1]["reason"] == "KeyboardInterrupt"


def test_chunks_that_keep_failing_their_checks_end_the_run_failed(clean, tmp_path, monkeypatch):
    spec_path, _ = clean
    monkeypatch.setattr(runner, "trusted", lambda out, plan, made_by, say: {})
    with pytest.raises(StudyDirectoryError, match="chunks 0, 1, 2 still fail their checks after 3 runs"):
        run(spec_path, tmp_path / "out")
    assert manifest(tmp_path / "out")["status"] == "failed"
    assert manifest(tmp_path / "out")["sessions"][-1]["chunks_run"] == 9


# ------------------------------------------------------------------ loading a study


def test_a_study_without_results_is_an_input_error_naming_the_file(tmp_path):
    with pytest.raises(MissingStudyFileError) as err:
        load_study(tmp_path)
    assert isinstance(err.value, InputError) and isinstance(err.value, FileNotFoundError)
    assert str(err.value).startswith(f"{tmp_path / 'results.parquet'}: no results.parquet")


def test_a_truncated_results_table_is_an_input_error_naming_the_file(clean, tmp_path):
    path = tmp_path / "results.parquet"
    path.write_bytes((clean[1] / "results.parquet").read_bytes()[:-30])
    with pytest.raises(InputError) as err:
        load_study(tmp_path)
    assert str(err.value).startswith(f"{path}: not a readable results table (") and "\n" not in str(err.value)


# ------------------------------------------------------------------ side tables

#: One small forward edge search of a recoverable-set study (one chunk, with its solves).
TINY_RECOVERABLE = """\
kind = "recoverable_set"
seed = 0
chunk_size = 1

[recoverable]
side = "positive"
limits = ["human"]
knots = 41
inner = 0.005
outer = 0.01
tol = 0.01
"""
#: Columns of wall-clock time, which differ between two runs of one study.
TIMES = ["solve_time", "wall_time"]


def test_a_damaged_side_table_chunk_is_found_and_its_chunk_run_again(tmp_path, capsys):
    spec_path = tmp_path / "rec.toml"
    spec_path.write_text(TINY_RECOVERABLE)
    run(spec_path, tmp_path / "clean")
    shutil.copytree(tmp_path / "clean", tmp_path / "out")
    out = tmp_path / "out"
    side = out / "chunks" / "solves" / "chunk_00000.parquet"
    side.write_bytes(side.read_bytes()[:-20])
    capsys.readouterr()

    outcome = run(spec_path, out)
    assert capsys.readouterr().err.splitlines() == [
        "chunk 0: checksum mismatch in chunks/solves/chunk_00000.parquet, re-running"
    ]
    assert outcome.counts["chunks_run"] == 1
    for name in ("results.parquet", "solves.parquet"):
        got, want = (
            comparable(pd.read_parquet(d / name)).drop(columns=TIMES, errors="ignore")
            for d in (out, tmp_path / "clean")
        )
        pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert len(pd.read_parquet(out / "solves.parquet")) >= 2
