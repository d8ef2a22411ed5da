"""The falsification study kind: each scenario one CMA-ES search for kicks that make the controller fail.

A spec with ``kind = "falsification"`` maps its ``[falsification]`` table
onto ``studies.falsification_params.Falsification``: the search (the
smallest failing impulse, or the worst timing of a given impulse), its
CMA-ES settings and the kick protocol whose bounds it searches
(``[falsification.kicks]``, a ``KickProtocol``; the simulation kind's
``[kicks]`` table draws kicks, this one bounds them). Every run starts at
the upright equilibrium and is judged by the study's verdict (``[validity]``,
``[stabilization]``): a run fails when it is not a success, that is
invalid, fallen or not stabilized. Grid axes (e.g. ``falsification.search``)
and ``runs`` (independent restarts, each with its own seed,
``falsification_search.search_seed``) give the scenarios; each search runs
whole inside one chunk, each of its generations one batch of the
simulator, so a killed study resumes at its first unfinished chunk.

Results: ``results.parquet`` holds one row per search: its cost
(``simulations``, ``generations``), why it stopped, whether a candidate
failed, and the best candidate (``falsification_search.best_row``) with its
kicks (``kick<k>_*``), impulse and verdict. The side table ``trace.parquet``
holds every candidate of every generation.

The spec (``studies.spec.StudySpec``) is taken as an argument: this module
does not import the spec machinery, which imports the kind registry.
"""

from __future__ import annotations

import time
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from logbalance.analysis.failure_margin import margin_scales, survival_margin
from logbalance.plants import dynamics
from logbalance.plants.validation import InputError
from logbalance.results.schema import CHUNK, ERROR, SCENARIO, conform
from logbalance.studies.chunk import Chunk, ChunkResult, labelled_error_result, worker_result
from logbalance.studies.falsification_params import Falsification
from logbalance.studies.falsification_search import run_search, search_seed
from logbalance.studies.scenarios import KickProtocol
from logbalance.studies.simulation_study import simulator_for
from logbalance.studies.spec_errors import SpecError

#: The side table of every candidate.
TRACE = "trace"
#: The kind's parameter table.
TABLE = "falsification"


def falsification(spec: Any, values: dict[str, Any]) -> Falsification:
    """The scenario's search (a SpecError naming falsification.* if invalid).

    Built from the spec's values under ``falsification.`` and its nested
    ``falsification.kicks.`` here, not by the spec's builder, which imports the
    kind registry that imports this module.

    Parameters
    ----------
    spec : StudySpec
        The study.
    values : dict
        The scenario's values (``StudySpec.values``).
    """
    merged = {**spec.fixed, **{k: v for k, v in values.items() if k != "replicate"}}
    own = {k.removeprefix(TABLE + "."): v for k, v in merged.items() if k.startswith(TABLE + ".")}
    kicks = {k.removeprefix("kicks."): v for k, v in own.items() if k.startswith("kicks.")}
    top = {k: v for k, v in own.items() if not k.startswith("kicks.")}
    try:
        if kicks:
            top["kicks"] = KickProtocol(**kicks)
        return Falsification(**top)
    except (ValueError, TypeError) as err:
        message = str(err)
        for head, path in (("KickProtocol.", f"{TABLE}.kicks."), ("Falsification.", f"{TABLE}.")):
            message = message.replace(head, path, 1) if message.startswith(head) else message
        raise SpecError(f"{spec.source}: {message}") from None


def bands(p: Any) -> tuple[float, float | None]:
    """(COM band [m], beta band [rad] or None) of a parameter set's stabilization criterion.

    Its bands where given, else the supervisor's thresholds, as the simulator judges stabilization.

    Parameters
    ----------
    p : ParameterSet
        The parameter set.
    """
    s, sup = p.stabilization, p.controller.supervisor
    return (
        sup.com_enter_case2 if s.com_band is None else s.com_band,
        sup.beta_enter_case3 if s.beta_band is None else s.beta_band,
    )


def search_scenario(spec: Any, scenario: int) -> tuple[dict[str, Any], pd.DataFrame]:
    """Run scenario ``scenario``'s search: its results row (without scenario and chunk) and its trace.

    Parameters
    ----------
    spec : StudySpec
        A ``kind = "falsification"`` study.
    scenario : int
        The scenario's id.
    """
    values = spec.values(scenario)
    params = falsification(spec, values)
    p = spec.parameter_set(values)
    box = params.box(p.controller.control_period)
    sim, lock = simulator_for(p, params.population, box.count)
    x0 = np.tile(dynamics.equilibrium(p.body).state, (params.population, 1))
    com_band, beta_band = bands(p)
    scales = margin_scales(p.body, p.validity)

    def evaluate(kicks: np.ndarray) -> pd.DataFrame:
        with lock:
            return sim.run(x0[: len(kicks)], kicks).metrics

    def margin_of(rows: pd.DataFrame) -> np.ndarray:
        return survival_margin(
            rows, scales, com_band=com_band, beta_band=beta_band, settled=p.stabilization.settled
        )

    outcome = run_search(params, box, search_seed(spec.settings.seed, scenario), evaluate, margin_of)
    trace = outcome.trace
    best = outcome.best
    row = {
        "search": params.search,
        "given_impulse": params.impulse if params.search == "worst_timing" else np.nan,
        "simulations": int(len(trace)),
        "generations": int(trace["generation"].max() + 1),
        "stop": outcome.stop,
        "failures": int((~trace["success"].astype(bool)).sum()),
        "found_failure": not bool(best["success"]),
        "best_generation": int(best["generation"]),
        "best_simulations": int(best["simulations"]),
        **{k: best[k] for k in ("objective", "survival_margin", "impulse")},
        **{k: best[k] for k in trace.columns if k.startswith("kick")},
        **{
            k: best[k] for k in ("success", "valid", "stabilized", "fallen", "fall_reason", "first_violation")
        },
    }
    return row, trace


