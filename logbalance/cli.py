"""The ``logbalance`` command line: one program, one verb per job.

Each verb lives in the subpackage that does the work; this module only parses
arguments and checks them, so ``logbalance --help`` stays fast (no Drake
import). Bad input (a ``UsageError`` here, or any
``plants.validation.InputError`` from the spec, the study directory or the
report) is printed as one line with exit status 2, before anything is
written; any other exception is a bug and keeps its traceback. ``logbalance``
without a verb prints its usage and exits 2.

``logbalance run SPEC`` takes a TOML file, or the name of a study packaged
with logbalance (``logbalance run quickstart --out DIR``: the
``studies/*.toml`` installed with the package, found by importlib.resources).

``logbalance run`` ends the same way on Ctrl-C and on SIGTERM (exit status
130 and 143, 128 + the signal's number): SIGTERM is raised in the main
thread as ``Terminated``, a ``KeyboardInterrupt``, so finished chunks are
kept, the workers stopped and the manifest marked interrupted, and one line
says how to resume.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import logbalance


class UsageError(Exception):
    """Bad input on the command line: printed as one line, exit status 2, no traceback."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread: a terminated run ends as an interrupted one does."""


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises ``Terminated`` (once; a second SIGTERM ends the process at once).

    The handler before is restored after. Outside the main thread, where no
    handler can be set, SIGTERM keeps its handler.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise Terminated()

    before = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def check_output_dir(option: str, out: str) -> Path:
    """``out`` as a Path if a directory can be written there; UsageError naming it if not.

    Refused: an empty path, an existing file, a path inside a file, and a
    directory (or, for a path not yet there, its nearest existing parent)
    that this process cannot write into (permissions, a read-only mount, an
    immutable folder). Nothing is created.

    Parameters
    ----------
    option : str
        The option's name for the message, e.g. "--out".
    out : str
        The path as given.
    """
    if not out.strip():
        raise UsageError(f"{option} {out!r}: an empty path; name a directory")
    path = Path(out)
    for parent in (path, *path.absolute().parents):
        if not parent.exists():
            continue
        if not parent.is_dir():
            where = "is a file" if parent == path else f"lies inside the file {parent}"
            raise UsageError(f"{option} {out}: {where}, not a directory")
        if not os.access(parent, os.W_OK | os.X_OK):
            where = "not writable" if parent == path else f"its parent {parent} is not writable"
            raise UsageError(f"{option} {out}: {where}")
        return path
    return path


def packaged_studies() -> dict[str, Path]:
    """The study specs installed with the package (``logbalance.studies``' ``*.toml``), by name.

    A name is the file's stem (``quickstart`` for ``quickstart.toml``).
    """
    from importlib.resources import files

    folder = files("logbalance.studies")
    return {
        Path(entry.name).stem: Path(str(entry))
        for entry in sorted(folder.iterdir(), key=lambda e: e.name)
        if entry.name.endswith(".toml")
    }


def resolve_spec(given: str) -> Path:
    """The spec file ``given`` names: a path that exists, else a packaged study's name (.toml optional).

    A UsageError in one line, listing the packaged names, if it is neither. An
    existing path is returned as it is, so that the spec's reader says what is
    wrong with it (a directory, unreadable).

    Parameters
    ----------
    given : str
        SPEC as typed on the command line.
    """
    path = Path(given)
    if path.exists():
        return path
    packaged = packaged_studies()
    name = path.stem if path.suffix == ".toml" and path.parent == Path(".") else given
    if name in packaged:
        return packaged[name]
    raise UsageError(
        f"{given}: neither a spec file nor a packaged study; the packaged studies: {', '.join(packaged)}"
    )


def _check_count(option: str, value: int | None, least: int) -> None:
    """UsageError unless ``value`` is None or at least ``least``."""
    if value is not None and value < least:
        raise UsageError(f"{option} {value}: must be >= {least}")


def _cmd_report(args: argparse.Namespace) -> int:
    from logbalance.reports.report import write_report

    for given in (args.dir, *(args.recoverable or ())):
        if not Path(given).is_dir():
            raise UsageError(f"{given}: no such study directory (write one with `logbalance run`)")
    check_output_dir(
        "--out" if args.out is not None else "DIR", args.out if args.out is not None else args.dir
    )

    files = write_report(args.dir, args.out, scenario=args.scenario, recoverable_dir=args.recoverable)
    print(f"wrote {files.markdown} and {files.html}")
    return 0


