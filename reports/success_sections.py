"""The report's sections on success: valid success beside the paper's criterion, invalid runs, outcomes,
peak torques.

Every rate is read from the success columns the simulator wrote (``success``:
stabilized and valid; ``stabilized``: the paper's criterion) and carries its
Wilson 95 % interval; a table without the verdict says so. Torques in N m,
beside ``logbalance.plants.human_limits.HUMAN`` (both legs).
"""

from __future__ import annotations

from typing import Any

from logbalance.plants.human_limits import HUMAN, HUMAN_PER_LEG
from logbalance.reports import figures
from logbalance.reports import statistics as st
from logbalance.reports import verdict as vd
from logbalance.reports.document import Doc, num, rate_text, torques_text
from logbalance.reports.study_rows import NOT_IN_STUDY, Parts, Sweep, lacks, span_text

# --- success, valid and by the paper's criterion ----------------------------------------------------


def success_section(doc: Doc, parts: Parts, sweeps: list[Sweep], manifest: dict[str, Any]) -> None:
    """Add the report's lead to ``doc``: valid success, with the paper's criterion beside it, each labelled.

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    sweeps : list of Sweep
        The study's IC sweeps; each adds its stabilizable range.
    manifest : dict
        The study's manifest.json (the validity limits named).
    """
    lead, rows = parts.lead, parts.rows
    paper = st.success_rate(rows, st.PAPER_CRITERION)
    doc.heading("Success")
    verdict = lead is not vd.PAPER
    if verdict:
        valid = st.success_rate(rows, lead.column)
        invalid = int((st.success_mask(rows, st.PAPER_CRITERION) & ~st.success_mask(rows, lead.column)).sum())
        doc.para(
            f"Valid success {rate_text(valid)}: runs stabilized and within "
            f"{vd.validity_limits(manifest, rows)} at every control sample "
            f"(the results' `{lead.column}` column, the simulator's verdict). Paper's criterion "
            f"{rate_text(paper)} (`{st.PAPER_CRITERION}`; contact and torque limits not checked). "
            f"{invalid} runs stabilized by the paper's criterion broke a limit and are not successes. "
            "Every other rate in this report is valid success unless it says the paper's criterion."
        )
    else:
        doc.para(
            f"{vd.NO_VERDICT[0].upper()}{vd.NO_VERDICT[1:]}: every rate in this report is the paper's "
            f"criterion (`{st.PAPER_CRITERION}`; contact and torque limits not checked), and a run it "
            f"counts may have slipped, lifted off or exceeded a human torque. Paper's criterion "
            f"{rate_text(paper)}."
        )
    table = []
    for name, pool in (
        ("all runs", rows),
        ("kicked", parts.kicked),
        ("no kick", parts.unkicked),
    ):
        if not len(pool):
            continue
        broke = st.success_mask(pool, st.PAPER_CRITERION) & ~st.success_mask(pool, lead.column)
        table.append(
            [
                name,
                rate_text(st.success_rate(pool, lead.column)) if verdict else vd.NO_VERDICT,
                rate_text(st.success_rate(pool, st.PAPER_CRITERION)),
                str(int(broke.sum())) if verdict else "-",
            ]
        )
    for s in sweeps:
        table.append(
            [
                "stabilizable initial COM_x" + (f" ({s.label})" if s.label else ""),
                span_text(s.found) if verdict else vd.NO_VERDICT,
                span_text(s.paper),
                "-",
            ]
        )
    doc.table(
        ["runs", lead.label if verdict else "valid success", vd.PAPER.label, "stabilized but invalid"], table
    )


def invalid_section(doc: Doc, parts: Parts) -> None:
    """Add to ``doc`` the invalid runs by the limit each broke first, and every limit's worst margins.

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    """
    doc.heading("Invalid runs: the limit broken first, and the margins")
    rows = parts.rows
    if parts.lead is vd.PAPER:
        doc.para(f"{vd.NO_VERDICT[0].upper()}{vd.NO_VERDICT[1:]}.")
        return
    if lacks(doc, rows, ("valid", "first_violation", "first_violation_time")):
        return
    counts = st.violation_counts(rows)
    invalid = ~st.success_mask(rows, "valid")
    p = st.wilson_interval(int(invalid.sum()), len(rows))
    times = rows.loc[invalid, "first_violation_time"].astype(float)
    stabilized = int(counts["stabilized"].sum())
    doc.para(
        f"Invalid {rate_text(p)}: runs that broke a limit at some control sample; {stabilized} of them "
        "were stabilized by the paper's criterion. First violation at median "
        f"{num(times.median(), '.3g', 's')} "
        "(from the start of the run). A margin is a limit's worst slack over a run, in the limit's unit: "
        "mu F_n - |F_t| [N], F_n - F_min [N], distance of the contact inside the sole [m], torque to its "
        "bound [N m], angle to the joint's range [rad]; negative means violated."
    )
    doc.table(
        ["first limit broken", "runs", "share of invalid", "of them stabilized", "median time", "latest"],
        [
            [
                r.limit,
                str(r.runs),
                _num_pct(r.share),
                str(r.stabilized),
                num(r.time_median, ".3g", "s"),
                num(r.time_max, ".3g", "s"),
            ]
            for r in counts.itertuples()
        ],
    )
    margins = st.margin_summary(rows, 0.05)
    if not len(margins):
        doc.para(f"{NOT_IN_STUDY}: the results table has no margin_ column")
        return
    doc.table(
        ["limit", "unit", "runs checked", "median margin", "5th percentile", "worst", "runs below 0"],
        [
            [
                r.limit,
                r.unit,
                str(r.n),
                num(r.median, ".3g"),
                num(r.q, ".3g"),
                num(r.min, ".3g"),
                str(r.violated),
            ]
            if r.n
            else [r.limit, r.unit, "0", "not checked", "", "", ""]
            for r in margins.itertuples()
        ],
    )


