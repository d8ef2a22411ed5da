"""The recoverable set as a study: one edge search per scenario, run by the harness like any other.

A spec with ``kind = "recoverable_set"`` maps its ``[recoverable]`` table onto
RecoverableSetParams; its grid axes (the side, the torque limits, any
``[body]`` field) give the scenarios, and each scenario is one bisection
(``analysis.recoverable_set.find_edge``) for the rigid-lean family of the IC
sweep, under the spec's joint ranges (``[criteria] joint_ranges``). Chunks of
one scenario spread the edges over the workers.

Results: ``results.parquet`` holds one row per edge (the bracket
[recovered, not_found], the solver effort, the edge trajectory's peak
torques); ``solves.parquet`` holds every solve of every bisection, failures
included, so a "not found" can be inspected rather than taken on trust.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import pandas as pd

from logbalance.analysis.recoverable_set import GUESSES, find_edge
from logbalance.plants.human_limits import HUMAN, JointRanges, TorqueLimits
from logbalance.plants.validation import check_choice, check_fields

if TYPE_CHECKING:  # the runner imports this module; these are for annotations only
    from logbalance.studies.runner import Chunk, ChunkResult
    from logbalance.studies.spec import StudySpec

SIDES = ("negative", "positive")
SOLVERS = ("snopt", "ipopt")


@dataclass(frozen=True)
class RecoverableSetParams:
    """One edge search of the recoverable set (see ``analysis.recoverable_set.find_edge``).

    Attributes
    ----------
    side : str
        "negative" (leaning back, COM_x < 0) or "positive" (forward).
    limits : TorqueLimits
        Torque bounds of every admissible trajectory [N m]; a spec names a
        preset ("human", "human_2x", "human_per_leg") or gives a table.
    recovery_time : float
        Time [s] by which the body must be at rest at the equilibrium, > 0.
    knots : int
        Knots of the first collocation grid, >= 3 (refinement adds more).
    tol : float
        Width [m] of the final bracket, > 0.
    inner, outer : float
        |COM_x(0)| [m] of the bisection's first bracket, 0 < inner < outer.
    solver : str
        "snopt" or "ipopt" (both ship with pydrake).
    iterations : int
        Major iteration limit per solve, >= 1.
    """

    side: str = "positive"
    limits: TorqueLimits = field(default_factory=lambda: HUMAN)
    recovery_time: float = 3.0
    knots: int = 121
    tol: float = 1e-3
    inner: float = 0.01
    outer: float = 0.30
    solver: str = "snopt"
    iterations: int = 300

    def __post_init__(self) -> None:
        check_choice(self, "side", SIDES)
        check_choice(self, "solver", SOLVERS)
        if not isinstance(self.limits, TorqueLimits):
            raise TypeError("RecoverableSetParams.limits must be a TorqueLimits")
        check_fields(self, "recovery_time", "tol", "inner", "outer")
        if self.knots < 3:
            raise ValueError(f"RecoverableSetParams.knots = {self.knots!r}: must be >= 3")
        if self.iterations < 1:
            raise ValueError(f"RecoverableSetParams.iterations = {self.iterations!r}: must be >= 1")
        if self.inner >= self.outer:
            raise ValueError(
                f"RecoverableSetParams.inner = {self.inner!r}: must be below outer = {self.outer!r}"
            )


def run_recoverable_chunk(spec: StudySpec, chunk: Chunk) -> ChunkResult:
    """One edge search per scenario of the chunk: its summary row, and every solve as a side table."""
    from logbalance.studies.runner import ChunkResult, conform

    start = time.perf_counter()
    rows, solves = [], []
    for scenario in chunk.scenarios:
        values = spec.values(scenario)
        head = {"scenario": scenario, "chunk": chunk.index, **spec.labels(values)}
        try:
            p = spec.parameter_set(values)
            rs = spec.recoverable(values)
            edge = find_edge(
                side=rs.side,
                body=p.body,
                limits=rs.limits,
                ranges=p.criteria.joint_ranges or JointRanges(),
                mu=p.validity.mu,
                horizon=rs.recovery_time,
                knots=rs.knots,
                tol=rs.tol,
                inner=rs.inner,
                outer=rs.outer,
                guesses=GUESSES,
                solver=rs.solver,
                iterations=rs.iterations,
            )
        except Exception as err:  # one failed search is an error row, not a lost chunk
            rows.append({**head, "error": f"{type(err).__name__}: {err}"})
            continue
        rows.append({**head, **edge.row(), "error": ""})
        solves += [{"scenario": scenario, **row} for row in edge.rows()]
    return ChunkResult(
        frame=conform(pd.DataFrame(rows)),
        tables={"solves": pd.DataFrame(solves)},
        wall_time=time.perf_counter() - start,
        host=socket.gethostname(),
        pid=os.getpid(),
    )
