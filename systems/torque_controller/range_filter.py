"""The joint-range conditions of the safety filter (a control barrier function), and its program.

The paper's model has no joint ranges; the fall monitor has (FallCriteria).
The safety filter (systems/torque_controller/safety_filter.py), between the torque commands and
the actuators, changes [tau1, tau2] as little as it must so that no ankle or
hip range is crossed. For each range
written as h(q) = (limit - margin) - s . q >= 0 (the joint rows of
``JointRanges.linear_bounds``), it asks the exponential barrier condition of
relative degree two,

    h'' + 2 lam h' + lam^2 h >= 0,

which keeps h >= 0 for all time when it holds from a start with h >= 0 and
h' >= -lam h (Nguyen & Sreenath 2016, "Exponential control barrier functions
for enforcing high relative-degree safety-critical constraints"). With
h' = -s . v and h'' = -s . q'', and q'' = M^-1 (B tau - c - g) affine in tau
(Eq. (1) without the hip force, which the controller does not measure), each
condition is a half-plane in (tau1, tau2):

    (s . M^-1 B) tau <= s . M^-1 (c + g) - 2 lam s . v + lam^2 h.

``nearest_feasible`` returns the torque nearest the command in the Euclidean
norm [N m] that meets the rows of each priority
level in turn within hard torque bounds. The two-variable program is solved
exactly, per instance, by enumerating its candidate active sets (none, each
row, each pair of rows). Where a level's rows cannot all be met, it takes
the candidates with that level's least total violation and goes on to the
next level among them. Every operation is elementwise, so an instance's
torque does not depend on its batch.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JOINT_ROWS, JointRanges

#: Stand-in for an absent torque bound [N m]: far outside any torque the controller commands.
UNBOUNDED = 1e9
#: Slack [N m] within which a candidate counts as meeting a row.
FEASIBILITY_TOL = 1e-7


def barrier_rows(
    x: np.ndarray,
    body: BodyParams,
    ranges: JointRanges,
    rate: float,
    margin: float,
    affine: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(G, b), shapes (N, 4, 2) and (N, 4): the barrier conditions as G tau <= b [N m].

    x is (N, 6) [theta, alpha, beta, rates]; rows in the order of
    ``JointRanges.linear_bounds``' joint rows. ``affine`` is
    ``dynamics.affine_in_torques`` at x (q'' at tau = 0, d q''/d tau_k),
    computed here when not given.

    Parameters
    ----------
    x : array (N, 6)
        Plant states [theta, alpha, beta, rates].
    body : BodyParams
        The body.
    ranges : JointRanges
        The joint ranges.
    rate : float
        The barrier's rate lam [1/s].
    margin : float
        How far inside each range [rad].
    affine : tuple or None
        dynamics.affine_in_torques at x, or None to compute it.
    """
    q, v = x[:, :3], x[:, 3:]
    drift, per_tau1, per_tau2 = dynamics.affine_in_torques(q, v, body) if affine is None else affine
    n = x.shape[0]
    a, ub = ranges.linear_bounds()
    s, limit = a[JOINT_ROWS], ub[JOINT_ROWS] - margin

    def dot(row: np.ndarray, w: np.ndarray) -> np.ndarray:
        return row[0] * w[:, 0] + row[1] * w[:, 1] + row[2] * w[:, 2]

    g = np.zeros((n, len(s), 2))
    b = np.zeros((n, len(s)))
    for i, row in enumerate(s):
        h = limit[i] - dot(row, q)
        h_dot = -dot(row, v)
        g[:, i, 0] = dot(row, per_tau1)
        g[:, i, 1] = dot(row, per_tau2)
        b[:, i] = -dot(row, drift) + 2.0 * rate * h_dot + rate**2 * h
    return g, b


