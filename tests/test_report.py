"""Report statistics, figures and the study report, from synthetic tables and a small real study.

The real study runs the closed loop (BatchSimulator) on a few scenarios with
a 1 s horizon: an initial-COM_x sweep, kicked runs and the flat-ground
baseline, so the report is made from the simulator's own columns; a harness
error row is added by hand, as the runner would write it.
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


def test_criterion_sensitivity_reapplies_the_bands_and_convergence():
    df = _raw(
        window_max_com_x=[0.003, 0.008, 0.015, 0.04, 0.0, 0.004],
        late_max_com_x=[0.002, 0.006, 0.009, 0.02, 0.0, 0.004],
        early_max_com_x=[0.003, 0.004, 0.015, 0.04, 0.0, 0.003],  # run 1 and 5 do not converge
        fallen=[False, False, False, False, True, False],  # run 4 fell: its window columns are zeros
        final_case=[1, 1, 1, 1, 2, 1],
    )
    t = st.criterion_sensitivity(df, com_bands=(0.005, 0.01, 0.05)).set_index("criterion")
    assert t.loc["as run (stabilized column)", "stabilized"] == 6
    assert t.loc["|COM_x| <= 0.5 cm, any", "stabilized"] == 2  # runs 0, 5
    assert t.loc["|COM_x| <= 0.5 cm, converging", "stabilized"] == 1  # run 0
    assert t.loc["|COM_x| <= 1 cm, converging", "stabilized"] == 1
    assert t.loc["|COM_x| <= 5 cm, converging", "stabilized"] == 3  # runs 0, 2, 3
    assert t.loc["|COM_x| <= 5 cm, any", "stabilized"] == 5
    assert (t["n"] == 6).all()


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
    from logbalance.reports.mcap_log import write_mcap
    from logbalance.studies.scenarios import (
        InitialCondition,
        KickProtocol,
        initial_columns,
        initial_state,
        kick_columns,
        kick_schedule,
        stack_kicks,
    )
    from logbalance.systems.flat_ground_baseline import build_flat_ground_controller
    from logbalance.systems.simulation import BatchSimulator, StabilizationCriterion

    directory = tmp_path_factory.mktemp("study")
    horizon, criterion = 1.0, StabilizationCriterion(window=0.5)
    sim = BatchSimulator(body=BODY, batch_size=8, horizon=horizon, stabilization=criterion)
    frames, trajectories = [], []

    coms = np.array([-0.006, -0.004, -0.002, 0.0, 0.002, 0.004, 0.006])
    x0 = np.array([initial_state(InitialCondition(family="rigid_lean", com_x=c), BODY) for c in coms])
    sweep = sim.run(x0, record=[3], record_period=0.01)
    none = np.full((len(coms), 0, 4), np.nan)
    frames.append(
        pd.DataFrame(
            {
                "initial.com_x": coms,
                "controller.kind": "switched",
                **kick_columns(none, 3),
                **initial_columns(x0, BODY),
                "reentry_case1_after_last_kick": np.nan,
            }
        ).join(sweep.metrics)
    )
    trajectories.append(sweep.trajectories[3])

    protocol = KickProtocol(count=3, window=0.5, duration=0.1, mean=0.0, std=40.0)
    kicks = stack_kicks([kick_schedule(protocol, 7, i) for i in range(8)], 3)
    x0 = np.tile(initial_state(InitialCondition(), BODY), (8, 1))
    kicked = sim.run(x0, kicks, record=[0], record_period=0.01)
    frames.append(
        pd.DataFrame(
            {
                "initial.com_x": 0.0,
                "controller.kind": "switched",
                **kick_columns(kicks, 3),
                **initial_columns(x0, BODY),
                "reentry_case1_after_last_kick": _reentry(kicked.metrics, kicks),
            }
        ).join(kicked.metrics)
    )
    trajectories.append(kicked.trajectories[0])

    base = BatchSimulator(
        body=BODY,
        batch_size=1,
        horizon=horizon,
        stabilization=criterion,
        controller_diagram=build_flat_ground_controller(body=BODY, batch_size=1),
    )
    x0 = np.array([initial_state(InitialCondition(family="rigid_lean", com_x=0.005), BODY)])
    frames.append(
        pd.DataFrame(
            {
                "initial.com_x": [0.005],
                "controller.kind": "flat_ground",
                **kick_columns(none[:1], 3),
                **initial_columns(x0, BODY),
                "reentry_case1_after_last_kick": np.nan,
            }
        ).join(base.run(x0).metrics)
    )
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
        "flat-ground posture controller",
        "stabilizable initial COM_x",
        "867 of 1000 (86.7 %)",
        "< 1 s every time",
        "after 2-3 s",
        '"quite well"',
    ):
        assert row in md and html.escape(row) in page
    # The equilibrium (COM_x = 0) of the sweep stays put: the range is found and contains 0 cm.
    assert re.search(
        r"\| stabilizable initial COM_x, no disturbance \| \[-5, 9\.6\] cm \| \[-?[\d.]+, [\d.]+\] cm", md
    )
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
    manifest = {"spec": {"body": {"mu": 0.9}}, "resolved": {"body": {"mu": 0.5}}}
    assert lookup(manifest, "body.mu") == 0.5
    assert lookup({"spec": {"body": {"r": 0.1}}}, "body.mu") is None


def test_load_study_reads_a_study_without_manifest(tmp_path):
    _raw(scenario=[0, 1]).to_parquet(tmp_path / "results.parquet")
    study = load_study(tmp_path)
    assert study.manifest == {} and study.trajectories is None and len(study.results) == 2
    files = write_report(tmp_path)
    md = files.markdown.read_text()
    assert "no manifest.json" in md
    assert md.count("| not in this study |") == 8  # every row of the paper


@pytest.mark.parametrize("module", ["statistics", "figures", "report"])
def test_every_public_argument_is_documented(module):
    import importlib
    import inspect

    mod = importlib.import_module(f"logbalance.reports.{module}")
    for name, fn in inspect.getmembers(mod, inspect.isfunction):
        if name.startswith("_") or fn.__module__ != mod.__name__:
            continue
        doc = inspect.getdoc(fn) or ""
        assert doc, f"{module}.{name} has no docstring"
        for arg in inspect.signature(fn).parameters:
            assert re.search(rf"\b{arg}\b", doc), f"{module}.{name}: argument {arg!r} undocumented"


def test_report_compares_the_stabilizable_range_with_the_papers(tmp_path):
    values = [round(v, 3) for v in np.arange(-0.08, 0.1201, 0.01)]
    table = _sweep(values, {v for v in values if -0.06 <= v <= 0.08})
    table["scenario"] = np.arange(len(table))
    table.to_parquet(tmp_path / "results.parquet")
    md = write_report(tmp_path).markdown.read_text()
    row = next(line for line in md.splitlines() if line.startswith("| stabilizable initial COM_x"))
    assert "| [-6, 8] cm |" in row
    assert "lower edge between -7 and -6 cm" in row and "upper edge between 8 and 9 cm" in row
    assert "lower edge reaches the paper's -5 cm" in row and "upper edge short of the paper's 9.6 cm" in row
    assert "not in this study: the results table has no column `fallen`" in md


@pytest.mark.parametrize("trials", [1, 3, 7, 28, 1000])
def test_wilson_interval_contains_the_rate_even_at_zero_and_all(trials):
    from logbalance.reports.statistics import wilson_interval

    for k in (0, trials):
        w = wilson_interval(k, trials)
        assert w.low <= k / trials <= w.high
