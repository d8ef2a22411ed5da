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
    hip_force: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(G, b), shapes (N, 3, 2) and (N, 3): F_n >= min_normal_force and |F_t| <= mu F_n as G tau <= b.

    x is (N, 6) [theta, alpha, beta, rates]; rows in N: -F_n <= -F_min,
    F_t - mu F_n <= 0, -F_t - mu F_n <= 0, with F_n, F_t the log's force on
    the foot [N] under torques tau and the hip force ``hip_force`` (none when
    None). ``affine`` is q'' affine in the torques at x under that hip force
    (``dynamics.affine_in_torques``, its drift with the force's part added),
    computed here when not given.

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
        q'' affine in the torques at x under ``hip_force``, or None to compute it.
    hip_force : array (N, 2) or None
        The force on the hip [F_x, F_y] [N], world frame; None: none.
    """
    q, v = x[:, :3], x[:, 3:]
    theta = q[:, 0]
    no_force = np.zeros((len(x), 2))
    force = no_force if hip_force is None else hip_force
    drift, per_tau1, per_tau2 = affine_under_force(x, body, hip_force) if affine is None else affine
    at_rest = np.zeros_like(v)
    weight = body.total_mass * body.g
    f_n0, f_t0 = rc.split_contact_force(dynamics.contact_force(q, v, drift, force, body), theta)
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


def affine_under_force(
    x: np.ndarray,
    body: BodyParams,
    hip_force: np.ndarray | None,
    free: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a0, a1, a2), each (N, 3): q'' = a0 + a1 tau1 + a2 tau2 at x under the hip force [rad/s^2].

    ``dynamics.affine_in_torques`` when ``hip_force`` is None; otherwise its
    drift is q'' at zero torque under the force (M^-1 (J1^T F_hip - c - g));
    the torques' parts do not depend on the force.

    Parameters
    ----------
    x : array (N, 6)
        Plant states [theta, alpha, beta, rates].
    body : BodyParams
        The body.
    hip_force : array (N, 2) or None
        The force on the hip [F_x, F_y] [N], world frame; None: none.
    free : tuple or None
        ``dynamics.affine_in_torques`` at x when the caller has it; None: computed here.
    """
    q, v = x[:, :3], x[:, 3:]
    drift, per_tau1, per_tau2 = dynamics.affine_in_torques(q, v, body) if free is None else free
    if hip_force is not None:
        drift = dynamics.forward_dynamics(q, v, np.zeros((len(x), 2)), hip_force, body)
    return drift, per_tau1, per_tau2


class SafetyFilter(BatchedSystem):
    """Inputs ``tau1``, ``tau2`` (commanded, N m) and ``state``; outputs ``tau1``, ``tau2``, filtered.

    See the module docstring. ``lower`` and ``upper`` (2,) [N m] are the hard
    torque bounds (+-inf for none). ``ranges`` (with ``range_params``) adds
    the joint-range level when ``range_params.enabled``; ``contact`` (with
    ``limits``, the verdict's) the contact level when ``contact.enabled``.
    It acts before the actuators (JointTorques), so a torque-rate limit
    still bounds what is applied. With ``observed_hip_force`` it has an input
    ``hip_force`` [N] (N, 2), the estimated push on the hip
    (hip_force_observer.HipForceObserver), that both levels' rows take into
    account; without, they assume none.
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
        observed_hip_force: bool = False,
    ):
        super().__init__(batch_size)
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        mu_c = (1.0 - contact.friction_margin) * limits.mu
        f_min_c = limits.min_normal_force + contact.normal_margin
        self.declare_input("tau1", 1)
        self.declare_input("tau2", 1)
        self.declare_input("state", 6)
        inputs = ("tau1", "tau2", "state")
        if observed_hip_force:
            self.declare_input("hip_force", 2)
            inputs += ("hip_force",)

        def program(x, command, force):
            # q'' affine in the torques at the sample: one solve serves both levels' rows.
            free = affine_under_force(x, body, None)
            affine = free if force is None else affine_under_force(x, body, force, free)
            levels = []
            if contact.enabled:
                rows = contact_rows(x, body, mu_c, f_min_c, affine, force)
                if force is not None:
                    # The push may end within the period: the contact must hold without it too.
                    unpushed = contact_rows(x, body, mu_c, f_min_c, free)
                    rows = tuple(np.concatenate([a, b], axis=1) for a, b in zip(rows, unpushed, strict=True))
                levels.append(rows)
            if range_params.enabled:
                levels.append(barrier_rows(x, body, ranges, range_params.rate, range_params.margin, affine))
            return nearest_feasible(command, levels, lo, hi)

        def filtered(context):
            x = self.read(context, "state")
            command = np.clip(interleave(self.read(context, "tau1"), self.read(context, "tau2")), lo, hi)
            if not observed_hip_force:
                return program(x, command, None)
            force = self.read(context, "hip_force")
            # Instances with no push seen take the program without one (the same numbers as
            # without the observer); the program is per instance, so the split changes no bit.
            pushed = (force != 0.0).any(axis=1)
            out = np.empty_like(command)
            if (~pushed).any():
                out[~pushed] = program(x[~pushed], command[~pushed], None)
            if pushed.any():
                out[pushed] = program(x[pushed], command[pushed], force[pushed])
            return out

        self.declare_direct_outputs((("tau1", 1), ("tau2", 1)), filtered, inputs)
