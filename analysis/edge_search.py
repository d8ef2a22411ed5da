"""One edge search of the recoverable set: which side, under which limits, with which solver settings.

``EdgeSearch`` is the one owner of the search's defaults: the recovery time,
the first collocation grid, the bisection's bracket and tolerance, the solver
and its iteration limit. ``analysis.recoverable_set.find_edge`` takes one,
``find_recovery`` reads its keyword defaults from its fields, and a study's
``[recoverable]`` table maps onto it key by key.
"""

from __future__ import annotations

from dataclasses import dataclass

from logbalance.plants.human_limits import HUMAN, TorqueLimits
from logbalance.plants.validation import check_choice, check_fields

#: The two sides of the upright equilibrium: leaning back (COM_x < 0) and forward (COM_x > 0).
SIDES = ("negative", "positive")
#: The nonlinear solvers shipped with pydrake that the search can use.
SOLVERS = ("snopt", "ipopt")


@dataclass(frozen=True)
class EdgeSearch:
    """One edge search of the recoverable set (``analysis.recoverable_set.find_edge``).

    Attributes
    ----------
    side : str
        "negative" (leaning back, COM_x < 0) or "positive" (forward).
    limits : TorqueLimits
        Torque bounds of every admissible trajectory [N m]; a spec names a
        preset ("human", "human_2x", "human_per_leg") or gives a table.
    recovery_time : float
        Time [s] by which the body must be at rest at the equilibrium, > 0.
    knots : int
        Knots of the first, uniform collocation grid, >= 3 (refinement adds
        more); 121 knots over 3 s is a step of 25 ms.
    tol : float
        Width [m] of the final bisection bracket, > 0.
    inner, outer : float
        |COM_x(0)| [m] of the bisection's first bracket, 0 < inner < outer.
    solver : str
        "snopt" or "ipopt" (both ship with pydrake).
    iterations : int
        Major iteration limit (SNOPT) or iteration limit (Ipopt) per solve, >= 1.
    """

    side: str = "positive"
    limits: TorqueLimits = HUMAN
    recovery_time: float = 3.0
    knots: int = 121
    tol: float = 1e-3
    inner: float = 0.01
    outer: float = 0.30
    solver: str = "snopt"
    iterations: int = 300

    def __post_init__(self) -> None:
        check_choice(self, "side", SIDES)
        check_choice(self, "solver", SOLVERS)
        if not isinstance(self.limits, TorqueLimits):
            raise TypeError(f"EdgeSearch.limits = {self.limits!r}: must be a TorqueLimits")
        check_fields(self, "recovery_time", "tol", "inner", "outer")
        for name, least in (("knots", 3), ("iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"EdgeSearch.{name} = {value!r}: must be an integer")
            if value < least:
                raise ValueError(f"EdgeSearch.{name} = {value!r}: must be >= {least}")
        if self.inner >= self.outer:
            raise ValueError(f"EdgeSearch.inner = {self.inner!r}: must be below outer = {self.outer!r}")
