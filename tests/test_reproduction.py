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
@pytest.mark.parametrize(
    "study",
    [
        "paper_ic_sweep",
        "paper_kicks",
        "paper_ic_sweep_human",
        "paper_kicks_human",
        "paper_ic_sweep_mu",
        "paper_kicks_mu",
        "muscle_case1",
        "muscle_kicks",
    ],
)
def test_rerun_of_the_committed_reproduction_gives_the_same_numbers(tmp_path, study):
    committed = ROOT / "reports" / "reproduction" / study / "results.parquet"
    spec = load_spec(ROOT / "studies" / f"{study}.toml")
    with LocalExecutor(None) as executor:
        run_study(spec, tmp_path / study, executor=executor, progress=False)
    fresh = comparable(pd.read_parquet(tmp_path / study / "results.parquet"))
    pd.testing.assert_frame_equal(fresh, comparable(pd.read_parquet(committed)), check_exact=True)


@pytest.mark.parametrize(
    ("study", "column", "value"),
    [("paper_kicks_human", "validity.torque_limits", "human"), ("paper_kicks_mu", "validity.mu", 0.6)],
)
def test_committed_paired_study_agrees_with_its_unpaired_original(study, column, value):
    """The paired studies' rows at the defaults (HUMAN limits, mu = 0.6) are paper_kicks run for run
    (common random numbers; files only)."""
    here = ROOT / "reports" / "reproduction"
    paired = pd.read_parquet(here / study / "results.parquet")
    paper = pd.read_parquet(here / "paper_kicks" / "results.parquet")
    defaults = paired[paired[column] == value].reset_index(drop=True)
    assert len(defaults) == len(paper) == 1000
    for name in (
        "kick1_F_x",
        "kick2_t",
        "stabilized",
        "success",
        "first_violation",
        "fall_reason",
        "peak_tau2",
    ):
        pd.testing.assert_series_equal(defaults[name], paper[name], check_names=False)
