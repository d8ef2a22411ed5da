"""The ``logbalance`` command line: one program, one verb per job.

Each verb lives in the subpackage that does the work; this module only parses
arguments, so ``logbalance --help`` stays fast (no Drake import).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import logbalance


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit status 2, no traceback."""


def _cmd_simulate(args: argparse.Namespace) -> int:
    from logbalance.plants.open_loop import simulate_open_loop_to_csv

    path = simulate_open_loop_to_csv(com_x0=args.com_x0, duration=args.duration, out=args.out)
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="logbalance",
        description="Verification and batch studies of a human balancing on a log, on Drake.",
    )
    parser.add_argument("--version", action="version", version=f"logbalance {logbalance.__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")

    sim = sub.add_parser("simulate", help="simulate the plant alone from a lean and write a CSV")
    sim.add_argument("--com-x0", type=float, default=0.005, help="initial COM_x [m] (default 0.005)")
    sim.add_argument("--duration", type=float, default=1.0, help="simulated time [s] (default 1)")
    sim.add_argument("--out", default="open_loop.csv", help="output CSV path")
    sim.set_defaults(func=_cmd_simulate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except (UsageError, ValueError, TypeError, FileNotFoundError, FileExistsError) as err:
        print(f"logbalance {args.verb}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
