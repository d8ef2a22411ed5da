"""A report as a document: blocks rendered to Markdown and to a self-contained HTML page.

``Doc`` collects headings, paragraphs, tables, figures and code blocks;
``to_markdown`` links figures from their files and ``to_html`` embeds them as
base64 PNG (no external CSS, JS or image). Text formatting helpers for the
report's numbers are here too: lengths in cm, rates as "k of n (rate %;
95 % CI)", peak torques [N m] beside the human limits.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from logbalance.plants.human_limits import HUMAN
from logbalance.reports import statistics as st


@dataclass
class Doc:
    """A report as a list of blocks (headings, paragraphs, tables, figures, code), rendered twice.

    Attributes
    ----------
    blocks : list of tuple
        The blocks in order, each (kind, ...): ("h", level, text), ("p", text),
        ("table", header, rows), ("figure", png, caption), ("code", text).
    """

    blocks: list[tuple] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        """Add a heading ``text`` at ``level`` (1 the title, 2 a section)."""
        self.blocks.append(("h", level, text))

    def para(self, text: str) -> None:
        """Add a paragraph ``text`` (`code` spans allowed)."""
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        """Add a table with the column names ``header`` and the cells ``rows``; "no runs" if it has none."""
        rows = rows or [["no runs", *[""] * (len(header) - 1)]]
        self.blocks.append(("table", header, rows))

    def figure(self, png: Path, caption: str) -> None:
        """Add the figure file ``png`` with its ``caption``."""
        self.blocks.append(("figure", png, caption))

    def code(self, text: str) -> None:
        """Add a preformatted block ``text``."""
        self.blocks.append(("code", text))


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(doc: Doc, out_dir: Path) -> str:
    """Markdown of doc; figures linked relative to ``out_dir``."""
    parts = []
    for block in doc.blocks:
        kind = block[0]
        if kind == "h":
            parts.append(f"{'#' * block[1]} {block[2]}")
        elif kind == "p":
            parts.append(block[1])
        elif kind == "table":
            header, rows = block[1], block[2]
            lines = ["| " + " | ".join(_md_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
            parts.append("\n".join(lines))
        elif kind == "figure":
            parts.append(f"![{block[2]}]({block[1].relative_to(out_dir).as_posix()})\n\n*{block[2]}*")
        elif kind == "code":
            parts.append(f"```\n{block[1]}\n```")
    return "\n\n".join(parts) + "\n"


def _inline(text: str) -> str:
    """HTML of one line of text: escaped, with `code` spans."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(str(text)))


_CSS = (
    "body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.4}"
    "table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #bbb;padding:.25em .5em;"
    "text-align:left;vertical-align:top}th{background:#eee}figure{margin:1em 0}img{max-width:100%}"
    "pre{background:#f6f6f6;padding:.5em;overflow:auto}code{background:#f3f3f3}"
)


def to_html(doc: Doc, title: str) -> str:
    """A self-contained HTML page of doc titled ``title``.

    Figures are embedded as base64 PNG; no external CSS, JS or image.
    """
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
    ]
    for block in doc.blocks:
        kind = block[0]
        if kind == "h":
            parts.append(f"<h{block[1]}>{_inline(block[2])}</h{block[1]}>")
        elif kind == "p":
            parts.append(f"<p>{_inline(block[1])}</p>")
        elif kind == "table":
            head = "".join(f"<th>{_inline(h)}</th>" for h in block[1])
            body = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in block[2]
            )
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "figure":
            # Embedded, so the page is one file that opens offline and anywhere it is copied.
            data = base64.b64encode(block[1].read_bytes()).decode("ascii")
            caption = _inline(block[2])
            parts.append(
                f'<figure><img alt="{html.escape(block[2])}" src="data:image/png;base64,{data}">'
                f"<figcaption>{caption}</figcaption></figure>"
            )
        elif kind == "code":
            parts.append(f"<pre>{html.escape(block[1])}</pre>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def num(x: float | None, fmt: str = ".3g", unit: str = "") -> str:
    """x in format ``fmt`` followed by ``unit``; "-" for None or a non-finite x."""
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:{fmt}}{(' ' + unit) if unit else ''}"


def rate_text(p: st.Proportion) -> str:
    """p as "k of n (rate %; 95 % CI low-high %)", or "no runs"."""
    if p.trials == 0:
        return "no runs"
    ci = f"{100 * p.confidence:g} % CI {100 * p.low:.1f}-{100 * p.high:.1f} %"
    return f"{p.successes} of {p.trials} ({100 * p.rate:.1f} %; {ci})"


def torques_text(df: pd.DataFrame) -> str:
    """Median / 95th percentile of df's peak |tau1| and |tau2| [N m] beside the HUMAN limits; "-" if none."""
    t = st.peak_torques(df)
    if not np.isfinite(t["tau1_median"]):
        return "-"
    return (
        f"tau1 {t['tau1_median']:.0f} / {t['tau1_q']:.0f}, tau2 {t['tau2_median']:.0f} / {t['tau2_q']:.0f} "
        f"(limits {HUMAN.upper[0]:g}, {HUMAN.upper[1]:g})"
    )


def cm(x: float | None) -> str:
    """A length x [m] in cm to three digits; "-" for None."""
    return "-" if x is None else f"{100 * x:.3g}"
