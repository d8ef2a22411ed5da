"""Study specs: a TOML file mapped field for field onto the parameter dataclasses, and validated.

A spec's top-level keys are those of StudySettings (``seed`` is required);
its tables are the SECTIONS, each field for field the dataclass it names,
nested tables for nested dataclasses::

    name = "radius_vs_kick_mean"
    kind = "simulation"       # or "recoverable_set" (studies.recoverable_study)
    seed = 7                  # every study states its seed
    runs = 200                # replicates per grid point
    horizon = 10.0            # [s]
    chunk_size = 200          # scenarios per chunk (the simulator's batch size)
    common_random_numbers = false  # true: every grid point draws the same kicks (paired)

    [body]                    # BodyParams
    r = [0.08, 0.10, 0.12]    # a list: a grid axis

    [controller]              # ControllerParams
    control_period = 1e-3
    torque_limits = "human"   # a preset (TorqueLimits), or a table, or "none"
    [controller.case1]        # Case1Params
    hip_kp = 1500.0

    [muscles]                 # systems.muscle_controller_params.MuscleControl
    enabled = false           # true: the plant is driven by MuscleActuators

    [initial]                 # scenarios.InitialCondition
    family = "rigid_lean"
    com_x = {dist = "uniform", low = -0.02, high = 0.02}   # a draw per scenario [m]

    [kicks]                   # scenarios.KickProtocol
    count = 3
    mean = {start = 0.0, stop = 100.0, step = 25.0}        # a range: a grid axis [N]

    [record]                  # RecordSettings: trajectories to keep
    scenarios = [0, 1]

A ``kind = "recoverable_set"`` study reads ``[recoverable]``
(recoverable_study.RecoverableSetParams) with ``[body]`` and ``[criteria]``
instead of ``[initial]``, ``[kicks]`` and ``[record]``; a table the study's
kind would ignore is refused.

Any field may be a value, a list (a grid axis), a range table ``{start, stop,
step}`` or ``{start, stop, num}`` (a grid axis, stop included), or, for a real
field, a distribution ``{dist = "normal", mean, std}`` or ``{dist = "uniform",
low, high}`` drawn per scenario. Scenarios are the product of the grid axes,
each point ``runs`` times. An optional field takes "none" for None. TOML has
no null, so "none" is the spelling.

Refused before anything runs, with the file, the key path and the reason: an
unknown key, a wrong type, a value the dataclasses' own validation rejects
(their messages, with the class name replaced by the key path), an unreachable
or singular initial posture, kicks outside the horizon.
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import TorqueLimits
from logbalance.plants.limit_presets import TORQUE_LIMIT_PRESETS
from logbalance.plants.validation import check_choice
from logbalance.plants.validity import ValidityLimits
from logbalance.studies.recoverable_study import RecoverableSetParams
from logbalance.studies.scenarios import (
    DISTRIBUTIONS,
    Distribution,
    Grid,
    InitialCondition,
    KickProtocol,
    draw_index,
    initial_state,
    scenario_values,
)
from logbalance.systems.loop.fall_monitor import FallCriteria
from logbalance.systems.loop.simulation import BatchSimulator, IntegratorParams, StabilizationCriterion
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: The spelling of None for optional fields.
NONE = "none"

#: Named values a spec may give for a dataclass-valued field.
#: The torque-limit sets are ``plants.limit_presets.TORQUE_LIMIT_PRESETS``.
PRESETS: dict[type, dict[str, Any]] = {TorqueLimits: dict(TORQUE_LIMIT_PRESETS)}

#: What a study computes: closed-loop simulations, or edges of the recoverable set
#: (``studies.recoverable_study``, its ``[recoverable]`` table).
KINDS = ("simulation", "recoverable_set")

#: Validate every combination of grid values up to this many; beyond, each axis on its own.
MAX_COMBINATIONS_CHECKED = 4096


class SpecError(ValueError):
    """A spec that cannot run; the message names the file, the key path and the reason."""


@dataclass(frozen=True)
class StudySettings:
    """The top-level keys of a spec.

    Attributes
    ----------
    seed : int
        Seed of every random draw, >= 0 (required: a study states its seed).
    kind : str
        One of KINDS: "simulation" (default) or "recoverable_set".
    name, description : str
        For the manifest and reports.
    runs : int
        Scenarios per grid point, >= 1.
    horizon : float
        Simulated time per scenario [s], > 0; may be swept. Default: BatchSimulator's.
    chunk_size : int
        Scenarios per chunk, >= 1: the unit of work, of resumption and the
        simulator's batch size.
    common_random_numbers : bool
        Draw kicks and distributions per replicate, not per scenario, so
        every grid point sees the same random scenarios (a paired
        comparison; ``scenarios.draw_index``). Default False.
    """

    seed: int
    kind: str = "simulation"
    name: str = ""
    description: str = ""
    runs: int = 1
    horizon: float = inspect.signature(BatchSimulator).parameters["horizon"].default
    chunk_size: int = 100
    common_random_numbers: bool = False

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError(f"StudySettings.seed = {self.seed!r}: must be >= 0")
        check_choice(self, "kind", KINDS)
        if self.runs < 1:
            raise ValueError(f"StudySettings.runs = {self.runs!r}: must be >= 1")
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"StudySettings.horizon = {self.horizon!r}: must be > 0")
        if self.chunk_size < 1:
            raise ValueError(f"StudySettings.chunk_size = {self.chunk_size!r}: must be >= 1")


@dataclass(frozen=True)
class RecordSettings:
    """Which trajectories to keep, as MCAP logs beside the results.

    Attributes
    ----------
    scenarios : tuple of int
        Scenario ids whose trajectories to record.
    period : float or None
        Sampling period [s], > 0; None: every control sample.
    """

    scenarios: tuple[int, ...] = ()
    period: float | None = None

    def __post_init__(self) -> None:
        if any(i < 0 for i in self.scenarios):
            raise ValueError(f"RecordSettings.scenarios = {list(self.scenarios)}: ids must be >= 0")
        if self.period is not None and not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"RecordSettings.period = {self.period!r}: must be > 0")


#: The tables of a spec and the dataclasses they map onto.
SECTIONS: dict[str, type] = {
    "body": BodyParams,
    "controller": ControllerParams,
    "muscles": MuscleControl,
    "criteria": FallCriteria,
    "validity": ValidityLimits,
    "integrator": IntegratorParams,
    "stabilization": StabilizationCriterion,
    "initial": InitialCondition,
    "kicks": KickProtocol,
    "record": RecordSettings,
    "recoverable": RecoverableSetParams,
}

#: What fixes a closed-loop diagram (BatchSimulator's keywords): scenarios that share these share a simulator.
PARAMETER_SET_KEYS = (
    "body",
    "controller",
    "muscles",
    "criteria",
    "validity",
    "integrator",
    "stabilization",
    "horizon",
)


@dataclass(frozen=True)
class ParameterSet:
    """Everything a BatchSimulator is built from but its batch size; hashable, so it keys a cache."""

    body: BodyParams
    controller: ControllerParams
    muscles: MuscleControl
    criteria: FallCriteria
    validity: ValidityLimits
    integrator: IntegratorParams
    stabilization: StabilizationCriterion
    horizon: float


def _section(path: str) -> str:
    return path.split(".", 1)[0]


def _unwrap(tp: Any) -> tuple[Any, bool]:
    """(type, optional) of a field's annotation: X | None gives (X, True)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], len(args) < len(typing.get_args(tp))
    return tp, False


