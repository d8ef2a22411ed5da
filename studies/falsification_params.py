"""The ``[falsification]`` table: which search, its CMA-ES settings, the kick protocol it searches within.

The bounds of the search (``analysis.kick_search.KickBox``) come from the
protocol (``studies.scenarios.KickProtocol``, its nested table
``[falsification.kicks]``): its count of kicks, the window they start in,
its kick duration as the longest kick, and its force distribution's support
as the force bounds (a uniform distribution's own; a normal one's
mean +- ``force_sigmas`` std, as it has none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from logbalance.analysis.kick_search import KickBox, largest_given_impulse
from logbalance.plants.validation import check_choice
from logbalance.studies.scenarios import KickProtocol

#: The searches: the smallest impulse that fails, or the worst timing of a given impulse.
SEARCHES = ("smallest_impulse", "worst_timing")


def _paper_kicks() -> KickProtocol:
    """The paper's protocol: three kicks (KickProtocol's other defaults)."""
    return KickProtocol(count=3)


@dataclass(frozen=True)
class Falsification:
    """One CMA-ES search for kicks that make the controller fail (``studies.falsification_study``).

    Attributes
    ----------
    search : str
        One of SEARCHES: "smallest_impulse" minimizes the schedule's impulse
        among failing runs (``analysis.failure_margin.smallest_impulse_objective``);
        "worst_timing" places the given ``impulse`` where the run comes nearest
        to failing (``worst_timing_objective``).
    population : int
        Candidates per generation, >= 2: one batch of the simulator each.
    generations : int
        Generations at most, >= 1 (CMA-ES may stop earlier on its own criteria).
    sigma0 : float
        CMA-ES's initial step size in the unit cube, in (0, 1]; the search starts at its centre.
    impulse : float or None
        The given impulse [N s] of "worst_timing", > 0, split equally among the
        kicks; required there. Read by "worst_timing" only, so that one spec
        may sweep ``search`` over both.
    penalty : float
        [N s] per unit of survival margin added to a surviving run's impulse
        in "smallest_impulse", > 0.
    force_sigmas : float
        Force bounds of a normal force distribution: mean +- force_sigmas std, > 0.
    min_duration : float
        Shortest kick [s], at least the control period and at most the
        protocol's duration (the longest kick).
    stop_on_failure : bool
        End a "worst_timing" search after its first generation holding a
        failing run (it has then shown a timing that fails the impulse). Read
        by "worst_timing" only: "smallest_impulse" goes on, to lower the
        failing impulse.
    kicks : KickProtocol
        The protocol whose bounds are searched; default the paper's (3 kicks of
        0.1 s in the first 8 s, F_x ~ N(50 N, 80 N)).
    reference : str
        A study directory of the protocol's random draws, for the report to set
        the search beside (relative paths from the spec file's folder); "" for none.
    """

    search: str = "smallest_impulse"
    population: int = 32
    generations: int = 20
    sigma0: float = 0.3
    impulse: float | None = None
    penalty: float = 1000.0
    force_sigmas: float = 3.0
    min_duration: float = 0.01
    stop_on_failure: bool = False
    kicks: KickProtocol = field(default_factory=_paper_kicks)
    reference: str = ""

    def __post_init__(self) -> None:
        check_choice(self, "search", SEARCHES)
        for name, least in (("population", 2), ("generations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"Falsification.{name} = {value!r}: must be an integer >= {least}")
        if not (math.isfinite(self.sigma0) and 0 < self.sigma0 <= 1):
            raise ValueError(f"Falsification.sigma0 = {self.sigma0!r}: must be in (0, 1]")
        for name in ("penalty", "force_sigmas", "min_duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Falsification.{name} = {value!r}: must be > 0")
        if self.impulse is not None and not (math.isfinite(self.impulse) and self.impulse > 0):
            raise ValueError(f"Falsification.impulse = {self.impulse!r}: must be > 0")
        if self.search == "worst_timing" and self.impulse is None:
            raise ValueError("Falsification.impulse = None: worst_timing needs the given impulse")
        if self.kicks.count < 1:
            raise ValueError(
                f"Falsification.kicks = {self.kicks!r}: the protocol must have kicks (count >= 1)"
            )
        if self.min_duration > self.kicks.duration:
            raise ValueError(
                f"Falsification.min_duration = {self.min_duration!r}: must be <= kicks.duration = "
                f"{self.kicks.duration!r}"
            )

    def force_bounds(self) -> tuple[float, float]:
        """(low, high) F_x [N]: the protocol's force support (module docstring)."""
        k = self.kicks
        half = (math.sqrt(3.0) if k.distribution == "uniform" else self.force_sigmas) * k.std
        if half == 0:
            raise ValueError(f"Falsification.kicks = {k!r}: a force of std 0 leaves nothing to search")
        return k.mean - half, k.mean + half

    def box(self, period: float) -> KickBox:
        """The search's bounds on the control grid of ``period`` [s] (ValueError naming the field if none).

        Parameters
        ----------
        period : float
            The controller's control period [s].
        """
        low, high = self.force_bounds()
        k = self.kicks
        for name, value in (("min_duration", self.min_duration), ("kicks.duration", k.duration)):
            if (
                abs(value / period - round(value / period)) > 1e-9 * max(1.0, value / period)
                or value < period
            ):
                raise ValueError(
                    f"Falsification.{name} = {value!r}: must be a whole number >= 1 of control periods "
                    f"({period!r} s)"
                )
        box = KickBox(k.count, k.window, self.min_duration, k.duration, low, high, period)
        if self.impulse is not None and self.impulse > largest_given_impulse(box):
            raise ValueError(
                f"Falsification.impulse = {self.impulse!r}: above the {largest_given_impulse(box):.6g} N s "
                f"that {k.count} kicks of at most {k.duration} s and |F_x| <= {max(abs(low), abs(high)):.6g} "
                "N carry"
            )
        return box
