"""The cross-check of one study's scenarios on the reduced model and on the MultibodyPlant twin.

Reads two study directories' ``results.parquet`` (``results.study_files``):
one run with ``[plant] model = "reduced"``, one with ``"multibody"``, of the
same scenarios with the same draws (the same scenario ids, initial states and
kick schedules, checked column for column). Never runs physics.

Per scenario that ran on both plants (error rows on either side are counted
and left out), the reduced model's verdict is one of REDUCED_CLASSES (valid
and stabilized, i.e. ``success``; valid but not stabilized; invalid) and the
twin's outcome one of TWIN_CLASSES (stabilized and standing; standing but not
stabilized; fallen). ``agreement`` counts the matrix; ``render`` writes it
with the share of the reduced model's valid-and-stabilized runs that also
stabilize on the twin (with its Wilson 95 % interval), what the twin does with
the runs the reduced model calls invalid (by first violation), the twin's
measured slip and lift-off statistics (``results.schema.OPTIONAL_COLUMNS``),
and the final-state differences between the plants.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from logbalance.plants.validation import InputError
from logbalance.reports.rates import wilson_interval
from logbalance.results.atomic import atomic_output
from logbalance.results.schema import ERROR, OPTIONAL_COLUMNS, SCENARIO
from logbalance.results.study_files import load_study

#: The reduced model's verdict of a run, in the matrix's row order.
REDUCED_CLASSES = ("valid & stabilized", "valid, not stabilized", "invalid")
#: The twin's outcome of a run, in the matrix's column order.
TWIN_CLASSES = ("stabilized", "standing, not stabilized", "fell")
#: Prefixes of the columns that fix a scenario's draws (initial state, kick schedule): equal on both sides.
DRAW_PREFIXES = ("initial_", "kick")
#: Final-state columns whose twin-minus-reduced differences the report lists [rad, rad/s, m].
FINAL_COLUMNS = ("final_theta", "final_alpha", "final_beta", "final_COM_x")
#: Per-run extremes whose differences the report lists: the final window's largest |COM_x| [m].
WINDOW_COLUMNS = ("window_max_com_x",)


class CrosscheckError(InputError):
    """Two study directories that cannot be compared: which and why, in one line."""


@dataclass(frozen=True)
class PlantPair:
    """The scenarios that ran on both plants, side by side.

    Attributes
    ----------
    table : DataFrame
        One row per scenario: ``scenario``, ``reduced`` (one of REDUCED_CLASSES),
        ``twin`` (one of TWIN_CLASSES), the reduced model's ``first_violation``,
        both plants' ``fallen`` and ``fall_reason`` (``reduced_`` and ``twin_``),
        OPTIONAL_COLUMNS, and ``diff_<column>`` (twin minus reduced) for
        FINAL_COLUMNS and WINDOW_COLUMNS.
    errors : int
        Scenarios left out for an error row on either side.
    """

    table: pd.DataFrame
    errors: int


def _ran(frame: pd.DataFrame) -> pd.Series:
    return frame[ERROR].fillna("").astype(str) == "" if ERROR in frame else pd.Series(True, frame.index)


def _check_draws(reduced: pd.DataFrame, twin: pd.DataFrame, where: str) -> None:
    """Refuse two tables whose scenarios or draws differ."""
    if not np.array_equal(reduced[SCENARIO].to_numpy(), twin[SCENARIO].to_numpy()):
        raise CrosscheckError(f"{where}: the two studies hold different scenario ids")
    draws = [c for c in reduced.columns if c.startswith(DRAW_PREFIXES)]
    if sorted(draws) != sorted(c for c in twin.columns if c.startswith(DRAW_PREFIXES)):
        raise CrosscheckError(f"{where}: the two studies' initial-state and kick columns differ")
    for column in draws:
        a, b = reduced[column].to_numpy(float), twin[column].to_numpy(float)
        if not np.array_equal(a, b, equal_nan=True):
            raise CrosscheckError(f"{where}: {column} differs between the studies: not the same draws")


def pair_tables(reduced: pd.DataFrame, twin: pd.DataFrame, where: str = "compare-plants") -> PlantPair:
    """The two results tables side by side (see PlantPair); CrosscheckError if they do not pair.

    Parameters
    ----------
    reduced : DataFrame
        The reduced model's results (no OPTIONAL_COLUMNS).
    twin : DataFrame
        The twin's results (all OPTIONAL_COLUMNS).
    where : str
        Names the pair in messages.
    """
    if any(c in reduced for c in OPTIONAL_COLUMNS):
        raise CrosscheckError(f"{where}: the first study has the twin's columns: it ran on the twin")
    missing = [c for c in OPTIONAL_COLUMNS if c not in twin]
    if missing:
        raise CrosscheckError(f"{where}: the second study has no {', '.join(missing)}: not run on the twin")
    for name, frame in (("first", reduced), ("second", twin)):
        if "success" not in frame:
            raise CrosscheckError(f"{where}: the {name} study has no validity verdict (a success column)")
    reduced = reduced.sort_values(SCENARIO, ignore_index=True)
    twin = twin.sort_values(SCENARIO, ignore_index=True)
    _check_draws(reduced, twin, where)
    ran = (_ran(reduced) & _ran(twin)).to_numpy()
    r, t = reduced[ran].reset_index(drop=True), twin[ran].reset_index(drop=True)
    valid = r["valid"].astype(bool).to_numpy()
    reduced_class = np.where(r["success"].astype(bool), REDUCED_CLASSES[0], REDUCED_CLASSES[1])
    reduced_class = np.where(valid, reduced_class, REDUCED_CLASSES[2])
    fell = t["fallen"].astype(bool).to_numpy()
    twin_class = np.where(t["stabilized"].astype(bool) & ~fell, TWIN_CLASSES[0], TWIN_CLASSES[1])
    twin_class = np.where(fell, TWIN_CLASSES[2], twin_class)
    table = pd.DataFrame(
        {
            SCENARIO: r[SCENARIO].to_numpy(),
            "reduced": reduced_class,
            "twin": twin_class,
            "first_violation": r["first_violation"].astype(str).to_numpy(),
            "reduced_fallen": r["fallen"].astype(bool).to_numpy(),
            "twin_fallen": fell,
            "reduced_fall_reason": r["fall_reason"].astype(str).to_numpy(),
            "twin_fall_reason": t["fall_reason"].astype(str).to_numpy(),
        }
    )
    for column in OPTIONAL_COLUMNS:
        table[column] = t[column].to_numpy(float)
    for column in (*FINAL_COLUMNS, *WINDOW_COLUMNS):
        table[f"diff_{column}"] = t[column].to_numpy(float) - r[column].to_numpy(float)
    return PlantPair(table, int((~ran).sum()))


def load_pair(reduced_dir: str | os.PathLike, twin_dir: str | os.PathLike) -> PlantPair:
    """The two study directories' results side by side (``pair_tables``).

    Parameters
    ----------
    reduced_dir : path-like
        A study directory run on the reduced model.
    twin_dir : path-like
        The same study's scenarios run on the twin.
    """
    reduced, twin = load_study(reduced_dir).results, load_study(twin_dir).results
    return pair_tables(reduced, twin, f"{reduced_dir} and {twin_dir}")


def agreement(pair: PlantPair) -> pd.DataFrame:
    """Counts of REDUCED_CLASSES (rows) x TWIN_CLASSES (columns), every class shown; they sum to the runs.

    Parameters
    ----------
    pair : PlantPair
        The paired results.
    """
    counts = pd.crosstab(pair.table["reduced"], pair.table["twin"])
    return counts.reindex(index=list(REDUCED_CLASSES), columns=list(TWIN_CLASSES), fill_value=0)


def _row(cells: list[object]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _stat_line(name: str, values: pd.Series, scale: float, unit: str) -> str:
    v = values.dropna() * scale
    if v.empty:
        return f"- {name}: none"
    stats = f"median {v.median():.3g} {unit}, 95th percentile {v.quantile(0.95):.3g} {unit}"
    return f"- {name}: {stats}, largest {v.max():.3g} {unit}"


def render(pair: PlantPair, title: str = "Reduced model against the MultibodyPlant twin") -> str:
    """The cross-check as markdown (module docstring).

    Parameters
    ----------
    pair : PlantPair
        The paired results.
    title : str
        The document's heading.
    """
    t, matrix = pair.table, agreement(pair)
    lines = [f"# {title}", ""]
    lines.append(f"{len(t)} scenarios ran on both plants ({pair.errors} left out for an error row).")
    lines += ["", "## Agreement", "", _row(["reduced model \\ twin", *TWIN_CLASSES, "total"])]
    lines.append(_row(["---"] * (len(TWIN_CLASSES) + 2)))
    for name in REDUCED_CLASSES:
        counts = [int(c) for c in matrix.loc[name]]
        lines.append(_row([name, *counts, sum(counts)]))
    good = matrix.loc[REDUCED_CLASSES[0]]
    share = wilson_interval(int(good[TWIN_CLASSES[0]]), int(good.sum()))
    lines.append("")
    if share.trials:
        lines.append(
            f"Of the {share.trials} runs the reduced model calls valid and stabilized, {share.successes} "
            f"({100 * share.rate:.1f} %, Wilson 95 % interval "
            f"{100 * share.low:.1f}-{100 * share.high:.1f} %) also stabilize on the twin."
        )
    invalid = t[t["reduced"] == REDUCED_CLASSES[2]]
    lines += ["", "## The runs the reduced model calls invalid, by first violation", ""]
    if invalid.empty:
        lines.append("None.")
    else:
        by = pd.crosstab(invalid["first_violation"], invalid["twin"]).reindex(
            columns=list(TWIN_CLASSES), fill_value=0
        )
        lines += [_row(["first violation", *TWIN_CLASSES]), _row(["---"] * (len(TWIN_CLASSES) + 1))]
        lines += [_row([name, *(int(c) for c in row)]) for name, row in by.iterrows()]
    lines += ["", "## Fall reasons of the runs that fell", ""]
    for side in ("reduced", "twin"):
        counts = t.loc[t[f"{side}_fallen"], f"{side}_fall_reason"].value_counts()
        text = ", ".join(f"{name} {n}" for name, n in counts.items()) or "none"
        lines.append(f"- {side}: {text}")
    lines += ["", "## The twin's measured contact events", ""]
    lines.append(_stat_line("largest slip distance of a run", t["twin_max_slip"], 1e3, "mm"))
    lines.append(_stat_line("time without contact of a run", t["twin_time_without_contact"], 1e3, "ms"))
    lines.append(f"- runs that slipped (slip event): {int(t['twin_slip_time'].notna().sum())}")
    lines.append(f"- runs that lifted off (lift-off event): {int(t['twin_lift_off_time'].notna().sum())}")
    standing = t[~t["reduced_fallen"] & ~t["twin_fallen"]]
    heading = f"## Final-state differences, twin minus reduced ({len(standing)} runs standing on both)"
    lines += ["", heading, ""]
    units = {"final_COM_x": (1e3, "mm"), "window_max_com_x": (1e3, "mm")}
    for column in (*FINAL_COLUMNS, *WINDOW_COLUMNS):
        scale, unit = units.get(column, (1e3, "mrad"))
        diff = standing[f"diff_{column}"].abs()
        lines.append(_stat_line(f"|{column}|", diff, scale, unit))
    return "\n".join(lines) + "\n"


def write_crosscheck(
    reduced_dir: str | os.PathLike, twin_dir: str | os.PathLike, out: str | os.PathLike
) -> Path:
    """Write the cross-check of two study directories as markdown to ``out``; return its path.

    Parameters
    ----------
    reduced_dir : path-like
        A study directory run on the reduced model.
    twin_dir : path-like
        The same scenarios run on the twin.
    out : path-like
        The markdown file to write (atomically).
    """
    pair = load_pair(reduced_dir, twin_dir)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = render(pair, f"Reduced model ({reduced_dir}) against the MultibodyPlant twin ({twin_dir})")
    with atomic_output(out) as tmp:
        tmp.write_text(text)
    return out
