"""The report of a falsification study: the failing kicks the searches found, their cost, beside random draws.

A falsification study (``kind = "falsification"``) holds one row per CMA-ES
search in results.parquet and every candidate in trace.parquet. The report
gives, per search, the best candidate (for the smallest-impulse search the
failing one of smallest impulse; for the worst timing the one nearest to
failing, or deepest in failure) with its kicks and verdict, and the
simulations the search cost; the trace as a figure
(``reports.falsification_figure``); and beside it the smallest failing
impulse among the random draws of a reference study of the same protocol
(a simulation study directory, named by the spec's ``falsification.reference``
or passed in), read from its results' kick columns and verdict. The impulse
of a schedule is ``results.kick_impulse.impulse``'s, for the search and the
draws alike. Nothing is simulated here.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from logbalance.plants.validation import InputError
from logbalance.reports.document import Doc, num
from logbalance.reports.falsification_figure import plot_trace
from logbalance.reports.provenance import provenance_section
from logbalance.results.kick_impulse import impulse, schedules
from logbalance.results.study_files import Study, load_study, lookup, side_table_path

#: The side table of every candidate (``studies.falsification_study.TRACE``'s file).
TRACE = "trace"
#: The resolved spec's sections a reference study must share with the search to be set beside it.
SHARED_SECTIONS = ("body", "controller", "criteria", "validity", "integrator", "stabilization", "horizon")


def is_falsification(study: Study) -> bool:
    """Whether ``study`` is a falsification study (its results have the searches' ``found_failure``).

    Parameters
    ----------
    study : Study
        A loaded study directory.
    """
    return "found_failure" in study.results


def reference_dir(study: Study) -> Path | None:
    """The reference study directory the spec names (``falsification.reference``), or None.

    A relative path is taken from the spec file's folder, as the manifest
    records the spec's path.

    Parameters
    ----------
    study : Study
        The falsification study.
    """
    given = lookup(study.manifest, "falsification.reference")
    if not isinstance(given, str) or not given:
        return None
    path = Path(given)
    if path.is_absolute():
        return path
    spec = study.manifest.get("spec", {})
    spec_path = spec.get("path") if isinstance(spec, dict) else None
    return (Path(spec_path).parent if isinstance(spec_path, str) else Path()) / path


def reference_differences(study: Study, reference: Study) -> list[str]:
    """The key paths at which the reference's resolved spec differs from the search's, in SHARED_SECTIONS
    and the kick protocol (the reference's ``kicks`` against the search's ``falsification.kicks``).

    Parameters
    ----------
    study : Study
        The falsification study.
    reference : Study
        The reference simulation study.
    """
    ours, theirs = study.manifest.get("resolved", {}), reference.manifest.get("resolved", {})
    differ = []
    for name in SHARED_SECTIONS:
        differ += _paths(ours.get(name), theirs.get(name), name)
    differ += _paths(ours.get("falsification", {}).get("kicks"), theirs.get("kicks"), "kicks")
    return differ


def _paths(a: Any, b: Any, path: str) -> list[str]:
    """The dotted key paths under ``path`` at which the nested values ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [p for key in sorted(set(a) | set(b)) for p in _paths(a.get(key), b.get(key), f"{path}.{key}")]
    return [] if a == b else [path]


def draws_summary(reference: Study) -> dict[str, Any]:
    """What the reference's random draws show: runs, failing runs, median and smallest failing impulse.

    Parameters
    ----------
    reference : Study
        A simulation study with kick columns and the ``success`` verdict.
    """
    table = reference.results
    if "success" not in table:
        raise InputError(f"{reference.directory}: the results have no `success` column (no validity verdict)")
    ok = table["error"] == "" if "error" in table else pd.Series(True, index=table.index)
    table = table[ok]
    kicks = schedules(table)
    total = impulse(kicks)
    failing = ~table["success"].fillna(False).astype(bool).to_numpy()
    out: dict[str, Any] = {
        "runs": len(table),
        "failing": int(failing.sum()),
        "median_impulse": float(np.median(total)) if len(total) else np.nan,
        "smallest_failing": np.nan,
    }
    if failing.any():
        k = int(np.argmin(np.where(failing, total, np.inf)))
        out.update(smallest_failing=float(total[k]), row=table.iloc[k], kicks=kicks[k])
    has_modes = {"fallen", "valid"} <= set(table.columns)
    out["by_mode"] = smallest_by_mode(table, total) if has_modes else None
    return out


#: How a run fails, in the order a run is classed: it fell; it stood but broke a limit; it stood
#: within every limit but was not stabilized at the horizon.
FAILURE_MODES = ("fallen", "invalid, standing", "valid, not stabilized")


def failure_mode(table: pd.DataFrame) -> pd.Series:
    """Per row, how the run failed (one of FAILURE_MODES), or "" for a valid success.

    Parameters
    ----------
    table : DataFrame
        Rows with ``success``, ``fallen`` and ``valid``.
    """
    success = table["success"].fillna(False).astype(bool)
    fallen = table["fallen"].fillna(False).astype(bool)
    valid = table["valid"].fillna(False).astype(bool)
    mode = np.where(fallen, FAILURE_MODES[0], np.where(~valid, FAILURE_MODES[1], FAILURE_MODES[2]))
    return pd.Series(np.where(success, "", mode), index=table.index)


def smallest_by_mode(table: pd.DataFrame, impulses: np.ndarray) -> dict[str, tuple[int, float]]:
    """Per failure mode: (runs failing so, their smallest impulse [N s], NaN if none).

    Parameters
    ----------
    table : DataFrame
        Rows with the verdict's columns.
    impulses : array (n,)
        Each row's schedule impulse [N s].
    """
    mode = failure_mode(table).to_numpy()
    out = {}
    for name in FAILURE_MODES:
        hit = mode == name
        out[name] = (int(hit.sum()), float(np.min(impulses[hit])) if hit.any() else np.nan)
    return out


def _kick_rows(label: str, kicks: np.ndarray) -> list[list[str]]:
    """Table rows of one schedule's kicks: who, kick number, start, end [s], F_x [N], impulse [N s]."""
    rows = []
    for k, (start, end, force, _) in enumerate(kicks):
        if not np.isfinite(force):
            continue
        rows.append(
            [
                label,
                str(k + 1),
                num(start, ".3f"),
                num(end, ".3f"),
                num(force, ".1f"),
                num(abs(force) * (end - start), ".2f"),
            ]
        )
    return rows


def _verdict(row: Any) -> str:
    """A run's verdict in words: success, or how it failed."""
    if bool(row.get("success")):
        return "valid success"
    if bool(row.get("fallen")):
        return f"fallen ({row.get('fall_reason') or 'unknown'})"
    if not bool(row.get("valid")):
        return f"invalid (first: {row.get('first_violation') or 'unknown'})"
    return "valid, not stabilized"


def falsification_report(
    doc: Doc, study: Study, fig_dir: Path, reference: str | os.PathLike | None = None
) -> list[Path]:
    """Add the falsification's sections to ``doc``; return the figure files written.

    Parameters
    ----------
    doc : Doc
        The report being written.
    study : Study
        The falsification study.
    fig_dir : Path
        Where figures go.
    reference : path-like, optional
        The reference study directory; default the spec's ``falsification.reference``.
    """
    results = study.results
    trace_path = side_table_path(study.directory, TRACE)
    if not trace_path.is_file():
        raise InputError(f"{trace_path}: a falsification study's trace is missing; run the study again")
    trace = pd.read_parquet(trace_path)
    ran = results[results["error"] == ""]
    ref_path = Path(reference) if reference is not None else reference_dir(study)
    draws, ref_note = None, "No reference study of random draws is named (`falsification.reference`)."
    if ref_path is not None:
        try:
            ref = load_study(ref_path)
            draws = draws_summary(ref)
            differ = reference_differences(study, ref)
            ref_note = f"Reference: the random draws of `{ref_path}` " + (
                "(same body, controller, verdict, horizon and kick protocol)."
                if not differ
                else f"(it differs in: {', '.join(differ)}; compare with care)."
            )
        except InputError as err:
            ref_note = f"The reference study could not be read: {err}"
    doc.para(
        f"{len(results)} searches, {len(results) - len(ran)} lost by the harness; "
        f"{int(ran['simulations'].sum())} closed-loop simulations in all. A run fails when it is not a "
        "valid success (invalid, fallen or not stabilized). Every number is read from the study's files."
    )
    doc.heading("What the searches found", 2)
    rows = [
        [
            str(r["scenario"]),
            str(r["search"]).replace("_", " "),
            num(r.get("given_impulse"), ".2f", "N s"),
            str(int(r["simulations"])),
            f"{int(r['generations'])} ({r['stop']})",
            f"{int(r['failures'])} of {int(r['simulations'])}",
            num(r["impulse"], ".2f", "N s") if bool(r["found_failure"]) else "none failed",
            num(r["survival_margin"], ".3g"),
            _verdict(r),
            str(int(r["best_simulations"])),
        ]
        for _, r in ran.iterrows()
    ]
    doc.table(
        [
            "scenario",
            "search",
            "given impulse",
            "simulations",
            "generations (stop)",
            "failing candidates",
            "best failing impulse",
            "its survival margin",
            "its verdict",
            "found at simulation",
        ],
        rows,
    )
    _comparison(doc, ran, trace, draws, ref_note)
    _modes(doc, trace, ran, draws)
    doc.heading("The best kicks", 2)
    kick_rows: list[list[str]] = []
    for _, r in ran.iterrows():
        label = f"search {r['scenario']} ({str(r['search']).replace('_', ' ')})"
        kick_rows += _kick_rows(label, schedules(pd.DataFrame([r]))[0])
    if draws is not None and "kicks" in draws:
        kick_rows += _kick_rows(f"random draw {int(draws['row']['scenario'])}", draws["kicks"])
    doc.table(["schedule", "kick", "start [s]", "end [s]", "F_x [N]", "impulse [N s]"], kick_rows)
    searches = {int(r["scenario"]): str(r["search"]) for _, r in ran.iterrows()}
    if not searches:
        return []
    written = plot_trace(
        trace,
        searches,
        None if draws is None else _finite(draws["smallest_failing"]),
        fig_dir / "falsification_trace",
    )
    doc.figure(
        written[0],
        "The searches' trace: the best found so far against the closed-loop simulations spent "
        "(grey: every failing candidate's impulse).",
    )
    return list(written)


def _modes(doc: Doc, trace: pd.DataFrame, ran: pd.DataFrame, draws: dict[str, Any] | None) -> None:
    """The smallest failing impulse by how the run failed, for the smallest-impulse searches and the draws."""
    scenarios = ran.loc[ran["search"] == "smallest_impulse", "scenario"]
    candidates = trace[trace["scenario"].isin(scenarios)]
    if candidates.empty:
        return
    found = smallest_by_mode(candidates, candidates["impulse"].to_numpy(float))
    rows = []
    for name in FAILURE_MODES:
        n, smallest = found[name]
        row = [name, f"{n} of {len(candidates)}", num(smallest, ".2f", "N s")]
        if draws is not None and draws["by_mode"] is not None:
            m, theirs = draws["by_mode"][name]
            row += [f"{m} of {draws['runs']}", num(theirs, ".2f", "N s")]
        rows.append(row)
    header = ["how the run failed", "search candidates", "their smallest impulse"]
    if draws is not None and draws["by_mode"] is not None:
        header += ["random draws", "their smallest impulse"]
    doc.para(
        "The smallest failing impulse by how the run failed (fallen; standing but outside a limit; "
        "within every limit but not stabilized at the horizon), over every candidate of the "
        "smallest-impulse search" + (" and over the random draws." if draws is not None else ".")
    )
    doc.table(header, rows)


def _finite(x: float) -> float | None:
    """x, or None where it is not finite."""
    return float(x) if np.isfinite(x) else None


def _comparison(
    doc: Doc, ran: pd.DataFrame, trace: pd.DataFrame, draws: dict[str, Any] | None, note: str
) -> None:
    """The smallest failing impulse of the search beside the random draws', in words."""
    doc.heading("Search against random draws", 2)
    smallest = ran[(ran["search"] == "smallest_impulse") & ran["found_failure"].fillna(False).astype(bool)]
    found = float(smallest["impulse"].min()) if len(smallest) else np.nan
    at = int(smallest.loc[smallest["impulse"].idxmin(), "best_simulations"]) if len(smallest) else 0
    cost = int(ran.loc[ran["search"] == "smallest_impulse", "simulations"].sum())
    lines = [note]
    if draws is not None:
        lines.append(
            f"The {draws['runs']} random draws: {draws['failing']} fail; their median impulse is "
            f"{num(draws['median_impulse'], '.2f', 'N s')}, their smallest failing impulse "
            f"{num(draws['smallest_failing'], '.2f', 'N s')}."
        )
    if not np.isfinite(found):
        lines.append(
            f"The smallest-impulse search found no failing kick in {cost} simulations; the trace below "
            "shows how near it came."
        )
    elif draws is not None and np.isfinite(draws["smallest_failing"]):
        ratio = found / draws["smallest_failing"]
        relation = "below" if found < draws["smallest_failing"] else "not below"
        lines.append(
            f"The search's smallest failing impulse, {num(found, '.2f', 'N s')} (found at simulation {at} "
            f"of the search's {cost}), is {relation} the draws' ({100 * ratio:.0f} % of it)."
        )
        below = trace[
            trace["scenario"].isin(smallest["scenario"])
            & ~trace["success"].fillna(False).astype(bool)
            & (trace["impulse"] < draws["smallest_failing"])
        ]
        if len(below):
            lines.append(
                f"Its first failing candidate below the draws' smallest came at simulation "
                f"{int(below['simulations'].min())}."
            )
    else:
        lines.append(
            f"The search's smallest failing impulse: {num(found, '.2f', 'N s')}, in {cost} simulations."
        )
    doc.para(" ".join(lines))


def falsification_document(study: Study, fig_dir: Path, name: str) -> tuple[Doc, str, list[Path]]:
    """The whole report of a falsification study: (document, title, figure files written).

    Parameters
    ----------
    study : Study
        The falsification study.
    fig_dir : Path
        Where figures go.
    name : str
        The study's name, for the title.
    """
    title = f"Falsification report: {name}"
    doc = Doc()
    doc.heading(title, 1)
    written = falsification_report(doc, study, fig_dir)
    provenance_section(doc, study)
    return doc, title, written
