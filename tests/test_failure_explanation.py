"""The failure-explanation kind: which kick a failure is explained from, the verdict's limits in the search,
the verdicts of the search, a small study with a recoverable and an unrecoverable failure, its resumption,
and the report's split and share.
"""

from __future__ import annotations

import math
import shutil
import tomllib

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from logbalance.analysis.failure_recovery import (
    FOUND,
    NOT_FOUND,
    UNDECIDED,
    VERDICTS,
    FailureRecovery,
    attempt_verdict,
    explain_state,
    search_limits,
)
from logbalance.analysis.recovery_results import RecoveryResult
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import HUMAN, JointRanges
from logbalance.plants.initial_conditions import rigid_lean
from logbalance.plants.validity import ValidityLimits
from logbalance.reports.document import Doc
from logbalance.reports.failure_report import VERDICT_WORDS, failure_section, failure_split, recoverable_share
from logbalance.results.study_files import load_study
from logbalance.studies.executors import SerialExecutor
from logbalance.studies.failure_study import at_record_period, explained_kick, failure_reason, failure_time
from logbalance.studies.runner import run_study
from logbalance.studies.spec import parse_spec
from logbalance.studies.spec_errors import SpecError

#: Two 1 s runs from the equilibrium, one kick each at a fixed force: 60 N leaves the run unsettled by the
#: horizon (a recovery exists from the kick's end); 600 N breaks the friction cone during its kick and
#: leaves the body too fast for any found recovery.
STUDY = """\
name = "t_explained"
kind = "failure_explanation"
seed = 3
runs = 1
horizon = 1.0
chunk_size = 1

[stabilization]
window = 0.5

[kicks]
count = 1
window = 0.5
duration = 0.1
std = 0.0
mean = [60.0, 600.0]

[explanation]
recovery_time = 2.0
knots = 21
"""


def _row(**values: float) -> pd.Series:
    base = {f"kick{k}_{c}": math.nan for k in (1, 2, 3) for c in ("t", "t_end")}
    return pd.Series({**base, "first_violation_time": math.nan, "fall_time": math.nan, **values})


def test_the_explained_kick_is_the_last_to_start_before_the_failure():
    row = _row(kick1_t=2.0, kick1_t_end=2.1, kick2_t=0.5, kick2_t_end=0.6, kick3_t=5.0, kick3_t_end=5.1)
    assert explained_kick(row, 3, 4.0) == (1, 2.0, 2.1)  # kick 3 starts after the failure
    assert explained_kick(row, 3, 2.05) == (1, 2.0, 2.1)  # a failure during kick 1
    assert explained_kick(row, 3, 2.0) == (2, 0.5, 0.6)  # kick 1 starts at the failure, not before it
    assert explained_kick(row, 3, math.inf) == (3, 5.0, 5.1)  # never failed by a limit: the last kick
    assert explained_kick(row, 3, 0.4) == (0, 0.0, 0.0)  # before any kick: the initial state


def test_the_failure_time_is_the_first_violation_or_the_fall():
    assert failure_time(_row(first_violation_time=3.2, fall_time=3.5)) == 3.2
    assert failure_time(_row(fall_time=1.5)) == 1.5
    assert failure_time(_row()) == math.inf
    assert failure_reason(pd.Series({"first_violation": "friction", "fallen": True})) == "friction"
    assert (
        failure_reason(pd.Series({"first_violation": "", "fallen": True, "fall_reason": "com"}))
        == "fell: com"
    )
    assert failure_reason(pd.Series({"first_violation": "", "fallen": False})) == "not_stabilized"


def test_a_full_recording_is_cut_to_the_record_periods_samples():
    # 1 ms samples 0..999 and the horizon's at 1 s: a 10 ms period keeps 0, 10, ..., 990 and the last.
    frame = pd.DataFrame({"t": np.r_[np.arange(1000) * 1e-3, 1.0]})
    cut = at_record_period(frame, 0.01, 1e-3)
    assert len(cut) == 101
    assert cut["t"].iloc[1] == pytest.approx(0.01) and cut["t"].iloc[-2] == pytest.approx(0.99)
    assert cut["t"].iloc[-1] == 1.0
    assert len(at_record_period(frame, None, 1e-3)) == 1001


def test_the_search_keeps_the_verdicts_limits_and_the_contact_on_the_foot():
    body = BodyParams()
    validity = ValidityLimits(mu=0.45)
    limits = search_limits(validity, body, 0.01)
    assert limits.mu == 0.45 and limits.torque_limits is validity.torque_limits
    # The heel edge is at theta = (l0 - toe) / r = -1.0 rad, the singular angle l0 / r = 1.0 rad.
    assert limits.joint_ranges.foot_tilt_max == pytest.approx(0.99)
    assert limits.joint_ranges.hip_flexion_max == validity.joint_ranges.hip_flexion_max
    for bad in (ValidityLimits(torque_limits=None), ValidityLimits(joint_ranges=None)):
        with pytest.raises(ValueError, match="needs both"):
            search_limits(bad, body, 0.01)
    with pytest.raises(ValueError, match="F_n >= 0 only"):
        search_limits(ValidityLimits(min_normal_force=10.0), body, 0.01)


