"""The CI regression gate judges valid success and fails only on a drop that sampling cannot explain."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from logbalance.reports.regression_gate import main


def _study(tmp_path, valid: int, invalid: int, runs: int, *, verdict: bool = True):
    """``valid`` valid successes, ``invalid`` runs stabilized but invalid (friction), the rest of
    ``runs`` fallen, and 5 harness error rows."""
    d = tmp_path / "study"
    d.mkdir()
    fallen = runs - valid - invalid
    stabilized = [True] * (valid + invalid) + [False] * (fallen + 5)
    ok = [True] * valid + [False] * (invalid + fallen + 5)
    table = pd.DataFrame(
        {
            "stabilized": stabilized,
            "fall_reason": [""] * (valid + invalid) + ["hip_flexion"] * fallen + ["error"] * 5,
        }
    )
    if verdict:
        table["valid"] = [True] * valid + [False] * (runs - valid + 5)
        table["first_violation"] = [""] * valid + ["friction"] * (runs - valid + 5)
        table["success"] = ok
    table.to_parquet(d / "results.parquet")
    return d


def _baseline(tmp_path, rate: float):
    path = tmp_path / "b.json"
    path.write_text(json.dumps({"success": 0, "runs": 0, "rate": rate, "criterion": "valid"}))
    return path


@pytest.mark.parametrize(("baseline", "code"), [(0.15, 0), (0.17, 0), (0.2, 1), (0.25, 1)])
def test_gate_compares_the_wilson_upper_bound_of_valid_success_with_the_baseline(
    tmp_path, capsys, baseline, code
):
    # 10 valid of 100 (error rows left out): Wilson 95% interval [0.055, 0.174]. The 20 stabilized but
    # invalid runs are no successes: counted, 30 of 100 would give [0.219, 0.396] and pass 0.2 and 0.25.
    d = _study(tmp_path, valid=10, invalid=20, runs=100)
    assert main([str(d), str(_baseline(tmp_path, baseline))]) == code
    assert "10/100 valid successes" in capsys.readouterr().out


def test_a_stabilized_but_invalid_run_is_not_counted_in_the_baseline(tmp_path):
    d = _study(tmp_path, valid=30, invalid=40, runs=100)
    path = tmp_path / "new" / "b.json"
    assert main([str(d), str(path), "--update"]) == 0
    assert json.loads(path.read_text()) == {"success": 30, "runs": 100, "rate": 0.3, "criterion": "valid"}


def test_gate_refuses_a_table_without_the_verdict_in_one_line(tmp_path, capsys):
    d = _study(tmp_path, valid=10, invalid=0, runs=100, verdict=False)
    assert main([str(d), str(_baseline(tmp_path, 0.1))]) == 2
    assert main([str(d), str(tmp_path / "c.json"), "--update"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("no `success` column" in line for line in err)
    assert not (tmp_path / "c.json").exists()


def test_gate_refuses_a_baseline_of_the_papers_criterion(tmp_path, capsys):
    d = _study(tmp_path, valid=10, invalid=0, runs=100)
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"stabilized": 186, "runs": 200, "rate": 0.93}))
    assert main([str(d), str(old)]) == 2
    assert "not a valid-success baseline" in capsys.readouterr().err


def test_gate_update_and_missing_files(tmp_path, capsys):
    d = _study(tmp_path, valid=30, invalid=0, runs=100)
    assert main([str(d), str(tmp_path / "new" / "b.json"), "--update"]) == 0
    assert json.loads((tmp_path / "new" / "b.json").read_text())["rate"] == pytest.approx(0.3)
    assert main([str(d), str(tmp_path / "new" / "b.json")]) == 0
    assert main([str(d), str(tmp_path / "absent.json")]) == 2
    assert main([str(tmp_path / "nothing"), str(tmp_path / "new" / "b.json")]) == 2
    err = capsys.readouterr().err
    assert "no baseline" in err and "no results" in err


@pytest.mark.parametrize("rate", ["0.9", None, 1.5, True])
def test_gate_refuses_a_baseline_whose_rate_is_not_a_share_in_one_line(tmp_path, capsys, rate):
    d = _study(tmp_path, valid=10, invalid=0, runs=100)
    path = tmp_path / "b.json"
    path.write_text(json.dumps({"rate": rate, "criterion": "valid"}))
    assert main([str(d), str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "must be a number in [0, 1]" in err


def test_gate_refuses_a_corrupt_results_table_and_its_errors_are_input_errors(tmp_path, capsys):
    from logbalance.plants.validation import InputError
    from logbalance.reports.regression_gate import GateInputError, success

    d = tmp_path / "study"
    d.mkdir()
    (d / "results.parquet").write_bytes(b"not parquet")
    assert main([str(d), str(_baseline(tmp_path, 0.5))]) == 2
    assert "not a results table" in capsys.readouterr().err
    with pytest.raises(InputError, match="no results"):
        success(tmp_path / "nowhere")
    assert issubclass(GateInputError, InputError)
