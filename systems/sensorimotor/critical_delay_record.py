"""The analytical critical delays of a study's loop, as the study directory keeps them (CRITICAL_DELAY_FILE).

A JSON object beside results.parquet: the control period, the largest delay
searched, and the critical total delay [periods and s] of the linearized Case 1
loop without compensation and with the state predictor (null where the loop
stays stable up to the largest delay searched; analysis/delay_margin.py). The
study side writes it (``logbalance.studies.delay_margin_record``); reports read
it and never compute it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from logbalance.plants.validation import InputError

#: The file's name in a study directory.
CRITICAL_DELAY_FILE = "critical_delay.json"


@dataclass(frozen=True)
class CriticalDelays:
    """The critical total delays of one loop.

    Attributes
    ----------
    period : float
        The control period h [s].
    max_periods : int
        The largest total delay searched [periods].
    uncompensated : int or None
        The critical delay [periods] without compensation; None: stable up to max_periods.
    predictor : int or None
        The critical delay [periods] with the state predictor; None: stable up to max_periods.
    """

    period: float
    max_periods: int
    uncompensated: int | None
    predictor: int | None

    def seconds(self, which: str) -> float | None:
        """The critical delay ``which`` ("uncompensated" or "predictor") in seconds; None if none found.

        Parameters
        ----------
        which : str
            "uncompensated" or "predictor".
        """
        periods = getattr(self, which)
        return None if periods is None else periods * self.period

    def as_dict(self) -> dict[str, Any]:
        """The JSON object: the fields, and each delay also in seconds (``<name>_s``)."""
        out: dict[str, Any] = asdict(self)
        for which in ("uncompensated", "predictor"):
            out[f"{which}_s"] = self.seconds(which)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str) -> CriticalDelays:
        """The record of a JSON object; InputError naming ``source`` and the key if malformed.

        Parameters
        ----------
        data : dict
            The parsed file.
        source : str
            The file's name in messages.
        """

        def periods(key: str) -> int | None:
            value = data.get(key)
            if value is None:
                return None
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(f"{source}: {key} = {value!r}: must be a whole number of periods >= 0")
            return value

        period = data.get("period")
        if (
            isinstance(period, bool)
            or not isinstance(period, (int, float))
            or not (math.isfinite(period) and period > 0)
        ):
            raise InputError(f"{source}: period = {period!r}: must be a control period > 0 [s]")
        top = periods("max_periods")
        if top is None:
            raise InputError(f"{source}: max_periods: missing")
        return cls(float(period), top, periods("uncompensated"), periods("predictor"))