def _num_pct(share: float) -> str:
    return num(100 * share, ".1f", "%")


def torque_section(doc: Doc, parts: Parts) -> None:
    """Add to ``doc`` the peak torques of each group of ``parts`` beside the human limits.

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    """
    doc.heading("Peak torques and human limits")
    lo, hi, leg = HUMAN.lower, HUMAN.upper, HUMAN_PER_LEG
    doc.para(
        "Limits: `logbalance.plants.human_limits.HUMAN`, both legs in parallel as the planar model lumps "
        f"them: tau1 in [{lo[0]:g}, {hi[0]:g}] N m, tau2 in [{lo[1]:g}, {hi[1]:g}] N m, twice the per-leg "
        f"isometric maximal voluntary torques (ankle plantarflexion {leg.upper[0]:g} N m, Anderson, Madigan "
        f"& Nussbaum 2007, J Biomech 40:3105; hip extension {leg.upper[1]:g} N m and flexion "
        f"{-leg.lower[1]:g} N m, Harbo, Brincks & Andersen 2012, Eur J Appl Physiol 112:267). The recorded "
        "peaks are of |tau|, without sign."
    )
    lead = parts.lead
    ok = st.success_mask(parts.rows, lead.column)
    pools = [
        ("all runs", parts.rows),
        (lead.runs, parts.rows[ok]),
        (f"not a {lead.run}", parts.rows[~ok]),
        (f"kicked, {lead.runs}", parts.kicked[st.success_mask(parts.kicked, lead.column)]),
    ]
    if lead is not vd.PAPER:
        broke = st.success_mask(parts.rows, st.PAPER_CRITERION) & ~ok
        pools.insert(3, ("stabilized by the paper's criterion but invalid", parts.rows[broke]))
    rows = []
    for name, pool in pools:
        if not len(pool):
            continue
        t = st.peak_torques(pool)
        rows.append(
            [
                name,
                str(len(pool)),
                num(t["tau1_median"], ".0f"),
                num(t["tau1_q"], ".0f"),
                f"{HUMAN.upper[0]:g}",
                num(t["tau2_median"], ".0f"),
                num(t["tau2_q"], ".0f"),
                f"{HUMAN.upper[1]:g}",
            ]
        )
    doc.table(
        ["runs", "n", "tau1 median", "tau1 95 %", "tau1 limit", "tau2 median", "tau2 95 %", "tau2 limit"],
        rows,
    )


def outcomes_section(doc: Doc, parts: Parts) -> None:
    """Add to ``doc`` each group's rates, peak torques and outcomes (``figures.outcome``).

    Parameters
    ----------
    doc : Doc
        The report being written.
    parts : Parts
        The results' rows, grouped.
    """
    doc.heading("Outcomes")
    verdict = parts.lead is not vd.PAPER
    rows = []
    for name, pool in (
        ("all runs", parts.rows),
        ("kicked", parts.kicked),
        ("no kick", parts.unkicked),
    ):
        if len(pool):
            kinds = figures.outcome(pool).value_counts()
            rates = [rate_text(st.success_rate(pool, c)) for c in (parts.lead.column, st.PAPER_CRITERION)]
            rows.append(
                [
                    name,
                    *(rates if verdict else rates[1:]),
                    torques_text(pool),
                    ", ".join(f"{k} {v}" for k, v in kinds.items()),
                ]
            )
    if parts.errors:
        dashes = ["-", "-"] if verdict else ["-"]
        rows.append(
            ["lost by the harness (error)", *dashes, "-", f"{parts.errors} rows, left out of every rate"]
        )
    rates = ["valid success", "paper's criterion"] if verdict else ["paper's criterion (no validity verdict)"]
    doc.table(["runs", *rates, "peak torques median / 95 % [N m]", "outcomes"], rows)