def nearest_feasible(
    command: np.ndarray,
    levels: Sequence[tuple[np.ndarray, np.ndarray]],
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """(N, 2) torques nearest ``command``, rows kept by priority, within the bounds.

    command (N, 2); ``levels`` a sequence of (g (N, m, 2), b (N, m)), the
    rows g tau <= b of each priority level, highest first; ``lower``,
    ``upper`` (2,) [N m]. The bounds are hard. The program is lexicographic: the least
    summed violation of the first level's rows, then, among those, of the
    second's, and so on, then the nearest to the command. ``command`` must
    lie within the bounds.
    """
    lower, upper = np.clip(lower, -UNBOUNDED, UNBOUNDED), np.clip(upper, -UNBOUNDED, UNBOUNDED)
    levels = [(g, b) for g, b in levels if g.shape[1]]
    if not levels:
        return command
    # Most instances, most of the time, already meet every row: only the others are solved.
    met = np.ones(len(command), dtype=bool)
    for g, b in levels:
        met &= (g[..., 0] * command[:, :1] + g[..., 1] * command[:, 1:] <= b).all(axis=1)
    if met.all():
        return command
    out = command.copy()
    bad = ~met
    out[bad] = _solve(command[bad], [(g[bad], b[bad]) for g, b in levels], lower, upper)
    # The bounds are hard: a candidate on a bound lands on it to the last bit.
    return np.clip(out, lower, upper)


def _solve(
    command: np.ndarray,
    levels: list[tuple[np.ndarray, np.ndarray]],
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """nearest_feasible's program by enumeration of its active sets (finite bounds).

    In z = tau - command every row is a line; the optimum of each
    level's least-violation program and of the final projection lies at an
    intersection of two rows' lines or at the projection onto one, so those
    candidates (and z = 0) hold it.
    """
    n = command.shape[0]
    g = np.concatenate([gl for gl, _ in levels], axis=1)
    b = np.concatenate([bl for _, bl in levels], axis=1)
    sizes = [gl.shape[1] for gl, _ in levels]
    box_g = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    box_b = np.concatenate([upper - command, command - lower], axis=1)
    gz = np.concatenate([g, np.broadcast_to(box_g, (n, 4, 2))], axis=1)
    cz = np.concatenate([b - (g[..., 0] * command[:, :1] + g[..., 1] * command[:, 1:]), box_b], axis=1)
    rows = gz.shape[1]
    soft = g.shape[1]

    candidates = [np.zeros((n, 2))]
    for i in range(rows):
        gi, ci = gz[:, i], cz[:, i]
        norm2 = gi[:, 0] ** 2 + gi[:, 1] ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            candidates.append(np.where(norm2[:, None] > 0, gi * (ci / norm2)[:, None], np.nan))
    for i, j in itertools.combinations(range(rows), 2):
        gi, gj, ci, cj = gz[:, i], gz[:, j], cz[:, i], cz[:, j]
        det = gi[:, 0] * gj[:, 1] - gi[:, 1] * gj[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            z0 = (ci * gj[:, 1] - cj * gi[:, 1]) / det
            z1 = (gi[:, 0] * cj - gj[:, 0] * ci) / det
        ok = np.abs(det) > 1e-12
        candidates.append(np.where(ok[:, None], np.column_stack([z0, z1]), np.nan))
    z = np.stack(candidates, axis=1)  # (N, K, 2)

    # (N, K, rows): by how much candidate k exceeds each row
    excess = gz[:, None, :, 0] * z[..., 0:1] + gz[:, None, :, 1] * z[..., 1:2] - cz[:, None, :]
    excess = np.where(np.isnan(excess), np.inf, excess)
    within_bounds = (excess[..., soft:] <= FEASIBILITY_TOL).all(axis=-1)
    # Lexicographic: within the bounds, then each level's least violation in turn, then nearest.
    keep = within_bounds
    start = 0
    for size in sizes:
        violation = np.clip(excess[..., start : start + size], 0.0, None).sum(axis=-1)
        violation = np.where(violation <= FEASIBILITY_TOL, 0.0, violation)
        key = np.where(keep, violation, np.inf)
        best = key.min(axis=1, keepdims=True)
        keep = keep & (key <= best * (1.0 + 1e-9) + FEASIBILITY_TOL)
        start += size
    cost = np.where(keep, z[..., 0] ** 2 + z[..., 1] ** 2, np.inf)
    chosen = z[np.arange(n), np.argmin(cost, axis=1)]
    return command + chosen
