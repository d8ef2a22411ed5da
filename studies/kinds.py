"""Study kinds: the interface every kind implements, and the registry the runner and the spec read.

A kind says what a study computes per scenario. A new kind is one module
with a class that has the members of ``StudyKind`` and one line in
``REGISTRY``; the runner, the manifest and the spec's table checks follow.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Protocol

import pandas as pd

from logbalance.studies.chunk import Chunk, ChunkResult
from logbalance.studies.failure_study import FAILURE_EXPLANATION
from logbalance.studies.falsification_study import FALSIFICATION
from logbalance.studies.recoverable_study import RECOVERABLE_SET
from logbalance.studies.simulation_study import SIMULATION


class StudyKind(Protocol):
    """What a study kind provides to the harness.

    The spec is passed as an argument (a ``studies.spec.StudySpec``), never
    imported, so the spec may import this registry.

    Attributes
    ----------
    name : str
        The spec's ``kind``.
    reads : tuple of str
        The spec tables this kind reads beyond the shared ones; a kind that reads none of them refuses them.
    refuses : mapping of str to str
        Spec tables this kind refuses although others read them, with the reason.
    side_tables : tuple of str
        The tables it writes besides results.parquet (DIR/<name>.parquet).
    simulates : bool
        Whether a scenario integrates the closed loop over the horizon: then
        the spec checks the horizon against the control period and the
        stabilization window, bounds the control periods simulated in all,
        and designs each parameter set's controller before anything runs.
    parameter_table : str or None
        The spec table of this kind's own parameters (a ``studies.spec.SECTIONS``
        name), shown with its defaults in the resolved study; None if it has none.
    """

    name: str
    reads: tuple[str, ...]
    refuses: Mapping[str, str]
    side_tables: tuple[str, ...]
    simulates: bool
    parameter_table: str | None

    def validate(
        self, spec: Any, parameter_sets: list[Any], scenario_values: list[dict[str, Any]]
    ) -> list[str]:
        """What stops the spec from running, one line each naming the file and key.

        Parameters
        ----------
        spec : StudySpec
            The study.
        parameter_sets : list of ParameterSet
            The parameter sets to check.
        scenario_values : list of dict
            Values of the scenario axes to check with each.
        """
        ...

    def run_chunk(self, spec: Any, chunk: Chunk) -> ChunkResult:
        """Run one chunk in a worker; one row per scenario, errors as rows.

        Parameters
        ----------
        spec : StudySpec
            The study.
        chunk : Chunk
            The chunk.
        """
        ...

    def error_result(self, spec: Any, chunk: Chunk, message: str) -> ChunkResult:
        """Error rows for every scenario of a chunk that could not be run.

        Parameters
        ----------
        spec : StudySpec
            The study.
        chunk : Chunk
            The chunk.
        message : str
            Why, one line.
        """
        ...

    def counts(self, table: pd.DataFrame) -> dict[str, Any]:
        """The kind's outcome counts over the assembled results.

        Parameters
        ----------
        table : DataFrame
            The assembled results.
        """
        ...

    def summary(self, counts: dict[str, Any]) -> str:
        """The outcome part of the summary line.

        Parameters
        ----------
        counts : dict
            The study's counts.
        """
        ...


#: Every kind by name; the first is the default.
REGISTRY: Mapping[str, StudyKind] = MappingProxyType(
    {k.name: k for k in (SIMULATION, RECOVERABLE_SET, FAILURE_EXPLANATION, FALSIFICATION)}
)
#: The kinds' names, for the spec's ``kind`` (``studies.spec.KINDS``).
KIND_NAMES = tuple(REGISTRY)
#: The tables each kind reads beyond the shared ones (a study of a kind that does not read one refuses it).
KIND_TABLES: Mapping[str, tuple[str, ...]] = MappingProxyType({k.name: k.reads for k in REGISTRY.values()})


def study_kind(name: str) -> StudyKind:
    """The kind called ``name``.

    Parameters
    ----------
    name : str
        One of ``KIND_NAMES``.
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"kind = {name!r}: must be one of {', '.join(KIND_NAMES)}") from None
