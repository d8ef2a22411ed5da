"""A run's lifecycle, through the command line in real processes: workers end with their run, SIGTERM
ends it as Ctrl-C does, one run at a time in a study directory, and a bad Dask address refused at once.

Every process a test starts is killed by pid in a ``finally`` (``_reap``), whatever the test found.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from study_texts import STUDY_24, TINY

from logbalance.cli import main

#: Seconds a worker may outlive its run (it looks at its parent every executors.WATCH_POLL s; the
#: bound leaves room for a loaded machine and still fails a worker that stays).
OUTLIVE = 6.0


def write_spec(tmp_path: Path, text: str = STUDY_24) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def start_run(tmp_path: Path, spec: Path, out: Path, *extra: str, log: str = "run.log") -> subprocess.Popen:
    """`python -m logbalance run SPEC --out OUT ...` in a session of its own; its stderr into tmp_path/log."""
    command = [sys.executable, "-m", "logbalance", "run", str(spec), "--out", str(out), *extra]
    with open(tmp_path / log, "w") as stderr:
        return subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=stderr)


def chunk_files(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("chunk_*.parquet"))


def wait_for(condition, process: subprocess.Popen, what: str, timeout: float = 120.0) -> None:
    """Poll ``condition`` until true; fail if ``process`` ends first or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert process.poll() is None, f"the run ended before {what}"
        assert time.monotonic() < deadline, f"no {what} within {timeout} s"
        time.sleep(0.02)


def descendants(process: subprocess.Popen) -> list[psutil.Process]:
    return psutil.Process(process.pid).children(recursive=True)


def alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    """Those of ``procs`` still running (a zombie, dead but not yet reaped by init, is not)."""
    running = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                running.append(p)
        except psutil.NoSuchProcess:
            pass
    return running


def seconds_until_gone(procs: list[psutil.Process], timeout: float) -> float:
    """Seconds until none of ``procs`` runs; ``inf`` if some still run after ``timeout``."""
    begun = time.monotonic()
    while alive(procs):
        if time.monotonic() - begun > timeout:
            return float("inf")
        time.sleep(0.02)
    return time.monotonic() - begun


def reap(process: subprocess.Popen, procs: list[psutil.Process]) -> None:
    """Kill ``process`` and ``procs`` by pid (psutil refuses a pid reused by another process)."""
    for p in alive(procs):
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    if process.poll() is None:
        process.kill()
    process.wait()


def one_line(log: Path, needle: str) -> str:
    """The single line of ``log`` holding ``needle``; fail on a traceback or on none or several."""
    text = log.read_text()
    assert "Traceback" not in text, text
    lines = [line for line in text.splitlines() if needle in line]
    assert len(lines) == 1, text
    return lines[0]


# ------------------------------------------------------------------ workers end with their run


def test_workers_end_within_seconds_of_a_kill_9_of_the_run(tmp_path):
    out = tmp_path / "out"
    process = start_run(tmp_path, write_spec(tmp_path), out, "--workers", "2", "--quiet")
    procs: list[psutil.Process] = []
    try:
        wait_for(lambda: chunk_files(out), process, "chunk written")
        procs = descendants(process)
        workers = [p for p in procs if "spawn_main" in " ".join(p.cmdline())]
        assert len(workers) == 2, [p.cmdline() for p in procs]
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        # The workers and the resource tracker (its pipe closes with the last of them) are gone.
        assert seconds_until_gone(procs, timeout=15.0) < OUTLIVE, [p.cmdline() for p in alive(procs)]
    finally:
        reap(process, procs)


#: A script whose two local workers each sleep a minute in a task (argv[1]: the start method).
SLEEPERS = """\
import sys
import time

from logbalance.studies.executors import LocalExecutor


def sleep_then(seconds, item):
    time.sleep(seconds)
    return item


if __name__ == "__main__":
    with LocalExecutor(2, sys.argv[1]) as executor:
        for outcome in executor.run(sleep_then, 60.0, [1, 2]):
            print(outcome)
"""


@pytest.mark.parametrize("start_method", ["spawn", "forkserver"])
def test_local_workers_of_either_start_method_end_with_their_run(tmp_path, start_method):
    script = tmp_path / "sleepers.py"
    script.write_text(SLEEPERS)
    process = subprocess.Popen([sys.executable, str(script), start_method], start_new_session=True)
    procs: list[psutil.Process] = []
    try:
        # spawn: the resource tracker and 2 workers; forkserver: also the fork server, the workers' parent
        least = 3 if start_method == "spawn" else 4
        wait_for(lambda: len(descendants(process)) >= least, process, "workers started", timeout=60)
        time.sleep(1.0)  # the workers' initializers have run
        procs = descendants(process)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        assert seconds_until_gone(procs, timeout=15.0) < OUTLIVE, [p.cmdline() for p in alive(procs)]
    finally:
        reap(process, procs)


