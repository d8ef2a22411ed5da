"""Study kinds and paired draws: the recoverable set run by the harness, common random numbers,
the torque-limit presets, and the tables a kind refuses."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from logbalance.cli import main
from logbalance.plants.human_limits import HUMAN
from logbalance.studies.executors import SerialExecutor
from logbalance.studies.runner import run_study
from logbalance.studies.spec import SpecError, load_spec

STUDIES = Path(__file__).resolve().parents[1] / "studies"

#: Two small forward edge searches whose bracket is recovered at both ends: two quick solves each.
TINY_RECOVERABLE = """\
kind = "recoverable_set"
seed = 0
chunk_size = 1

[recoverable]
side = "positive"
limits = ["human", "human_2x"]
knots = 41
inner = 0.005
outer = 0.01
tol = 0.01
"""

PAIRED = """\
seed = 3
runs = 6
horizon = 0.05
chunk_size = 6
common_random_numbers = {crn}

[stabilization]  # inside the short horizon
window = 0.05

[controller]
torque_limits = ["none", "human"]

[kicks]
count = 2
window = 0.05
duration = 0.01
"""


def write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------ the recoverable set


@pytest.fixture(scope="module")
def tiny_recoverable(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("recoverable")
    spec = load_spec(write(tmp, TINY_RECOVERABLE))
    outcome = run_study(spec, tmp / "out", executor=SerialExecutor(), progress=False)
    return tmp / "out", outcome


def test_recoverable_study_writes_one_row_per_edge_and_every_solve(tiny_recoverable):
    out, outcome = tiny_recoverable
    table = pd.read_parquet(out / "results.parquet")
    solves = pd.read_parquet(out / "solves.parquet")
    assert list(table["recoverable.limits"]) == ["human", "human_2x"]
    assert (table["side"] == "positive").all() and (table["error"] == "").all()
    # Both ends of the bracket recovered: the edge lies beyond the outer point.
    np.testing.assert_allclose(table["recovered"], [0.01, 0.01])
    assert table["not_found"].isna().all()
    assert len(solves) == table["solves"].sum() >= 4
    assert set(solves["scenario"]) == {0, 1}
    assert {0.005, 0.01} <= set(solves.loc[solves["found"], "com_x0"].round(6))
    assert table.loc[0, "peak_tau1"] <= HUMAN.tau1_max + 1e-6
    assert table.loc[0, "peak_tau2"] <= HUMAN.tau2_max + 1e-6
    assert outcome.counts["edges_found"] == 2 and outcome.counts["errors"] == 0
    assert "2 edges bracketed" in outcome.summary()


def test_recoverable_study_resumes_without_solving_again(tiny_recoverable, tmp_path):
    out, _ = tiny_recoverable
    spec = load_spec(write(tmp_path, TINY_RECOVERABLE))
    before = (out / "solves.parquet").read_bytes()
    again = run_study(spec, out, executor=SerialExecutor(), progress=False)
    assert again.counts["chunks_run"] == 0
    assert (out / "solves.parquet").read_bytes() == before


def test_a_failing_edge_search_is_an_error_row(tmp_path, monkeypatch):
    import logbalance.studies.recoverable_study as rs

    def broken(**kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(rs, "find_edge", broken)
    spec = load_spec(write(tmp_path, TINY_RECOVERABLE))
    outcome = run_study(spec, tmp_path / "out", executor=SerialExecutor(), progress=False)
    table = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert (table["error"] == "RuntimeError: solver exploded").all()
    assert outcome.counts["errors"] == 2


RECOVERABLE_BAD = [
    ('[recoverable]\nside = "up"\n', "recoverable.side = 'up': must be one of negative, positive"),
    ("[recoverable]\ninner = 0.3\nouter = 0.1\n", "recoverable.inner = 0.3: must be below outer = 0.1"),
    ('[recoverable]\nlimits = "superhuman"\n', "recoverable.limits = 'superhuman': must be a table"),
    ("[recoverable]\nknots = 2\n", "recoverable.knots = 2: must be >= 3"),
    ('[criteria]\njoint_ranges = "none"\n', 'criteria.joint_ranges = "none": a recoverable-set study needs'),
    ("[kicks]\ncount = 1\n", '[kicks]: only a kind = "simulation" study reads it'),
    ("[muscles]\nenabled = true\n", '[muscles]: a kind = "recoverable_set" study optimizes joint torques'),
]


@pytest.mark.parametrize(("body", "message"), RECOVERABLE_BAD, ids=[m[:40] for _, m in RECOVERABLE_BAD])
def test_bad_recoverable_spec_is_refused_with_key_and_reason(tmp_path, body, message):
    path = write(tmp_path, 'kind = "recoverable_set"\nseed = 0\n' + body)
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert message in str(err.value)


def test_simulation_study_refuses_a_recoverable_table_and_an_unknown_kind(tmp_path):
    with pytest.raises(SpecError, match=r'\[recoverable\]: only a kind = "recoverable_set" study reads it'):
        load_spec(write(tmp_path, "seed = 0\n[recoverable]\nside = 'negative'\n"))
    with pytest.raises(SpecError, match="kind = 'montecarlo': must be one of simulation, recoverable_set"):
        load_spec(write(tmp_path, 'seed = 0\nkind = "montecarlo"\n'))


def test_shipped_recoverable_study_is_the_issue_s_grid():
    spec = load_spec(STUDIES / "recoverable_set.toml")
    assert spec.settings.kind == "recoverable_set" and spec.n_scenarios == 6
    limits = {spec.recoverable(spec.values(i)).limits for i in range(6)}
    assert limits == {HUMAN.scaled(0.5), HUMAN, HUMAN.scaled(2.0)}


# ------------------------------------------------------------------ the kinds' interface


def test_the_registry_holds_each_kind_under_its_name_with_the_tables_only_it_reads():
    from logbalance.studies import spec as spec_module
    from logbalance.studies.kinds import KIND_NAMES, KIND_TABLES, REGISTRY, study_kind

    kinds = ("simulation", "recoverable_set", "failure_explanation", "falsification")
    assert KIND_NAMES == kinds == tuple(spec_module.KINDS)
    assert KIND_TABLES == {
        "simulation": ("initial", "kicks", "record"),
        "recoverable_set": ("recoverable",),
        "failure_explanation": ("initial", "kicks", "record", "explanation"),
        "falsification": ("falsification",),
    }
    assert all(study_kind(name) is REGISTRY[name] and REGISTRY[name].name == name for name in KIND_NAMES)
    assert REGISTRY["recoverable_set"].side_tables == ("solves",) and REGISTRY["simulation"].side_tables == ()
    assert REGISTRY["failure_explanation"].side_tables == ("recovery_solves",)
    assert REGISTRY["falsification"].side_tables == ("trace",)
    with pytest.raises(ValueError, match="kind = 'montecarlo': must be one of simulation, recoverable_set"):
        study_kind("montecarlo")


def test_simulation_kind_lists_every_problem_of_a_parameter_set_in_one_go(tmp_path):
    from dataclasses import replace

    from logbalance.studies.simulation_study import SIMULATION

    spec = load_spec(write(tmp_path, PAIRED.format(crn="false")))
    p = spec.parameter_set(spec.values(0))
    assert SIMULATION.validate(spec, [p], [{}]) == []
    short = replace(p, horizon=0.02, controller=replace(p.controller, control_period=0.02))
    problems = SIMULATION.validate(spec, [short, short], [{}])
    assert len(problems) == 2  # each problem once, although two parameter sets have it
    assert problems[0].startswith(f"{tmp_path / 'x.toml'}: kicks.window = 0.05: must be <= horizon = 0.02")
    assert "kicks.duration = 0.01: must be >= controller.control_period = 0.02" in problems[1]


def test_recoverable_kind_needs_joint_ranges(tmp_path):
    from dataclasses import replace

    from logbalance.studies.recoverable_study import RECOVERABLE_SET

    spec = load_spec(write(tmp_path, TINY_RECOVERABLE))
    p = spec.parameter_set(spec.values(0))
    assert RECOVERABLE_SET.validate(spec, [p], [spec.values(0), spec.values(1)]) == []
    free = replace(p, criteria=replace(p.criteria, joint_ranges=None))
    (problem,) = RECOVERABLE_SET.validate(spec, [p, free], [spec.values(0)])
    assert problem.startswith(f'{tmp_path / "x.toml"}: criteria.joint_ranges = "none": a recoverable-set')


def test_each_kind_counts_its_outcomes_without_the_error_rows():
    from logbalance.studies.kinds import REGISTRY

    table = pd.DataFrame(
        {
            "stabilized": [True, False, False, False, False],
            "fallen": pd.array([False, True, True, None, False], dtype="boolean"),
            "fall_reason": ["", "foot_tilt", "foot_tilt", "error", ""],
            "recovered": [0.01, np.nan, 0.02, 0.03, np.nan],
            "error": ["", "", "", "boom", ""],
        }
    )
    counts = REGISTRY["simulation"].counts(table)
    assert counts == {"stabilized": 1, "fallen": 2, "not_stabilized": 1, "fall_reasons": {"foot_tilt": 2}}
    assert REGISTRY["simulation"].summary({**counts, "errors": 1}) == (
        "1 stabilized, 2 fallen (foot_tilt 2), 1 standing but not stabilized, 1 errors."
    )
    assert REGISTRY["recoverable_set"].counts(table) == {"edges_found": 2}


def test_a_recoverable_chunk_that_could_not_run_is_error_rows_with_its_values(tmp_path):
    from logbalance.studies.chunk import Chunk
    from logbalance.studies.recoverable_study import RECOVERABLE_SET

    spec = load_spec(write(tmp_path, TINY_RECOVERABLE))
    frame = RECOVERABLE_SET.error_result(spec, Chunk(1, (1,), 2), "the worker process died").frame
    assert frame.to_dict("records") == [
        {"scenario": 1, "chunk": 1, "recoverable.limits": "human_2x", "error": "the worker process died"}
    ]


# ------------------------------------------------------------------ paired draws and limit sweeps


@pytest.mark.parametrize("crn", [True, False])
def test_common_random_numbers_give_every_grid_point_the_same_kicks(tmp_path, crn):
    spec = load_spec(write(tmp_path, PAIRED.format(crn=str(crn).lower())))
    outcome = run_study(spec, tmp_path / "out", executor=SerialExecutor(), progress=False)
    assert outcome.counts["errors"] == 0
    table = pd.read_parquet(tmp_path / "out" / "results.parquet")
    kick_columns = [c for c in table.columns if c.startswith("kick")]
    assert kick_columns
    first, second = table.iloc[:6][kick_columns], table.iloc[6:][kick_columns]
    same = np.array_equal(first.to_numpy(dtype=float), second.to_numpy(dtype=float), equal_nan=True)
    assert same is crn
    assert list(table["controller.torque_limits"]) == ["none"] * 6 + ["human"] * 6


def test_paired_kick_study_draws_what_the_unpaired_study_drew():
    """paper_kicks_human's replicate r sees paper_kicks's scenario r (same seed, one grid point there)."""
    from logbalance.studies.scenarios import kick_schedule

    human = load_spec(STUDIES / "paper_kicks_human.toml")
    paper = load_spec(STUDIES / "paper_kicks.toml")
    assert human.settings.seed == paper.settings.seed
    for i in (0, 1, 999):
        want = kick_schedule(paper.kick_protocol(paper.values(i)), paper.settings.seed, paper.draw_index(i))
        for point in range(3):
            j = point * 1000 + i
            got = kick_schedule(
                human.kick_protocol(human.values(j)), human.settings.seed, human.draw_index(j)
            )
            np.testing.assert_array_equal(got, want)


def test_limit_presets_name_the_human_set_and_its_multiples(tmp_path):
    spec = load_spec(STUDIES / "paper_ic_sweep_human.toml")
    limits = {spec.parameter_set(spec.values(i)).validity.torque_limits for i in (0, 221, 442)}
    assert limits == {HUMAN, HUMAN.scaled(2.0), None}
    assert math.isclose(HUMAN.scaled(2.0).tau1_max, 520.0)


def test_cli_runs_a_recoverable_study(tmp_path, capsys):
    text = TINY_RECOVERABLE.replace('limits = ["human", "human_2x"]', 'limits = "human"')
    code = main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "out"), "--executor", "serial"])
    assert code == 0
    assert "1 edges bracketed, 0 errors" in capsys.readouterr().out


# ------------------------------------------------------------------ the report


SWEEP = """\
seed = 0
runs = 1
horizon = 0.05
chunk_size = 22

