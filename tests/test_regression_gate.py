"""The CI regression gate fails only on a drop that sampling cannot explain."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from logbalance.reports.regression_gate import main


def _study(tmp_path, stabilized: int, runs: int):
    d = tmp_path / "study"
    d.mkdir()
    reasons = [""] * stabilized + ["hip_flexion"] * (runs - stabilized) + ["error"] * 5
    pd.DataFrame(
        {"stabilized": [True] * stabilized + [False] * (runs - stabilized + 5), "fall_reason": reasons}
    ).to_parquet(d / "results.parquet")
    return d


@pytest.mark.parametrize(("baseline", "code"), [(0.15, 0), (0.17, 0), (0.2, 1)])
def test_gate_compares_the_wilson_upper_bound_with_the_baseline(tmp_path, capsys, baseline, code):
    # 10 of 100 (error rows left out): Wilson 95% interval [0.055, 0.174].
    d = _study(tmp_path, 10, 100)
    (tmp_path / "b.json").write_text(json.dumps({"rate": baseline}))
    assert main([str(d), str(tmp_path / "b.json")]) == code
    assert "10/100 stabilized" in capsys.readouterr().out


def test_gate_update_and_missing_files(tmp_path, capsys):
    d = _study(tmp_path, 30, 100)
    assert main([str(d), str(tmp_path / "new" / "b.json"), "--update"]) == 0
    assert json.loads((tmp_path / "new" / "b.json").read_text())["rate"] == pytest.approx(0.3)
    assert main([str(d), str(tmp_path / "absent.json")]) == 2
    assert main([str(tmp_path / "nothing"), str(tmp_path / "new" / "b.json")]) == 2
    assert "no results" in capsys.readouterr().err
