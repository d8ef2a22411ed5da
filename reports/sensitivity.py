"""How the stabilized rate depends on the criterion's bands: the simulator's rule re-applied.

The rule is ``systems.loop.stabilization.stabilized``, the one the simulator
wrote the ``stabilized`` column with; here it is applied to the recorded
window columns at other COM bands, with and without the convergence test.
The re-applied rows are the paper's criterion (no contact or torque limit).
"""

from __future__ import annotations

import pandas as pd

from logbalance.reports.rates import (
    PAPER_CRITERION,
    VALID_SUCCESS,
    has_verdict,
    peak_torques,
    success_mask,
    usable,
    wilson_interval,
)
from logbalance.systems.loop.stabilization import STABILIZATION_COLUMNS, stabilized

#: COM bands [m] the rule is re-applied at.
COM_BANDS = (0.005, 0.01, 0.02, 0.05)


def criterion_sensitivity(
    df: pd.DataFrame,
    com_bands: tuple[float, ...] = COM_BANDS,
    *,
    beta_band: float | None,
    settled: float,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """The stabilized rate as run, and with the simulator's rule re-applied at each COM band.

    Parameters
    ----------
    df : DataFrame
        Results with the columns of ``STABILIZATION_COLUMNS``.
    com_bands : tuple of float
        Bands on |COM_x| over the final window [m].
    beta_band : float or None
        Band on |beta_tilde| over the final window [rad], as the study ran
        it; None: not re-applied.
    settled : float
        |COM_x| [m] that counts as at rest, as the study ran it.
    confidence : float
        Of the Wilson intervals.

    Returns
    -------
    DataFrame
        Columns criterion, com_band [m] (NaN as run), converging (None as
        run), n, stabilized, rate, rate_low, rate_high, and the median and
        95 % quantile of the peak torques [N m] of the runs counted.
    """
    rows = usable(df)
    records = []

    def record(name: str, band: float | None, converging: bool | None, mask: pd.Series) -> None:
        p = wilson_interval(int(mask.sum()), len(rows), confidence)
        records.append(
            {
                "criterion": name,
                "com_band": band,
                "converging": converging,
                "n": p.trials,
                "stabilized": p.successes,
                "rate": p.rate,
                "rate_low": p.low,
                "rate_high": p.high,
                **peak_torques(rows[mask]),
            }
        )

    record("as run (stabilized column)", None, None, success_mask(rows, PAPER_CRITERION))
    if has_verdict(rows):
        record("as run, and valid (success column)", None, None, success_mask(rows, VALID_SUCCESS))
    columns = {c: rows[c] for c in STABILIZATION_COLUMNS}
    columns["fallen"] = rows["fallen"].astype("boolean").fillna(True).astype(bool)
    for band in com_bands:
        for converging in (True, False):
            mask = stabilized(
                columns, com_band=band, beta_band=beta_band, settled=settled, converging=converging
            )
            label = f"|COM_x| <= {band * 100:g} cm, {'converging' if converging else 'any'}"
            record(label, band, converging, mask)
    return pd.DataFrame.from_records(records)
