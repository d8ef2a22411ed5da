"""Scenario generators: grids, distributions, initial conditions, the kick protocol, per-scenario RNG.

A study's scenarios are the product of its grid axes, each grid point
repeated ``runs`` times (the replicate is the fastest-varying index):

    scenario i = (grid point i // runs, replicate i % runs)

Every random draw of scenario i (a distributed parameter, the kick intervals,
the kick forces) comes from its own stream,

    np.random.default_rng(np.random.SeedSequence([seed, i, crc32(stream)]))

with ``stream`` the parameter's key path (e.g. "body.m1") or "kicks". So a
scenario's numbers depend only on the study's seed and its index, never on
the chunk, batch, executor or worker it lands in, and adding a distributed
parameter to a spec does not change the kicks the others drew.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants import initial_conditions as ic_families
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import STATE_NAMES
from logbalance.plants.rolling_contact import contact_distance
from logbalance.plants.validation import check_choice

#: Distribution kinds a spec may name, with their parameters.
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {"normal": ("mean", "std"), "uniform": ("low", "high")}

#: Initial-condition families: the equilibrium, or a posture of logbalance.plants.initial_conditions.
FAMILIES = ("equilibrium", *ic_families.FAMILIES)

#: Kick-force distributions of the kick protocol.
KICK_DISTRIBUTIONS = ("normal", "uniform")

#: Per kick, the columns of the results table (k = 1, 2, ...): start [s], end [s], F_x [N], F_y [N].
KICK_COLUMNS = ("t", "t_end", "F_x", "F_y")


def scenario_rng(seed: int, index: int, stream: str) -> np.random.Generator:
    """The generator of one stream of draws of scenario ``index``; a pure function of its arguments.

    Parameters
    ----------
    seed : int
        The study's seed.
    index : int
        The scenario's draw index (``draw_index``).
    stream : str
        The stream's name ("kicks", or a distribution's key path).
    """
    return np.random.default_rng(np.random.SeedSequence([seed, index, zlib.crc32(stream.encode())]))


@dataclass(frozen=True)
class Grid:
    """A swept parameter: one scenario block per value.

    Attributes
    ----------
    path : str
        Key path in the spec, e.g. "body.r".
    values : tuple
        The values, converted to the field's type (a preset name is replaced by its object).
    labels : tuple
        What the results table shows per value (the value as written).
    """

    path: str
    values: tuple
    labels: tuple


@dataclass(frozen=True)
class Distribution:
    """A parameter drawn afresh for every scenario.

    Attributes
    ----------
    path : str
        Key path in the spec, e.g. "initial.com_x".
    dist : str
        "normal" (parameters mean, std >= 0) or "uniform" (low <= high; draws in [low, high)).
    params : tuple of (str, float)
        The distribution's parameters, in DISTRIBUTIONS order, in the field's units.
    """

    path: str
    dist: str
    params: tuple[tuple[str, float], ...]

    def __post_init__(self) -> None:
        p = dict(self.params)
        if self.dist == "normal" and p["std"] < 0:
            raise ValueError(f"std = {p['std']!r}: must be >= 0")
        if self.dist == "uniform" and p["high"] < p["low"]:
            raise ValueError(f"high = {p['high']!r}: must be >= low = {p['low']!r}")

    def draw(self, seed: int, index: int) -> float:
        """Scenario ``index``'s value, drawn from the stream ``path`` of the study's ``seed``.

        Parameters
        ----------
        seed : int
            The study's seed.
        index : int
            The scenario's draw index.
        """
        rng = scenario_rng(seed, index, self.path)
        p = dict(self.params)
        if self.dist == "normal":
            return float(rng.normal(p["mean"], p["std"]))
        return float(rng.uniform(p["low"], p["high"]))

    def typical(self) -> float:
        """A value inside the support (the mean or the midpoint), to validate the spec with."""
        p = dict(self.params)
        return p["mean"] if self.dist == "normal" else 0.5 * (p["low"] + p["high"])

    def as_dict(self) -> dict[str, Any]:
        """{"dist": ..., parameter: value, ...}, as a spec writes it."""
        return {"dist": self.dist, **dict(self.params)}


def grid_point(index: int, shape: Sequence[int]) -> tuple[int, ...]:
    """Row-major multi-index of grid point ``index`` in a grid of the given shape (the first axis slowest)."""
    point = []
    for size in reversed(shape):
        index, k = divmod(index, size)
        point.append(k)
    return tuple(reversed(point))


def scenario_values(
    index: int,
    *,
    seed: int,
    runs: int,
    grids: Sequence[Grid],
    draws: Sequence[Distribution],
    common_random_numbers: bool = False,
) -> dict[str, Any]:
    """Scenario ``index``'s swept and drawn values by key path, plus "replicate".

    Draws come from scenario ``index``'s stream, or with ``common_random_numbers``
    from its replicate's (``draw_index``), the same at every grid point.

    Parameters
    ----------
    index : int
        The scenario's id.
    seed : int
        The study's seed.
    runs : int
        Replicates per grid point.
    grids : sequence of Grid
        The grid axes, the first slowest.
    draws : sequence of Distribution
        The drawn parameters.
    common_random_numbers : bool
        Whether replicates share their draws across grid points.
    """
    point = grid_point(index // runs, [len(g.values) for g in grids])
    values: dict[str, Any] = {g.path: g.values[k] for g, k in zip(grids, point, strict=True)}
    key = draw_index(index, runs, common_random_numbers)
    values.update({d.path: d.draw(seed, key) for d in draws})
    values["replicate"] = index % runs
    return values


@dataclass(frozen=True)
class InitialCondition:
    """Where a scenario starts: a posture from a named family, offsets, and joint rates.

    Attributes
    ----------
    family : str
        One of FAMILIES: "equilibrium" (the upright equilibrium of
        plants.dynamics, COM_x = 0), "rigid_lean" or "foot_roll" (the posture
        with COM_x = com_x, see plants.initial_conditions).
    com_x : float
        Target COM_x [m] of rigid_lean and foot_roll; must be 0 for "equilibrium".
    d_theta, d_alpha, d_beta : float
        Offsets [rad] added to the family's foot, leg and torso angles.
    theta_dot, alpha_dot, beta_dot : float
        Initial joint rates [rad/s].
    """

    family: str = "equilibrium"
    com_x: float = 0.0
    d_theta: float = 0.0
    d_alpha: float = 0.0
    d_beta: float = 0.0
    theta_dot: float = 0.0
    alpha_dot: float = 0.0
    beta_dot: float = 0.0

    def __post_init__(self) -> None:
        check_choice(self, "family", FAMILIES)
        if self.family == "equilibrium" and self.com_x != 0:
            raise ValueError(
                f"InitialCondition.com_x = {self.com_x!r}: the equilibrium has COM_x = 0; "
                "choose family rigid_lean or foot_roll to start elsewhere"
            )
        for name in ("com_x", "d_theta", "d_alpha", "d_beta", "theta_dot", "alpha_dot", "beta_dot"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"InitialCondition.{name} = {getattr(self, name)!r}: must be finite")


def initial_state(ic: InitialCondition, body: BodyParams, singular_margin: float = 0.0) -> np.ndarray:
    """The (6,) plant state [theta, alpha, beta [rad], rates [rad/s]] of an initial condition.

    Raises ValueError (with the offending field named as "InitialCondition.<field>")
    where the family cannot reach com_x, or where the foot angle puts the
    contact within ``singular_margin`` [m] of the ankle (l0 = r theta, where
    Eq. (1) is singular).

    Parameters
    ----------
    ic : InitialCondition
        The family, its COM_x(0) and the offsets.
    body : BodyParams
        The body.
    singular_margin : float
        Least distance [m] of the contact from the ankle.
    """
    if ic.family == "equilibrium":
        x = dynamics.equilibrium(body).state.copy()
    else:
        try:
            x = np.array(ic_families.initial_state(ic.family, ic.com_x, body), dtype=float)
        except ValueError as err:
            raise ValueError(f"InitialCondition.com_x = {ic.com_x!r}: {err}") from None
    x[:3] += (ic.d_theta, ic.d_alpha, ic.d_beta)
    x[3:] = (ic.theta_dot, ic.alpha_dot, ic.beta_dot)
    distance = float(contact_distance(x[0], body))
    if abs(distance) <= max(singular_margin, 1e-9):
        raise ValueError(
            f"InitialCondition.d_theta = {ic.d_theta!r}: theta = {x[0]:.6g} rad puts the contact "
            f"{abs(distance):.3g} m from the ankle, where Eq. (1) is singular (l0 = r theta at "
            f"{body.theta_singular:.6g} rad); keep it more than criteria.singular_margin = "
            f"{singular_margin} m away"
        )
    return x


def initial_columns(x0: np.ndarray, body: BodyParams) -> dict[str, np.ndarray]:
    """Results columns of (n, 6) initial states: initial_<state name> and initial_COM_x [m].

    Parameters
    ----------
    x0 : ndarray
        (n, 6) initial states [rad, rad/s].
    body : BodyParams
        The body, for the COM.
    """
    columns = {f"initial_{name}": x0[:, j] for j, name in enumerate(STATE_NAMES)}
    columns["initial_COM_x"] = dynamics.com(x0[:, :3], x0[:, 3:], body)[:, 0]
    return columns


@dataclass(frozen=True)
class KickProtocol:
    """Horizontal hip kicks at distinct random intervals, as in the paper.

    The first ``window`` seconds are cut into window / duration intervals;
    ``count`` distinct ones are drawn uniformly, and each carries a horizontal
    hip force F_x drawn from the force distribution, signed as drawn
    (F_y = 0). The paper: 3 kicks of 0.1 s among the first 8 s, F_x ~ N(50 N, 80 N).

    Attributes
    ----------
    count : int
        Kicks per scenario, >= 0. Default 0 (no disturbance); the other
        defaults are the paper's protocol.
    window : float
        Kicks start within [0, window) [s], > 0.
    duration : float
        Length of each kick and interval [s], > 0; window / duration must be an integer >= count.
    distribution : str
        Of F_x: "normal" (mean, std) or "uniform" (mean +- sqrt(3) std: the same mean and std).
    mean : float
        Mean of F_x [N].
    std : float
        Standard deviation of F_x [N], >= 0.
    """

    count: int = 0
    window: float = 8.0
    duration: float = 0.1
    distribution: str = "normal"
    mean: float = 50.0
    std: float = 80.0

    def __post_init__(self) -> None:
        if self.count < 0:
            raise ValueError(f"KickProtocol.count = {self.count!r}: must be >= 0")
        for name in ("window", "duration"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"KickProtocol.{name} = {getattr(self, name)!r}: must be > 0")
        if not math.isfinite(self.mean):
            raise ValueError(f"KickProtocol.mean = {self.mean!r}: must be finite")
        if not (math.isfinite(self.std) and self.std >= 0):
            raise ValueError(f"KickProtocol.std = {self.std!r}: must be >= 0")
        check_choice(self, "distribution", KICK_DISTRIBUTIONS)
        intervals = self.window / self.duration
        if abs(intervals - round(intervals)) > 1e-9 * intervals:
            raise ValueError(
                f"KickProtocol.duration = {self.duration!r}: "
                f"must divide window = {self.window!r} into whole intervals"
            )
        if self.count > round(intervals):
            raise ValueError(
                f"KickProtocol.count = {self.count!r}: must be <= the {round(intervals)} intervals of "
                f"{self.duration} s in window = {self.window} s"
            )

    @property
    def intervals(self) -> int:
        """Number of candidate intervals, window / duration."""
        return round(self.window / self.duration)


def draw_index(index: int, runs: int, common_random_numbers: bool) -> int:
    """Whose random stream scenario ``index`` draws from: its own, or its replicate's.

    With common random numbers, replicate r of every grid point gets the same
    draws (the same kicks), so grid points differ only in what is swept: the
    comparison between them is paired, and a study of one grid point draws
    exactly what a study without the grid drew for the same seed.

    Parameters
    ----------
    index : int
        The scenario's id.
    runs : int
        Replicates per grid point.
    common_random_numbers : bool
        Whether replicates share their draws across grid points.
    """
    return index % runs if common_random_numbers else index


def kick_schedule(protocol: KickProtocol, seed: int, index: int) -> np.ndarray:
    """Scenario ``index``'s (count, 4) kicks [t_start, t_end [s], F_x, F_y [N]], in time order.

    Parameters
    ----------
    protocol : KickProtocol
        The kicks to draw.
    seed : int
        The study's seed.
    index : int
        The scenario's draw index (``draw_index``).
    """
    rng = scenario_rng(seed, index, "kicks")
    slots = np.sort(rng.choice(protocol.intervals, size=protocol.count, replace=False))
    if protocol.distribution == "normal":
        force = rng.normal(protocol.mean, protocol.std, size=protocol.count)
    else:
        half = math.sqrt(3.0) * protocol.std
        force = rng.uniform(protocol.mean - half, protocol.mean + half, size=protocol.count)
    kicks = np.zeros((protocol.count, 4))
    kicks[:, 0] = slots * protocol.duration
    kicks[:, 1] = (slots + 1) * protocol.duration
    kicks[:, 2] = force
    return kicks


def kick_columns(kicks: np.ndarray, max_kicks: int) -> dict[str, np.ndarray]:
    """Results columns kick<k>_t, _t_end [s], _F_x, _F_y [N] (k = 1..max_kicks) of (n, K, 4) kicks.

    NaN where a scenario has fewer kicks.

    Parameters
    ----------
    kicks : ndarray
        (n, K, 4) schedules.
    max_kicks : int
        Kicks per scenario in the table.
    """
    n = len(kicks)
    columns = {}
    for k in range(max_kicks):
        for j, name in enumerate(KICK_COLUMNS):
            columns[f"kick{k + 1}_{name}"] = kicks[:, k, j] if k < kicks.shape[1] else np.full(n, np.nan)
    return columns


def stack_kicks(schedules: Sequence[np.ndarray], max_kicks: int) -> np.ndarray:
    """(n, max_kicks, 4) array of per-scenario (count_i, 4) schedules; missing kicks are NaN rows."""
    out = np.full((len(schedules), max_kicks, 4), np.nan)
    for i, s in enumerate(schedules):
        out[i, : len(s)] = s
    return out


def last_kick_start(kicks: np.ndarray) -> np.ndarray:
    """Start [s] of each scenario's last kick, from (n, K, 4) kicks with NaN rows for none; NaN if none."""
    starts = kicks[:, :, 0]
    out = np.full(len(kicks), np.nan)
    some = ~np.isnan(starts).all(axis=1)
    out[some] = np.nanmax(starts[some], axis=1)
    return out
