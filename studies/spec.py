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

    [muscles]                 # MuscleControl
    enabled = false           # true: the plant is driven by MuscleActuators

    [plant]                   # spec_tables.PlantChoice
    model = "reduced"         # the default; "multibody": the MultibodyPlant twin, whose
                              # [twin] table (TwinParams) is read only then

    [initial]                 # scenarios.InitialCondition
    family = "rigid_lean"
    com_x = {dist = "uniform", low = -0.02, high = 0.02}   # a draw per scenario [m]

    [kicks]                   # scenarios.KickProtocol
    count = 3
    mean = {start = 0.0, stop = 100.0, step = 25.0}        # a range: a grid axis [N]

    [record]                  # RecordSettings: trajectories to keep
    scenarios = [0, 1]

A ``kind = "recoverable_set"`` study reads ``[recoverable]``
(analysis.edge_search.EdgeSearch) with ``[body]`` and ``[criteria]``
instead of ``[initial]``, ``[kicks]`` and ``[record]``; a table the study's
kind would ignore is refused.

Any field may be a value, a list (a grid axis), a range table ``{start, stop,
step}`` or ``{start, stop, num}`` (a grid axis, stop included), or, for a real
field, a distribution ``{dist = "normal", mean, std}`` or ``{dist = "uniform",
low, high}`` drawn per scenario. Scenarios are the product of the grid axes,
each point ``runs`` times. An optional field takes "none" for None. TOML has
no null, so "none" is the spelling.

Refused before anything runs, all in one SpecError with one line per
problem, each naming the file, the key path and the reason: an unknown table
or key, a wrong type, a non-finite number, a value the dataclasses' own
validation rejects (their messages, with the class name replaced by the key
path), a study over the size limits (``studies.spec_bounds``, computed from
the grid sizes without building them), a horizon that is not a whole number
of control periods, a stabilization window or kicks outside the horizon, an
unreachable or singular initial posture, a controller whose gains cannot be
designed (``studies.spec_design``; the line names the parameter set by its
keys that differ from the defaults), a study whose every scenario starts
outside the joint ranges (``studies.spec_ranges``; if only some do, a
warning line, and the study runs).

The tables' dataclasses are in ``studies.spec_tables``, the reading of the
file in ``studies.spec_reader``, the building of dataclasses in
``studies.spec_build`` and the whole-study checks in ``studies.spec_checks``
(with ``studies.spec_design`` and ``studies.spec_ranges``).
"""

from __future__ import annotations

import sys
import tomllib
from collections.abc import Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from logbalance.studies.spec_build import build
from logbalance.studies.spec_checks import validate
from logbalance.studies.spec_errors import SpecError
from logbalance.studies.spec_reader import SpecReader, read_spec_text
from logbalance.studies.spec_tables import (
    KINDS,
    NONE,
    PARAMETER_SET_KEYS,
    PRESETS,
    SECTIONS,
    ParameterSet,
    RecordSettings,
    StudySettings,
    section,
)
from logbalance.studies.study_spec import StudySpec

__all__ = [
    "KINDS",
    "NONE",
    "PARAMETER_SET_KEYS",
    "PRESETS",
    "SECTIONS",
    "ParameterSet",
    "RecordSettings",
    "SpecError",
    "StudySettings",
    "StudySpec",
    "load_spec",
    "parse_spec",
]


def parse_spec(
    data: Mapping[str, Any],
    source: str = "<spec>",
    *,
    text: str | None = None,
    chunk_size: int | None = None,
    allow_large: bool = False,
) -> StudySpec:
    """Validate a parsed spec (a TOML document as a dict) into a StudySpec, or raise SpecError.

    Every problem of the document is gathered into the one SpecError, one line each.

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
    allow_large : bool
        Accept a study over the size limits of ``studies.spec_bounds``.
    """
    reader = SpecReader(source, allow_large=allow_large)
    problems = reader.problems
    known = [f.name for f in fields(StudySettings)] + list(SECTIONS)
    for key in data:
        if key not in known:
            problems.add(f"{source}: {key}: unknown key; the top level takes {', '.join(known)}")
    top = {k: v for k, v in data.items() if k in known and k not in SECTIONS}
    reader.flatten(StudySettings, top, "")
    for name, cls in SECTIONS.items():
        if name not in data:
            continue
        if not isinstance(data[name], dict):
            problems.add_error(reader.error(name, data[name], f"must be a table ([{name}])"))
            continue
        reader.tables.add(name)
        reader.flatten(cls, data[name], name + ".")
    settings_keys = {f.name for f in fields(StudySettings)}
    swept = []
    for s in reader.swept:
        if section(s.path) == "record" or (s.path in settings_keys and s.path != "horizon"):
            problems.add(f"{source}: {s.path}: cannot be swept")
        else:
            swept.append(s)
    settings_values = {k: v for k, v in reader.fixed.items() if "." not in k}
    if chunk_size is not None:
        settings_values["chunk_size"] = chunk_size
    settings = build(StudySettings, "", settings_values, reader.tables, source, problems)
    record = build(RecordSettings, "record.", reader.fixed, reader.tables, source, problems)
    if settings is None:  # the rest is still checked, under a stand-in for the settings
        settings = StudySettings(seed=0)
    spec = StudySpec(
        source=source,
        text=text,
        data=dict(data),
        settings=settings,
        fixed={k: v for k, v in reader.fixed.items() if "." in k and section(k) != "record"},
        swept=tuple(swept),
        tables=frozenset(reader.tables),
        record=record or RecordSettings(),
    )
    warnings = validate(spec, problems, allow_large=allow_large)
    problems.raise_any()
    return replace(spec, warnings=tuple(warnings))


def load_spec(path: str | Path, *, chunk_size: int | None = None, allow_large: bool = False) -> StudySpec:
    """Read and validate a TOML study spec (SpecError names the file, the key and the reason).

    The spec's warnings (``StudySpec.warnings``) are written to stderr, one line each.

    Parameters
    ----------
    path : str or pathlib.Path
        The spec file, UTF-8 TOML.
    chunk_size : int, optional
        Overrides the spec's chunk_size.
    allow_large : bool
        Accept a study over the size limits of ``studies.spec_bounds``.
    """
    path = Path(path)
    text = read_spec_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    spec = parse_spec(data, str(path), text=text, chunk_size=chunk_size, allow_large=allow_large)
    for line in spec.warnings:
        print(line, file=sys.stderr)
    return spec