def test_sigterm_ends_the_run_as_ctrl_c_does_and_a_rerun_completes(tmp_path):
    spec, out = write_spec(tmp_path, STUDY_24.replace("runs = 24", "runs = 12")), tmp_path / "out"  # 6 chunks
    process = start_run(tmp_path, spec, out, "--workers", "2")
    procs: list[psutil.Process] = []
    try:
        # Chunks are stored one after another: once a second chunk's file is there, the first is whole.
        wait_for(lambda: len(chunk_files(out)) >= 2, process, "two chunks written")
        procs = descendants(process)
        process.send_signal(signal.SIGTERM)
        status = process.wait(timeout=60)
        # The run stops its workers itself (terminate, then kill after 5 s): gone by then, under load too.
        assert seconds_until_gone(procs, timeout=15.0) < 10.0, [p.cmdline() for p in alive(procs)]
    finally:
        reap(process, procs)
    assert status == 128 + signal.SIGTERM == 143, (tmp_path / "run.log").read_text()
    line = one_line(tmp_path / "run.log", "terminated")
    assert str(out) in line and "rerun to resume" in line
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] != "running" and manifest["sessions"][-1].get("status") != "running"
    assert not (out / ".lock").exists()
    there = {p.name: p.stat().st_mtime_ns for p in chunk_files(out)}
    assert 2 <= len(there) < 6

    assert main(["run", str(spec), "--out", str(out), "--executor", "serial", "--quiet"]) == 0
    assert len(chunk_files(out)) == 6
    kept = [name for name, mtime in there.items() if (out / "chunks" / name).stat().st_mtime_ns == mtime]
    # Every chunk finished before SIGTERM was kept, not run again; at most the one being stored then
    # (its file written, its checksum not yet) is run again.
    assert len(kept) >= len(there) - 1
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["sessions"][-1]["chunks_run"] == 6 - len(kept)


# ------------------------------------------------------------------ one run per study directory


def test_a_second_run_into_the_same_directory_is_refused_naming_the_first(tmp_path):
    spec, out = write_spec(tmp_path, STUDY_24.replace("runs = 24", "runs = 60")), tmp_path / "out"
    first = start_run(tmp_path, spec, out, "--workers", "1", "--quiet", log="first.log")
    procs: list[psutil.Process] = []
    try:
        wait_for(lambda: (out / ".lock").is_file() and (out / ".lock").stat().st_size, first, "lock taken")
        begun = time.monotonic()
        second = subprocess.run(
            [sys.executable, "-m", "logbalance", "run", str(spec), "--out", str(out), "--workers", "1"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        refused_after = time.monotonic() - begun
        procs = descendants(first)
        assert first.poll() is None, "the first run ended before the second was refused"
        assert second.returncode == 2, second.stderr
        assert "Traceback" not in second.stderr and len(second.stderr.strip().splitlines()) == 1
        assert f"pid {first.pid} on {socket.gethostname()}" in second.stderr and str(out) in second.stderr
        assert refused_after < 20  # before any chunk: the second run's start-up only
        assert json.loads((out / ".lock").read_text())["pid"] == first.pid  # the first still holds it
        assert len(json.loads((out / "manifest.json").read_text())["sessions"]) == 1
    finally:
        reap(first, procs)


def test_a_stale_lock_of_a_dead_run_is_taken_over_in_one_line(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    out.mkdir()
    stale = {"pid": dead.pid, "host": socket.gethostname(), "started": "2026-01-01T00:00:00+00:00"}
    (out / ".lock").write_text(json.dumps(stale))
    spec = write_spec(tmp_path, TINY)
    assert main(["run", str(spec), "--out", str(out), "--executor", "serial", "--quiet"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if "stale lock" in line]
    assert len(lines) == 1 and f"pid {dead.pid} on {socket.gethostname()}" in lines[0]
    assert (out / "results.parquet").is_file() and not (out / ".lock").exists()


def test_a_run_in_a_directory_this_process_holds_is_refused(tmp_path):
    from logbalance.results.lock import StudyLockError, study_lock
    from logbalance.studies.executors import SerialExecutor
    from logbalance.studies.runner import run_study
    from logbalance.studies.spec import load_spec

    out = tmp_path / "out"
    spec = load_spec(write_spec(tmp_path, TINY))
    with study_lock(out), pytest.raises(StudyLockError, match=f"pid {os.getpid()} on "):
        run_study(spec, out, executor=SerialExecutor(), progress=False)
    assert not (out / "manifest.json").exists()  # refused before anything was written
    run_study(spec, out, executor=SerialExecutor(), progress=False)  # released: the directory is free
    assert (out / "results.parquet").is_file()


# ------------------------------------------------------------------ Dask scheduler addresses


@pytest.mark.parametrize(
    "address, says, in_process",
    [
        ("tcp://127.0.0.1", "not HOST:PORT", True),
        ("127.0.0.1:8786", "no protocol", True),
        ("http://127.0.0.1:8786", "unknown protocol", True),
        ("tcp://127.0.0.1:1", "no scheduler answered", False),  # a closed port
    ],
)
def test_a_bad_dask_address_is_refused_in_one_line_within_seconds(tmp_path, capfd, address, says, in_process):
    """The closed port through the real command (its exit status and its stderr as a shell sees them);
    the malformed addresses through ``main`` in this process, where the same words reach stderr and
    no interpreter start (an import of Drake) is paid per address."""
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    args = [
        "run",
        str(write_spec(tmp_path, TINY)),
        "--out",
        str(out),
        "--executor",
        "dask",
        "--scheduler",
        address,
    ]
    begun = time.monotonic()
    if in_process:
        returncode = main(args)
        stderr = capfd.readouterr().err
    else:
        run = subprocess.run(
            [sys.executable, "-m", "logbalance", *args], capture_output=True, text=True, timeout=60
        )
        returncode, stderr = run.returncode, run.stderr
    elapsed = time.monotonic() - begun
    assert returncode == 2, stderr
    assert len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr
    assert address in stderr and says in stderr
    # Within the 5 s connect timeout and the start-up of a loaded machine; distributed's own 30 s
    # (twice, for a malformed address) would fail it.
    assert elapsed < 20.0, f"refused after {elapsed:.1f} s"
    assert not out.exists()
