"""The safety filter: one program per sample that keeps the contact, the torques and the joints valid.

Between the torque commands and the actuators, this layer returns the torque
[tau1, tau2] nearest the command that keeps, in order of priority,

1. the torque bounds (hard): the ankle PID's contact floor, the controller's
   own torque limits and the verdict's (``plants.validity.ValidityLimits``);
2. the contact's conditions (``ContactFilterParams``): the friction cone
   |F_t| <= mu_c F_n and F_n >= F_min_c, with mu_c and F_min_c derived from
   the verdict's mu and minimum normal force;
3. the joint ranges' barrier conditions (``range_filter.barrier_rows``);
4. the planners' command (the nearest point in the Euclidean norm of the torques [N m]).

The contact's conditions are affine in the torques at a given state: with
q'' = a0 + a1 tau1 + a2 tau2 (``dynamics.affine_in_torques``, no hip force,
which the controller does not measure), the log's force on the foot is, by
Newton for the whole body (``dynamics.contact_force``),

    F_c(tau) = F_c(0) + (sum_i m_i J_i a1) tau1 + (sum_i m_i J_i a2) tau2,

and F_n = n . F_c, F_t = t . F_c in the contact frame (``rolling_contact``).
So each condition is a half-plane in (tau1, tau2), as the joints' are, and
``range_filter.nearest_feasible`` solves the whole program exactly. Where a
level cannot be met within the bounds, the least violation of that level is
taken (and the next level decides among those torques); the verdict then
records the violation.

.. pydrake_system::
    name: SafetyFilter
    input_ports:
    - tau1   commanded ankle torque [N m]
    - tau2   commanded hip torque [N m]
    - state  [theta, alpha, beta, rates] (the controller's sample)
    output_ports:
    - tau1   filtered ankle torque [N m]
    - tau2   filtered hip torque [N m]
"""

from __future__ import annotations

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JointRanges
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.batched import BatchedSystem, interleave
from logbalance.systems.torque_controller.controller_params import ContactFilterParams, RangeFilterParams
from logbalance.systems.torque_controller.range_filter import barrier_rows, nearest_feasible


def contact_rows(
    x: np.ndarray,
    body: BodyParams,
    mu: float,
    min_normal_force: float,
    affine: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(G, b), shapes (N, 3, 2) and (N, 3): F_n >= min_normal_force and |F_t| <= mu F_n as G tau <= b.

    x is (N, 6) [theta, alpha, beta, rates]; rows in N: -F_n <= -F_min,
    F_t - mu F_n <= 0, -F_t - mu F_n <= 0, with F_n, F_t the log's force on
    the foot [N] under torques tau and no hip force. ``affine`` is
    ``dynamics.affine_in_torques`` at x, computed here when not given.

    Parameters
    ----------
    x : array (N, 6)
        Plant states [theta, alpha, beta, rates].
    body : BodyParams
        The body.
    mu : float
        The friction coefficient the filter keeps [1].
    min_normal_force : float
        The least normal force it keeps [N].
    affine : tuple or None
        dynamics.affine_in_torques at x, or None to compute it.
    """
    q, v = x[:, :3], x[:, 3:]
    theta = q[:, 0]
    drift, per_tau1, per_tau2 = dynamics.affine_in_torques(q, v, body) if affine is None else affine
    no_force = np.zeros((len(x), 2))
    at_rest = np.zeros_like(v)
    weight = body.total_mass * body.g
    f_n0, f_t0 = rc.split_contact_force(dynamics.contact_force(q, v, drift, no_force, body), theta)
    per_unit = []
    for per_tau in (per_tau1, per_tau2):
        # The force's part linear in the torque: Newton with the rates and gravity taken out.
        fx, fy = dynamics.contact_force(q, at_rest, per_tau, no_force, body)
        per_unit.append(rc.split_contact_force((fx, fy - weight), theta))
    (n1, t1), (n2, t2) = per_unit
    g = np.stack(
        [
            np.stack([-n1, -n2], axis=-1),
            np.stack([t1 - mu * n1, t2 - mu * n2], axis=-1),
            np.stack([-t1 - mu * n1, -t2 - mu * n2], axis=-1),
        ],
        axis=1,
    )
    b = np.stack([f_n0 - min_normal_force, mu * f_n0 - f_t0, mu * f_n0 + f_t0], axis=1)
    return g, b


class SafetyFilter(BatchedSystem):
    """Inputs ``tau1``, ``tau2`` (commanded, N m) and ``state``; outputs ``tau1``, ``tau2``, filtered.

    See the module docstring. ``lower`` and ``upper`` (2,) [N m] are the hard
    torque bounds (+-inf for none). ``ranges`` (with ``range_params``) adds
    the joint-range level when ``range_params.enabled``; ``contact`` (with
    ``limits``, the verdict's) the contact level when ``contact.enabled``.
    It acts before the actuators (JointTorques), so a torque-rate limit
    still bounds what is applied.
    """

    def __init__(
        self,
        body: BodyParams,
        ranges: JointRanges,
        range_params: RangeFilterParams,
        contact: ContactFilterParams,
        limits: ValidityLimits,
        lower: np.ndarray,
        upper: np.ndarray,
        batch_size: int = 1,
    ):
        super().__init__(batch_size)
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        mu_c = (1.0 - contact.friction_margin) * limits.mu
        f_min_c = limits.min_normal_force + contact.normal_margin
        self.declare_input("tau1", 1)
        self.declare_input("tau2", 1)
        self.declare_input("state", 6)

        def filtered(context):
            x = self.read(context, "state")
            command = np.clip(interleave(self.read(context, "tau1"), self.read(context, "tau2")), lo, hi)
            # q'' affine in the torques at the sample: one solve serves both levels' rows.
            affine = dynamics.affine_in_torques(x[:, :3], x[:, 3:], body)
            levels = []
            if contact.enabled:
                levels.append(contact_rows(x, body, mu_c, f_min_c, affine))
            if range_params.enabled:
                levels.append(barrier_rows(x, body, ranges, range_params.rate, range_params.margin, affine))
            return nearest_feasible(command, levels, lo, hi)

        self.declare_direct_outputs((("tau1", 1), ("tau2", 1)), filtered, ("tau1", "tau2", "state"))
