"""The recoverable-set study kind: one edge search per scenario, run by the harness like any other.

A spec with ``kind = "recoverable_set"`` maps its ``[recoverable]`` table onto
``analysis.edge_search.EdgeSearch``; its grid axes (the side, the torque
limits, any ``[body]`` field) give the scenarios, and each scenario is one
bisection (``analysis.recoverable_set.find_edge``) for the rigid-lean family
of the IC sweep, under the spec's joint ranges (``[criteria] joint_ranges``)
and friction coefficient (``[validity] mu``). Chunks of one scenario spread
the edges over the workers.

Results: ``results.parquet`` holds one row per edge (the bracket
[recovered, not_found], the solver effort, the edge trajectory's peak
torques); the side table ``solves.parquet`` holds every solve of every
bisection, failures included, so a "not found" can be inspected rather than
taken on trust.

The spec (``studies.spec.StudySpec``) is taken as an argument: this module
does not import the spec machinery, which imports the kind registry.
"""

from __future__ import annotations

import time
from types import MappingProxyType
from typing import Any

import pandas as pd

from logbalance.analysis.recoverable_set import GUESSES, find_edge
from logbalance.plants.human_limits import JointRanges
from logbalance.plants.validation import InputError
from logbalance.results.schema import CHUNK, ERROR, SCENARIO, conform
from logbalance.studies.chunk import Chunk, ChunkResult, labelled_error_result, worker_result

#: The side table of every solve.
SOLVES = "solves"


def run_recoverable_chunk(spec: Any, chunk: Chunk) -> ChunkResult:
    """One edge search per scenario of the chunk: its summary row, and every solve as a side table.

    Parameters
    ----------
    spec : StudySpec
        A ``kind = "recoverable_set"`` study.
    chunk : Chunk
        Its scenarios to search.
    """
    start = time.perf_counter()
    rows, solves = [], []
    for scenario in chunk.scenarios:
        values = spec.values(scenario)
        head = {SCENARIO: scenario, CHUNK: chunk.index, **spec.labels(values)}
        try:
            p = spec.parameter_set(values)
            edge = find_edge(
                search=spec.recoverable(values),
                body=p.body,
                ranges=p.criteria.joint_ranges or JointRanges(),
                mu=p.validity.mu,
                guesses=GUESSES,
            )
        except Exception as err:  # one failed search is an error row, not a lost chunk
            rows.append({**head, ERROR: f"{type(err).__name__}: {err}"})
            continue
        rows.append({**head, **edge.row(), ERROR: ""})
        solves += [{SCENARIO: scenario, **row} for row in edge.rows()]
    return worker_result(
        conform(pd.DataFrame(rows)), time.perf_counter() - start, tables={SOLVES: pd.DataFrame(solves)}
    )


class RecoverableSetKind:
    """Edges of the recoverable set: one bisection per scenario (see the module docstring).

    Attributes
    ----------
    name : str
        "recoverable_set".
    reads : tuple of str
        The spec tables only this kind reads.
    refuses : mapping of str to str
        Spec tables this kind refuses, with the reason.
    side_tables : tuple of str
        Tables written besides results.parquet: every solve.
    simulates : bool
        False: each scenario is an edge search of trajectory optimizations, no closed loop.
    parameter_table : str or None
        "recoverable": the edge search (analysis.edge_search.EdgeSearch).
    """

    name = "recoverable_set"
    reads = ("recoverable",)
    refuses = MappingProxyType({"muscles": "optimizes joint torques"})
    side_tables = (SOLVES,)
    simulates = False
    parameter_table: str | None = "recoverable"

    def validate(
        self, spec: Any, parameter_sets: list[Any], scenario_values: list[dict[str, Any]]
    ) -> list[str]:
        """What stops this spec from running, one line each naming the file and key ([] if nothing).

        Every edge search is built (an invalid one is the spec's own error,
        its lines collected here), and every parameter set must have joint
        ranges: without them an optimizer recovers by swinging the torso
        through whole turns.

        Parameters
        ----------
        spec : StudySpec
            The study.
        parameter_sets : list of ParameterSet
            The parameter sets to check.
        scenario_values : list of dict
            Values of the scenario axes to check.
        """
        problems = []
        for values in scenario_values:
            try:
                spec.recoverable(values)
            except InputError as err:  # the spec's error, naming file and key
                problems += str(err).splitlines()
        if any(p.criteria.joint_ranges is None for p in parameter_sets):
            problems.append(
                f'{spec.source}: criteria.joint_ranges = "none": a recoverable-set study needs joint ranges '
                "(without them an optimizer recovers by swinging the torso through whole turns)"
            )
        return list(dict.fromkeys(problems))

    def run_chunk(self, spec: Any, chunk: Chunk) -> ChunkResult:
        """``run_recoverable_chunk(spec, chunk)``: see there."""
        return run_recoverable_chunk(spec, chunk)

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
        """Outcomes: the edges bracketed (a recovered lean found, on a row without error).

        Parameters
        ----------
        table : DataFrame
            The assembled results.
        """
        error = table[ERROR] != ""
        recovered = table["recovered"] if "recovered" in table else pd.Series(float("nan"), index=table.index)
        return {"edges_found": int((recovered.notna() & ~error).sum())}

    def summary(self, counts: dict[str, Any]) -> str:
        """The outcome part of the run's summary line.

        Parameters
        ----------
        counts : dict
            The study's counts (``counts`` and ``errors``).
        """
        return f"{counts['edges_found']} edges bracketed, {counts['errors']} errors."


#: The recoverable-set kind.
RECOVERABLE_SET = RecoverableSetKind()
