"""Report statistics, figures and the study report, from synthetic tables and a small real study.

The real study runs the closed loop (BatchSimulator) on a few scenarios with
a 1 s horizon: an initial-COM_x sweep and kicked runs, so the report is made
from the simulator's own columns; a harness error row is added by hand, as
the runner would write it.
"""

from __future__ import annotations

import html
import json
import re

import numpy as np
import pandas as pd
import pytest

from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import HUMAN
from logbalance.reports import statistics as st
from logbalance.reports.report import load_study, lookup, write_report

BODY = BodyParams()


# ------------------------------------------------------------------ statistics


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (867, 1000, 0.84454, 0.88665),  # the paper's kick result: [0.845, 0.887]
        (0, 10, 0.0, 0.27753),  # upper bound z^2 / (n + z^2)
        (10, 10, 0.72247, 1.0),
        (5, 10, 0.23659, 0.76341),
    ],
)
def test_wilson_interval_matches_known_values(k, n, low, high):
    p = st.wilson_interval(k, n)
    assert p.rate == pytest.approx(k / n)
    assert p.low == pytest.approx(low, abs=1e-5)
    assert p.high == pytest.approx(high, abs=1e-5)
    # Each bound p solves (k/n - p)^2 = z^2 p (1 - p) / n, the score test at the edge.
    z = 1.959963984540054
    for bound in (p.low, p.high):
        assert (k / n - bound) ** 2 == pytest.approx(z * z * bound * (1 - bound) / n, abs=1e-12)


def test_wilson_interval_of_the_paper_contains_its_rate_but_not_80_percent():
    p = st.wilson_interval(867, 1000)
    assert p.contains(0.867) and not p.contains(0.80) and not p.contains(0.89)


def test_wilson_interval_refuses_more_successes_than_trials():
    with pytest.raises(ValueError, match="successes <= trials"):
        st.wilson_interval(11, 10)


def test_binned_success_counts_each_bin():
    df = pd.DataFrame(
        {"x": [0.5, 1.5, 1.6, 2.5, 2.6, 2.7], "stabilized": [True, True, False, False, False, True]}
    )
    table = st.binned_success(df, "x", np.array([0.0, 1.0, 2.0, 3.0]))
    assert table["n"].tolist() == [1, 2, 3]
    assert table["successes"].tolist() == [1, 1, 1]
    assert table["rate_low"].iloc[1] == pytest.approx(st.wilson_interval(1, 2).low)


def test_logistic_fit_recovers_a_known_slope():
    rng = np.random.default_rng(20240501)
    x = rng.uniform(0.0, 200.0, 4000)  # peak kick [N]
    b0, b1 = 4.0, -0.05  # 50 % at 80 N
    y = rng.random(x.size) < 1.0 / (1.0 + np.exp(-(b0 + b1 * x)))
    fit = st.logistic_fit(x, y)
    assert not fit.separated
    assert fit.slope == pytest.approx(b1, rel=0.12)
    assert fit.intercept == pytest.approx(b0, rel=0.12)
    assert fit.x50 == pytest.approx(80.0, abs=4.0)
    # The standard error is the spread a refit would show: the truth lies within 3 of them.
    assert abs(fit.slope - b1) < 3 * fit.slope_se < 0.01


def test_logistic_fit_flags_separated_data():
    fit = st.logistic_fit(np.array([1.0, 2.0, 3.0, 4.0]), np.array([True, True, False, False]))
    assert fit.separated and fit.slope < 0 and 2.0 < fit.x50 < 3.0


def _sweep(values, stabilized_at):
    return pd.DataFrame(
        {
            "initial.com_x": values,
            "stabilized": [v in stabilized_at for v in values],
            "fall_reason": ["" if v in stabilized_at else "ankle_dorsiflexion" for v in values],
        }
    )


def test_stabilizable_range_stops_at_a_hole_and_reports_isolated_successes():
    values = [round(v, 3) for v in np.arange(-0.08, 0.1201, 0.01)]
    good = {v for v in values if -0.05 <= v <= 0.09} - {0.03}  # a hole at 3 cm
    good |= {-0.07}  # a lone success beyond the edge
    r = st.stabilizable_range(_sweep(values, good), "initial.com_x")
    assert (r.low, r.high) == pytest.approx((-0.05, 0.02))
    assert (r.below, r.above) == pytest.approx((-0.06, 0.03))
    assert r.isolated == pytest.approx((-0.07, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09))
    assert r.resolution == pytest.approx(0.01)
    assert r.n_values == 21


def test_stabilizable_range_at_the_end_of_the_sweep_has_no_bracket():
    values = [-0.02, -0.01, 0.0, 0.01, 0.02]
    r = st.stabilizable_range(_sweep(values, {-0.02, -0.01, 0.0, 0.01}), "initial.com_x")
    assert (r.low, r.high, r.below, r.above) == (-0.02, 0.01, None, 0.02)


def test_stabilizable_range_is_empty_when_the_equilibrium_fails():
    values = [-0.01, 0.0, 0.01, 0.02]
    r = st.stabilizable_range(_sweep(values, {0.02}), "initial.com_x")
    assert not r.found and r.center == 0.0 and r.isolated == (0.02,)


