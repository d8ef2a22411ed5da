"""A validated study: its settings, fixed values, grid axes and distributions by key path.

``StudySpec`` is what ``studies.spec.load_spec`` returns and what the runner,
the executors and the workers read: each scenario's values from its index,
the parameter set of its simulator, its initial state and kicks, the resolved
study and the identity hash that the study directory keeps.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any, overload

import numpy as np

from logbalance.analysis.edge_search import EdgeSearch
from logbalance.plants.twin_params import TwinParams
from logbalance.plants.validity import ValidityLimits
from logbalance.studies.kinds import study_kind
from logbalance.studies.scenarios import (
    Distribution,
    Grid,
    InitialCondition,
    KickProtocol,
    draw_index,
    initial_state,
    scenario_values,
)
from logbalance.studies.spec_build import build, rewrite
from logbalance.studies.spec_errors import Problems
from logbalance.studies.spec_tables import (
    PARAMETER_SET_KEYS,
    SECTIONS,
    SENSORIMOTOR_TABLE,
    SIMULATOR_TABLES,
    ParameterSet,
    PlantChoice,
    RecordSettings,
    StudySettings,
    section,
)


@dataclass(frozen=True, eq=False)
class StudySpec:
    """A validated study: fixed values, grid axes and distributions, by key path.

    Picklable (plain dataclasses all the way down), so executors send it to
    workers, which rebuild each scenario from it and its index.

    Attributes
    ----------
    source : str
        The file's name in messages (its path).
    text : str or None
        The document as written, kept for the manifest.
    data : mapping
        The document as TOML parsed it.
    settings : StudySettings
        The top-level keys.
    fixed : mapping
        Values given once, by key path (outside the top level and [record]).
    swept : tuple of Grid or Distribution
        Grid axes and distributions, in the spec's order.
    tables : frozenset of str
        Key paths given as tables.
    record : RecordSettings
        Which trajectories to keep.
    warnings : tuple of str
        What the checks found that lets the study run but spoils some
        scenarios, one line each naming the file and keys.
    """

    source: str
    text: str | None
    data: Mapping[str, Any]
    settings: StudySettings
    fixed: Mapping[str, Any]
    swept: tuple[Grid | Distribution, ...]
    tables: frozenset[str]
    record: RecordSettings
    warnings: tuple[str, ...] = ()

    @property
    def grids(self) -> tuple[Grid, ...]:
        """The grid axes."""
        return tuple(s for s in self.swept if isinstance(s, Grid))

    @property
    def draws(self) -> tuple[Distribution, ...]:
        """The distributions drawn per scenario."""
        return tuple(s for s in self.swept if isinstance(s, Distribution))

    @property
    def n_scenarios(self) -> int:
        """Number of scenarios: the product of the grid sizes times runs."""
        return math.prod(len(g.values) for g in self.grids) * self.settings.runs

    @property
    def max_kicks(self) -> int:
        """Most kicks any scenario has (the simulators' schedule width)."""
        counts = [g.values for g in self.grids if g.path == "kicks.count"]
        return max(counts[0]) if counts else self.fixed.get("kicks.count", KickProtocol.count)

    @property
    def sweeps_parameter_sets(self) -> bool:
        """Whether scenarios differ in what a simulator is built from (else one parameter set serves all)."""
        return any(section(p) in PARAMETER_SET_KEYS for p in self.swept_paths)

    @property
    def swept_paths(self) -> tuple[str, ...]:
        """Key paths of the grid axes and distributions, in the spec's order: the results' value columns."""
        return tuple(s.path for s in self.swept)

    def values(self, index: int) -> dict[str, Any]:
        """Scenario ``index``'s swept and drawn values by key path (plus "replicate").

        Parameters
        ----------
        index : int
            The scenario, 0 <= index < n_scenarios.
        """
        if not 0 <= index < self.n_scenarios:
            raise IndexError(f"scenario {index} of a study of {self.n_scenarios}")
        s = self.settings
        return scenario_values(
            index,
            seed=s.seed,
            runs=s.runs,
            grids=self.grids,
            draws=self.draws,
            common_random_numbers=s.common_random_numbers,
        )

    def draw_index(self, index: int) -> int:
        """The random stream scenario ``index`` draws its kicks and distributions from.

        Parameters
        ----------
        index : int
            The scenario.
        """
        s = self.settings
        return draw_index(index, s.runs, s.common_random_numbers)

    def labels(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The results' value columns of one scenario: preset objects shown by the name they were given as.

        Parameters
        ----------
        values : mapping
            The scenario's values (``values``).
        """
        out = {}
        for s in self.swept:
            value = values[s.path]
            out[s.path] = s.labels[s.values.index(value)] if isinstance(s, Grid) else value
        return out

    def _merged(self, values: Mapping[str, Any]) -> dict[str, Any]:
        merged = dict(self.fixed)
        merged.update({k: v for k, v in values.items() if k != "replicate"})
        return merged

    @overload
    def parameter_set(self, values: Mapping[str, Any], problems: None = None) -> ParameterSet: ...

    @overload
    def parameter_set(self, values: Mapping[str, Any], problems: Problems) -> ParameterSet | None: ...

    def parameter_set(
        self, values: Mapping[str, Any], problems: Problems | None = None
    ) -> ParameterSet | None:
        """The simulator parameters of a scenario with these values.

        Parameters
        ----------
        values : mapping
            The scenario's values (``values``).
        problems : Problems, optional
            None: raise SpecError, naming every bad key, if invalid. Given:
            record every problem there and return None if there was one.
        """
        merged = self._merged(values)
        found = Problems()
        built = {
            name: build(SECTIONS[name], name + ".", merged, set(self.tables), self.source, found)
            for name in SIMULATOR_TABLES
        }
        twin = self._twin(merged, built["validity"], found)
        sensorimotor = None
        if SENSORIMOTOR_TABLE in self.tables:
            table, prefix = SECTIONS[SENSORIMOTOR_TABLE], SENSORIMOTOR_TABLE + "."
            sensorimotor = build(table, prefix, merged, set(self.tables), self.source, found)
        horizon = merged.get("horizon", self.settings.horizon)
        if not (math.isfinite(horizon) and horizon > 0):
            found.add(f"{self.source}: horizon = {horizon!r}: must be > 0")
        if problems is None:
            found.raise_any()
        elif found.lines:
            for line in found.lines:
                problems.add(line)
            return None
        return ParameterSet(horizon=horizon, twin=twin, sensorimotor=sensorimotor, **built)

    def _twin(
        self, merged: Mapping[str, Any], validity: ValidityLimits | None, found: Problems
    ) -> TwinParams | None:
        """The ``[twin]`` table's TwinParams if ``[plant] model = "multibody"``, else None.

        The twin's friction, twin.mu_static and twin.mu_dynamic, where not
        given, is the verdict's validity.mu. A ``[twin]`` table on the reduced
        model is refused (recorded in ``found``), as a table nothing reads.
        """
        tables = set(self.tables)
        plant = build(PlantChoice, "plant.", merged, tables, self.source, found)
        if plant is None:
            return None
        if plant.model == "reduced":
            if "twin" in tables or any(section(k) == "twin" for k in merged):
                found.add(f'{self.source}: [twin]: only a [plant] model = "multibody" study reads it')
            return None
        if validity is not None:
            merged = {"twin.mu_static": validity.mu, "twin.mu_dynamic": validity.mu, **merged}
        return build(TwinParams, "twin.", merged, tables, self.source, found)

    def parameter_set_key(self, values: Mapping[str, Any]) -> tuple:
        """What distinguishes the scenario's parameter set within this study (cheap; no dataclasses built)."""
        return tuple(values[p] for p in self.swept_paths if section(p) in PARAMETER_SET_KEYS)

    def initial_condition(self, values: Mapping[str, Any]) -> InitialCondition:
        """The scenario's initial condition (SpecError naming initial.* if invalid).

        Parameters
        ----------
        values : mapping
            The scenario's values (``values``).
        """
        return build(InitialCondition, "initial.", self._merged(values), set(self.tables), self.source)

    def kick_protocol(self, values: Mapping[str, Any]) -> KickProtocol:
        """The scenario's kicks (SpecError naming kicks.* if invalid).

        Parameters
        ----------
        values : mapping
            The scenario's values (``values``).
        """
        return build(KickProtocol, "kicks.", self._merged(values), set(self.tables), self.source)

    @overload
    def recoverable(self, values: Mapping[str, Any], problems: None = None) -> EdgeSearch: ...

    @overload
    def recoverable(self, values: Mapping[str, Any], problems: Problems) -> EdgeSearch | None: ...

    def recoverable(self, values: Mapping[str, Any], problems: Problems | None = None) -> EdgeSearch | None:
        """The scenario's edge search of a recoverable-set study.

        Parameters
        ----------
        values : mapping
            The scenario's values (``values``).
        problems : Problems, optional
            None: raise SpecError (naming recoverable.*) at the first bad
            field. Given: record every bad field there (None if no search
            can be built).
        """
        tables = set(self.tables)
        return build(EdgeSearch, "recoverable.", self._merged(values), tables, self.source, problems)

    def initial_state(self, values: Mapping[str, Any], p: ParameterSet) -> np.ndarray:
        """The scenario's (6,) initial state; SpecError (naming initial.*) if unreachable or singular.

        Parameters
        ----------
        values : mapping
            The scenario's values (``values``).
        p : ParameterSet
            Its parameter set (the body, the singular margin).
        """
        ic = self.initial_condition(values)
        try:
            return initial_state(ic, p.body, p.criteria.singular_margin)
        except ValueError as err:
            raise rewrite(err, InitialCondition, "initial.", self.source) from None

    def resolved(self) -> dict[str, Any]:
        """The study with every default filled in; swept fields show their grid or distribution."""
        values = {s.path: s.values[0] if isinstance(s, Grid) else s.typical() for s in self.swept}
        p = self.parameter_set(values)
        sections: dict[str, Any] = {name: asdict(getattr(p, name)) for name in SIMULATOR_TABLES}
        if p.twin is not None:  # the reduced model's resolved study (and identity) has neither table
            sections["plant"] = asdict(PlantChoice(model="multibody"))
            sections["twin"] = asdict(p.twin)
        if p.sensorimotor is not None:  # a study without the table keeps its resolved study and identity
            sections[SENSORIMOTOR_TABLE] = asdict(p.sensorimotor)
        sections["initial"] = asdict(self.initial_condition(values))
        sections["kicks"] = asdict(self.kick_protocol(values))
        sections["record"] = asdict(self.record)
        own = study_kind(self.settings.kind).parameter_table
        if own is not None:
            sections[own] = asdict(
                build(SECTIONS[own], own + ".", self._merged(values), set(self.tables), self.source)
            )
        settings = asdict(self.settings)
        for s in self.swept:
            target: dict[str, Any] = settings if s.path == "horizon" else sections
            *parents, leaf = s.path.split(".")
            for key in parents:
                target = target.setdefault(key, {})
            target[leaf] = {"grid": list(s.labels)} if isinstance(s, Grid) else s.as_dict()
        return {
            **settings,
            **sections,
            "scenarios": self.n_scenarios,
            "swept": list(self.swept_paths),
        }

    def identity(self) -> str:
        """A hash of what determines the results: the resolved spec without its chunk size."""
        resolved = self.resolved()
        resolved.pop("chunk_size")
        return hashlib.sha256(json.dumps(resolved, sort_keys=True, default=str).encode()).hexdigest()

    def with_chunk_size(self, chunk_size: int) -> StudySpec:
        """The same study cut into chunks of another size.

        Parameters
        ----------
        chunk_size : int
            Scenarios per chunk, >= 1.
        """
        try:
            settings = replace(self.settings, chunk_size=chunk_size)
        except ValueError as err:
            raise rewrite(err, StudySettings, "", self.source) from None
        return replace(self, settings=settings)
