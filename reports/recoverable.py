"""The physically recoverable set read from a recoverable-set study, and the controller's share of it.

A recoverable-set study (``studies/recoverable_study.py``) has one row per
edge search: ``recoverable.side`` and ``recoverable.limits`` (the preset name,
or "as given" when the spec fixed them), the last recovered COM_x(0)
``recovered`` and the first not found beyond it ``not_found`` [m]. This module
turns those rows into one interval per limit set and measures how much of it
a controller's stabilizable interval covers. Figures are drawn here; the
report's prose is in ``reports.report``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from logbalance.plants.human_limits import TorqueLimits
from logbalance.reports.figures import save
from logbalance.studies.spec import PRESETS

SIDE, LIMITS = "recoverable.side", "recoverable.limits"
#: Column of a simulation study's torque-limit sweep.
CONTROLLER_LIMITS = "controller.torque_limits"
#: The label of the muscles' torque capacity near upright; a muscle-driven sweep is compared with it.
MUSCLES = "muscles"
#: The presets a spec can name, by value, to name fixed limits found in a manifest.
PRESET_NAMES = {limits: name for name, limits in PRESETS[TorqueLimits].items()}
#: The label of unlimited actuators.
UNLIMITED = "none"


@dataclass(frozen=True)
class RecoverableRange:
    """The recoverable initial COM_x of one limit set [m], each edge as a bracket.

    low, high: the last leans recovered backward and forward; low_beyond,
    high_beyond: the first leans beyond them where no trajectory was found
    (nan where the search recovered its outer point: the edge lies beyond it).
    """

    limits: str
    low: float
    high: float
    low_beyond: float
    high_beyond: float

    @property
    def width(self) -> float:
        return self.high - self.low


def recoverable_ranges(results: pd.DataFrame, fixed_limits: str = "as given") -> list[RecoverableRange]:
    """One RecoverableRange per limit set with both sides searched (error rows skipped), in row order.

    ``fixed_limits`` labels the rows of a study that did not sweep its limits.
    """
    ok = results[(results.get("error", "") == "") & results["recovered"].notna()]
    labels = ok[LIMITS].astype(str) if LIMITS in ok else pd.Series(fixed_limits, index=ok.index)
    out = []
    for label in dict.fromkeys(labels):
        rows = ok[labels == label]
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
            )
        )
    return out


def limits_label(value: Any) -> str:
    """A sweep's torque limits as the name a spec gives them: a preset name, "none", or "custom"."""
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


def share(low: float | None, high: float | None, recoverable: RecoverableRange) -> float:
    """The part of the recoverable interval [0, 1] that [low, high] covers; 0 for no interval."""
    if low is None or high is None or not recoverable.width > 0:
        return 0.0 if low is None else math.nan
    overlap = min(high, recoverable.high) - max(low, recoverable.low)
    return max(overlap, 0.0) / recoverable.width


def match(label: str, ranges: list[RecoverableRange]) -> RecoverableRange | None:
    """The recoverable range for a controller run with limits ``label``.

    Unlimited actuators have no recoverable set of their own; they are
    compared with the widest one computed (the report says so).
    """
    for r in ranges:
        if r.limits == label:
            return r
    if label == UNLIMITED and ranges:
        return max(ranges, key=lambda r: r.width)
    return None


def plot_ranges(
    controller: list[tuple[str, float | None, float | None]],
    ranges: list[RecoverableRange],
    path: str | os.PathLike,
    paper: tuple[float, float] | None = None,
) -> tuple[Path, Path]:
    """Horizontal bars: each recoverable interval (grey) with the controller's (blue) inside it.

    ``controller`` holds (limits label, low, high) [m] per stabilizable range.
    """
    rows = len(controller) + len(ranges)
    fig = Figure(figsize=(7.5, 0.55 * rows + 1.4))
    ax = fig.add_subplot()
    labels, y = [], 0
    for r in ranges:
        ax.barh(y, 100 * r.width, left=100 * r.low, color="0.8", edgecolor="0.4", height=0.6)
        for edge, beyond in ((r.low, r.low_beyond), (r.high, r.high_beyond)):
            if np.isfinite(beyond):
                ax.plot([100 * edge, 100 * beyond], [y, y], color="k", lw=3, solid_capstyle="butt")
        labels.append(f"recoverable, limits {r.limits}")
        y += 1
    for label, low, high in controller:
        if low is not None and high is not None:
            ax.barh(y, 100 * (high - low), left=100 * low, color="tab:blue", height=0.6)
        labels.append(f"controller, limits {label}")
        y += 1
    if paper is not None:
        for edge in paper:
            ax.axvline(100 * edge, color="tab:red", ls="--", lw=1)
        ax.plot([], [], color="tab:red", ls="--", lw=1, label="paper's range")
        ax.legend(loc="lower right", fontsize=8)
    ax.axvline(0.0, color="k", lw=0.5)
    ax.set_yticks(range(rows), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("initial COM_x [cm] (rigid lean about the level foot)")
    ax.set_title("Stabilizable leans inside the physically recoverable set (black: edge bracket)", fontsize=9)
    ax.grid(True, axis="x", lw=0.4, alpha=0.5)
    fig.tight_layout()
    return save(fig, path)
