"""The stabilization rule has one owner: the simulator's column is the rule, re-applied it agrees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logbalance.reports.sensitivity import criterion_sensitivity
from logbalance.systems.loop.stabilization import STABILIZATION_COLUMNS, StabilizationCriterion, stabilized
from logbalance.systems.torque_controller.controller_params import SupervisorParams

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("study", ["paper_kicks", "paper_ic_sweep"])
def test_rule_reapplied_at_the_studys_bands_gives_the_committed_column(study):
    table = pd.read_parquet(ROOT / "reports" / "reproduction" / study / "results.parquet")
    s, sup = StabilizationCriterion(), SupervisorParams()
    again = stabilized(table, com_band=sup.com_enter_case2, beta_band=sup.beta_enter_case3, settled=s.settled)
    assert again.sum() > 100
    np.testing.assert_array_equal(again.to_numpy(bool), table["stabilized"].to_numpy(bool))
    # A narrower band can only lose runs (the kicks' runs do; the IC sweep's all settle inside 5 mm).
    narrow = stabilized(table, com_band=0.005, beta_band=sup.beta_enter_case3, settled=s.settled)
    assert not (narrow & ~again).any()
    assert narrow.sum() < again.sum() if study == "paper_kicks" else narrow.sum() == again.sum()


def test_each_condition_of_the_rule_can_fail_a_run():
    base = {
        "fallen": np.array([False] * 6),
        "final_case": np.array([1, 1, 2, 1, 1, 1]),
        "window_max_com_x": np.array([0.01, 0.03, 0.01, 0.01, 0.01, 0.01]),
        "window_max_beta_tilde": np.array([0.1, 0.1, 0.1, 0.2, 0.1, 0.1]),
        "early_max_com_x": np.array([0.01, 0.01, 0.01, 0.01, 0.005, 0.005]),
        "late_max_com_x": np.array([0.005, 0.005, 0.005, 0.005, 0.006, 0.0005]),
    }
    got = stabilized(base, com_band=0.02, beta_band=0.15, settled=1e-3)
    # in band and converging; COM out of band; not Case 1; beta out of band; growing; growing but settled
    np.testing.assert_array_equal(got, [True, False, False, False, False, True])
    assert stabilized(base, com_band=0.02, beta_band=0.15, settled=1e-3, converging=False)[4]
    fallen = dict(base, fallen=np.array([True] * 6))
    assert not stabilized(fallen, com_band=1.0, beta_band=None, settled=1.0).any()
    assert set(base) == set(STABILIZATION_COLUMNS)


def test_report_sensitivity_row_at_the_studys_band_matches_the_column_as_run():
    table = pd.read_parquet(ROOT / "reports" / "reproduction" / "paper_kicks" / "results.parquet")
    sens = criterion_sensitivity(table, beta_band=SupervisorParams().beta_enter_case3, settled=1e-3)
    as_run = sens.iloc[0]["stabilized"]
    at_band = sens[(sens.com_band == SupervisorParams().com_enter_case2) & (sens.converging == True)]  # noqa: E712
    assert int(at_band["stabilized"].iloc[0]) == int(as_run) == int(table["stabilized"].sum())
