"""The twin as a study option and the cross-check report.

``[plant] model = "multibody"`` with an optional ``[twin]`` table (TwinParams
field for field) runs a study's closed loops on the MultibodyPlant twin; the
results then carry the monitor's measured contact events
(``results.schema.OPTIONAL_COLUMNS``), a reduced-model study none.
``reports.twin_crosscheck`` pairs two such directories and counts the
agreement matrix.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pandas as pd
import pytest

from logbalance.cli import main
from logbalance.reports.twin_crosscheck import (
    REDUCED_CLASSES,
    TWIN_CLASSES,
    CrosscheckError,
    agreement,
    load_pair,
    render,
)
from logbalance.results.schema import OPTIONAL_COLUMNS
from logbalance.studies.executors import SerialExecutor
from logbalance.studies.runner import run_study
from logbalance.studies.spec import SpecError, parse_spec

SMALL = """
seed = 3
runs = 2
horizon = 0.3
chunk_size = 2
[stabilization]
window = 0.2
[initial]
family = "rigid_lean"
com_x = 0.01
[kicks]
count = 0
"""


def _spec(extra: str, source: str = "x.toml"):
    return parse_spec(tomllib.loads(SMALL + extra), source)


def _refusal(extra: str) -> str:
    with pytest.raises(SpecError) as err:
        _spec(extra)
    return str(err.value)


def test_a_bad_twin_or_plant_key_is_refused_naming_the_file_and_key():
    multibody = '[plant]\nmodel = "multibody"\n'
    assert "x.toml: twin.foot_masss: unknown key" in _refusal(multibody + "[twin]\nfoot_masss = 0.1\n")
    assert "x.toml: twin.foot_mass = 'heavy': must be a real number" in _refusal(
        multibody + '[twin]\nfoot_mass = "heavy"\n'
    )
    assert "x.toml: twin.contact_stiffness = -1.0" in _refusal(multibody + "[twin]\ncontact_stiffness = -1\n")
    assert "x.toml: plant.model = 'rigid': must be one of reduced, multibody" in _refusal(
        '[plant]\nmodel = "rigid"\n'
    )
    assert 'x.toml: [twin]: only a [plant] model = "multibody" study reads it' in _refusal(
        "[twin]\nfoot_mass = 0.2\n"
    )
    assert "x.toml: twin.time_step = 0.003: must divide controller.control_period" in _refusal(
        multibody + "[twin]\ntime_step = 3e-3\n"
    )


def test_the_twin_takes_the_verdicts_friction_unless_given_and_the_reduced_identity_is_unchanged():
    p = _spec('[plant]\nmodel = "multibody"\n[validity]\nmu = 0.3\n[twin]\nfoot_mass = 0.2\n')
    twin = p.parameter_set(p.values(0)).twin
    assert (twin.mu_static, twin.mu_dynamic, twin.foot_mass) == (0.3, 0.3, 0.2)
    given = _spec('[plant]\nmodel = "multibody"\n[twin]\nmu_static = 0.9\nmu_dynamic = 0.8\n')
    assert given.parameter_set(given.values(0)).twin.mu_dynamic == 0.8
    plain, reduced = _spec(""), _spec('[plant]\nmodel = "reduced"\n')
    assert plain.parameter_set(plain.values(0)).twin is None
    assert reduced.identity() == plain.identity()
    assert _spec('[plant]\nmodel = "multibody"\n').identity() != plain.identity()


def test_the_reduced_table_has_no_twin_columns_and_the_twin_table_has_them(tmp_path):
    tables = {}
    for model in ("reduced", "multibody"):
        spec = _spec(f'[plant]\nmodel = "{model}"\n', f"{model}.toml")
        with SerialExecutor() as executor:
            outcome = run_study(spec, tmp_path / model, executor=executor, progress=False)
        tables[model] = pd.read_parquet(outcome.results)
    reduced, twin = tables["reduced"], tables["multibody"]
    assert not any(c in reduced for c in OPTIONAL_COLUMNS)
    assert all(c in twin for c in OPTIONAL_COLUMNS)
    assert set(twin.columns) == set(reduced.columns) | set(OPTIONAL_COLUMNS)
    # 1 cm lean, 0.3 s: the foot stays on the log and creeps by far less than a millimetre.
    assert (twin["twin_time_without_contact"] == 0).all()
    assert (twin["twin_max_slip"] < 1e-3).all() and (twin["twin_max_slip"] > 0).all()
    assert twin["twin_slip_time"].isna().all()
    # Same start, same controller: after 0.3 s the two plants' COM_x agree within a millimetre.
    assert np.abs(twin["final_COM_x"] - reduced["final_COM_x"]).max() < 1e-3
    pair = load_pair(tmp_path / "reduced", tmp_path / "multibody")
    assert int(agreement(pair).to_numpy().sum()) == 2


def _synthetic(root, name: str, rows: list[dict], twin: bool):
    frame = pd.DataFrame(rows)
    frame["initial_COM_x"] = 0.01 * frame["scenario"]
    frame["kick1_F_x"] = 10.0 * frame["scenario"]
    for column in ("final_theta", "final_alpha", "final_beta", "final_COM_x", "window_max_com_x"):
        frame[column] = 0.001 * frame["scenario"] + (0.0005 if twin else 0.0)
    if twin:
        frame["twin_max_slip"] = 1e-4 * (1 + frame["scenario"])
        frame["twin_slip_time"] = np.where(frame["scenario"] == 5, 2.0, np.nan)
        frame["twin_time_without_contact"] = 0.0
        frame["twin_lift_off_time"] = np.nan
    frame["error"] = frame.pop("error") if "error" in frame else ""
    path = root / name
    path.mkdir()
    frame.to_parquet(path / "results.parquet")
    return path


def _row(i, *, fallen=False, stabilized=True, valid=True, violation="", error=""):
    return dict(
        scenario=i,
        fallen=fallen,
        stabilized=stabilized and not fallen,
        valid=valid,
        success=stabilized and valid and not fallen,
        first_violation=violation,
        fall_reason="hip_flexion" if fallen else "",
        error=error,
    )


def test_the_crosschecks_matrix_counts_add_up_to_the_runs(tmp_path):
    reduced = [
        _row(0),
        _row(1),
        _row(2),
        _row(3, stabilized=False),
        _row(4, valid=False, violation="friction"),
        _row(5, fallen=True, valid=False, violation="tau1"),
        _row(6, error="boom"),
    ]
    twin = [
        _row(0),
        _row(1),
        _row(2, stabilized=False),
        _row(3, fallen=True),
        _row(4),
        _row(5, fallen=True),
        _row(6),
    ]
    a = _synthetic(tmp_path, "reduced", reduced, twin=False)
    b = _synthetic(tmp_path, "twin", twin, twin=True)
    pair = load_pair(a, b)
    matrix = agreement(pair)
    assert list(matrix.index) == list(REDUCED_CLASSES) and list(matrix.columns) == list(TWIN_CLASSES)
    assert pair.errors == 1 and int(matrix.to_numpy().sum()) == len(reduced) - 1
    assert matrix.loc["valid & stabilized"].tolist() == [2, 1, 0]
    assert matrix.loc["valid, not stabilized"].tolist() == [0, 0, 1]
    assert matrix.loc["invalid"].tolist() == [1, 0, 1]
    text = render(pair)
    assert "2 (66.7 %" in text and "runs that slipped (slip event): 1" in text
    out = tmp_path / "crosscheck.md"
    assert main(["compare-plants", str(a), str(b), "--out", str(out)]) == 0
    assert "| valid & stabilized | 2 | 1 | 0 | 3 |" in out.read_text()
    with pytest.raises(CrosscheckError, match="the first study has the twin's columns"):
        load_pair(b, b)
    other = _synthetic(tmp_path, "other", twin, twin=True)
    frame = pd.read_parquet(other / "results.parquet")
    frame.loc[0, "kick1_F_x"] = 99.0
    frame.to_parquet(other / "results.parquet")
    with pytest.raises(CrosscheckError, match="kick1_F_x differs between the studies"):
        load_pair(a, other)