def _raw(**columns):
    n = len(next(iter(columns.values())))
    base = {
        "fallen": [False] * n,
        "fall_reason": [""] * n,
        "final_case": [1] * n,
        "window_max_com_x": [0.0] * n,
        "window_max_beta_tilde": [0.0] * n,
        "early_max_com_x": [0.01] * n,
        "late_max_com_x": [0.005] * n,
        "peak_tau1": [100.0] * n,
        "peak_tau2": [100.0] * n,
        "peak_friction_demand": [0.1] * n,
        "min_F_n": [300.0] * n,
        "stabilized": [True] * n,
    }
    base.update(columns)
    return pd.DataFrame(base)


def test_assumption_checks_count_each_violation():
    df = _raw(
        peak_friction_demand=[0.2, 0.7, 0.61, 0.5],
        min_F_n=[100.0, 50.0, -1.0, 10.0],
        fall_reason=["", "lift_off", "", "contact_off_foot"],
        stabilized=[True, False, True, False],
        peak_tau1=[100.0, 261.0, 200.0, 90.0],  # 260 N m is HUMAN's plantarflexion bound
        peak_tau2=[301.0, 100.0, 250.0, 90.0],  # 300 N m extension, 240 flexion
    )
    t = st.assumption_checks(df, mu=0.6, limits=HUMAN).set_index("check")
    assert t.loc["friction demand above mu", "runs"] == 2
    assert t.loc["friction demand above mu", "stabilized_runs"] == 1
    assert t.loc["foot lifts off the log", "runs"] == 2  # lift_off reason, and min F_n < 0
    assert t.loc["contact leaves the foot", "runs"] == 1
    assert t.loc["ankle torque beyond human limit", "runs"] == 1
    assert t.loc["hip torque beyond human limit", "runs"] == 1
    assert t.loc["hip torque possibly beyond", "runs"] == 2
    assert t.loc["either torque beyond human limit", "runs"] == 2
    assert t.loc["friction demand above mu", "share_high"] == pytest.approx(st.wilson_interval(2, 4).high)


def test_error_rows_are_left_out_of_rates():
    df = _raw(stabilized=[True, False, False], fall_reason=["", "ankle_dorsiflexion", "error"])
    p = st.success_rate(df)
    assert (p.successes, p.trials) == (1, 2)


def test_paper_case_order_allows_one_cycle_per_kick_and_no_other_switch():
    nan = float("nan")
    counts = {  # runs: clean once; clean twice with two kicks; twice with one kick; a 3 -> 2; 2 -> 1; none
        "switches_12": [1, 2, 2, 2, 1, 0],
        "switches_23": [1, 2, 2, 2, 0, 0],
        "switches_31": [1, 2, 2, 1, 0, 0],
        "switches_13": [0, 0, 0, 0, 0, 0],
        "switches_21": [0, 0, 0, 0, 1, 0],
        "switches_32": [0, 0, 0, 1, 0, 0],
        "kick1_F_x": [100.0, 100.0, 100.0, 100.0, 60.0, 10.0],
        "kick2_F_x": [nan, -90.0, nan, 100.0, nan, nan],
    }
    df = pd.DataFrame(counts)
    assert list(st.in_paper_case_order(df)) == [True, True, False, False, False, True]
    df.loc[0, "switches_23"] = nan  # a failed simulation has no counts
    assert not st.in_paper_case_order(df)[0]
    with pytest.raises(KeyError, match="transition counts"):
        st.in_paper_case_order(df.drop(columns="switches_32"))


def test_peak_kick_takes_the_largest_magnitude_and_its_time():
    df = pd.DataFrame(
        {
            "kick1_t": [0.5, np.nan],
            "kick1_F_x": [40.0, np.nan],
            "kick2_t": [1.2, np.nan],
            "kick2_F_x": [-90.0, np.nan],
        }
    )
    peak = st.peak_kick(df)
    assert peak["magnitude"].iloc[0] == 90.0 and peak["time"].iloc[0] == 1.2
    assert np.isnan(peak["magnitude"].iloc[1]) and peak["count"].tolist() == [2, 0]


# ------------------------------------------------------------------ a small real study


