"""Falsifying the kick protocol: the search space, the objectives, the CMA-ES search, the kind, the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logbalance.analysis.failure_margin import margin_scales, smallest_impulse_objective, survival_margin
from logbalance.analysis.kick_search import (
    KickBox,
    given_impulse_kicks,
    largest_given_impulse,
    smallest_impulse_kicks,
)
from logbalance.plants.body_params import BodyParams
from logbalance.plants.validity import MARGIN_COLUMNS, ValidityLimits
from logbalance.reports.document import Doc, to_markdown
from logbalance.reports.falsification_report import draws_summary, falsification_report
from logbalance.reports.report import write_report
from logbalance.results.kick_impulse import impulse
from logbalance.results.schema import comparable
from logbalance.results.study_files import Study, load_study
from logbalance.studies.executors import SerialExecutor
from logbalance.studies.falsification_params import Falsification
from logbalance.studies.falsification_search import VERDICT_COLUMNS, run_search
from logbalance.studies.falsification_study import run_falsification_chunk
from logbalance.studies.runner import run_study
from logbalance.studies.spec import SpecError, load_spec, parse_spec
from logbalance.systems.loop.simulation import BatchSimulator

STUDIES = Path(__file__).resolve().parents[1] / "studies"
TINY = STUDIES / "falsification_tiny.toml"
#: paper_kicks' bounds on the 1 ms control grid.
BOX = KickBox(
    count=3, window=8.0, duration_low=0.01, duration_high=0.1, force_low=-190.0, force_high=290.0, period=1e-3
)


def _on_grid(t: np.ndarray, period: float) -> bool:
    return bool(np.allclose(t / period, np.rint(t / period), atol=1e-6))


def _check_schedules(kicks: np.ndarray, box: KickBox) -> None:
    """Every kick inside the box: in [0, window), durations and forces in bounds, on the grid, no overlap."""
    start, end, force = kicks[..., 0], kicks[..., 1], kicks[..., 2]
    d = end - start
    assert start.min() >= 0 and end.max() <= box.window + 1e-9
    assert d.min() >= box.duration_low - 1e-9 and d.max() <= box.duration_high + 1e-9
    assert force.min() >= box.force_low - 1e-9 and force.max() <= box.force_high + 1e-9
    assert _on_grid(start, box.period) and _on_grid(end, box.period)
    order = np.argsort(start, axis=1)
    s, e = np.take_along_axis(start, order, axis=1), np.take_along_axis(end, order, axis=1)
    assert (s[:, 1:] >= e[:, :-1] - 1e-9).all()


def test_points_of_the_unit_cube_decode_into_kicks_inside_the_bounds():
    x = np.random.default_rng(0).uniform(size=(2000, BOX.dimension))
    x[:10] = 0.0
    x[10:20] = 1.0  # the corners: the longest kicks packed end to end
    _check_schedules(smallest_impulse_kicks(BOX, x), BOX)
    # The last corner's three longest kicks end exactly at the window.
    assert smallest_impulse_kicks(BOX, x[10:11])[0, :, 1].max() == pytest.approx(8.0)


def test_a_given_impulse_is_split_equally_and_kept_exactly_within_the_force_bounds():
    x = np.random.default_rng(1).uniform(size=(2000, BOX.dimension))
    kicks = given_impulse_kicks(BOX, x, 21.57)
    _check_schedules(kicks, BOX)
    per_kick = np.abs(kicks[..., 2]) * (kicks[..., 1] - kicks[..., 0])
    assert np.allclose(per_kick, 21.57 / 3, rtol=1e-12)
    assert np.allclose(impulse(kicks), 21.57, rtol=1e-12)
    # Both directions are searched; a backward kick is at least 7.19 / 190 s long.
    backward = kicks[..., 2] < 0
    assert 0.3 < backward.mean() < 0.7
    assert (kicks[..., 1] - kicks[..., 0])[backward].min() >= 21.57 / 3 / 190 - 1e-12
    assert largest_given_impulse(BOX) == pytest.approx(3 * 0.1 * 290)
    with pytest.raises(ValueError, match="above the largest"):
        given_impulse_kicks(BOX, x[:1], 88.0)


def _results_row(**overrides) -> dict:
    row = {
        "success": True,
        "fallen": False,
        "window_max_com_x": 0.018,
        "window_max_beta_tilde": 0.01,
        "early_max_com_x": 0.018,
        "late_max_com_x": 0.0,
        **{c: 1e3 for c in MARGIN_COLUMNS},
    }
    row.update(overrides)
    return row


def test_the_survival_margin_is_the_nearest_limit_and_signed_by_the_verdict():
    body, limits = BodyParams(), ValidityLimits()
    scales = margin_scales(body, limits)
    weight = (body.m0 + body.m1 + body.m2) * body.g
    table = pd.DataFrame(
        [
            _results_row(margin_friction=0.05 * weight),  # friction nearest: 0.05
            _results_row(),  # the COM band nearest: (0.02 - 0.018) / 0.02 = 0.1
            _results_row(success=False, valid=False, margin_joint_range=-0.05),  # -0.05 rad / 1 rad
            _results_row(margin_tau1=0.0),  # a saturated torque is not near failing: the COM band, 0.1
            _results_row(success=False, fallen=True, window_max_com_x=np.nan),
            _results_row(success=False),  # not stabilized, every margin positive: 0
        ]
    )
    m = survival_margin(table, scales, com_band=0.02, beta_band=0.15, settled=1e-3)
    assert m == pytest.approx([0.05, 0.1, -0.05, 0.1, -1.0, 0.0])
    # A surviving run pays its margin on top of its impulse; a failing one only its impulse.
    assert smallest_impulse_objective(np.array([5.0, 5.0]), np.array([0.1, -0.2]), 100.0) == pytest.approx(
        [15.0, 5.0]
    )


def _fake_evaluate(threshold: float):
    """A closed loop that fails exactly when the schedule's impulse reaches ``threshold`` [N s]."""

    def evaluate(kicks: np.ndarray) -> pd.DataFrame:
        total = impulse(kicks)
        ok = total < threshold
        return pd.DataFrame(
            {
                "success": ok,
                "valid": ok,
                "stabilized": ok,
                "fallen": ~ok,
                "fall_reason": np.where(ok, "", "diverged"),
                "first_violation": "",
                "margin": (threshold - total) / threshold,
                **{
                    c: np.nan
                    for c in VERDICT_COLUMNS
                    if c.startswith(("margin_", "window_", "early_", "late_"))
                },
            }
        )

    return evaluate