def run_falsification_chunk(spec: Any, chunk: Chunk) -> ChunkResult:
    """One search per scenario of the chunk: its row, and every candidate in the side table ``trace``.

    Parameters
    ----------
    spec : StudySpec
        A ``kind = "falsification"`` study.
    chunk : Chunk
        Its scenarios.
    """
    start = time.perf_counter()
    rows, traces = [], []
    for scenario in chunk.scenarios:
        head = {SCENARIO: scenario, CHUNK: chunk.index, **spec.labels(spec.values(scenario))}
        try:
            row, trace = search_scenario(spec, scenario)
        except Exception as err:  # one failed search is an error row, not a lost chunk
            rows.append({**head, ERROR: f"{type(err).__name__}: {err}"})
            continue
        rows.append({**head, **row, ERROR: ""})
        trace.insert(0, SCENARIO, scenario)
        traces.append(trace)
    tables = {TRACE: pd.concat(traces, ignore_index=True) if traces else pd.DataFrame()}
    return worker_result(conform(pd.DataFrame(rows)), time.perf_counter() - start, tables=tables)


class FalsificationKind:
    """Searches for failing kicks: one CMA-ES search per scenario (see the module docstring).

    Attributes
    ----------
    name : str
        "falsification".
    reads : tuple of str
        The spec tables only this kind reads.
    refuses : mapping of str to str
        Spec tables this kind refuses although others read them, with the reason.
    side_tables : tuple of str
        Tables written besides results.parquet: every candidate.
    simulates : bool
        True: each candidate integrates the closed loop over the horizon.
    parameter_table : str or None
        "falsification": the search (studies.falsification_params.Falsification).
    """

    name = "falsification"
    reads = (TABLE,)
    refuses = MappingProxyType({"muscles": "searches the torque controller's kicks"})
    side_tables = (TRACE,)
    simulates = True
    parameter_table: str | None = TABLE

    def validate(
        self, spec: Any, parameter_sets: list[Any], scenario_values: list[dict[str, Any]]
    ) -> list[str]:
        """What stops this spec from running, one line each naming the file and key ([] if nothing).

        Every search is built and its bounds put on each parameter set's control
        grid: the kicks inside the horizon, their durations whole control periods,
        a given impulse within what the bounds carry.

        Parameters
        ----------
        spec : StudySpec
            The study.
        parameter_sets : list of ParameterSet
            The parameter sets to check.
        scenario_values : list of dict
            Values of the scenario axes to check with each.
        """
        source, problems = spec.source, []
        for values in scenario_values:
            try:
                params = falsification(spec, values)
            except InputError as err:  # the spec's error, naming file and key
                problems += str(err).splitlines()
                continue
            for p in parameter_sets:
                try:
                    params.box(p.controller.control_period)
                except ValueError as err:
                    problems.append(f"{source}: {TABLE}.{str(err).removeprefix('Falsification.')}")
                if params.kicks.window > p.horizon + 1e-12:
                    problems.append(
                        f"{source}: {TABLE}.kicks.window = {params.kicks.window!r}: must be <= horizon = "
                        f"{p.horizon!r} (a kick after the horizon never acts)"
                    )
        return list(dict.fromkeys(problems))

    def run_chunk(self, spec: Any, chunk: Chunk) -> ChunkResult:
        """``run_falsification_chunk(spec, chunk)``: see there."""
        return run_falsification_chunk(spec, chunk)

    def error_result(self, spec: Any, chunk: Chunk, message: str) -> ChunkResult:
        """Error rows (scenario, chunk, swept values, the message) for a chunk that could not be run.

        Parameters
        ----------
        spec : StudySpec
            The study.
        chunk : Chunk
            The chunk that failed.
        message : str
            Why, one line.
        """
        return labelled_error_result(spec, chunk, message)

    def counts(self, table: pd.DataFrame) -> dict[str, Any]:
        """Outcomes: searches that found a failing run, and the simulations they cost.

        Parameters
        ----------
        table : DataFrame
            The assembled results.
        """
        ok = table[ERROR] == ""
        found = table["found_failure"] if "found_failure" in table else pd.Series(False, index=table.index)
        simulations = table["simulations"] if "simulations" in table else pd.Series(0, index=table.index)
        return {
            "searches_failing": int((found.fillna(False).astype(bool) & ok).sum()),
            "simulations": int(simulations[ok].fillna(0).sum()),
        }

    def summary(self, counts: dict[str, Any]) -> str:
        """The outcome part of the run's summary line.

        Parameters
        ----------
        counts : dict
            The study's counts (``counts`` and ``errors``).
        """
        return (
            f"{counts['searches_failing']} searches found a failing run, in {counts['simulations']} "
            f"simulations; {counts['errors']} errors."
        )


#: The falsification kind.
FALSIFICATION = FalsificationKind()