def _reentry(metrics: pd.DataFrame, kicks: np.ndarray) -> np.ndarray:
    """Time [s] from the last kick's start to the last entry into Case 1 (NaN if none after it)."""
    last = np.nanmax(kicks[:, :, 0], axis=1)
    back = metrics["last_entry_case1"].to_numpy() - last
    return np.where(back > 0, back, np.nan)


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    """A study directory from real closed-loop runs (about 10 s of simulation)."""
    from logbalance.results.mcap_log import write_mcap
    from logbalance.studies.scenarios import (
        InitialCondition,
        KickProtocol,
        initial_columns,
        initial_state,
        kick_columns,
        kick_schedule,
        stack_kicks,
    )
    from logbalance.systems.loop.simulation import BatchSimulator
    from logbalance.systems.loop.stabilization import StabilizationCriterion

    directory = tmp_path_factory.mktemp("study")
    horizon, criterion = 1.0, StabilizationCriterion(window=0.5)
    frames, trajectories = [], []

    coms = np.array([-0.006, -0.004, -0.002, 0.0, 0.002, 0.004, 0.006])
    sweep_x0 = np.array([initial_state(InitialCondition(family="rigid_lean", com_x=c), BODY) for c in coms])
    protocol = KickProtocol(count=3, window=0.5, duration=0.1, mean=0.0, std=40.0)
    kicks = stack_kicks([kick_schedule(protocol, 7, i) for i in range(8)], 3)
    kicked_x0 = np.tile(initial_state(InitialCondition(), BODY), (8, 1))
    # The sweep (no kicks: zero-force rows, as BatchSimulator pads a batch) and the kicked runs in one
    # batch: a scenario's numbers do not depend on its batch (tests/test_controller.py), and a step costs
    # about as much for 15 rows as for 7.
    n = len(coms)
    sim = BatchSimulator(body=BODY, batch_size=n + 8, horizon=horizon, stabilization=criterion)
    both = sim.run(
        np.concatenate([sweep_x0, kicked_x0]),
        np.concatenate([np.zeros((n, 3, 4)), kicks]),
        record=[3, n],
        record_period=0.01,
    )
    sweep_metrics = both.metrics.iloc[:n].reset_index(drop=True)
    kicked_metrics = both.metrics.iloc[n:].reset_index(drop=True)

    none = np.full((n, 0, 4), np.nan)
    frames.append(
        pd.DataFrame(
            {
                "initial.com_x": coms,
                **kick_columns(none, 3),
                **initial_columns(sweep_x0, BODY),
                "reentry_case1_after_last_kick": np.nan,
            }
        ).join(sweep_metrics)
    )
    trajectories.append(both.trajectories[3])
    frames.append(
        pd.DataFrame(
            {
                "initial.com_x": 0.0,
                **kick_columns(kicks, 3),
                **initial_columns(kicked_x0, BODY),
                "reentry_case1_after_last_kick": _reentry(kicked_metrics, kicks),
            }
        ).join(kicked_metrics)
    )
    trajectories.append(both.trajectories[n])

    results = pd.concat(frames, ignore_index=True)
    error = results.iloc[[0]].copy()
    error.loc[:, "fall_reason"] = "error"
    error.loc[:, "stabilized"] = False
    results = pd.concat([results, error], ignore_index=True)
    results.insert(0, "scenario", np.arange(len(results)))
    results.to_parquet(directory / "results.parquet")
    trajectories[0].attrs["scenario"] = 3
    trajectories[1].attrs["scenario"] = len(coms)
    write_mcap(directory / "trajectories.mcap", trajectories, BODY)
    manifest = {
        "name": "report-test",
        "seed": 7,
        "spec": {"horizon": horizon, "kicks": {"count": 3}},
        "resolved": {"body": {"mu": 0.6, "r": 0.1}, "stabilization": {"window": 0.5, "settled": 0.001}},
        "versions": {"logbalance": "0.1.0", "drake": "1.51.1"},
        "git_commit": "0123456789abcdef",
        "host": "test-host",
        "chunk_wall_time": [1.5, 2.5],
        "counts": {"scenarios": len(results), "errors": 1},
        "an_unknown_key": {"nested": [1, "a"]},
    }
    (directory / "manifest.json").write_text(json.dumps(manifest))
    return directory


def test_report_has_the_headline_table_and_embeds_its_figures(study_dir, tmp_path):
    files = write_report(study_dir, tmp_path / "out")
    md = files.markdown.read_text()
    page = files.html.read_text()
    assert "## Paper vs this run" in md
    for row in (
        "stabilizable initial COM_x",
        "867 of 1000 (86.7 %)",
        "< 1 s every time",
        "after 2-3 s",
        '"quite well"',
    ):
        assert row in md and html.escape(row) in page
    # The equilibrium (COM_x = 0) of the sweep stays put: the range is found and contains 0 cm.
    assert re.search(
        r"\| stabilizable initial COM_x, no disturbance \| \[-5, 9\.6\] cm \| "
        r"(valid success|paper's criterion) \[-?[\d.]+, [\d.]+\] cm",
        md,
    )
    assert md.index("## Success") < md.index("## Paper vs this run")
    assert "the sweep stops short of the paper's lower edge -5 cm" in md  # the sweep spans only +-6 mm
    assert (
        "| muscle controller, no disturbance | stabilizes Case 1 and slightly beyond | not in this study"
        in md
    )
    assert "1 rows, left out of every rate" in md
    assert "0123456789abcdef" in md and "test-host" in page and "an_unknown_key.nested" in md
    pngs = [p for p in files.figures if p.suffix == ".png"]
    svgs = [p for p in files.figures if p.suffix == ".svg"]
    names = {p.stem for p in pngs}
    assert {"success_vs_kick", "success_vs_kick_time", "ic_sweep_0"} <= names
    assert any(n.startswith("trajectory_") for n in names) and len(svgs) == len(pngs)
    assert all(p.is_file() and p.stat().st_size > 1000 for p in files.figures)
    for p in pngs:
        assert f"(figures/{p.name})" in md
    assert page.count('src="data:image/png;base64,') == len(pngs)
    for attribute in re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", page):
        assert "http" not in attribute and attribute.startswith("data:image/png;base64,")
    assert "<script" not in page and "<link" not in page


def test_report_plots_the_scenario_asked_for(study_dir, tmp_path):
    files = write_report(study_dir, tmp_path, scenario=7)
    assert (tmp_path / "figures" / "trajectory_7.png") in files.figures
    with pytest.raises(ValueError, match="no scenario 99"):
        write_report(study_dir, tmp_path, scenario=99)


