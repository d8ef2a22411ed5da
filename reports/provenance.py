"""The report's provenance section: the results file, and every manifest entry as written."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from logbalance.reports.document import Doc
from logbalance.results.study_files import MANIFEST, RESULTS, Study


def provenance_section(doc: Doc, study: Study) -> None:
    """Add to ``doc`` the results file of ``study`` and its manifest: scalars in a table, the spec as JSON.

    Parameters
    ----------
    doc : Doc
        The report being written.
    study : Study
        The study reported.
    """
    doc.heading("Provenance")
    m = study.manifest
    rows = [["results", f"{study.directory / RESULTS} ({len(study.results)} rows)"]]
    if not m:
        rows.append(["manifest", f"no {MANIFEST}"])
    spec_keys = [k for k in m if "spec" in str(k) or "resolved" in str(k)]
    for key, value in m.items():
        if key in spec_keys:
            continue
        if isinstance(value, dict):
            rows += [[f"{key}.{k}", _short(v)] for k, v in value.items()]
        else:
            rows.append([str(key), _short(value)])
    doc.table(["item", "value"], rows)
    for key in spec_keys:
        doc.para(f"Manifest `{key}`:")
        doc.code(json.dumps(m[key], indent=2, sort_keys=True, default=str))


def _short(value: Any) -> str:
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        v = np.asarray(value, dtype=float)
        return f"{len(v)} values, sum {v.sum():.4g}, median {np.median(v):.4g}, max {v.max():.4g}"
    text = value if isinstance(value, str) else json.dumps(value, default=str)
    return text if len(text) <= 300 else text[:297] + "..."