def _trajectory(path: str, scenario: int | None):
    """The trajectory of ``scenario`` (default: the first) from an MCAP log, and the body it ran with."""
    from pathlib import Path

    from logbalance.plants.body_params import BodyParams
    from logbalance.results.mcap_log import read_mcap

    if not Path(path).is_file():
        raise UsageError(f"{path}: no such MCAP log (run a study that records trajectories)")
    frames = read_mcap(path)
    chosen = (
        frames[0]
        if scenario is None
        else next((f for f in frames if f.attrs.get("scenario") == scenario), None)
    )
    if chosen is None:
        known = ", ".join(str(f.attrs.get("scenario")) for f in frames)
        raise UsageError(f"{path}: scenario {scenario} is not in the log (it holds {known})")
    return chosen, BodyParams(**chosen.attrs.get("body", {}))


def _cmd_animate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from logbalance.reports.animation import animate_html

    trajectory, body = _trajectory(str(Path(args.dir) / "trajectories.mcap"), args.scenario)
    out = Path(args.out or Path(args.dir) / f"animation_{trajectory.attrs.get('scenario', 0)}.html")
    animate_html(trajectory, body, out)
    print(f"wrote {out}")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from logbalance.reports.replay import replay, replay_all

    if not Path(args.file).is_file():
        raise UsageError(f"{args.file}: no such MCAP log")
    if args.sto is not None:
        check_output_dir("--sto", args.sto)
    out = Path(args.out or Path(args.file).with_suffix(".png"))
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.scenario is None:
        figures = replay_all(args.file, out)
    else:
        figures = [replay(args.file, out, scenario=args.scenario)]
    print(f"wrote {len(figures)} figure{'s' if len(figures) != 1 else ''}: {', '.join(map(str, figures))}")
    if args.sto is not None:
        from logbalance.results.opensim_sto import export_log

        written = export_log(args.file, args.sto, scenario=args.scenario)
        print(f"wrote {len(written)} OpenSim .sto file{'s' if len(written) != 1 else ''} into {args.sto}")
    return 0