def _attempt(found: bool, status: str, reason: str) -> RecoveryResult:
    empty = np.empty((0, 6))
    return RecoveryResult(
        com_x0=0.0, found=found, reason=reason, solver="SNOPT", status=status, solver_code=0, guess="g",
        horizon=1.0, knots=3, refinements=0, solve_time=1.0, max_defect=0.0, max_violation=0.0,
        worst_constraint="", max_replay_error=0.0, t=np.empty(0), x=empty, u=np.empty((0, 2)),
    )  # fmt: skip


def test_the_report_words_every_verdict_the_search_gives():
    assert tuple(VERDICT_WORDS) == VERDICTS


def test_only_local_infeasibility_counts_as_no_recovery_found():
    assert attempt_verdict(_attempt(True, "kSolutionFound", "recovered")) == FOUND
    assert attempt_verdict(_attempt(False, "kInfeasibleConstraints", "solver: x")) == NOT_FOUND
    assert attempt_verdict(_attempt(False, "kIterationLimit", "solver: y")) == UNDECIDED
    # The solver's success with a trajectory that fails the independent checks is numerical, not "none".
    assert attempt_verdict(_attempt(False, "kSolutionFound", "replay error 1e-3")) == UNDECIDED


def test_a_solve_stopped_by_its_iteration_limit_is_undecided_after_every_guess():
    search = FailureRecovery(recovery_time=1.0, knots=5, iterations=1)
    x0 = rigid_lean(0.01, BodyParams())
    e = explain_state(x0, body=BodyParams(), validity=ValidityLimits(), search=search)
    assert e.verdict == UNDECIDED
    assert (
        [a.guess for a in e.attempts]
        == list(search.guesses)
        == ["linear_equilibrium_torque", "linear_zero_torque"]
    )
    assert e.row()["recovery_solves"] == 2 and e.row()["recovery_status"] == "kIterationLimit"


def test_a_state_outside_the_joint_ranges_has_no_recovery_and_needs_no_solve():
    x = dynamics.equilibrium(BodyParams()).state.copy()
    x[2] = x[1] + JointRanges().hip_extension_max + 0.05  # the hip overextended
    e = explain_state(x, body=BodyParams(), validity=ValidityLimits(), search=FailureRecovery())
    assert e.verdict == NOT_FOUND and len(e.attempts) == 1 and e.attempts[0].solve_time == 0.0
    assert "hip_extension_max" in e.row()["recovery_reason"]


@pytest.fixture(scope="module")
def study_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("explained") / "t_explained"
    spec = parse_spec(tomllib.loads(STUDY), "t_explained.toml", text=STUDY)
    with SerialExecutor() as executor:
        run_study(spec, out, executor=executor, progress=False)
    return spec, out


def test_a_study_explains_a_recoverable_and_an_unrecoverable_failure(study_run):
    _, out = study_run
    d = pd.read_parquet(out / "results.parquet").set_index("kicks.mean")
    assert list(d.index) == [60.0, 600.0] and not d["success"].any()
    soft, hard = d.loc[60.0], d.loc[600.0]
    # 60 N at 0.4-0.5 s: valid but not settled by 1 s; from the kick's end a recovery is found.
    assert soft["failure"] == "not_stabilized" and soft["explained_kick"] == 1 and not soft["during_kick"]
    assert soft["kick_end_t"] == pytest.approx(soft["kick1_t_end"]) == pytest.approx(0.5)
    assert soft["recovery"] == FOUND and soft["recovery_guesses"] == "linear_equilibrium_torque"
    assert abs(soft["recovery_peak_tau1"]) <= HUMAN.upper[0] + 1e-6
    # 600 N: friction broken during the kick; every guess ends locally infeasible.
    assert hard["failure"] == "friction" and hard["during_kick"]
    assert hard["first_violation_time"] < hard["kick1_t_end"]
    assert hard["recovery"] == NOT_FOUND and hard["recovery_status"] == "kInfeasibleConstraints"
    assert hard["recovery_solves"] == 2 and hard["kick_end_COM_x_dot"] > 0.3
    solves = pd.read_parquet(out / "recovery_solves.parquet")
    assert len(solves) == 3 and set(solves["scenario"]) == {0, 1}
    assert d["recovery_solve_time"].to_numpy() == pytest.approx(
        solves.groupby("scenario")["solve_time"].sum().to_numpy()
    )


