"""Which success a report's number is, how it is named, and whether a kick study ran the paper's protocol.

Two criteria judge a run. The validity verdict (results column ``success``,
written by the simulator as ``stabilized & valid``): stabilized, and within
the contact's and the body's limits (friction, normal force, the contact on
the foot, joint torques, joint ranges) at every control sample. The paper's
criterion (column ``stabilized``): stabilized, with no contact or torque
limit checked. A report leads with the first and gives the second beside
it; a table from before the verdict has only the second, and says so.

The limits are read from the manifest's resolved spec, ``validity.mu``,
``validity.min_normal_force`` [N], ``validity.torque_limits`` (a preset name
or a table [N m]) and ``validity.joint_ranges`` [rad], or from the results
table where the study swept them. Nothing here recomputes the verdict.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from logbalance.plants.human_limits import JointRanges
from logbalance.plants.validity import ValidityLimits
from logbalance.reports import recoverable as rec
from logbalance.reports import statistics as st
from logbalance.results.study_files import lookup

NO_VERDICT = "no validity verdict in this study's results (produced before the verdict existed)"
#: The paper's kick protocol (its Section V): spec key, value, unit.
PAPER_PROTOCOL: tuple[tuple[str, Any, str], ...] = (
    ("kicks.count", 3, ""),
    ("kicks.window", 8.0, "s"),
    ("kicks.duration", 0.1, "s"),
    ("kicks.distribution", "normal", ""),
    ("kicks.mean", 50.0, "N"),
    ("kicks.std", 80.0, "N"),
    ("initial.family", "equilibrium", ""),
)


@dataclass(frozen=True)
class Criterion:
    """A success column and how the report names it.

    Attributes
    ----------
    column : str
        The results' boolean column: "success" or "stabilized".
    label : str
        The full name, with what is checked, for table headers.
    name : str
        The short name: "valid success" or "paper's criterion".
    run, runs : str
        A run, and runs, counted by it ("valid success", "valid successes").
    """

    column: str
    label: str
    name: str
    run: str
    runs: str


#: The paper's criterion: stabilized, no limit checked.
PAPER = Criterion(
    st.PAPER_CRITERION,
    "paper's criterion (stabilized; contact and torque limits not checked)",
    "paper's criterion",
    "run stabilized by the paper's criterion",
    "runs stabilized by the paper's criterion",
)


def spec_value(manifest: dict[str, Any], rows: pd.DataFrame, key: str) -> tuple[Any, str]:
    """The value of the dotted spec ``key`` for ``rows``, and where it came from.

    From the column ``key`` of rows where it holds one value ("column"; a
    swept or drawn parameter), "per run" where it holds several, else the
    manifest's resolved spec ("manifest", which may give None), else
    (None, "missing").

    Parameters
    ----------
    manifest : dict
        The study's manifest.json.
    rows : DataFrame
        The results rows the value is wanted for.
    key : str
        A dotted spec path, e.g. "kicks.count".
    """
    if key in rows and len(rows):
        try:
            values = rows[key].dropna().unique()
        except TypeError:  # unhashable cells (a table per run)
            return None, "per run"
        if len(values) > 1:
            return None, "per run"
        if len(values) == 1:
            return values[0], "column"
    head, _, last = key.rpartition(".")
    parent = lookup(manifest, head) if head else manifest
    if isinstance(parent, dict) and last in parent:
        return parent[last], "manifest"
    return None, "missing"


def as_number(value: Any) -> float | None:
    """value as a float if it is a real number (numpy's too), else None; a bool is not a number here."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        return None
    return float(value)


def _torque_text(value: Any, source: str) -> str:
    if source == "per run":
        return "each run's validity.torque_limits"
    if source == "missing":
        return "the HUMAN torque limits"
    if value is None or value == rec.UNLIMITED:
        return "no torque limit"
    name = rec.limits_label(value)
    if name != "custom":
        return f"the {name.upper()} torque limits"
    if isinstance(value, dict):
        shown = ", ".join(f"{k} {v}" for k, v in value.items() if v is not None)
        return f"custom torque limits ({shown} N m)"
    return "custom torque limits"


def _ranges_text(value: Any, source: str) -> str:
    if source == "per run":
        return "each run's validity.joint_ranges"
    if source == "missing":
        return "the anatomical joint ranges"
    if value is None or value == rec.UNLIMITED:
        return "no joint range"
    if isinstance(value, str):
        return f"the {value} joint ranges"
    if isinstance(value, dict):
        default = dataclasses.asdict(JointRanges())
        same = set(value) <= set(default) and all(
            as_number(v) is not None and math.isclose(float(v), default[k], abs_tol=1e-12)
            for k, v in value.items()
        )
        return "the anatomical joint ranges" if same else "the joint ranges of validity.joint_ranges"
    return "the joint ranges of validity.joint_ranges"


def _bound_text(value: Any, source: str, name: str, default: float, fmt: str) -> str:
    if source == "per run":
        return fmt.format(f"each run's validity.{name}").replace(" N", "")
    number = as_number(value)
    return fmt.format(f"{number if number is not None else default:g}")


#: The keys of the manifest's validity table: ValidityLimits' fields.
_LIMIT_KEYS = tuple(f.name for f in dataclasses.fields(ValidityLimits))
#: The simulator's default limits, named where a manifest does not give them.
_DEFAULT = ValidityLimits()


def validity_limits(manifest: dict[str, Any], rows: pd.DataFrame) -> str:
    """The limits a valid run of ``rows`` kept, in words, e.g. "friction mu = 0.6, F_n >= 0 N, ...".

    A limit the manifest does not give is named at the simulator's default
    (mu = 0.6, F_n >= 0 N, the HUMAN torque limits, the anatomical joint
    ranges) and marked as such.

    Parameters
    ----------
    manifest : dict
        The study's manifest.json; its resolved ``validity`` table.
    rows : DataFrame
        The results rows (a swept validity.* column is read per run).
    """
    found = {key: spec_value(manifest, rows, f"validity.{key}") for key in _LIMIT_KEYS}
    words = {
        "mu": _bound_text(*found["mu"], "mu", _DEFAULT.mu, "friction mu = {}"),
        "min_normal_force": _bound_text(
            *found["min_normal_force"], "min_normal_force", _DEFAULT.min_normal_force, "F_n >= {} N"
        ),
        "torque_limits": _torque_text(*found["torque_limits"]),
        "joint_ranges": _ranges_text(*found["joint_ranges"]),
    }
    missing = [key for key, (_, source) in found.items() if source == "missing"]
    if len(missing) < len(_LIMIT_KEYS):
        words = {k: w + (" (default)" if k in missing else "") for k, w in words.items()}
    text = [words["mu"], words["min_normal_force"], "the contact on the foot"]
    text = ", ".join(text + [words["torque_limits"]]) + " and " + words["joint_ranges"]
    return text + (
        " (the defaults: the manifest has no validity table)" if len(missing) == len(_LIMIT_KEYS) else ""
    )


def valid_criterion(manifest: dict[str, Any], rows: pd.DataFrame) -> Criterion:
    """The validity verdict as a Criterion, its label naming the limits (``validity_limits``).

    Parameters
    ----------
    manifest : dict
        The study's manifest.json.
    rows : DataFrame
        The results rows.
    """
    return Criterion(
        st.VALID_SUCCESS,
        f"valid success (within {validity_limits(manifest, rows)})",
        "valid success",
        "valid success",
        "valid successes",
    )


def lead_criterion(manifest: dict[str, Any], rows: pd.DataFrame) -> Criterion:
    """The criterion a report leads with: the validity verdict where rows have it, else PAPER.

    Parameters
    ----------
    manifest : dict
        The study's manifest.json.
    rows : DataFrame
        The results rows.
    """
    return valid_criterion(manifest, rows) if st.has_verdict(rows) else PAPER


def _same(value: Any, want: Any) -> bool:
    if isinstance(want, str):
        return isinstance(value, str) and value == want
    number = as_number(value)
    return number is not None and math.isclose(number, float(want), rel_tol=1e-9, abs_tol=1e-12)


def _shown(value: Any) -> str:
    number = as_number(value)
    return f"{number:g}" if number is not None else str(value)


def protocol_differences(manifest: dict[str, Any], rows: pd.DataFrame) -> list[str]:
    """How the kick protocol of ``rows`` differs from the paper's (PAPER_PROTOCOL); empty if it does not.

    A key the manifest does not give counts as a difference (the protocol
    cannot be shown to be the paper's).

    Parameters
    ----------
    manifest : dict
        The study's manifest.json; its resolved ``kicks`` and ``initial`` tables.
    rows : DataFrame
        The results rows of one group (a swept kicks.* column is read from them).
    """
    differences, missing = [], []
    for key, want, unit in PAPER_PROTOCOL:
        value, source = spec_value(manifest, rows, key)
        u = f" {unit}" if unit else ""
        if source == "missing":
            missing.append(key)
        elif source == "per run":
            differences.append(f"{key} varies between runs, the paper's {_shown(want)}{u}")
        elif not _same(value, want):
            differences.append(f"{key} = {_shown(value)}{u}, the paper's {_shown(want)}{u}")
    if missing:
        differences.append(", ".join(missing) + " not in the manifest")
    return differences
