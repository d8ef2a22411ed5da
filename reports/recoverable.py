"""The physically recoverable set read from recoverable-set studies, and the controller's share of it.

A recoverable-set study (``studies/recoverable_study.py``) has one row per
edge search: ``recoverable.side`` and ``recoverable.limits`` (the preset name,
or "as given" when the spec fixed them), the last recovered COM_x(0)
``recovered`` and the first not found beyond it ``not_found`` [m]. Its
friction coefficient is the column ``validity.mu`` where the study swept it,
else the manifest's (``body.mu`` in studies from before the validity
verdict). This module turns those rows into one interval per (limit set, mu)
and measures how much of it a controller's stabilizable interval covers: an
IC sweep is compared only with the recoverable interval of the same torque
limits and the same mu (``sweep_limits``, ``sweep_mu``, ``match``). Figures
are drawn here; the report's prose is in ``reports.report``.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from logbalance.plants.human_limits import HUMAN, TorqueLimits
from logbalance.plants.limit_presets import TORQUE_LIMIT_PRESETS
from logbalance.plants.validity import ValidityLimits
from logbalance.reports import statistics as st
from logbalance.reports.figures import save
from logbalance.results.study_files import Study, lookup

SIDE, LIMITS = "recoverable.side", "recoverable.limits"
#: Column of a simulation study's torque-limit sweep: the body's limits the verdict checks.
VALIDITY_LIMITS = "validity.torque_limits"
#: Column of the controller's torque limits: the sweep's limits in studies from before the verdict.
CONTROLLER_LIMITS = "controller.torque_limits"
#: Column of the friction coefficient, and where studies from before the verdict kept it.
MU, BODY_MU = "validity.mu", "body.mu"
#: The friction coefficient assumed where a study records none: the simulator's default.
DEFAULT_MU = ValidityLimits.mu
#: The label of the muscles' torque capacity near upright; a muscle-driven sweep is compared with it.
MUSCLES = "muscles"
#: The presets a spec can name, by value, to name fixed limits found in a manifest.
PRESET_NAMES = {limits: name for name, limits in TORQUE_LIMIT_PRESETS.items()}
#: The label of unlimited actuators.
UNLIMITED = "none"
_ABSENT = object()


@dataclass(frozen=True)
class RecoverableRange:
    """The recoverable initial COM_x of one limit set at one friction coefficient [m], each edge as a bracket.

    limits: the limit set's label (``limits_label``). low, high: the last
    leans recovered backward and forward; low_beyond,
    high_beyond: the first leans beyond them where no trajectory was found
    (nan where the search recovered its outer point: the edge lies beyond it).
    mu: the friction coefficient of the search [1]; mu_assumed: True where the
    study recorded none and ``DEFAULT_MU`` is assumed. study: the directory
    it was read from ("" if not given).
    """

    limits: str
    low: float
    high: float
    low_beyond: float
    high_beyond: float
    mu: float = DEFAULT_MU
    mu_assumed: bool = False
    study: str = ""

    @property
    def width(self) -> float:
        return self.high - self.low


def _real(value: Any) -> float | None:
    """value as a float if it is a finite real number (numpy's too), else None; a bool is not one here."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        return None
    return float(value) if math.isfinite(value) else None


def _given(manifest: dict[str, Any], key: str) -> Any:
    """The manifest's value at dotted ``key``, None included; ``_ABSENT`` where it does not give the key."""
    head, _, last = key.rpartition(".")
    parent = lookup(manifest, head)
    return parent[last] if isinstance(parent, dict) and last in parent else _ABSENT


def _value(rows: pd.DataFrame, manifest: dict[str, Any], key: str) -> Any:
    """The value of spec ``key`` for the rows of one sweep: its column's first, else the manifest's."""
    if key in rows and len(rows):
        return rows[key].iloc[0]
    return _given(manifest, key)


def fixed_limits(manifest: dict[str, Any]) -> str:
    """The fixed limits of a recoverable-set study, as a spec names them, from its manifest."""
    return limits_label(lookup(manifest, LIMITS) or "as given")


def fixed_mu(manifest: dict[str, Any]) -> float | None:
    """A study's fixed mu from its manifest: validity.mu, else body.mu (old studies); None if neither."""
    for key in (MU, BODY_MU):
        value = _real(_given(manifest, key))
        if value is not None:
            return value
    return None


def recoverable_ranges(
    results: pd.DataFrame,
    fixed_limits: str = "as given",
    fixed_mu: float | None = None,
    study: str = "",
) -> list[RecoverableRange]:
    """One RecoverableRange per (limit set, mu) with both sides searched (error rows skipped), in row order.

    Parameters
    ----------
    results : DataFrame
        A recoverable-set study's results table, one row per edge search.
    fixed_limits : str
        The label of the rows of a study that did not sweep its limits.
    fixed_mu : float, optional
        The mu of a study that did not sweep it (the columns ``validity.mu``
        and ``body.mu`` take precedence); None: not recorded, ``DEFAULT_MU``
        assumed and the ranges marked ``mu_assumed``.
    study : str
        Where the rows came from, kept in each range.
    """
    ok = results[(results.get("error", "") == "") & results["recovered"].notna()]
    labels = ok[LIMITS].astype(str) if LIMITS in ok else pd.Series(fixed_limits, index=ok.index)
    column = next((c for c in (MU, BODY_MU) if c in ok), None)
    assumed = column is None and fixed_mu is None
    given = DEFAULT_MU if fixed_mu is None else fixed_mu
    mus = ok[column].astype(float).fillna(given) if column else pd.Series(given, index=ok.index, dtype=float)
    out = []
    for label, mu in dict.fromkeys(zip(labels, mus, strict=True)):
        rows = ok[(labels == label) & (mus == mu)]
        side = rows["side"].astype(str)
        if not {"negative", "positive"} <= set(side):
            continue
        neg, pos = rows[side == "negative"].iloc[0], rows[side == "positive"].iloc[0]
        out.append(
            RecoverableRange(
                label,
                float(neg["recovered"]),
                float(pos["recovered"]),
                float(neg["not_found"]),
                float(pos["not_found"]),
                float(mu),
                assumed,
                study,
            )
        )
    return out


def study_ranges(study: Study) -> list[RecoverableRange]:
    """The recoverable ranges of the recoverable-set ``study``, its fixed limits and mu from its manifest."""
    return recoverable_ranges(
        study.results, fixed_limits(study.manifest), fixed_mu(study.manifest), str(study.directory)
    )


def limits_label(value: Any) -> str:
    """Torque limits ``value`` (a label, a table [N m], TorqueLimits or None) as a spec names them.

    A preset name, "none" (None or "none": unlimited), or "custom".
    """
    if value is None or (isinstance(value, str) and value == UNLIMITED):
        return UNLIMITED
    if isinstance(value, str):
        return value
    if isinstance(value, dict):
        try:
            value = TorqueLimits(**value)
        except (TypeError, ValueError):
            return "custom"
    return PRESET_NAMES.get(value, "custom") if isinstance(value, TorqueLimits) else "custom"


def sweep_limits(rows: pd.DataFrame, manifest: dict[str, Any]) -> str:
    """The body's torque limits the ``rows`` of one IC sweep were judged by, as a spec names them.

    ``validity.torque_limits`` (the column where swept, else the ``manifest``'s;
    None there is "none"); for a study from before the verdict, which has no
    validity table, ``controller.torque_limits`` likewise. Where neither is
    recorded: the verdict's default (``HUMAN``) for a table with the verdict,
    else the controller's (unlimited).
    """
    for key in (VALIDITY_LIMITS, CONTROLLER_LIMITS):
        value = _value(rows, manifest, key)
        if value is not _ABSENT:
            return limits_label(value)
    return PRESET_NAMES[HUMAN] if st.has_verdict(rows) else UNLIMITED


def sweep_mu(rows: pd.DataFrame, manifest: dict[str, Any]) -> tuple[float, bool]:
    """The friction coefficient of the ``rows`` of one IC sweep, and whether it is assumed.

    ``validity.mu`` (column where swept, else the ``manifest``'s), else
    ``body.mu`` (where studies before the verdict kept it), else
    ``DEFAULT_MU`` assumed: (mu, True).
    """
    for key in (MU, BODY_MU):
        value = _real(_value(rows, manifest, key))
        if value is not None:
            return value, False
    return DEFAULT_MU, True


def share(low: float | None, high: float | None, recoverable: RecoverableRange) -> float:
    """The part [0, 1] of the ``recoverable`` interval that [low, high] [m] covers; 0 for no interval."""
    if low is None or high is None or not recoverable.width > 0:
        return 0.0 if low is None else math.nan
    overlap = min(high, recoverable.high) - max(low, recoverable.low)
    return max(overlap, 0.0) / recoverable.width


def same_mu(a: float, b: float) -> bool:
    """Whether friction coefficients a and b are the same value (to rounding in a table)."""
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def match(label: str, mu: float, ranges: list[RecoverableRange]) -> RecoverableRange | None:
    """The recoverable range for a controller run with limits ``label`` at friction coefficient ``mu``.

    Only ranges at the same mu qualify; among them the first with the same
    limits. Unlimited actuators have no recoverable set of their own; they
    are compared with the widest one computed at that mu (the report says
    so). None where no range has the same (limits, mu).
    """
    same = [r for r in ranges if same_mu(r.mu, mu)]
    for r in same:
        if r.limits == label:
            return r
    if label == UNLIMITED and same:
        return max(same, key=lambda r: r.width)
    return None


def range_label(r: RecoverableRange) -> str:
    """The name of recoverable range r in tables and figures, e.g. "human, mu = 0.6"."""
    return f"{r.limits}, mu = {r.mu:g}" + (" (assumed)" if r.mu_assumed else "")


def plot_ranges(
    controller: list[tuple[str, float | None, float | None]],
    ranges: list[RecoverableRange],
    path: str | os.PathLike,
    paper: tuple[float, float] | None = None,
    judged: str = "",
) -> tuple[Path, Path]:
    """Horizontal bars: each recoverable interval (grey) with the controller's (blue) inside it.

    Parameters
    ----------
    controller : list of (str, float or None, float or None)
        (label, low, high) [m] per stabilizable range, the label naming its
        limits and mu; None for no range.
    ranges : list of RecoverableRange
        The recoverable ranges, drawn first.
    path : path-like
        Where to save, without suffix (PNG and SVG are written).
    paper : (float, float), optional
        The paper's range [m], drawn as dashed lines.
    judged : str
        The success the controller's ranges count, e.g. "valid success".
    """
    rows = len(controller) + len(ranges)
    fig = Figure(figsize=(7.5, 0.55 * rows + 1.7))
    ax = fig.add_subplot()
    labels, y = [], 0
    for r in ranges:
        ax.barh(y, 100 * r.width, left=100 * r.low, color="0.8", edgecolor="0.4", height=0.6)
        for edge, beyond in ((r.low, r.low_beyond), (r.high, r.high_beyond)):
            if np.isfinite(beyond):
                ax.plot([100 * edge, 100 * beyond], [y, y], color="k", lw=3, solid_capstyle="butt")
        labels.append(f"recoverable, limits {range_label(r)}")
        y += 1
    for label, low, high in controller:
        if low is not None and high is not None:
            ax.barh(y, 100 * (high - low), left=100 * low, color="tab:blue", height=0.6)
        labels.append(f"controller, limits {label}")
        y += 1
    handles = []
    if ranges:
        handles.append(Patch(facecolor="0.8", edgecolor="0.4", label="recoverable (black: edge bracket)"))
    if controller:
        handles.append(Patch(color="tab:blue", label=f"controller ({judged})" if judged else "controller"))
    if paper is not None:
        for edge in paper:
            ax.axvline(100 * edge, color="tab:red", ls="--", lw=1)
        handles.append(Line2D([], [], color="tab:red", ls="--", lw=1, label="paper's range"))
    ax.axvline(0.0, color="k", lw=0.5)
    ax.set_yticks(range(rows), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("initial COM_x [cm] (rigid lean about the level foot)")
    judged_text = f" ({judged})" if judged and controller else ""
    fig.suptitle(f"Stabilizable leans{judged_text} inside the physically recoverable set", fontsize=9)
    ax.grid(True, axis="x", lw=0.4, alpha=0.5)
    if handles:
        fig.legend(handles=handles, loc="lower center", ncols=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.06 if handles else 0.0, 1.0, 1.0))
    return save(fig, path)