def test_a_study_directory_without_results_names_the_missing_file(tmp_path):
    (tmp_path / "manifest.json").write_text("{}")
    with pytest.raises(FileNotFoundError, match=r"results\.parquet") as info:
        write_report(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_manifest_lookup_prefers_the_resolved_spec():
    manifest = {"spec": {"validity": {"mu": 0.9}}, "resolved": {"validity": {"mu": 0.5}}}
    assert lookup(manifest, "validity.mu") == 0.5
    assert lookup({"spec": {"validity": {"min_normal_force": 0.0}}}, "validity.mu") is None


def test_load_study_reads_a_study_without_manifest(tmp_path):
    _raw(scenario=[0, 1]).to_parquet(tmp_path / "results.parquet")
    study = load_study(tmp_path)
    assert study.manifest == {} and study.trajectories is None and len(study.results) == 2
    files = write_report(tmp_path)
    md = files.markdown.read_text()
    assert "no manifest.json" in md
    assert md.count("| not in this study |") == 7  # every row of the paper


def test_report_compares_the_stabilizable_range_with_the_papers(tmp_path):
    values = [round(v, 3) for v in np.arange(-0.08, 0.1201, 0.01)]
    table = _sweep(values, {v for v in values if -0.06 <= v <= 0.08})
    table["scenario"] = np.arange(len(table))
    table.to_parquet(tmp_path / "results.parquet")
    md = write_report(tmp_path).markdown.read_text()
    row = next(line for line in md.splitlines() if line.startswith("| stabilizable initial COM_x, no"))
    assert "| paper's criterion [-6, 8] cm; no validity verdict |" in row
    assert "lower edge between -7 and -6 cm" in row and "upper edge between 8 and 9 cm" in row
    assert "lower edge reaches the paper's -5 cm" in row and "upper edge short of the paper's 9.6 cm" in row
    assert "not in this study: the results table has no column `peak_friction_demand`" in md


@pytest.mark.parametrize("trials", [1, 3, 7, 28, 1000])
def test_wilson_interval_contains_the_rate_even_at_zero_and_all(trials):
    from logbalance.reports.statistics import wilson_interval

    for k in (0, trials):
        w = wilson_interval(k, trials)
        assert w.low <= k / trials <= w.high


# ------------------------------------------------------------------ the validity verdict


def _write(directory, table: pd.DataFrame, manifest: dict | None = None):
    directory.mkdir(parents=True, exist_ok=True)
    table = table.copy()
    table.insert(0, "scenario", np.arange(len(table)))
    table.to_parquet(directory / "results.parquet")
    if manifest is not None:
        (directory / "manifest.json").write_text(json.dumps(manifest))
    return directory


def _kicked(n: int, stabilized, success=None, **columns) -> pd.DataFrame:
    """n kicked runs (one kick each, F_x from 0 to 200 N); the verdict's columns only if success is given."""
    table = {
        "kick1_t": np.full(n, 0.5),
        "kick1_F_x": np.linspace(0.0, 200.0, n),
        "stabilized": list(stabilized),
        "fallen": [False] * n,
        "fall_reason": [""] * n,
        "peak_tau1": np.full(n, 100.0),
        "peak_tau2": np.full(n, 100.0),
    }
    if success is not None:
        table["success"] = list(success)
        table["valid"] = list(success)
        table["first_violation"] = ["" if ok else "friction" for ok in success]
        table["first_violation_time"] = [np.nan if ok else 1.0 for ok in success]
    table.update(columns)
    return pd.DataFrame(table)


#: Ten kicked runs: 6 valid successes, 2 stabilized but invalid (friction, tau2), 2 fallen and invalid.
VERDICT = _kicked(
    10,
    stabilized=[True] * 8 + [False] * 2,
    success=[True] * 6 + [False] * 4,
    valid=[True] * 6 + [False] * 4,
    fallen=[False] * 8 + [True] * 2,
    fall_reason=[""] * 8 + ["lift_off", "ankle_dorsiflexion"],
    first_violation=[""] * 6 + ["friction", "tau2", "normal_force", "joint_range"],
    first_violation_time=[np.nan] * 6 + [0.8, 1.2, 2.5, 3.0],
    margin_friction=[5.0, 6.0, 7.0, 8.0, 9.0, 10.0, -3.0, 4.0, 2.0, 1.0],
    margin_normal_force=[50.0] * 8 + [-1.0, 20.0],
    margin_tau1=[np.inf] * 10,  # not checked
    margin_tau2=[30.0] * 7 + [-12.0, 30.0, 30.0],
)
PAPER_PROTOCOL = {
    "resolved": {
        "kicks": {
            "count": 3,
            "window": 8.0,
            "duration": 0.1,
            "distribution": "normal",
            "mean": 50.0,
            "std": 80.0,
        },
        "initial": {"family": "equilibrium", "com_x": 0.0},
        "validity": {"mu": 0.6, "min_normal_force": 0.0, "torque_limits": "human", "joint_ranges": None},
    }
}
QUICKSTART = {
    "resolved": {
        "kicks": {
            "count": 1,
            "window": 2.0,
            "duration": 0.1,
            "distribution": "normal",
            "mean": 50.0,
            "std": 80.0,
        },
        "initial": {"family": "rigid_lean"},
    }
}


def _row(md: str, start: str) -> str:
    return next(line for line in md.splitlines() if line.startswith(start))


def test_success_defaults_to_the_verdict_and_falls_back_to_stabilized_for_old_tables():
    assert st.success_column(VERDICT) == "success"
    assert (st.success_rate(VERDICT).successes, st.success_rate(VERDICT).trials) == (6, 10)
    assert st.success_rate(VERDICT, column="stabilized").successes == 8
    old = VERDICT.drop(columns=["success", "valid", "first_violation", "first_violation_time"])
    assert st.success_column(old) == "stabilized" and st.success_rate(old).successes == 8
    assert st.binned_success(VERDICT, "kick1_F_x", 2)["successes"].tolist() == [5, 1]


def test_stabilizable_range_defaults_to_valid_success():
    values = [-0.02, -0.01, 0.0, 0.01, 0.02]
    sweep = _sweep(values, set(values))
    sweep["success"] = [False, True, True, True, True]  # -2 cm stabilized, but slipped
    assert st.stabilizable_range(sweep, "initial.com_x").low == pytest.approx(-0.01)
    assert st.stabilizable_range(sweep, "initial.com_x", success="stabilized").low == pytest.approx(-0.02)


@pytest.mark.parametrize(("k0", "n0", "k1", "n1"), [(3, 10, 7, 10), (0, 5, 5, 5), (10, 10, 2, 12)])
def test_firth_fit_of_a_binary_covariate_adds_half_to_each_cell(k0, n0, k1, n1):
    # The two-group model is saturated, where Firth's estimate is the log odds with 1/2 added to each
    # cell (the Haldane correction): finite even for 0 of 5 against 5 of 5, where ML has none.
    x = np.r_[np.zeros(n0), np.ones(n1)]
    y = np.r_[np.arange(n0) < k0, np.arange(n1) < k1]
    fit = st.logistic_fit(x, y, method="firth")
    assert fit.intercept == pytest.approx(np.log((k0 + 0.5) / (n0 - k0 + 0.5)), abs=1e-8)
    assert fit.intercept + fit.slope == pytest.approx(np.log((k1 + 0.5) / (n1 - k1 + 0.5)), abs=1e-8)
    assert np.isfinite(fit.slope_se)


def test_firth_fit_is_close_to_maximum_likelihood_without_separation():
    rng = np.random.default_rng(20240502)
    x = rng.normal(50.0, 80.0, 1000)  # peak kick [N]
    y = rng.random(x.size) < 1.0 / (1.0 + np.exp(-(3.0 - 0.02 * x)))
    ml, firth = st.logistic_fit(x, y, method="ml"), st.logistic_fit(x, y, method="firth")
    assert (ml.method, firth.method, st.logistic_fit(x, y).method) == ("ml", "firth", "ml")
    # Firth's bias correction is O(1/n): a small fraction of a standard error at n = 1000.
    assert abs(firth.slope - ml.slope) < 0.1 * ml.slope_se
    assert abs(firth.intercept - ml.intercept) < 0.1 * ml.intercept_se
    assert firth.x50 == pytest.approx(ml.x50, abs=1.0) and abs(firth.slope) < abs(ml.slope)


def test_separated_outcomes_give_a_finite_firth_fit_and_no_absurd_50_percent_point():
    from logbalance.reports.figures import fit_label

    x = np.linspace(-100.0, 300.0, 28)
    every = st.logistic_fit(x, np.ones(x.size, bool))
    assert every.separated and every.all_equal and every.method == "firth"
    assert np.isnan(every.x50) and abs(every.intercept) < 10 and np.all(every.predict(x) > 0.5)
    assert fit_label(every, "F [N]") == "logistic fit (Firth), separated, no 50 % point in the data"
    split = st.logistic_fit(x, x < 100.0)
    assert split.separated and split.method == "firth" and 80.0 < split.x50 < 120.0
    assert fit_label(split, "F [N]").startswith("logistic fit (Firth), 50 % at ")
    assert np.isnan(st.logistic_fit(x, x < 100.0, method="ml").x50)  # ML's stopping point is not a fit


def test_report_of_all_successes_prints_no_50_percent_point(tmp_path):
    table = _kicked(10, stabilized=[True] * 10, success=[True] * 10)
    md = write_report(_write(tmp_path / "s", table)).markdown.read_text()
    assert "every run of 10 succeeded: no logistic fit, no 50 % point" in md
    assert "50 % at" not in md and not re.search(r"e\+\d\d N", md)


def test_violation_counts_and_margin_summary():
    counts = st.violation_counts(VERDICT).set_index("limit")
    assert counts["runs"].to_dict() == {
        "friction": 1,
        "normal_force": 1,
        "contact_on_foot": 0,
        "tau1": 0,
        "tau2": 1,
        "joint_range": 1,
    }
    assert counts.loc["friction", "stabilized"] == 1 and counts.loc["normal_force", "stabilized"] == 0
    assert counts.loc["tau2", "time_median"] == 1.2 and counts["share"].sum() == pytest.approx(1.0)
    margins = st.margin_summary(VERDICT).set_index("limit")
    assert list(margins.index) == ["friction", "normal_force", "tau1", "tau2"]  # the columns present
    # friction sorted: -3, 1, 2, 4, 5, 6, ...: median 5.5; 5th percentile at 0.45 of the way from -3 to 1.
    assert margins.loc["friction", "median"] == pytest.approx(5.5)
    assert margins.loc["friction", "q"] == pytest.approx(-1.2)
    assert (margins.loc["friction", "violated"], margins.loc["tau2", "violated"]) == (1, 1)
    assert margins.loc["tau1", "n"] == 0  # +inf: not checked
    diverged = st.margin_summary(VERDICT.assign(margin_tau2=[-np.inf] + [1.0] * 9)).set_index("limit")
    assert diverged.loc["tau2", "q"] == -np.inf and diverged.loc["tau2", "violated"] == 1


def test_report_does_not_count_a_stabilized_but_invalid_run(tmp_path):
    md = write_report(_write(tmp_path / "s", VERDICT, PAPER_PROTOCOL)).markdown.read_text()
    assert md.index("## Success") < md.index("## Paper vs this run") < md.index("## Invalid runs")
    label = (
        "valid success (within friction mu = 0.6, F_n >= 0 N, the contact on the foot, the HUMAN torque "
        "limits and no joint range)"
    )
    paper = "paper's criterion (stabilized; contact and torque limits not checked)"
    assert f"| runs | {label} | {paper} | stabilized but invalid |" in md
    assert (
        "| all runs | 6 of 10 (60.0 %; 95 % CI 31.3-83.2 %) | 8 of 10 (80.0 %; 95 % CI 49.0-94.3 %) | 2 |"
        in md
    )
    assert "2 runs stabilized by the paper's criterion broke a limit and are not successes" in md
    kick = _row(md, "| 3 random hip kicks per run |")
    assert "| valid success 6 of 10 (60.0 %; 95 % CI 31.3-83.2 %); paper's criterion 8 of 10 (80.0 %;" in kick
    # The breakdown: each invalid run by the limit it broke first; median first violation of 0.8, 1.2, 2.5, 3.
    assert "| friction | 1 | 25.0 % | 1 | 0.8 s | 0.8 s |" in md and "| tau2 | 1 | 25.0 % | 1 | 1.2 s |" in md
    assert "First violation at median 1.85 s" in md
    assert "| friction | N | 10 | 5.5 | -1.2 | -3 | 1 |" in md and "| tau1 | N m | 0 | not checked |" in md
    assert "valid success 6, stabilized but invalid (friction) 1, stabilized but invalid (tau2) 1" in md


def test_report_of_a_table_before_the_verdict_says_so_and_labels_the_papers_criterion(tmp_path):
    old = VERDICT.drop(columns=["success", "valid", "first_violation", "first_violation_time"])
    md = write_report(_write(tmp_path / "s", old, PAPER_PROTOCOL)).markdown.read_text()
    no_verdict = "no validity verdict in this study's results (produced before the verdict existed)"
    for section in ("## Success", "## Paper vs this run", "## Invalid runs"):
        start = md.index(section)
        assert no_verdict in md[start : md.index("\n## ", start + 1)].lower(), section
    assert "paper's criterion (`stabilized`; contact and torque limits not checked)" in md
    kick = _row(md, "| 3 random hip kicks per run |")
    assert "| paper's criterion 8 of 10 (80.0 %; 95 % CI 49.0-94.3 %); no validity verdict |" in kick
    assert "valid success 8" not in md


@pytest.mark.parametrize(("stabilized", "where"), [(87, "inside"), (80, "outside")])
def test_kick_row_compares_with_the_papers_count_on_the_papers_protocol(tmp_path, stabilized, where):
    table = _kicked(100, stabilized=np.arange(100) < stabilized, success=np.arange(100) < 50)
    md = write_report(_write(tmp_path / "s", table, PAPER_PROTOCOL)).markdown.read_text()
    kick = _row(md, "| 3 random hip kicks per run |")
    # Like with like: the paper checked no limit, so its 86.7 % meets the paper's criterion's interval.
    assert (
        f"the paper's protocol; the paper's 86.7 % lies {where} this run's 95 % interval by the paper's"
        in kick
    )


def test_kick_row_of_another_protocol_says_what_differs_and_claims_nothing(tmp_path):
    table = _kicked(28, stabilized=[True] * 10 + [False] * 18, success=[True] * 10 + [False] * 18)
    md = write_report(_write(tmp_path / "s", table, QUICKSTART)).markdown.read_text()
    kick = _row(md, "| 3 random hip kicks per run |")
    assert (
        "not the paper's protocol (kicks.count = 1, the paper's 3; kicks.window = 2 s, the paper's 8 s; "
        "initial.family = rigid_lean, the paper's equilibrium): no comparison with its 86.7 %"
    ) in kick
    assert "lies" not in kick and "inside" not in kick and "outside" not in kick
    bare = write_report(_write(tmp_path / "b", table)).markdown.read_text()  # no manifest: cannot tell
    assert "kicks.std, initial.family not in the manifest): no comparison" in _row(bare, "| 3 random hip")


def test_case2_row_counts_only_the_episodes_after_a_kick(tmp_path):
    columns = {
        "case2_longest": [1.5, 0.3, 0.0, 0.0],  # run 0's 1.5 s episode began with the initial lean
        "case2_longest_kicked": [0.4, 0.3, 0.0, 0.0],
        "time_case3": [0.2, 0.1, 0.0, 0.0],
    }
    table = _kicked(4, stabilized=[True] * 4, success=[True] * 4, **columns)
    md = write_report(_write(tmp_path / "new", table)).markdown.read_text()
    row = _row(md, "| Case 2 after a kick |")
    assert "| longest 0.4 s; every episode < 1 s in 2/2 runs that entered Case 2 after a kick |" in row
    assert "case2_longest`" not in row
    md = write_report(
        _write(tmp_path / "old", table.drop(columns="case2_longest_kicked"))
    ).markdown.read_text()
    row = _row(md, "| Case 2 after a kick |")
    assert "| longest 1.5 s; every episode < 1 s in 1/2 runs" in row
    assert "from `case2_longest`: this table has no `case2_longest_kicked`" in row


def test_validity_label_names_the_manifests_limits():
    from logbalance.reports.verdict import validity_limits

    joint = {"ankle_dorsiflexion_max": np.radians(20.0), "hip_flexion_max": np.radians(120.0)}
    manifest = {
        "resolved": {
            "validity": {
                "mu": 0.8,
                "min_normal_force": 5.0,
                "torque_limits": "human_2x",
                "joint_ranges": joint,
            }
        }
    }
    rows = pd.DataFrame({"stabilized": [True]})
    assert validity_limits(manifest, rows) == (
        "friction mu = 0.8, F_n >= 5 N, the contact on the foot, the HUMAN_2X torque limits and the "
        "anatomical joint ranges"
    )
    swept = pd.DataFrame({"validity.mu": [0.4, 1.0]})
    assert validity_limits(manifest, swept).startswith("friction mu = each run's validity.mu, F_n >= 5 N")
    assert validity_limits({}, rows).endswith("(the defaults: the manifest has no validity table)")


def test_limit_names_are_the_simulators():
    validity = pytest.importorskip("logbalance.plants.validity")
    assert st.LIMITS == validity.LIMIT_NAMES
    assert tuple(f"margin_{name}" for name in st.LIMITS) == validity.MARGIN_COLUMNS


@pytest.fixture(scope="module")
def modules_reports_import() -> list[str]:
    """Every module a fresh interpreter holds after importing the report, the regression gate and the
    recoverable-set report (one interpreter for the tests below: each start imports Drake)."""
    import subprocess
    import sys

    code = (
        "import json, sys, logbalance.reports.report, logbalance.reports.regression_gate, "
        "logbalance.reports.recoverable; print(json.dumps(sorted(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def test_reports_do_not_import_the_runner(modules_reports_import):
    assert "logbalance.reports.regression_gate" in modules_reports_import
    runner = ("logbalance.studies.runner", "logbalance.studies.exec")
    assert [m for m in modules_reports_import if m.startswith(runner)] == []


def test_protocol_differences_read_a_swept_column_per_group():
    from logbalance.reports.verdict import protocol_differences

    assert protocol_differences(PAPER_PROTOCOL, pd.DataFrame({"kicks.count": np.array([3, 3])})) == []
    assert protocol_differences(PAPER_PROTOCOL, pd.DataFrame({"kicks.mean": [0.0, 0.0]})) == [
        "kicks.mean = 0 N, the paper's 50 N"
    ]
    assert protocol_differences(PAPER_PROTOCOL, pd.DataFrame({"kicks.mean": [0.0, 50.0]})) == [
        "kicks.mean varies between runs, the paper's 50 N"
    ]


# ------------------------------------------------------------------ the recoverable set: like with like


def test_reports_do_not_import_the_study_machinery(modules_reports_import):
    assert "logbalance.reports.recoverable" in modules_reports_import
    assert [m for m in modules_reports_import if m.startswith("logbalance.studies")] == []


def test_an_ic_sweep_is_matched_by_the_body_limits_and_mu_it_was_judged_by():
    from dataclasses import asdict

    from logbalance.reports import recoverable as rec

    human, twice = asdict(HUMAN), asdict(HUMAN.scaled(2.0))

    # A study with the verdict: validity's limits, not the controller's; None there is unlimited.
    def manifest(validity: dict, controller: dict | None) -> dict:
        return {"resolved": {"validity": validity, "controller": {"torque_limits": controller}}}

    new = manifest({"mu": 0.8, "torque_limits": human}, None)
    unlimited = manifest({"mu": 0.6, "torque_limits": None}, twice)
    # A study from before it: the controller's limits, and mu where the body kept it.
    old = {"resolved": {"body": {"mu": 0.4}, "controller": {"torque_limits": twice}}}
    rows = pd.DataFrame({"success": [True, False]})
    assert rec.sweep_limits(rows, new) == "human" and rec.sweep_mu(rows, new) == (0.8, False)
    assert rec.sweep_limits(rows, unlimited) == "none"
    assert rec.sweep_limits(rows, old) == "human_2x" and rec.sweep_mu(rows, old) == (0.4, False)
    swept = pd.DataFrame({"validity.torque_limits": ["human_2x"] * 2, "validity.mu": [1.0, 1.0]})
    assert rec.sweep_limits(swept, new) == "human_2x" and rec.sweep_mu(swept, new) == (1.0, False)
    legacy = pd.DataFrame({"controller.torque_limits": ["none"] * 2, "stabilized": [True, True]})
    assert rec.sweep_limits(legacy, {}) == "none" and rec.sweep_mu(legacy, {}) == (0.6, True)


def test_a_recoverable_range_is_matched_only_at_the_same_mu():
    from logbalance.reports import recoverable as rec

    nan = float("nan")
    ranges = [
        rec.RecoverableRange("human", -0.05, 0.10, nan, nan, mu=0.6),
        rec.RecoverableRange("human_2x", -0.06, 0.12, nan, nan, mu=0.6),
        rec.RecoverableRange("human", -0.04, 0.06, nan, nan, mu=0.4),
    ]
    assert rec.match("human", 0.4, ranges) is ranges[2]
    assert rec.match("human", 0.6000000000001, ranges) is ranges[0]
    assert rec.match("none", 0.6, ranges) is ranges[1]  # the widest at that mu
    assert rec.match("none", 0.4, ranges) is ranges[2]
    assert rec.match("human_2x", 0.4, ranges) is None
    assert rec.match("human", 0.8, ranges) is None
    assert rec.share(-0.02, 0.02, ranges[2]) == pytest.approx(0.4)
    assert rec.share(-0.02, 0.02, ranges[0]) == pytest.approx(4 / 15)


def test_recoverable_ranges_are_one_per_limit_set_and_mu():
    from logbalance.reports import recoverable as rec

    table = pd.DataFrame(
        {
            "side": ["negative", "positive"] * 3,
            "recoverable.limits": ["human"] * 4 + ["human_2x"] * 2,
            "validity.mu": [0.4, 0.4, 1.0, 1.0, 1.0, 1.0],
            "recovered": [-0.04, 0.06, -0.05, 0.08, -0.06, 0.12],
            "not_found": [-0.045, 0.065, -0.055, 0.085, -0.065, float("nan")],
            "error": "",
        }
    )
    got = [(r.limits, r.mu, round(100 * r.width, 6), r.mu_assumed) for r in rec.recoverable_ranges(table)]
    assert got == [("human", 0.4, 10.0, False), ("human", 1.0, 13.0, False), ("human_2x", 1.0, 18.0, False)]
    # Without a mu column: the manifest's, or the default marked as assumed.
    fixed = table[table["validity.mu"] == 1.0].drop(columns="validity.mu")
    assert {r.mu for r in rec.recoverable_ranges(fixed, fixed_mu=0.8)} == {0.8}
    assert all(r.mu == 0.6 and r.mu_assumed for r in rec.recoverable_ranges(fixed))
    assert rec.fixed_mu({"resolved": {"body": {"mu": 0.5}}}) == 0.5  # where old studies kept it
    assert rec.fixed_mu({"resolved": {"validity": {"mu": 0.7}}}) == 0.7 and rec.fixed_mu({}) is None


def test_report_reads_the_stabilized_column_as_written_and_names_the_criterion_run(tmp_path):
    # Every run's raw window columns are far outside any band; the simulator's column says 3 of 4 stabilized.
    table = _kicked(4, stabilized=[True, True, True, False], window_max_com_x=[0.5] * 4)
    table = table.assign(
        fallen=False, final_case=1, window_max_beta_tilde=0.1, early_max_com_x=0.5, late_max_com_x=0.4
    )
    manifest = {
        "resolved": {
            "stabilization": {"window": 1.0, "com_band": None, "beta_band": 0.2, "settled": 0.001},
            "controller": {"supervisor": {"com_enter_case2": 0.02}},
        }
    }
    md = write_report(_write(tmp_path / "s", table, manifest)).markdown.read_text()
    assert "Paper's criterion 3 of 4 (75.0 %" in md
    section = md[md.index("## The stabilization criterion") : md.index("## Where the model")]
    assert "| stabilization.com_band | 0.02 m (None: the supervisor's com_enter_case2) |" in section
    assert "| stabilization.beta_band | 0.2 rad |" in section and "| stabilization.window | 1 s |" in section
    # The sensitivity table re-applies the rule at other bands beside the column as run: the raw
    # windows (0.5 m) fail every band, the column as written counts 3.
    assert "| as run (stabilized column) | 3 of 4" in section
    assert "| \\|COM_x\\| <= 5 cm, any | 0 of 4" in section
    bare = write_report(_write(tmp_path / "t", table)).markdown.read_text()
    assert "not in this study: the manifest has no resolved `stabilization` table" in bare


def test_muscle_row_is_answered_by_a_muscle_studys_sweeps_from_the_manifest(tmp_path):
    values = [round(v, 3) for v in np.arange(-0.03, 0.0301, 0.01)]
    table = _sweep(values, {v for v in values if -0.02 <= v <= 0.02})
    muscle = {
        "resolved": {"muscles": {"enabled": True}, "controller": {"supervisor": {"com_enter_case2": 0.02}}}
    }
    md = write_report(_write(tmp_path / "m", table, muscle)).markdown.read_text()
    row = _row(md, "| muscle controller, no disturbance |")
    assert "paper's criterion [-2, 2] cm" in row and "reaches Case 1's -2 cm" in row
    assert "| stabilizable initial COM_x, no disturbance | [-5, 9.6] cm | not in this study |" in md
    torque = write_report(_write(tmp_path / "t", table)).markdown.read_text()
    assert _row(torque, "| muscle controller, no disturbance |").endswith("| not in this study |  |  |")
    assert "paper's criterion [-2, 2] cm" in _row(torque, "| stabilizable initial COM_x, no disturbance |")