def _fake_margin(rows: pd.DataFrame) -> np.ndarray:
    return rows["margin"].to_numpy(float)


def test_the_search_converges_on_the_failure_edge_of_a_known_loop():
    params = Falsification(population=16, generations=40)
    outcome = run_search(params, BOX, 7, _fake_evaluate(6.0), _fake_margin)
    _check_schedules(
        outcome.trace[[f"kick{k}_{c}" for k in (1, 2, 3) for c in ("t", "t_end", "F_x", "F_y")]]
        .to_numpy()
        .reshape(-1, 3, 4),
        BOX,
    )
    assert (
        (
            (outcome.trace[[f"x{j}" for j in range(9)]] >= 0)
            & (outcome.trace[[f"x{j}" for j in range(9)]] <= 1)
        )
        .all()
        .all()
    )
    assert not outcome.best["success"]
    assert 6.0 <= outcome.best["impulse"] < 6.3  # within 5 % of the true edge
    assert outcome.trace["simulations"].tolist() == list(range(1, len(outcome.trace) + 1))


def test_a_seeded_search_is_reproducible_and_leaves_numpys_global_generator_alone():
    params = Falsification(population=6, generations=3)
    np.random.seed(123)  # noqa: NPY002 (the generator the search must leave alone)
    before = np.random.random()  # noqa: NPY002 (the generator the search must leave alone)
    np.random.seed(123)  # noqa: NPY002 (the generator the search must leave alone)
    a = run_search(params, BOX, 11, _fake_evaluate(20.0), _fake_margin).trace
    after = np.random.random()  # noqa: NPY002 (the generator the search must leave alone)
    b = run_search(params, BOX, 11, _fake_evaluate(20.0), _fake_margin).trace
    c = run_search(params, BOX, 12, _fake_evaluate(20.0), _fake_margin).trace
    pd.testing.assert_frame_equal(a, b)
    assert not np.allclose(a["x0"], c["x0"])
    assert after == before