def test_the_study_simulates_the_same_rows_as_the_simulation_kind(study_run, tmp_path):
    spec, out = study_run
    text = STUDY.replace('kind = "failure_explanation"', 'kind = "simulation"').split("[explanation]")[0]
    plain = parse_spec(tomllib.loads(text), "plain.toml", text=text)
    with SerialExecutor() as executor:
        run_study(plain, tmp_path / "plain", executor=executor, progress=False)
    a = pd.read_parquet(out / "results.parquet")
    b = pd.read_parquet(tmp_path / "plain" / "results.parquet")
    pd.testing.assert_frame_equal(a[b.columns], b, check_exact=True)


def test_a_lost_chunk_is_run_again_to_the_same_rows(study_run, tmp_path):
    spec, out = study_run
    copy = tmp_path / "resumed"
    shutil.copytree(out, copy)
    chunks = sorted((copy / "chunks").glob("chunk_*.parquet"))
    assert len(chunks) == 2
    chunks[1].unlink()  # the 600 N run: its two infeasible solves are the cheaper to repeat
    with SerialExecutor() as executor:
        outcome = run_study(spec, copy, executor=executor, progress=False)
    assert outcome.counts["chunks_resumed"] == 1 and outcome.counts["chunks_run"] == 1
    a, b = pd.read_parquet(out / "results.parquet"), pd.read_parquet(copy / "results.parquet")
    times = [c for c in a.columns if c.endswith("_time") and c.startswith("recovery_")]
    pd.testing.assert_frame_equal(a.drop(columns=times), b.drop(columns=times), check_exact=True)


def _table() -> pd.DataFrame:
    verdicts = [""] * 10 + [FOUND] * 3 + [NOT_FOUND] * 2 + [UNDECIDED]
    return pd.DataFrame({
        "success": [True] * 10 + [False] * 6,
        "recovery": verdicts,
        "failure": [""] * 10 + ["joint_range"] * 2 + ["friction", "joint_range", "friction", "friction"],
        "during_kick": [None] * 10 + [False, False, True, False, True, True],
        "kick_end_COM_x": np.linspace(0, 0.02, 16),
        "kick_end_COM_x_dot": np.linspace(0, 0.2, 16),
        "recovery_solve_time": [math.nan] * 10 + [50.0] * 6,
        "error": [""] * 16,
    })  # fmt: skip


def test_the_share_of_the_recoverable_runs_counts_successes_over_successes_and_found():
    share = recoverable_share(_table())
    assert (share.found.successes, share.found.trials) == (10, 13)
    assert (share.with_undecided.successes, share.with_undecided.trials) == (10, 14)
    assert (share.after_kick.successes, share.after_kick.trials) == (10, 12)  # one found came during a kick
    ci = stats.binomtest(10, 13).proportion_ci(method="wilson")
    assert (share.found.low, share.found.high) == pytest.approx((ci.low, ci.high))
    split = failure_split(_table()).set_index(["failure", "during_kick"])
    assert split.loc[("joint_range", False)].tolist() == [1, 2, 0, 3]
    assert split.loc[("friction", True)].tolist() == [1, 1, 1, 3]


def test_the_report_section_splits_the_failures(study_run):
    _, out = study_run
    doc = Doc()
    failure_section(doc, load_study(out))
    text = "\n".join(str(b) for b in doc.blocks)
    assert "no proof" in text
    tables = [b for b in doc.blocks if b[0] == "table"]
    rows = {tuple(r[:2]): r[2:] for r in tables[0][2]}
    assert rows[("not_stabilized", "after the kick")] == ["1", "0", "1", "0"]
    assert rows[("friction", "during the kick")] == ["1", "1", "0", "0"]
    assert "0 of 1 (0.0 %" in text  # no valid success; the one recoverable failure the controller missed


def test_the_kick_tables_are_shared_with_the_simulation_kind_and_the_search_needs_its_limits():
    parse_spec(tomllib.loads(STUDY), "ok.toml")  # [kicks] is read by both kinds
    with pytest.raises(SpecError, match="needs both"):
        parse_spec(tomllib.loads(STUDY + '[validity]\ntorque_limits = "none"\n'), "x.toml")
    plain = STUDY.replace('kind = "failure_explanation"\n', "")
    with pytest.raises(SpecError, match=r'\[explanation\]: only a kind = "failure_explanation" study'):
        parse_spec(tomllib.loads(plain), "x.toml")
    recoverable = 'seed = 1\nkind = "recoverable_set"\n[kicks]\ncount = 1\n'
    with pytest.raises(SpecError, match=r'\[kicks\]: only a kind = "simulation" study reads it'):
        parse_spec(tomllib.loads(recoverable), "x.toml")
