"""A study run from Python, and its results read with pandas.

    python examples/study_from_python.py [--horizon 5.0] [--out DIR]

The study is written here as TOML (the format of ``studies/*.toml``): five
initial leans, COM_x from -2 to +6 cm [m], each with one random hip kick
F_x ~ N(50 N, 80 N) lasting 0.1 s in the first second, over a horizon of
``--horizon`` s. ``load_spec`` checks it, ``run_study`` runs it into
``--out`` (default: a temporary directory, removed afterwards) on one
process, and ``DIR/results.parquet`` holds one row per scenario: the swept
value ``initial.com_x`` [m], the kick ``kick1_F_x`` [N], and the verdict
(``stabilized``, ``valid``, ``success``, ``fall_reason``, ...).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import pandas as pd

from logbalance.studies.executors import SerialExecutor
from logbalance.studies.runner import run_study
from logbalance.studies.spec import load_spec

SPEC = """\
name = "example_from_python"
seed = 7
runs = 1                  # scenarios per initial lean
horizon = {horizon}       # [s]
chunk_size = 5

[initial]
family = "rigid_lean"
com_x = {{start = -0.02, stop = 0.06, step = 0.02}}   # [m], a grid axis

[kicks]
count = 1
window = 1.0              # [s]
duration = 0.1            # [s]
distribution = "normal"
mean = 50.0               # [N]
std = 80.0                # [N]
"""

#: The columns printed.
COLUMNS = ["scenario", "initial.com_x", "kick1_F_x", "stabilized", "valid", "success", "fall_reason"]


def run(out: Path, horizon: float) -> pd.DataFrame:
    """Write the spec into ``out``, run the study there, and return results.parquet as a DataFrame."""
    out.mkdir(parents=True, exist_ok=True)
    spec_path = out / "example.toml"
    spec_path.write_text(SPEC.format(horizon=horizon))
    spec = load_spec(spec_path)
    with SerialExecutor() as executor:
        outcome = run_study(spec, out / "study", executor=executor, progress=False)
    print(outcome.summary())
    return pd.read_parquet(outcome.results)


def main() -> None:
    """Parse the arguments, run the study, print a few columns of its results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=5.0, help="simulated time per scenario [s]")
    parser.add_argument("--out", type=Path, help="where to keep the study (default: a temporary directory)")
    args = parser.parse_args()
    if args.out is not None:
        results = run(args.out, args.horizon)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            results = run(Path(tmp), args.horizon)
    with pd.option_context("display.width", 120):
        print(results[COLUMNS].to_string(index=False))
    print(f"success: {int(results['success'].sum())} of {len(results)}")


if __name__ == "__main__":
    main()