def test_worst_timing_stops_at_its_first_failing_generation():
    params = Falsification(
        search="worst_timing", impulse=21.57, population=4, generations=5, stop_on_failure=True
    )
    outcome = run_search(params, BOX, 3, _fake_evaluate(10.0), _fake_margin)  # every run fails
    assert outcome.stop == "failure" and outcome.trace["generation"].max() == 0
    assert np.allclose(outcome.trace["impulse"], 21.57)


def test_the_spec_refuses_a_worst_timing_without_its_impulse_and_one_the_bounds_cannot_carry(tmp_path):
    text = TINY.read_text()
    with pytest.raises(SpecError, match=r"falsification\.impulse = None"):
        parse_spec(_toml(text.replace("impulse = 3.0", "")), "tiny.toml")
    with pytest.raises(SpecError, match=r"falsification\.impulse = 30\.0: above"):
        parse_spec(_toml(text.replace("impulse = 3.0", "impulse = 30.0")), "tiny.toml")
    with pytest.raises(SpecError, match=r"falsification\.min_duration = 0\.0105: must be a whole number"):
        parse_spec(_toml(text.replace("min_duration = 0.01 ", "min_duration = 0.0105 ")), "tiny.toml")
    with pytest.raises(SpecError, match=r"\[kicks\]: only a kind = \"simulation\""):
        parse_spec(_toml(text + "\n[kicks]\ncount = 1\n"), "tiny.toml")
    with pytest.raises(SpecError, match=r"\[falsification\]: only a kind = \"falsification\""):
        parse_spec(_toml(text.replace('kind = "falsification"', 'kind = "simulation"')), "tiny.toml")
    # The search's settings are part of the study's identity (a changed population is another study).
    spec = parse_spec(_toml(text), "tiny.toml")
    assert spec.resolved()["falsification"]["population"] == 4
    assert parse_spec(_toml(text.replace("population = 4", "population = 5")), "t.toml").identity() != (
        spec.identity()
    )


def _toml(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


def _interrupt_second_chunk(spec, chunk):
    """The study's chunk function, killed (as Ctrl-C) when it reaches chunk 1."""
    if chunk.index == 1:
        raise KeyboardInterrupt
    return run_falsification_chunk(spec, chunk)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """The tiny study run whole, serially (two searches of 8 runs of 0.3 s)."""
    out = tmp_path_factory.mktemp("tiny")
    run_study(load_spec(TINY), out, executor=SerialExecutor(), progress=False)
    return out


def test_a_killed_study_resumes_to_the_same_trace_and_results(tiny, tmp_path):
    spec = load_spec(TINY)
    with pytest.raises(KeyboardInterrupt):
        run_study(spec, tmp_path, executor=SerialExecutor(), progress=False, task=_interrupt_second_chunk)
    assert not (tmp_path / "results.parquet").exists() and not (tmp_path / "trace.parquet").exists()
    outcome = run_study(spec, tmp_path, executor=SerialExecutor(), progress=False)
    assert outcome.counts["chunks_resumed"] == 1
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "trace.parquet"), pd.read_parquet(tiny / "trace.parquet")
    )
    pd.testing.assert_frame_equal(
        comparable(pd.read_parquet(tmp_path / "results.parquet")),
        comparable(pd.read_parquet(tiny / "results.parquet")),
    )


