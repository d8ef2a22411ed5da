"""The CI regression gate: a study's valid-success rate against a committed baseline.

    python -m logbalance.reports.regression_gate DIR BASELINE.json

judges DIR/results.parquet by its ``success`` column (stabilized and within
the contact's and the body's limits at every control sample; rows the
harness lost, ``fall_reason == "error"``, left out), and fails (exit 1)
when the upper end of the Wilson 95 % interval of that rate falls below the
baseline's rate: a drop that sampling cannot explain. A results table
without a ``success`` column (from before the validity verdict), a missing
file, or a baseline that does not record valid success is refused (exit 2,
one line). ``--update`` writes DIR's rate as the new baseline instead:
{"success": k, "runs": n, "rate": k/n, "criterion": "valid"}.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from logbalance.plants.validation import InputError
from logbalance.reports.rates import VALID_SUCCESS, success_mask, usable, wilson_interval
from logbalance.results.study_files import read_json_object

#: The baseline's "criterion": valid success (the results' success column).
CRITERION = "valid"


class GateInputError(InputError):
    """An input the gate cannot judge (a missing or bad study directory or baseline); the message is the
    one line it prints."""


def success(study_dir: Path) -> tuple[int, int]:
    """(valid successes, runs) of the study directory ``study_dir``, error rows left out.

    Raises GateInputError without DIR/results.parquet and when the table has
    no ``success`` column.
    """
    path = study_dir / "results.parquet"
    if not path.is_file():
        raise GateInputError(f"{path}: no results (run `logbalance run SPEC --out {study_dir}` first)")
    try:
        table = usable(pd.read_parquet(path))
    except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
        raise GateInputError(f"{path}: not a results table ({err})") from None
    if VALID_SUCCESS not in table:
        raise GateInputError(
            f"{path}: no `{VALID_SUCCESS}` column (a table from before the validity verdict); "
            "rerun the study to judge valid success"
        )
    return int(success_mask(table, VALID_SUCCESS).sum()), len(table)


def baseline_rate(path: Path) -> float:
    """The valid-success rate [1] a baseline file ``path`` records; GateInputError for any other criterion.

    A file ``read_json_object`` refuses (not JSON, not an object) is a GateInputError too.
    """
    try:
        baseline = read_json_object(path)
    except (InputError, OSError) as err:
        raise GateInputError(f"{path}: {err}" if isinstance(err, OSError) else str(err)) from None
    if baseline.get("criterion") != CRITERION or "rate" not in baseline:
        raise GateInputError(
            f"{path}: not a valid-success baseline (criterion {baseline.get('criterion')!r}, "
            f"want {CRITERION!r}); write one with --update"
        )
    rate = baseline["rate"]
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 <= rate <= 1:
        raise GateInputError(f"{path}: rate = {rate!r} must be a number in [0, 1]")
    return float(rate)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the gate on ``argv`` (DIR BASELINE [--update]); 0 pass or updated, 1 fail, 2 refused."""
    parser = argparse.ArgumentParser(prog="python -m logbalance.reports.regression_gate", description=__doc__)
    parser.add_argument("dir", type=Path)
    parser.add_argument("baseline", type=Path)
    parser.add_argument("--update", action="store_true", help="write this study's rate as the baseline")
    args = parser.parse_args(argv)
    try:
        k, n = success(args.dir)
        if n == 0:
            raise GateInputError(f"{args.dir / 'results.parquet'}: no usable runs")
        if args.update:
            record = {"success": k, "runs": n, "rate": k / n, "criterion": CRITERION}
            args.baseline.parent.mkdir(parents=True, exist_ok=True)
            args.baseline.write_text(json.dumps(record, indent=2) + "\n")
            print(f"regression gate: baseline {args.baseline} set to {k}/{n} valid successes")
            return 0
        if not args.baseline.is_file():
            raise GateInputError(f"{args.baseline}: no baseline (create it with --update)")
        baseline = baseline_rate(args.baseline)
    except GateInputError as err:
        print(f"regression gate: error: {err}", file=sys.stderr)
        return 2
    interval = wilson_interval(k, n)
    verdict = "pass" if interval.high >= baseline else "FAIL"
    print(
        f"regression gate: {verdict}: {k}/{n} valid successes, 95% interval "
        f"[{interval.low:.3f}, {interval.high:.3f}], baseline {baseline:.3f}"
    )
    return 0 if verdict == "pass" else 1


if __name__ == "__main__":
    raise SystemExit(main())
