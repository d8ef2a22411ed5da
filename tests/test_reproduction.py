"""The committed reproduction report's numbers come back on a rerun."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from logbalance.studies.executors import LocalExecutor
from logbalance.studies.runner import comparable, run_study
from logbalance.studies.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize("study", ["paper_ic_sweep", "paper_kicks"])
def test_rerun_of_the_committed_reproduction_gives_the_same_numbers(tmp_path, study):
    committed = ROOT / "reports" / "reproduction" / study / "results.parquet"
    spec = load_spec(ROOT / "studies" / f"{study}.toml")
    with LocalExecutor(None) as executor:
        run_study(spec, tmp_path / study, executor=executor, progress=False)
    fresh = comparable(pd.read_parquet(tmp_path / study / "results.parquet"))
    pd.testing.assert_frame_equal(fresh, comparable(pd.read_parquet(committed)), check_exact=True)
