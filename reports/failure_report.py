"""The report's section on a failure-explanation study: did a valid recovery exist where a run failed?

It reads the columns a ``kind = "failure_explanation"`` study wrote (``failure``,
``explained_kick``, ``during_kick``, ``kick_end_COM_x``, ``kick_end_COM_x_dot``,
``recovery``, ``recovery_guesses``, ``recovery_solve_time``) and the
manifest's resolved ``[explanation]`` and ``[validity]`` tables; it computes
no physics and re-judges no run. The failures (rows that are no valid success)
split by the search's verdict (``analysis.failure_recovery.VERDICTS``):
"no recovery found", "the controller missed one" (a valid recovery was found
from the state the controller was in), "undecided" (the solver stopped for a
numerical reason); and the controller's valid success as a share of the
recoverable runs, k / (k + m) for k valid successes and m failures with a
recovery found, with Wilson intervals (``RecoverableShare``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from logbalance.reports import statistics as st
from logbalance.reports import verdict as vd
from logbalance.reports.document import Doc, num, rate_text
from logbalance.results.study_files import Study

#: The ``recovery`` column's values (``analysis.failure_recovery.VERDICTS``, which a report may not import;
#: tests/test_failure_explanation.py holds the two equal) and their words in the report.
NOT_FOUND, FOUND, UNDECIDED = "no_recovery_found", "recovery_found", "undecided"
VERDICT_WORDS = {NOT_FOUND: "no recovery found", FOUND: "the controller missed one", UNDECIDED: "undecided"}


def is_failure_explanation(study: Study) -> bool:
    """Whether the study is a failure-explanation study (its table has the ``recovery`` column).

    Parameters
    ----------
    study : Study
        The study directory's contents.
    """
    return "recovery" in study.results


def failure_split(rows: pd.DataFrame) -> pd.DataFrame:
    """Failures by reason and by when they came (during the explained kick or after it), counted per verdict.

    Parameters
    ----------
    rows : DataFrame
        Result rows without errors; failures have a non-empty ``recovery``.

    Returns
    -------
    DataFrame
        One row per (failure, during_kick) with a column per verdict and ``failures``.
    """
    failed = rows[rows["recovery"].fillna("") != ""]
    counts = (
        failed.assign(during_kick=failed["during_kick"].fillna(False).astype(bool))
        .groupby(["failure", "during_kick", "recovery"])
        .size()
        .unstack("recovery", fill_value=0)
        .reindex(columns=list(VERDICT_WORDS), fill_value=0)
    )
    counts["failures"] = counts.sum(axis=1)
    return counts.reset_index()


@dataclass(frozen=True)
class RecoverableShare:
    """The valid successes k as a share of the recoverable runs, three ways, with Wilson intervals.

    Attributes
    ----------
    found : Proportion
        k of (k + m), m the failures with a recovery found (the section's share).
    with_undecided : Proportion
        k of (k + m + u), u the undecided failures counted as recoverable too.
    after_kick : Proportion
        k of (k + m'), m' those of the m that failed after the explained kick's end: a failure
        during the kick broke its limit before the state the recovery starts from.
    """

    found: st.Proportion
    with_undecided: st.Proportion
    after_kick: st.Proportion


def recoverable_share(rows: pd.DataFrame) -> RecoverableShare:
    """The valid successes as a share of the recoverable runs (``RecoverableShare``).

    Parameters
    ----------
    rows : DataFrame
        Result rows without errors (``success``, ``recovery`` and ``during_kick`` columns).
    """
    k = int(rows["success"].fillna(False).astype(bool).sum())
    verdicts = rows["recovery"].fillna("")
    found = verdicts == FOUND
    after = found & ~rows["during_kick"].fillna(False).astype(bool)
    m, u = int(found.sum()), int((verdicts == UNDECIDED).sum())
    return RecoverableShare(
        found=st.wilson_interval(k, k + m),
        with_undecided=st.wilson_interval(k, k + m + u),
        after_kick=st.wilson_interval(k, k + int(after.sum())),
    )


def _search_text(manifest: dict[str, Any]) -> str:
    search = manifest.get("resolved", {}).get("explanation", {})
    if not search:
        return "the recovery search (its settings are not in the manifest)"
    guesses = ", then ".join(f"`{g}`" for g in search.get("guesses", []))
    return (
        f"{str(search.get('solver', '?')).upper()} on a Hermite-Simpson collocation of "
        f"{search.get('knots', '?')} knots over {search.get('recovery_time', '?')} s (refined where a "
        f"re-integrated segment misses), from each initial guess in turn until one is found: {guesses}"
    )


def _contact_text(manifest: dict[str, Any]) -> str:
    margin = manifest.get("resolved", {}).get("explanation", {}).get("contact_margin")
    within = f"{1 - margin:g} of" if isinstance(margin, int | float) else "inside"
    return f"in the search the contact on the foot is |theta| within {within} its heel edge or singular angle"


def failure_section(doc: Doc, study: Study) -> None:
    """Add the section "Every failure explained" for a failure-explanation study; nothing for another study.

    Parameters
    ----------
    doc : Doc
        The report.
    study : Study
        The study directory's contents.
    """
    if not is_failure_explanation(study):
        return
    rows = study.results[study.results["error"] == ""]
    failed = rows[rows["recovery"].fillna("") != ""]
    doc.heading("Every failure explained: did a valid recovery exist?")
    doc.para(
        f"For each of the {len(failed)} runs that are no valid success: the state at the end of the kick "
        "with the latest start before its failure (its first violation or fall; the last kick for a run "
        "that broke no limit but did not settle), and from it a trajectory optimization for a torque "
        "history that brings the body to rest at the equilibrium within the same limits as the verdict "
        f"({vd.validity_limits(study.manifest, rows)}; {_contact_text(study.manifest)}): "
        f"{_search_text(study.manifest)}. A recovery counts as found only when the "
        "trajectory passes independent checks (collocation defect, every constraint at every knot and "
        "midpoint, each segment re-integrated)."
    )
    doc.para(
        '"No recovery found" means every guess ended at the solver\'s local infeasibility verdict (or the '
        'state was already outside a joint range): a local NLP\'s "infeasible" is no proof that none '
        'exists. "Undecided": the solver stopped for a numerical reason and no guess found one. "The '
        'controller missed one": a valid recovery existed from the state the controller was in.'
    )
    split = failure_split(rows)
    table = [
        [
            str(r["failure"]),
            "during the kick" if r["during_kick"] else "after the kick",
            str(int(r["failures"])),
            *(str(int(r[v])) for v in VERDICT_WORDS),
        ]
        for _, r in split.iterrows()
    ]
    totals = split[["failures", *VERDICT_WORDS]].sum()
    table.append(["all", "", *(str(int(totals[c])) for c in ["failures", *VERDICT_WORDS])])
    doc.table(["failure (first)", "when", "runs", *VERDICT_WORDS.values()], table)
    share = recoverable_share(rows)
    doc.para(
        f"Valid success among all {len(rows)} runs: "
        f"{rate_text(st.wilson_interval(int(rows['success'].fillna(False).astype(bool).sum()), len(rows)))}. "
        "As a share of the recoverable runs (valid successes and failures with a recovery found): "
        f"{rate_text(share.found)}; counting the undecided as recoverable too: "
        f"{rate_text(share.with_undecided)}. A failure during its kick broke a limit before the state the "
        "search starts from, so its recovery shows that the body could be brought back from the kick's "
        "end, not that the run could have stayed valid; counting only the failures after the kick as "
        f"recoverable: {rate_text(share.after_kick)}."
    )
    doc.table(["verdict", "runs", "median COM_x [cm]", "median COM_x' [m/s]", "mean solve time [s]"], [
        [
            words,
            str(len(part)),
            num(100 * float(np.median(part["kick_end_COM_x"])) if len(part) else None),
            num(float(np.median(part["kick_end_COM_x_dot"])) if len(part) else None),
            num(float(part["recovery_solve_time"].mean()) if len(part) else None, ".0f"),
        ]
        for verdict, words in VERDICT_WORDS.items()
        for part in [failed[failed["recovery"] == verdict]]
    ])  # fmt: skip
    total = num(float(failed["recovery_solve_time"].sum()), ".0f", "s")
    doc.para(
        "COM_x and COM_x' are at the end of the explained kick; the solve time is the solver's wall time "
        f"summed over the guesses tried (all failures: {total})."
    )
