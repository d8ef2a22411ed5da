"""The falsification's trace as a figure: the best objective found against the simulations spent.

One panel per search of the study. For the smallest failing impulse, the
smallest failing impulse found so far [N s] (drawn once the search has
found one), the best objective so far (dotted: the impulse plus the
penalty of a surviving run, which CMA-ES minimizes), every failing
candidate's impulse (grey) and, dashed, the smallest failing impulse among
a reference study's random draws; for the worst timing, the lowest survival margin so
far, with the verdict's edge at 0 (below it the run fails).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from logbalance.reports.figures import save


def running_best(trace: pd.DataFrame, search: str) -> tuple[np.ndarray, np.ndarray]:
    """(simulations, best so far) of one search's trace, in the order the candidates ran.

    The best is the smallest failing impulse [N s] for "smallest_impulse"
    (NaN before the first failure), the lowest survival margin for
    "worst_timing".

    Parameters
    ----------
    trace : DataFrame
        One search's candidates (``simulations``, ``success``, ``impulse``, ``survival_margin``).
    search : str
        "smallest_impulse" or "worst_timing".
    """
    t = trace.sort_values("simulations")
    if search == "smallest_impulse":
        failing = ~t["success"].fillna(False).astype(bool)
        value = np.where(failing, t["impulse"].to_numpy(float), np.inf)
    else:
        value = t["survival_margin"].to_numpy(float)
    best = np.minimum.accumulate(value)
    return t["simulations"].to_numpy(float), np.where(np.isinf(best), np.nan, best)


def plot_trace(
    trace: pd.DataFrame, searches: dict[int, str], reference_impulse: float | None, path: Path
) -> tuple[Path, Path]:
    """Draw each search's running best against its simulations; write ``path`` as PNG and SVG.

    Parameters
    ----------
    trace : DataFrame
        Every candidate of the study (``scenario`` names its search).
    searches : dict of int to str
        Each scenario's search ("smallest_impulse" or "worst_timing").
    reference_impulse : float or None
        The smallest failing impulse among the reference's random draws [N s]; None: not drawn.
    path : Path
        Where to write (suffix replaced).
    """
    kinds = sorted(set(searches.values()))
    fig = Figure(figsize=(6.4, 3.2 * len(kinds)))
    axes = fig.subplots(len(kinds), 1, squeeze=False)[:, 0]
    for ax, kind in zip(axes, kinds, strict=True):
        for scenario, search in sorted(searches.items()):
            if search != kind:
                continue
            rows = trace.loc[trace["scenario"] == scenario].sort_values("simulations")
            x, best = running_best(rows, kind)
            line = ax.step(x, best, where="post", label=f"search {scenario}")[0]
            if kind == "smallest_impulse":
                objective = np.minimum.accumulate(rows["objective"].to_numpy(float))
                ax.step(
                    x,
                    objective,
                    where="post",
                    lw=0.8,
                    ls=":",
                    color=line.get_color(),
                    label=f"search {scenario}: best objective so far (impulse + penalty)",
                )
                failing = ~rows["success"].fillna(False).astype(bool)
                ax.plot(
                    rows.loc[failing, "simulations"],
                    rows.loc[failing, "impulse"],
                    ".",
                    ms=2,
                    alpha=0.4,
                    color="grey",
                    label="failing candidates",
                )
        if kind == "smallest_impulse":
            if reference_impulse is not None:
                ax.axhline(reference_impulse, ls="--", color="k", label="smallest failing random draw")
            ax.set_ylabel("smallest failing impulse so far [N s]")
        else:
            ax.axhline(0.0, ls="--", color="k", label="verdict's edge (below: fails)")
            ax.set_ylabel("lowest survival margin so far")
        ax.set_xlabel("simulations")
        ax.set_title(kind.replace("_", " "))
        ax.legend(fontsize="small")
    fig.tight_layout()
    return save(fig, path)
