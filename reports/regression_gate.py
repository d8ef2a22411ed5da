"""The CI regression gate: a study's success rate against a committed baseline.

    python -m logbalance.reports.regression_gate DIR BASELINE.json

fails (exit 1) when the upper end of the Wilson 95% interval of DIR's success
rate falls below the baseline's rate: a drop that sampling cannot explain.
``--update`` writes DIR's rate as the new baseline instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from logbalance.reports.statistics import usable, wilson_interval


def success(study_dir: Path) -> tuple[int, int]:
    """(stabilized, runs) of a study directory, error rows left out."""
    path = study_dir / "results.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no results (run `logbalance run SPEC --out {study_dir}` first)")
    table = usable(pd.read_parquet(path))
    return int(table["stabilized"].sum()), len(table)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m logbalance.reports.regression_gate", description=__doc__)
    parser.add_argument("dir", type=Path)
    parser.add_argument("baseline", type=Path)
    parser.add_argument("--update", action="store_true", help="write this study's rate as the baseline")
    args = parser.parse_args(argv)
    try:
        k, n = success(args.dir)
    except FileNotFoundError as err:
        print(f"regression gate: error: {err}", file=sys.stderr)
        return 2
    interval = wilson_interval(k, n)
    if args.update:
        args.baseline.parent.mkdir(parents=True, exist_ok=True)
        args.baseline.write_text(json.dumps({"stabilized": k, "runs": n, "rate": k / n}, indent=2) + "\n")
        print(f"regression gate: baseline {args.baseline} set to {k}/{n}")
        return 0
    if not args.baseline.is_file():
        print(
            f"regression gate: error: {args.baseline}: no baseline (create it with --update)", file=sys.stderr
        )
        return 2
    baseline = json.loads(args.baseline.read_text())["rate"]
    verdict = "pass" if interval.high >= baseline else "FAIL"
    print(
        f"regression gate: {verdict}: {k}/{n} stabilized, 95% interval "
        f"[{interval.low:.3f}, {interval.high:.3f}], baseline {baseline:.3f}"
    )
    return 0 if verdict == "pass" else 1


if __name__ == "__main__":
    raise SystemExit(main())