def test_every_candidate_of_the_study_lies_inside_the_bounds_and_its_margin_agrees_with_its_verdict(tiny):
    trace = pd.read_parquet(tiny / "trace.parquet")
    box = KickBox(
        count=1,
        window=0.2,
        duration_low=0.01,
        duration_high=0.05,
        force_low=-190.0,
        force_high=290.0,
        period=1e-3,
    )
    _check_schedules(
        trace[["kick1_t", "kick1_t_end", "kick1_F_x", "kick1_F_y"]].to_numpy().reshape(-1, 1, 4), box
    )
    assert len(trace) == 2 * 4 * 2
    success = trace["success"].astype(bool)
    assert (trace.loc[success, "survival_margin"] >= 0).all()
    assert (trace.loc[~success, "survival_margin"] <= 0).all()
    results = pd.read_parquet(tiny / "results.parquet")
    assert results["simulations"].tolist() == [8, 8]
    # The trace holds what the margin reads: recomputed from its own columns, it is the one stored.
    spec = load_spec(TINY)
    p = spec.parameter_set(spec.values(0))
    again = survival_margin(
        trace,
        margin_scales(p.body, p.validity),
        com_band=0.02,
        beta_band=0.15,
        settled=p.stabilization.settled,
    )
    assert np.array_equal(again, trace["survival_margin"].to_numpy())


def test_the_reported_failing_kicks_fail_again_when_simulated_afresh(tiny):
    spec = load_spec(TINY)
    results = pd.read_parquet(tiny / "results.parquet")
    failing = results[results["found_failure"].astype(bool)]
    assert len(failing) >= 1
    p = spec.parameter_set(spec.values(0))
    sim = BatchSimulator(
        body=p.body,
        controller=p.controller,
        batch_size=2,
        horizon=p.horizon,
        max_kicks=1,
        criteria=p.criteria,
        validity=p.validity,
        integrator=p.integrator,
        stabilization=p.stabilization,
    )
    kicks = failing[["kick1_t", "kick1_t_end", "kick1_F_x", "kick1_F_y"]].to_numpy().reshape(-1, 1, 4)
    x0 = np.tile(sim.equilibrium.state, (len(kicks), 1))
    again = sim.run(x0, kicks).metrics
    assert not again["success"].any()
    assert again["stabilized"].tolist() == failing["stabilized"].astype(bool).tolist()


def test_the_report_sets_the_search_beside_the_smallest_failing_random_draw(tiny, tmp_path):
    draws = pd.DataFrame(
        {
            "scenario": [0, 1, 2],
            "kick1_t": [1.0, 2.0, 3.0],
            "kick1_t_end": [1.1, 2.1, 3.1],
            "kick1_F_x": [-50.0, 120.0, 200.0],
            "kick1_F_y": 0.0,
            "success": [True, False, False],
            "fallen": [False, True, False],
            "valid": [True, False, True],
            "error": "",
        }
    )
    summary = draws_summary(Study(tmp_path, draws, {}, None))
    assert summary["failing"] == 2 and summary["smallest_failing"] == pytest.approx(12.0)
    assert summary["median_impulse"] == pytest.approx(12.0)
    assert summary["by_mode"] == {
        "fallen": (1, pytest.approx(12.0)),
        "invalid, standing": (0, pytest.approx(np.nan, nan_ok=True)),
        "valid, not stabilized": (1, pytest.approx(20.0)),
    }
    ref = tmp_path / "draws"
    ref.mkdir()
    draws.to_parquet(ref / "results.parquet")
    doc = Doc()
    (tmp_path / "figures").mkdir()
    written = falsification_report(doc, load_study(tiny), tmp_path / "figures", reference=ref)
    text = to_markdown(doc, tmp_path)
    assert [p.suffix for p in written] == [".png", ".svg"]
    assert (
        "The 3 random draws: 2 fail; their median impulse is 12.00 N s, "
        "their smallest failing impulse 12.00 N s" in text
    )
    smallest = (
        pd.read_parquet(tiny / "results.parquet").query("search == 'smallest_impulse'")["impulse"].iloc[0]
    )
    assert smallest < 12.0
    at = int(
        pd.read_parquet(tiny / "results.parquet")
        .query("search == 'smallest_impulse'")["best_simulations"]
        .iloc[0]
    )
    assert (
        f"The search's smallest failing impulse, {smallest:.2f} N s (found at simulation {at} "
        "of the search's 8), is below" in text
    )
    # The whole report of the study: the same sections, through write_report.
    files = write_report(tiny, tmp_path / "report")
    assert "## Search against random draws" in files.markdown.read_text()