def _cmd_compare_plants(args: argparse.Namespace) -> int:
    from logbalance.reports.twin_crosscheck import write_crosscheck

    for given in (args.reduced, args.twin):
        if not Path(given).is_dir():
            raise UsageError(f"{given}: no such study directory (write one with `logbalance run`)")
    check_output_dir("--out", str(Path(args.out).parent))
    print(f"wrote {write_crosscheck(args.reduced, args.twin, args.out)}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from logbalance.studies.executors import DaskExecutor, LocalExecutor, SerialExecutor
    from logbalance.studies.runner import run_study
    from logbalance.studies.spec import load_spec

    check_output_dir("--out", args.out)
    _check_count("--record", args.record, 0)
    _check_count("--workers", args.workers, 1)
    _check_count("--chunk-size", args.chunk_size, 1)
    if args.executor == "dask" and not args.scheduler:
        raise UsageError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    if args.scheduler and args.executor != "dask":
        raise UsageError("--scheduler goes with --executor dask")
    if args.workers is not None and args.executor != "local":
        raise UsageError("--workers sets the local executor's processes; a Dask cluster has its own")
    # The spec is refused before any worker starts.
    spec = load_spec(resolve_spec(args.spec), chunk_size=args.chunk_size, allow_large=args.allow_large)
    if args.record and spec.settings.kind != "simulation":
        raise UsageError(
            f'--record logs simulated trajectories; a kind = "{spec.settings.kind}" study simulates none '
            "(its solves are in DIR/solves.parquet)"
        )
    try:
        with sigterm_as_interrupt():
            if args.executor == "dask":
                executor = DaskExecutor(args.scheduler)
            elif args.executor == "serial":
                executor = SerialExecutor()
            else:
                executor = LocalExecutor(args.workers)
            with executor:
                outcome = run_study(
                    spec, args.out, executor=executor, force=args.force, progress=not args.quiet
                )
    except KeyboardInterrupt as stop:
        terminated = isinstance(stop, Terminated)
        print(
            f"logbalance run: {'terminated (SIGTERM)' if terminated else 'interrupted'}; "
            f"finished chunks are kept in {args.out}: rerun to resume",
            file=sys.stderr,
        )
        return 128 + (signal.SIGTERM if terminated else signal.SIGINT)  # 143 or 130, the shell's convention
    print(outcome.summary())
    if args.record:
        from logbalance.studies.recording import record_outcomes

        path = record_outcomes(spec, args.out, args.record)
        print(f"recorded the first {args.record} stabilized and fallen scenarios into {path}")
    # Error rows are in the results, but a caller (CI, a script) should not take the study as clean.
    return 1 if outcome.counts["errors"] else 0


def _add_run_parser(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser(
        "run",
        help="run a study spec (TOML) into a results directory; resumes an interrupted run",
        description="Run the scenarios of a study spec in chunks and write DIR/results.parquet and "
        "DIR/manifest.json. Rerunning on the same DIR resumes, skipping finished chunks.",
    )
    run.add_argument(
        "spec",
        metavar="SPEC",
        help="the study spec: a TOML file (e.g. studies/quickstart.toml) or a packaged study's name "
        "(e.g. quickstart)",
    )
    run.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    run.add_argument("--chunk-size", type=int, metavar="N", help="scenarios per chunk (default: the spec's)")
    run.add_argument(
        "--executor",
        choices=("local", "dask", "serial"),
        default="local",
        help="where chunks run (default local)",
    )
    run.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: every CPU)")
    run.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address, with --executor dask")
    run.add_argument("--force", action="store_true", help="discard the results of a different study in DIR")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument(
        "--allow-large",
        action="store_true",
        help="run a study over the size limits (scenarios, control periods in all) instead of refusing it",
    )
    run.add_argument(
        "--record",
        type=int,
        metavar="N",
        help="also log the trajectories of the first N stabilized and the first N fallen scenarios (MCAP)",
    )
    run.set_defaults(func=_cmd_run)


def build_parser() -> argparse.ArgumentParser:
    """The ``logbalance`` parser: one subcommand per verb (run, report, animate, replay, compare-plants)."""
    parser = argparse.ArgumentParser(
        prog="logbalance",
        description="Verification and batch studies of a human balancing on a log, on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"logbalance {logbalance.__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")

    _add_run_parser(sub)

    report = sub.add_parser("report", help="write report.md and report.html for a study directory")
    report.add_argument("dir", metavar="DIR", help="a study directory written by `logbalance run`")
    report.add_argument("--out", metavar="OUT", help="where to write the report (default: DIR)")
    report.add_argument("--scenario", type=int, help="scenario id for the trajectory figure")
    report.add_argument(
        "--recoverable",
        metavar="RDIR",
        action="append",
        help="a recoverable-set study directory: draw each IC sweep's range inside the recoverable range of "
        "the same torque limits and mu; repeat for several (e.g. one per friction coefficient)",
    )
    report.set_defaults(func=_cmd_report)

    animate = sub.add_parser("animate", help="write a self-contained HTML animation of a recorded scenario")
    animate.add_argument("dir", metavar="DIR", help="a study directory with trajectories.mcap")
    animate.add_argument("--scenario", type=int, help="scenario id (default: the first recorded)")
    animate.add_argument("--out", metavar="FILE.html", help="output file (default: DIR/animation_ID.html)")
    animate.set_defaults(func=_cmd_animate)

    replay = sub.add_parser("replay", help="re-plot the runs of an MCAP log from the log alone")
    replay.add_argument("file", metavar="FILE.mcap")
    replay.add_argument("--scenario", type=int, help="scenario id (default: every scenario of the log)")
    replay.add_argument(
        "--out",
        metavar="OUT.png",
        help="the figure with --scenario; without, OUT_scenario_ID.png for every scenario "
        "(default OUT: FILE.png beside the log)",
    )
    replay.add_argument(
        "--sto",
        metavar="DIR",
        help="also write DIR/scenario_ID.sto (OpenSim Storage, angles in degrees) for every scenario "
        "of the log, or for --scenario's alone",
    )
    replay.set_defaults(func=_cmd_replay)

    compare = sub.add_parser(
        "compare-plants",
        help="cross-check a study run on the reduced model against the same scenarios on the twin",
    )
    compare.add_argument(
        "reduced", metavar="DIR_REDUCED", help='a study directory, [plant] model = "reduced"'
    )
    compare.add_argument("twin", metavar="DIR_TWIN", help='the same scenarios, [plant] model = "multibody"')
    compare.add_argument("--out", metavar="FILE.md", required=True, help="the markdown report to write")
    compare.set_defaults(func=_cmd_compare_plants)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; the exit status: 0 done, 1 a study with error rows, 2 bad input.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program's name; default ``sys.argv[1:]``.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_usage(sys.stderr)
        print("logbalance: error: name a verb (logbalance --help describes them)", file=sys.stderr)
        return 2
    from logbalance.plants.validation import InputError  # here, not above: it imports Drake

    try:
        return args.func(args)
    except (UsageError, InputError) as err:
        print(f"logbalance {args.verb}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
