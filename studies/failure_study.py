"""The failure-explanation study kind: every failed kick run, asked whether a valid recovery existed.

A ``kind = "failure_explanation"`` spec takes the tables of a kick
simulation study (the scenarios, and so the draws, are the simulation kind's:
``studies.simulation_study.run_chunk``) and an ``[explanation]`` table
(``analysis.failure_recovery.FailureRecovery``). Each chunk is simulated
once, every scenario recorded at every control sample; then for each failed
run (not a valid success) the state at the end of the *explained kick* is
taken from its trajectory and ``analysis.failure_recovery.explain_state``
searches for a recovery from it under the limits of the study's own verdict
(``[validity]``: mu, torque limits, joint ranges, the contact on the sole).

The explained kick (``explained_kick``, numbered as the ``kick<k>_`` columns)
is the kick with the latest start before the run's failure time: its first
violation of the verdict, or its fall, whichever came first; for a run that
broke no limit and did not fall (it did not settle), the last kick. Kick 0
is the initial state at t = 0, for a run that failed before any kick.

Results: the simulation kind's columns for every scenario, plus ``failure``
(the first violated limit, "fell: <reason>", or "not_stabilized"; "" for a
valid success), ``explained_kick``, ``during_kick`` (the failure came before
the kick ended), ``kick_end_t`` [s] and the state there (``kick_end_<state>``
[rad, rad/s], ``kick_end_COM_x`` [m], ``kick_end_COM_x_dot`` [m/s]), and the
search's columns (``Explanation.row``: ``recovery`` one of
``failure_recovery.VERDICTS``, "" for a success; the deciding solve's reason
and solver status; the guesses tried; solve time [s]). The side table
``recovery_solves`` holds every solve. The trajectories of ``[record]``
scenarios are kept at the record period, as the simulation kind keeps them.

The spec (``studies.spec.StudySpec``) is taken as an argument: this module
does not import the spec machinery, which imports the kind registry.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from logbalance.analysis.failure_recovery import (
    UNDECIDED,
    VERDICTS,
    FailureRecovery,
    explain_state,
    search_limits,
)
from logbalance.plants.human_on_log import STATE_NAMES
from logbalance.results.schema import ERROR, SCENARIO, conform
from logbalance.studies import simulation_study
from logbalance.studies.chunk import Chunk, ChunkResult, worker_result

#: The side table of every solve.
RECOVERY_SOLVES = "recovery_solves"
#: Stored dtypes of the explanation's columns that are NA on a success's row.
_DTYPES = {
    "explained_kick": "Int64",
    "during_kick": "boolean",
    "recovery_solves": "Int64",
    "recovery_knots": "Int64",
}
#: Columns of the state at the explained kick's end.
KICK_END_COLUMNS = (*(f"kick_end_{n}" for n in STATE_NAMES), "kick_end_COM_x", "kick_end_COM_x_dot")


def failure_time(row: pd.Series) -> float:
    """When a run failed [s]: its first violation or its fall, whichever came first; inf if neither.

    Parameters
    ----------
    row : Series
        A simulation row (``first_violation_time``, ``fall_time`` [s], NaN where none).
    """
    times = [row.get("first_violation_time", math.nan), row.get("fall_time", math.nan)]
    finite = [float(t) for t in times if t is not None and np.isfinite(t)]
    return min(finite, default=math.inf)


def failure_reason(row: pd.Series) -> str:
    """Why a run is no valid success: its first violated limit, "fell: <reason>" or "not_stabilized".

    Parameters
    ----------
    row : Series
        A simulation row that is no success.
    """
    if row.get("first_violation"):
        return str(row["first_violation"])
    if bool(row.get("fallen")):
        return f"fell: {row['fall_reason']}"
    return "not_stabilized"


def explained_kick(row: pd.Series, max_kicks: int, t_fail: float) -> tuple[int, float, float]:
    """(k, start [s], end [s]) of the kick with the latest start before ``t_fail``; (0, 0, 0) if none.

    Parameters
    ----------
    row : Series
        A simulation row with ``kick<k>_t`` and ``kick<k>_t_end`` [s] (NaN where no kick).
    max_kicks : int
        Kicks per scenario in the table.
    t_fail : float
        The run's failure time [s] (``failure_time``); inf: every kick counts.
    """
    best = (0, 0.0, 0.0)
    for k in range(1, max_kicks + 1):
        start, end = float(row[f"kick{k}_t"]), float(row[f"kick{k}_t_end"])
        if np.isfinite(start) and start < t_fail and (best[0] == 0 or start > best[1]):
            best = (k, start, end)
    return best


def state_at(frame: pd.DataFrame, t: float, tol: float) -> pd.Series:
    """The recorded sample at time t [s]; ValueError if none lies within ``tol`` [s].

    Parameters
    ----------
    frame : DataFrame
        A trajectory (``systems.loop.simulation.TRAJECTORY_COLUMNS``).
    t : float
        The time [s].
    tol : float
        Largest admitted distance [s] of the nearest sample.
    """
    i = int(np.argmin(np.abs(frame["t"].to_numpy() - t)))
    if not abs(frame["t"].iat[i] - t) <= tol:
        raise ValueError(f"no recorded sample within {tol} s of t = {t} s")
    return frame.iloc[i]


def at_record_period(frame: pd.DataFrame, period: float | None, control_period: float) -> pd.DataFrame:
    """A trajectory recorded at every control sample, cut to what ``period`` would have recorded.

    The simulator records at every ``round(period / control_period)``-th control
    sample and once more at the horizon (``BatchSimulator.run``).

    Parameters
    ----------
    frame : DataFrame
        Recorded at every control sample, the horizon's sample last.
    period : float or None
        The record period [s]; None: every control sample.
    control_period : float
        The controller's period [s].
    """
    steps = 1 if period is None else max(1, round(period / control_period))
    rows = list(range(0, len(frame) - 1, steps)) + [len(frame) - 1]
    out = frame.iloc[rows].reset_index(drop=True)
    out.attrs = dict(frame.attrs)
    return out


def _explain_row(row: pd.Series, frame: pd.DataFrame, spec: Any, p: Any):
    """The explanation columns of one failed run, and its solves."""
    search = failure_search(spec, spec.values(int(row[SCENARIO])))
    t_fail = failure_time(row)
    k, _, t_end = explained_kick(row, spec.max_kicks, t_fail)
    sample = state_at(frame, t_end, 0.5 * p.controller.control_period)
    x0 = sample[list(STATE_NAMES)].to_numpy(dtype=float)
    out: dict[str, Any] = {
        "failure": failure_reason(row),
        "explained_kick": k,
        "during_kick": bool(t_fail < t_end),
        "kick_end_t": float(sample["t"]),
        **{f"kick_end_{n}": float(sample[n]) for n in STATE_NAMES},
        "kick_end_COM_x": float(sample["COM_x"]),
        "kick_end_COM_x_dot": float(sample["COM_x_dot"]),
    }
    try:
        explanation = explain_state(x0, body=p.body, validity=p.validity, search=search)
    except Exception as err:  # a solver error is a numerical failure, not "no recovery"
        return {**out, "recovery": UNDECIDED, "recovery_reason": f"{type(err).__name__}: {err}"}, []
    solves = [{SCENARIO: int(row[SCENARIO]), **a.row()} for a in explanation.attempts]
    return {**out, **explanation.row()}, solves


def run_failure_chunk(spec: Any, chunk: Chunk) -> ChunkResult:
    """Simulate one chunk as the simulation kind does, then search a recovery for each failed run.

    Parameters
    ----------
    spec : StudySpec
        A ``kind = "failure_explanation"`` study.
    chunk : Chunk
        Scenarios of one parameter set.
    """
    start = time.perf_counter()
    everything = dataclasses.replace(
        spec, record=dataclasses.replace(spec.record, scenarios=chunk.scenarios, period=None)
    )
    simulated = simulation_study.run_chunk(everything, chunk)
    table = simulated.frame
    frames = dict(simulated.trajectories)
    p = spec.parameter_set(spec.values(chunk.scenarios[0]))
    rows, solves = [], []
    for _, row in table.iterrows():
        if row[ERROR] or bool(row["success"]):
            rows.append({"failure": "", "recovery": ""})
            continue
        try:
            explained, attempts = _explain_row(row, frames[int(row[SCENARIO])], spec, p)
        except Exception as err:  # one failed explanation is an error row, not a lost chunk
            rows.append(
                {"failure": failure_reason(row), ERROR: f"explanation failed: {type(err).__name__}: {err}"}
            )
            continue
        rows.append(explained)
        solves += attempts
    extra = pd.DataFrame(rows, index=table.index)
    if ERROR in extra:
        extra[ERROR] = extra[ERROR].fillna("")
        table[ERROR] = table[ERROR].where(table[ERROR] != "", extra.pop(ERROR))
    for name, dtype in _DTYPES.items():
        if name in extra:
            extra[name] = extra[name].astype(dtype)
    table = table.join(extra)
    kept = [
        (s, at_record_period(frames[s], spec.record.period, p.controller.control_period))
        for s in spec.record.scenarios
        if s in frames
    ]
    return worker_result(
        conform(table),
        time.perf_counter() - start,
        trajectories=kept,
        tables={RECOVERY_SOLVES: pd.DataFrame(solves)},
        body=simulated.body,
    )


def failure_search(spec: Any, values: dict[str, Any]) -> FailureRecovery:
    """The scenario's ``[explanation]`` table as a FailureRecovery (the spec's parser checked its keys).

    Parameters
    ----------
    spec : StudySpec
        The study.
    values : dict
        The scenario's values (``spec.values``); swept ``explanation.*`` keys among them.
    """
    merged = {**spec.fixed, **values}
    prefix = f"{FailureExplanationKind.parameter_table}."
    return FailureRecovery(**{k[len(prefix) :]: v for k, v in merged.items() if k.startswith(prefix)})


class FailureExplanationKind:
    """Kick runs, each failure searched for a valid recovery (see the module docstring).

    Attributes
    ----------
    name : str
        "failure_explanation".
    reads : tuple of str
        The spec tables it reads: the simulation kind's (shared with it) and ``[explanation]``.
    refuses : mapping of str to str
        Spec tables this kind refuses, with the reason.
    side_tables : tuple of str
        Tables written besides results.parquet: every solve.
    simulates : bool
        True: each scenario integrates the closed loop over the horizon.
    parameter_table : str or None
        "explanation": the recovery search (analysis.failure_recovery.FailureRecovery).
    """

    name = "failure_explanation"
    reads = (*simulation_study.SIMULATION.reads, "explanation")
    refuses = MappingProxyType(
        {"muscles": "optimizes joint torques", "plant": "searches recoveries of the reduced model"}
    )
    side_tables = (RECOVERY_SOLVES,)
    simulates = True
    parameter_table: str | None = "explanation"

    def validate(
        self, spec: Any, parameter_sets: list[Any], scenario_values: list[dict[str, Any]]
    ) -> list[str]:
        """What stops this spec from running, one line each naming the file and key ([] if nothing).

        The simulation kind's checks; the ``[explanation]`` table must build;
        the verdict must have the limits the search keeps (``search_limits``).

        Parameters
        ----------
        spec : StudySpec
            The study.
        parameter_sets : list of ParameterSet
            The parameter sets to check.
        scenario_values : list of dict
            Values of the scenario axes to check with each.
        """
        problems = simulation_study.SIMULATION.validate(spec, parameter_sets, scenario_values)
        margins = set()
        for values in scenario_values:
            try:
                margins.add(failure_search(spec, values).contact_margin)
            except (TypeError, ValueError) as err:
                problems.append(f"{spec.source}: explanation: {err}")
        for p in parameter_sets:
            for margin in margins:
                try:
                    search_limits(p.validity, p.body, margin)
                except ValueError as err:
                    problems.append(f"{spec.source}: {err}")
        return list(dict.fromkeys(problems))

    def run_chunk(self, spec: Any, chunk: Chunk) -> ChunkResult:
        """``run_failure_chunk(spec, chunk)``: see there."""
        return run_failure_chunk(spec, chunk)

    def error_result(self, spec: Any, chunk: Chunk, message: str) -> ChunkResult:
        """The simulation kind's error rows (its inputs kept where they rebuild).

        Parameters
        ----------
        spec : StudySpec
            The study.
        chunk : Chunk
            The chunk that failed.
        message : str
            Why, one line.
        """
        return simulation_study.SIMULATION.error_result(spec, chunk, message)

    def counts(self, table: pd.DataFrame) -> dict[str, Any]:
        """Outcomes: the simulation kind's, and the failures by verdict.

        Parameters
        ----------
        table : DataFrame
            The assembled results.
        """
        verdicts = table["recovery"] if "recovery" in table else pd.Series("", index=table.index)
        found = Counter(v for v in verdicts.fillna("") if v)
        return {
            **simulation_study.SIMULATION.counts(table),
            "explained": {v: int(found.get(v, 0)) for v in VERDICTS},
        }

    def summary(self, counts: dict[str, Any]) -> str:
        """The outcome part of the run's summary line.

        Parameters
        ----------
        counts : dict
            The study's counts (``counts`` and ``errors``).
        """
        e = counts["explained"]
        split = ", ".join(f"{v.replace('_', ' ')} {e[v]}" for v in VERDICTS)
        return f"{simulation_study.SIMULATION.summary(counts)[:-1]}; failures: {split}."


#: The failure-explanation kind.
FAILURE_EXPLANATION = FailureExplanationKind()
