"""A study directory as a report: report.md and a self-contained report.html.

A study directory DIR holds DIR/results.parquet (one row per scenario),
DIR/manifest.json (spec, seed, versions, timings; optional here) and
optionally DIR/trajectories.mcap. ``write_report(DIR)`` reads those files
only (it never simulates: numbers come from the table, figures from the
table and the log) and writes, into DIR or ``out_dir``:

    report.md      the report, figures linked from figures/
    report.html    the same, figures embedded as base64 PNG, no external CSS or JS
    figures/       each figure as PNG and SVG

Contents: first the success, valid (the results' ``success`` column:
stabilized and within the contact's and the body's limits at every control
sample) beside the paper's criterion (``stabilized``: no contact or torque
limit checked), each labelled (``reports.verdict``); a table from before the
verdict says it has none. Then a headline table "paper vs this run" over the
rows of the paper's results that the study can answer
(shared/paper/NOTES.md), compared with the paper's kick count only on the
paper's protocol; the invalid runs by the limit broken first and every
limit's margins; peak torques beside every success rate with the human
limits of ``logbalance.plants.human_limits.HUMAN``; the figures; a
trajectory when the study logged any; the stabilization criterion as run;
where the model's assumptions stop holding; provenance.

This module holds the orchestration only; each section is written by the
module that holds its group (``success_sections``, ``headline``,
``recoverable_report``, ``figure_sections``, ``check_sections``,
``provenance``), over the rows ``study_rows`` groups.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from logbalance.plants.validation import InputError
from logbalance.reports.check_sections import assumption_section, criterion_section
from logbalance.reports.delay_report import delay_section
from logbalance.reports.document import Doc, to_html, to_markdown
from logbalance.reports.failure_report import failure_section
from logbalance.reports.falsification_report import falsification_document, is_falsification
from logbalance.reports.figure_sections import figure_section, trajectory_section
from logbalance.reports.headline import headline_section
from logbalance.reports.provenance import provenance_section
from logbalance.reports.recoverable_report import recoverable_report, recoverable_section
from logbalance.reports.study_rows import ic_sweeps, split_rows, swept_columns
from logbalance.reports.success_sections import (
    invalid_section,
    outcomes_section,
    success_section,
    torque_section,
)
from logbalance.results.atomic import atomic_output
from logbalance.results.study_files import Study, load_study, lookup

__all__ = ["ReportFiles", "Study", "load_study", "lookup", "swept_columns", "write_report"]


@dataclass(frozen=True)
class ReportFiles:
    """The files write_report wrote.

    Attributes
    ----------
    markdown : Path
        report.md.
    html : Path
        report.html, figures embedded.
    figures : tuple of Path
        Every figure file written (PNG and SVG).
    """

    markdown: Path
    html: Path
    figures: tuple[Path, ...] = ()


def write_report(
    study_dir: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    scenario: int | None = None,
    recoverable_dir: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
) -> ReportFiles:
    """Write report.md, report.html and figures/ for the study in ``study_dir``.

    Parameters
    ----------
    study_dir : path-like
        The study directory (results.parquet required; manifest.json and
        trajectories.mcap optional).
    out_dir : path-like, optional
        Where to write (created if missing); default ``study_dir``.
    scenario : int, optional
        The scenario of trajectories.mcap to plot; default a representative one.
    recoverable_dir : path-like or sequence of path-likes, optional
        One or several recoverable-set study directories: each IC sweep's
        range is then drawn inside the recoverable range of the same torque
        limits and friction coefficient mu from any of them (the first found),
        and given as a share of it.

    Returns
    -------
    ReportFiles
        The Markdown, the HTML and every figure file written.
    """
    study = load_study(study_dir)
    if recoverable_dir is None:
        recoverable_dirs: list[str | os.PathLike] = []
    elif isinstance(recoverable_dir, str | os.PathLike):
        recoverable_dirs = [recoverable_dir]
    else:
        recoverable_dirs = list(recoverable_dir)
    recoverable = [load_study(d) for d in recoverable_dirs]
    for r in recoverable:
        if "recovered" not in r.results:
            raise InputError(f"{r.directory}: not a recoverable-set study (no column 'recovered')")
    out = Path(out_dir) if out_dir is not None else study.directory
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    given = study.manifest.get("name")
    name = given if isinstance(given, str) and given else study.directory.resolve().name
    if is_falsification(study):
        doc, title, written = falsification_document(study, fig_dir, name)
        return _write_documents(doc, out, title, written)
    if "recovered" in study.results:
        doc = Doc()
        doc.heading(f"Recoverable-set report: {name}", 1)
        written = recoverable_report(doc, study, fig_dir)
        provenance_section(doc, study)
        return _write_documents(doc, out, f"Recoverable-set report: {name}", written)
    parts = split_rows(study.results, study.manifest)
    sweeps = ic_sweeps(parts.unkicked)
    doc = Doc()
    doc.heading(f"Study report: {name}", 1)
    doc.para(
        f"{len(study.results)} scenarios: {len(parts.kicked)} kicked, {len(parts.unkicked)} without a kick, "
        f"{parts.errors} lost by the harness. "
        "Every number is read from the study's files; nothing is simulated here."
    )
    success_section(doc, parts, sweeps, study.manifest)
    headline_section(doc, parts, sweeps, study.manifest)
    invalid_section(doc, parts)
    failure_section(doc, study)
    written = recoverable_section(doc, sweeps, study.manifest, recoverable, fig_dir) if recoverable else []
    outcomes_section(doc, parts)
    torque_section(doc, parts)
    written += figure_section(doc, parts, sweeps, fig_dir)
    written += delay_section(doc, study, fig_dir)
    written += trajectory_section(doc, study, scenario, fig_dir)
    criterion_section(doc, parts, study.manifest)
    assumption_section(doc, parts, study.manifest)
    provenance_section(doc, study)
    return _write_documents(doc, out, f"Study report: {name}", written)


def _write_documents(doc: Doc, out: Path, title: str, written: list[Path]) -> ReportFiles:
    md_path, html_path = out / "report.md", out / "report.html"
    for path, text in ((md_path, to_markdown(doc, out)), (html_path, to_html(doc, title))):
        with atomic_output(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return ReportFiles(md_path, html_path, tuple(written))