[stabilization]  # inside the short horizon
window = 0.05

[validity]
torque_limits = ["human", "none"]

[initial]
family = "rigid_lean"
com_x = {start = -0.05, stop = 0.05, step = 0.01}
"""

#: The same IC sweep at three friction coefficients, the body's limits the default (HUMAN).
MU_SWEEP = """\
seed = 0
runs = 1
horizon = 0.05
chunk_size = 33

[stabilization]  # inside the short horizon
window = 0.05

[validity]
mu = [0.4, 0.6, 0.8]

[initial]
family = "rigid_lean"
com_x = {start = -0.05, stop = 0.05, step = 0.01}
"""

#: Edges (side, limits, recovered, not_found [m]) of a fake recoverable set: human [-5, 10] cm,
#: human_2x [-6, 12] cm (the forward edge at the outer point).
EDGES = [
    ("negative", "human", -0.05, -0.055),
    ("positive", "human", 0.10, 0.105),
    ("negative", "human_2x", -0.06, -0.065),
    ("positive", "human_2x", 0.12, float("nan")),
]


def fake_recoverable(
    directory: Path,
    edges: list[tuple] = EDGES,
    mu: list[float] | None = None,
    manifest: dict | None = None,
) -> Path:
    """A recoverable-set results directory: one row per edge, ``mu`` as a validity.mu column if given."""
    table = pd.DataFrame(edges, columns=["side", "recoverable.limits", "recovered", "not_found"])
    if manifest is not None and "recoverable" in manifest.get("resolved", {}):
        table = table.drop(columns="recoverable.limits")  # the limits fixed in the manifest
    table["recoverable.side"] = table["side"]
    if mu is not None:
        table["validity.mu"] = mu
    table["error"] = ""
    directory.mkdir(parents=True)
    table.to_parquet(directory / "results.parquet", index=False)
    if manifest is not None:
        (directory / "manifest.json").write_text(json.dumps(manifest))
    return directory


def test_report_draws_each_ic_sweep_inside_the_recoverable_range_of_its_limits(tmp_path):
    from logbalance.reports.report import write_report

    spec = load_spec(write(tmp_path, SWEEP))
    run_study(spec, tmp_path / "ic", executor=SerialExecutor(), progress=False)
    table = pd.read_parquet(tmp_path / "ic" / "results.parquet")
    com, limits = table["initial.com_x"], table["validity.torque_limits"]
    # Successes: [-3, 3] cm with human limits, [-4, 4] cm without (written in, to test the arithmetic).
    table["success"] = np.where(limits == "human", com.abs() <= 0.0301, com.abs() <= 0.0401)
    table.to_parquet(tmp_path / "ic" / "results.parquet", index=False)
    files = write_report(tmp_path / "ic", recoverable_dir=fake_recoverable(tmp_path / "rs"))
    text = files.markdown.read_text()
    assert "## Inside the physically recoverable set" in text
    assert "| controller's range (valid success) | recoverable range | share (valid success) |" in text
    # human: 6 cm of the 15 cm recoverable interval; none: 8 cm of the widest (human_2x, 18 cm).
    assert (
        "| human | 0.6 | [-3, 3] cm | [-5.00 cm (not found at -5.50), 10.00 cm (not found at 10.50)] | 40 % |"
        in text
    )
    assert (
        "| none | 0.6 | [-4, 4] cm | [-6.00 cm (not found at -6.50), 12.00 cm (outer point)] (limits human_2x"
        in text
    )
    assert "| 44 % |" in text
    # The fake study records no mu: taken at the default, and the report says so.
    assert "Widths of the recoverable intervals: human, mu = 0.6 (assumed): 15 cm;" in text
    assert "a recoverable-set study without a recorded friction coefficient is taken at the default" in text
    assert (tmp_path / "ic" / "figures" / "recoverable_ranges.png").stat().st_size > 5000


@pytest.fixture(scope="module")
def mu_sweep(tmp_path_factory):
    """An IC sweep at mu 0.4, 0.6, 0.8 whose valid successes are written in: [-2, 2], [-3, 3], [-4, 4] cm.

    The paper's criterion (``stabilized``) is set wider everywhere ([-5, 5] cm),
    so a share computed on it instead of on ``success`` would differ.
    """
    tmp = tmp_path_factory.mktemp("mu_sweep")
    spec = load_spec(write(tmp, MU_SWEEP))
    run_study(spec, tmp / "ic", executor=SerialExecutor(), progress=False)
    table = pd.read_parquet(tmp / "ic" / "results.parquet")
    com, mu = table["initial.com_x"].abs(), table["validity.mu"]
    edge = np.select([np.isclose(mu, 0.4), np.isclose(mu, 0.6)], [0.0201, 0.0301], 0.0401)
    table["success"] = com <= edge
    table["stabilized"] = True
    table.to_parquet(tmp / "ic" / "results.parquet", index=False)
    return tmp / "ic"


#: Recoverable edges at the human limits: mu 0.4 [-4, 6] cm (10 cm wide), mu 0.6 [-5, 7] cm (12 cm).
MU_EDGES = [
    ("negative", "human", -0.04, -0.045),
    ("positive", "human", 0.06, 0.065),
    ("negative", "human", -0.05, -0.055),
    ("positive", "human", 0.07, 0.075),
]
#: Each sweep's row when matched with its own mu's range: 4 cm of 10 cm, 6 cm of 12 cm; none at 0.8.
#: (Matched across mu they would read 33 % and 60 %.)
MU_ROWS = (
    "| human | 0.4 | [-2, 2] cm | [-4.00 cm (not found at -4.50), 6.00 cm (not found at 6.50)] | 40 % |",
    "| human | 0.6 | [-3, 3] cm | [-5.00 cm (not found at -5.50), 7.00 cm (not found at 7.50)] | 50 % |",
    "| human | 0.8 | [-4, 4] cm | no recoverable set at mu = 0.8 and these limits | - |",
)


def test_report_gives_each_mu_the_share_of_its_own_mus_recoverable_range(mu_sweep, tmp_path):
    from logbalance.reports.report import write_report

    rs = fake_recoverable(tmp_path / "rs", MU_EDGES, mu=[0.4, 0.4, 0.6, 0.6])
    text = write_report(mu_sweep, tmp_path / "out", recoverable_dir=rs).markdown.read_text()
    for row in MU_ROWS:
        assert row in text
    assert "Widths of the recoverable intervals: human, mu = 0.4: 10 cm; human, mu = 0.6: 12 cm." in text
    assert "(assumed)" not in text


def test_cli_compares_a_mu_sweep_with_several_recoverable_studies(mu_sweep, tmp_path, capsys):
    # One study with mu swept (a column), one with mu and the limits fixed in its manifest.
    swept = fake_recoverable(tmp_path / "rs_mu", MU_EDGES[:2], mu=[0.4, 0.4])
    resolved = {"validity": {"mu": 0.6}, "recoverable": {"limits": asdict(HUMAN)}}
    fixed = fake_recoverable(tmp_path / "rs", MU_EDGES[2:], manifest={"resolved": resolved})
    out = tmp_path / "out"
    argv = ["report", str(mu_sweep), "--out", str(out), "--recoverable", str(swept)]
    assert main([*argv, "--recoverable", str(fixed)]) == 0
    text = (out / "report.md").read_text()
    for row in MU_ROWS:
        assert row in text
    assert f"recoverable-set studies in `{swept}`, `{fixed}`" in text


def test_report_of_a_recoverable_study_lists_its_edges_and_solves(tiny_recoverable):
    from logbalance.reports.report import write_report

    out, _ = tiny_recoverable
    text = write_report(out).markdown.read_text()
    assert text.startswith("# Recoverable-set report")
    assert "| human | 0.6 | positive | 1 cm | - | " in text
    assert "| human_2x | 0.6 | positive | 1 cm | - | " in text
    assert "## Every solve" in text


def test_report_refuses_a_recoverable_dir_that_is_not_one(tmp_path):
    from logbalance.reports.report import write_report

    spec = load_spec(write(tmp_path, SWEEP))
    run_study(spec, tmp_path / "ic", executor=SerialExecutor(), progress=False)
    with pytest.raises(ValueError, match="not a recoverable-set study"):
        write_report(tmp_path / "ic", recoverable_dir=tmp_path / "ic")


def test_cli_refuses_to_record_trajectories_of_a_recoverable_study(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", str(write(tmp_path, TINY_RECOVERABLE)), "--out", str(out), "--record", "2"])
    assert code == 2 and not out.exists()
    assert '--record logs simulated trajectories; a kind = "recoverable_set" study' in capsys.readouterr().err