def _type_name(tp: Any) -> str:
    return {float: "a real number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, str(tp)
    )


@dataclass
class _Collected:
    """What flattening a spec's tables gathers, by key path."""

    source: str
    fixed: dict[str, Any] = field(default_factory=dict)
    swept: list[Grid | Distribution] = field(default_factory=list)
    tables: set[str] = field(default_factory=set)

    def error(self, path: str, value: Any, reason: str) -> SpecError:
        return SpecError(f"{self.source}: {path} = {value!r}: {reason}")

    def scalar(self, tp: Any, optional: bool, value: Any, path: str) -> Any:
        if optional and value == NONE:
            return None
        ok = {
            float: isinstance(value, (int, float)) and not isinstance(value, bool),
            int: isinstance(value, int) and not isinstance(value, bool),
            bool: isinstance(value, bool),
            str: isinstance(value, str),
        }.get(tp)
        if ok is None:
            raise SpecError(f"{self.source}: {path}: a field of type {tp} cannot be set from a spec")
        if not ok:
            hint = f' or "{NONE}"' if optional else ""
            raise self.error(path, value, f"must be {_type_name(tp)}{hint}")
        return float(value) if tp is float else value

    def preset(self, tp: type, optional: bool, value: Any, path: str) -> Any:
        names = dict(PRESETS.get(tp, {}))
        if optional:
            names[NONE] = None
        if isinstance(value, str) and value in names:
            return names[value]
        choices = ", ".join(f'"{n}"' for n in names)
        alternatives = f" or one of {choices}" if choices else ""
        raise self.error(path, value, f"must be a table of {tp.__name__} fields{alternatives}")

    def grid_range(self, tp: Any, value: dict, path: str) -> Grid:
        keys = set(value)
        if not (
            {"start", "stop"} <= keys
            and len(keys & {"step", "num"}) == 1
            and keys <= {"start", "stop", "step", "num"}
        ):
            raise self.error(path, value, "a range needs start, stop and one of step or num")
        if tp is not float:
            raise self.error(path, value, f"a range needs a real-valued field, not {_type_name(tp)}")
        start = self.scalar(float, False, value["start"], f"{path}.start")
        stop = self.scalar(float, False, value["stop"], f"{path}.stop")
        if "num" in value:
            num = self.scalar(int, False, value["num"], f"{path}.num")
            if num < 1:
                raise self.error(f"{path}.num", num, "must be >= 1")
            step = (stop - start) / (num - 1) if num > 1 else 0.0
        else:
            step = self.scalar(float, False, value["step"], f"{path}.step")
            if not step > 0 or stop < start:
                raise self.error(f"{path}.step", step, "must be > 0 with stop >= start")
            num = int(math.floor((stop - start) / step + 1e-9)) + 1
        # Rounded far below the step, so the grid holds 0.05 and 0.0, not 0.05000000000000001 and 1e-17.
        digits = 9 - math.floor(math.log10(step)) if step > 0 else 12
        values = tuple(round(start + k * step, digits) for k in range(num))
        return Grid(path, values, values)

    def distribution(self, tp: Any, value: dict, path: str) -> Distribution:
        kind = value["dist"]
        if kind not in DISTRIBUTIONS:
            raise self.error(f"{path}.dist", kind, f"must be one of {', '.join(DISTRIBUTIONS)}")
        if tp is not float:
            raise self.error(path, value, f"a distribution needs a real-valued field, not {_type_name(tp)}")
        names = DISTRIBUTIONS[kind]
        extra = set(value) - {"dist", *names}
        missing = [n for n in names if n not in value]
        if extra or missing:
            raise self.error(path, value, f"a {kind} distribution takes exactly {', '.join(names)}")
        params = tuple((n, self.scalar(float, False, value[n], f"{path}.{n}")) for n in names)
        try:
            return Distribution(path, kind, params)
        except ValueError as err:
            raise SpecError(f"{self.source}: {path}.{err}") from None

    def flatten(self, cls: type, table: Mapping[str, Any], prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        names = [f.name for f in fields(cls)]
        for key, value in table.items():
            path = f"{prefix}{key}"
            if key not in names:
                where = prefix.rstrip(".") or "the top level"
                raise SpecError(
                    f"{self.source}: {path}: unknown key; {where} ({cls.__name__}) takes {', '.join(names)}"
                )
            tp, optional = _unwrap(hints[key])
            if is_dataclass(tp):
                if isinstance(value, dict):
                    self.tables.add(path)
                    self.flatten(tp, value, path + ".")
                elif isinstance(value, list):
                    self._grid(path, value, [self.preset(tp, optional, v, path) for v in value])
                else:
                    self.fixed[path] = self.preset(tp, optional, value, path)
            elif typing.get_origin(tp) is tuple:
                elem = typing.get_args(tp)[0]
                if not isinstance(value, list):
                    raise self.error(path, value, f"must be a list of {_type_name(elem)}s")
                self.fixed[path] = tuple(self.scalar(elem, False, v, path) for v in value)
            elif isinstance(value, list):
                self._grid(path, value, [self.scalar(tp, optional, v, path) for v in value])
            elif isinstance(value, dict):
                if "dist" in value:
                    self.swept.append(self.distribution(tp, value, path))
                elif "start" in value:
                    self.swept.append(self.grid_range(tp, value, path))
                else:
                    raise self.error(
                        path,
                        value,
                        "a table here must be a distribution {dist = ...} or a range {start, stop, step}",
                    )
            else:
                self.fixed[path] = self.scalar(tp, optional, value, path)

    def _grid(self, path: str, written: list, values: list) -> None:
        if not values:
            raise self.error(path, written, "an empty list sweeps nothing")
        # A results column holds one type: values that are not all plain numbers (a preset, "none")
        # are shown as written, as strings.
        plain = all(isinstance(v, (int, float, str, bool)) for v in values)
        labels = values if plain else [str(w) for w in written]
        self.swept.append(Grid(path, tuple(values), tuple(labels)))


def _rewrite(err: Exception, cls: type, prefix: str, source: str) -> SpecError:
    """A dataclass's "Class.field = v: reason" as "source: prefix.field = v: reason"."""
    message = str(err)
    head = f"{cls.__name__}."
    if message.startswith(head):
        return SpecError(f"{source}: {prefix}{message[len(head) :]}")
    return SpecError(f"{source}: {prefix.rstrip('.') or 'spec'}: {message}")


def _build(cls: type, prefix: str, values: Mapping[str, Any], tables: set[str], source: str) -> Any:
    """An instance of cls from the values under key path ``prefix``; the dataclass validates it."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in fields(cls):
        path = prefix + f.name
        tp, _ = _unwrap(hints[f.name])
        if path in values:
            kwargs[f.name] = values[path]
        elif is_dataclass(tp) and path in tables:
            kwargs[f.name] = _build(tp, path + ".", values, tables, source)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise SpecError(f"{source}: {path}: required, and not given")
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as err:
        raise _rewrite(err, cls, prefix, source) from None


def _check_unvalidated(p: ParameterSet, source: str) -> None:
    """Ranges of the fields whose dataclasses do not check them themselves."""
    checks = [
        ("criteria.max_rate", p.criteria.max_rate, p.criteria.max_rate > 0, "must be > 0"),
        (
            "criteria.singular_margin",
            p.criteria.singular_margin,
            p.criteria.singular_margin >= 0,
            "must be >= 0",
        ),
        ("stabilization.window", p.stabilization.window, p.stabilization.window > 0, "must be > 0"),
    ]
    for name in ("com_band", "beta_band"):
        value = getattr(p.stabilization, name)
        checks.append(
            (f"stabilization.{name}", value, value is None or value > 0, f'must be > 0 or "{NONE}"')
        )
    for path, value, ok, reason in checks:
        if not (ok and (value is None or math.isfinite(value))):
            raise SpecError(f"{source}: {path} = {value!r}: {reason}")


@dataclass(frozen=True, eq=False)
class StudySpec:
    """A validated study: fixed values, grid axes and distributions, by key path.

    Picklable (plain dataclasses all the way down), so executors send it to
    workers, which rebuild each scenario from it and its index.
    """

    source: str
    text: str | None
    data: Mapping[str, Any]
    settings: StudySettings
    fixed: Mapping[str, Any]
    swept: tuple[Grid | Distribution, ...]
    tables: frozenset[str]
    record: RecordSettings

    @property
    def grids(self) -> tuple[Grid, ...]:
        return tuple(s for s in self.swept if isinstance(s, Grid))

    @property
    def draws(self) -> tuple[Distribution, ...]:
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
        return any(_section(p) in PARAMETER_SET_KEYS for p in self.swept_paths)

    @property
    def swept_paths(self) -> tuple[str, ...]:
        """Key paths of the grid axes and distributions, in the spec's order: the results' value columns."""
        return tuple(s.path for s in self.swept)

    def values(self, index: int) -> dict[str, Any]:
        """Scenario ``index``'s swept and drawn values by key path (plus "replicate")."""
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
        """The random stream scenario ``index`` draws its kicks and distributions from."""
        s = self.settings
        return draw_index(index, s.runs, s.common_random_numbers)

    def labels(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The results' value columns of one scenario: preset objects shown by the name they were given as."""
        out = {}
        for s in self.swept:
            value = values[s.path]
            out[s.path] = s.labels[s.values.index(value)] if isinstance(s, Grid) else value
        return out

    def _merged(self, values: Mapping[str, Any]) -> dict[str, Any]:
        merged = dict(self.fixed)
        merged.update({k: v for k, v in values.items() if k != "replicate"})
        return merged

    def parameter_set(self, values: Mapping[str, Any]) -> ParameterSet:
        """The simulator parameters of a scenario with these values (SpecError if invalid)."""
        merged = self._merged(values)
        built = {
            name: _build(SECTIONS[name], name + ".", merged, set(self.tables), self.source)
            for name in PARAMETER_SET_KEYS[:-1]
        }
        horizon = merged.get("horizon", self.settings.horizon)
        if not (math.isfinite(horizon) and horizon > 0):
            raise SpecError(f"{self.source}: horizon = {horizon!r}: must be > 0")
        p = ParameterSet(horizon=horizon, **built)
        _check_unvalidated(p, self.source)
        return p

    def parameter_set_key(self, values: Mapping[str, Any]) -> tuple:
        """What distinguishes the scenario's parameter set within this study (cheap; no dataclasses built)."""
        return tuple(values[p] for p in self.swept_paths if _section(p) in PARAMETER_SET_KEYS)

    def initial_condition(self, values: Mapping[str, Any]) -> InitialCondition:
        return _build(InitialCondition, "initial.", self._merged(values), set(self.tables), self.source)

    def kick_protocol(self, values: Mapping[str, Any]) -> KickProtocol:
        return _build(KickProtocol, "kicks.", self._merged(values), set(self.tables), self.source)

    def recoverable(self, values: Mapping[str, Any]) -> RecoverableSetParams:
        """The scenario's edge search of a recoverable-set study."""
        return _build(
            RecoverableSetParams, "recoverable.", self._merged(values), set(self.tables), self.source
        )

    def initial_state(self, values: Mapping[str, Any], p: ParameterSet) -> np.ndarray:
        """The scenario's (6,) initial state; SpecError (naming initial.*) if unreachable or singular."""
        ic = self.initial_condition(values)
        try:
            return initial_state(ic, p.body, p.criteria.singular_margin)
        except ValueError as err:
            raise _rewrite(err, InitialCondition, "initial.", self.source) from None

    def resolved(self) -> dict[str, Any]:
        """The study with every default filled in; swept fields show their grid or distribution."""
        values = {s.path: s.values[0] if isinstance(s, Grid) else s.typical() for s in self.swept}
        p = self.parameter_set(values)
        sections: dict[str, Any] = {name: asdict(getattr(p, name)) for name in PARAMETER_SET_KEYS[:-1]}
        sections["initial"] = asdict(self.initial_condition(values))
        sections["kicks"] = asdict(self.kick_protocol(values))
        sections["record"] = asdict(self.record)
        if self.settings.kind == "recoverable_set":
            sections["recoverable"] = asdict(self.recoverable(values))
        settings = asdict(self.settings)
        for s in self.swept:
            target: dict[str, Any] = settings if s.path == "horizon" else sections
            *parents, leaf = s.path.split(".")
            for key in parents:
                target = target[key]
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
        """The same study cut into chunks of another size."""
        try:
            settings = replace(self.settings, chunk_size=chunk_size)
        except ValueError as err:
            raise _rewrite(err, StudySettings, "", self.source) from None
        return replace(self, settings=settings)


def _combinations(axes: list[Grid | Distribution]) -> list[dict[str, Any]]:
    """Values to validate: every combination of the axes, or each axis alone when there are too many."""
    choices = [s.values if isinstance(s, Grid) else (s.typical(),) for s in axes]
    if math.prod(len(c) for c in choices) <= MAX_COMBINATIONS_CHECKED:
        return [
            dict(zip((s.path for s in axes), combo, strict=True)) for combo in itertools.product(*choices)
        ]
    base = {s.path: c[0] for s, c in zip(axes, choices, strict=True)}
    return [{**base, s.path: v} for s, c in zip(axes, choices, strict=True) for v in c]


#: The tables each kind of study reads; any other table is refused.
_KIND_ONLY = {"simulation": ("initial", "kicks", "record"), "recoverable_set": ("recoverable",)}


def _check_kind(spec: StudySpec) -> None:
    """Refuse a table the study's kind would silently ignore."""
    kind = spec.settings.kind
    for other, names in _KIND_ONLY.items():
        if other == kind:
            continue
        for name in names:
            if name in spec.data:
                raise SpecError(
                    f'{spec.source}: [{name}]: only a kind = "{other}" study reads it, not "{kind}"'
                )
    if kind == "recoverable_set" and "muscles" in spec.data:
        raise SpecError(f'{spec.source}: [muscles]: a kind = "recoverable_set" study optimizes joint torques')


def _validate(spec: StudySpec) -> None:
    """Build every parameter set and initial state the spec can produce (or a sample of each axis)."""
    source = spec.source
    _check_kind(spec)
    pset_axes = [s for s in spec.swept if _section(s.path) in PARAMETER_SET_KEYS]
    scenario_axes = [s for s in spec.swept if _section(s.path) not in PARAMETER_SET_KEYS]
    psets = []
    for values in _combinations(pset_axes):
        p = spec.parameter_set(values)
        try:
            dynamics.equilibrium(p.body)
        except ValueError as err:
            raise SpecError(f"{source}: body: {err}") from None
        psets.append(p)
    scenario_values_ = _combinations(scenario_axes)
    if len(psets) * len(scenario_values_) > MAX_COMBINATIONS_CHECKED:
        psets = psets[:1]
    if spec.settings.kind == "recoverable_set":
        for values in scenario_values_:
            spec.recoverable(values)
        for p in psets:
            if p.criteria.joint_ranges is None:
                raise SpecError(
                    f'{source}: criteria.joint_ranges = "none": a recoverable-set study needs joint ranges '
                    "(without them an optimizer recovers by swinging the torso through whole turns)"
                )
    for p in psets:
        for values in scenario_values_:
            spec.initial_state(values, p)
            kicks = spec.kick_protocol(values)
            if kicks.count and kicks.window > p.horizon + 1e-12:
                raise SpecError(
                    f"{source}: kicks.window = {kicks.window!r}: must be <= horizon = {p.horizon!r} "
                    "(a kick after the horizon never acts)"
                )
            if kicks.count and kicks.duration < p.controller.control_period - 1e-12:
                raise SpecError(
                    f"{source}: kicks.duration = {kicks.duration!r}: must be >= controller.control_period = "
                    f"{p.controller.control_period!r} (kicks act on whole control periods)"
                )
    too_big = [i for i in spec.record.scenarios if i >= spec.n_scenarios]
    if too_big:
        raise SpecError(
            f"{source}: record.scenarios = {too_big}: the study has scenarios 0..{spec.n_scenarios - 1}"
        )


def parse_spec(
    data: Mapping[str, Any], source: str = "<spec>", *, text: str | None = None, chunk_size: int | None = None
) -> StudySpec:
    """Validate a parsed spec (a TOML document as a dict) into a StudySpec, or raise SpecError.

    Parameters
    ----------
    data : mapping
        The document, as tomllib.loads gives it.
    source : str
        Its name in messages, conventionally the file's path.
    text : str, optional
        The document as written, kept for the manifest.
    chunk_size : int, optional
        Overrides the spec's chunk_size.
    """
    out = _Collected(source)
    known = [f.name for f in fields(StudySettings)] + list(SECTIONS)
    for key in data:
        if key not in known:
            raise SpecError(f"{source}: {key}: unknown key; the top level takes {', '.join(known)}")
    top = {k: v for k, v in data.items() if k not in SECTIONS}
    for name in SECTIONS:
        if name in data and not isinstance(data[name], dict):
            raise out.error(name, data[name], f"must be a table ([{name}])")
    out.flatten(StudySettings, top, "")
    for name, cls in SECTIONS.items():
        if name in data:
            out.tables.add(name)
            out.flatten(cls, data[name], name + ".")
    for s in out.swept:
        if _section(s.path) == "record" or (
            s.path in {f.name for f in fields(StudySettings)} and s.path != "horizon"
        ):
            raise SpecError(f"{source}: {s.path}: cannot be swept")
    settings_values = {k: v for k, v in out.fixed.items() if "." not in k}
    if chunk_size is not None:
        settings_values["chunk_size"] = chunk_size
    settings = _build(StudySettings, "", settings_values, out.tables, source)
    record = _build(RecordSettings, "record.", out.fixed, out.tables, source)
    spec = StudySpec(
        source=source,
        text=text,
        data=dict(data),
        settings=settings,
        fixed={k: v for k, v in out.fixed.items() if "." in k and _section(k) != "record"},
        swept=tuple(out.swept),
        tables=frozenset(out.tables),
        record=record,
    )
    _validate(spec)
    return spec


def load_spec(path: str | Path, *, chunk_size: int | None = None) -> StudySpec:
    """Read and validate a TOML study spec (SpecError names the file, the key and the reason)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SpecError(f"{path}: cannot read: {err.strerror or err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    return parse_spec(data, str(path), text=text, chunk_size=chunk_size)
