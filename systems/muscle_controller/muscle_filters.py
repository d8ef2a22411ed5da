"""The filters from desired muscle forces to activations: Eqs. (lqr_filter) and (pid_filter).

Forces here are the active parts F_i - F_i^0 = a_i F_i^max [N] of
Eq. (muscle_activation); activations are in [0, 1]. Both equations write
a = max{., 1}, which is never below 1: min{., 1} is meant (NOTES.md).

    lqr_filter:  a = min{ softplus_k(F_des) / F^max, 1 },  softplus_k(F) = ln(1 + e^(k F)) / k
    pid_filter:  F1_des = max(F_ankle_des, 0),  F2_des = max(-F_ankle_des, 0),
                 F_i_des <- SmoothingFunction(F_i_des)  (a first-order low-pass here),
                 a_i = min{ F_i_des / F_i^max, 1 }

The paper's softplus is k = 1/N; k is a parameter so the corner can be made
narrower or wider.
"""

from __future__ import annotations

import math

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.muscle_params import MuscleParams
from logbalance.systems.batched import BatchedSystem, interleave


def softplus(force: np.ndarray, sharpness: float) -> np.ndarray:
    """ln(1 + exp(k F)) / k [N], elementwise, without overflow (k = sharpness [1/N]).

    Parameters
    ----------
    force : array
        Force [N].
    sharpness : float
        k [1/N], > 0.
    """
    return np.logaddexp(0.0, sharpness * np.asarray(force, dtype=float)) / sharpness


def lqr_filter(force_des: np.ndarray, f_max: np.ndarray, sharpness: float) -> np.ndarray:
    """Eq. (lqr_filter) with min: a = min(softplus_k(F_des) / F^max, 1) [1], in (0, 1].

    Parameters
    ----------
    force_des : array (..., m)
        Desired active forces [N], either sign.
    f_max : array (m,)
        Maximal forces [N].
    sharpness : float
        The softplus's k [1/N].
    """
    return np.minimum(softplus(force_des, sharpness) / np.asarray(f_max, dtype=float), 1.0)


def split_ankle_force(f_ankle_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (pid_filter)'s split: (F1_des, F2_des) = (max(F, 0), max(-F, 0)) [N].

    Parameters
    ----------
    f_ankle_des : array
        Desired ankle force [N]: > 0 for the dorsiflexor F1, < 0 for the plantarflexor F2.
    """
    f = np.asarray(f_ankle_des, dtype=float)
    return np.maximum(f, 0.0), np.maximum(-f, 0.0)


class SoftplusActivation(BatchedSystem):
    """Eq. (lqr_filter) per muscle: input ``F_des`` [N] (width m), output ``activation`` [1] (width m).

    Direct feedthrough, memoryless.
    """

    def __init__(self, f_max: np.ndarray, sharpness: float, batch_size: int = 1):
        super().__init__(batch_size)
        f_max = np.asarray(f_max, dtype=float).reshape(-1)
        self.declare_input("F_des", len(f_max))
        self.declare_direct_output(
            "activation",
            len(f_max),
            lambda c: lqr_filter(self.read(c, "F_des"), f_max, sharpness),
            ("F_des",),
        )


class AnkleForceFilter(BatchedSystem):
    """Eq. (pid_filter): F_ankle_des [N] -> (a1, a2) [1], smoothed, normalized, floored.

    Inputs ``F_ankle_des`` [N] and ``state`` (the held sample, for the moment
    arms of the contact floor); output ``activation`` [a1, a2].

    The split forces pass a first-order low-pass of time constant T (the
    paper's unnamed SmoothingFunction; T = 0 passes them through), discretized
    exactly for the period h: y_k = y_{k-1} + c (u_k - y_{k-1}), c = 1 -
    exp(-h / T). The output is y_k itself (no extra sample of delay); the
    discrete state (declared only for T > 0) holds y_{k-1}.

    With ``passive_feedforward`` the force before the split is F_ankle_des +
    (tau_p(q) - tau1_eq) / h1(q) [N], tau_p(q) = F2^0 h2(q) - F1^0 h1(q) the
    ankle torque of the muscles at zero activation at the held posture q and
    tau1_eq = tau_p at the equilibrium: the passive torque's change with the
    posture is carried by the muscle that opposes it, so the muscles' ankle
    torque is tau1_eq minus the PID's share, as the torque PID's is.

    With a contact floor tau_min [N m], F1_des is capped so that the ankle
    torque of the muscles, tau1 = (F2^0 + F2) h2 - (F1^0 + F1) h1, stays >=
    tau_min: the massless foot presses on the log with tau1 / (l0 - r theta),
    so a lower tau1 would need the log to pull.
    """

    def __init__(
        self,
        body: BodyParams,
        muscle: MuscleParams,
        period: float,
        smoothing_time: float,
        contact_floor: float | None,
        batch_size: int = 1,
        passive_feedforward: bool = False,
    ):
        super().__init__(batch_size)
        f_max = np.array(muscle.F_max[:2])
        f0 = mg.equilibrium_forces(body, muscle)
        h_eq = np.asarray(mg.moment_arms(dynamics.equilibrium(body).q, body, muscle), dtype=float)
        tau1_eq = f0[1] * h_eq[1] - f0[0] * h_eq[0]
        c = 1.0 if smoothing_time == 0 else 1.0 - math.exp(-period / smoothing_time)
        self.declare_input("F_ankle_des", 1)
        self.declare_input("state", 6)
        # Memory only when there is smoothing: a state nothing updates would be a spurious mode.
        self._held = self.DeclareDiscreteState(np.zeros(2 * self.batch_size)) if smoothing_time > 0 else None

        def arms(context) -> np.ndarray:
            return np.asarray(mg.moment_arms(self.read(context, "state")[:, :3], body, muscle), dtype=float)

        def smoothed(context) -> np.ndarray:
            force = self.read(context, "F_ankle_des")[:, 0]
            if passive_feedforward:
                h = arms(context)
                force = force + (f0[1] * h[:, 1] - f0[0] * h[:, 0] - tau1_eq) / h[:, 0]
            f1, f2 = split_ankle_force(force)
            if self._held is None:
                return interleave(f1, f2)
            previous = context.get_discrete_state(self._held).get_value().reshape(self.batch_size, 2)
            return previous + c * (interleave(f1, f2) - previous)

        def law(context) -> np.ndarray:
            f = smoothed(context)
            if contact_floor is not None:
                h = arms(context)
                cap = ((f0[1] + f[:, 1]) * h[:, 1] - f0[0] * h[:, 0] - contact_floor) / h[:, 0]
                f = interleave(np.minimum(f[:, 0], np.maximum(cap, 0.0)), f[:, 1])
            return np.minimum(f / f_max, 1.0)

        def update(context, discrete_state) -> None:
            discrete_state.get_mutable_vector(self._held).SetFromVector(smoothed(context).reshape(-1))

        tickets = {self._inputs[n][0].ticket() for n in ("F_ankle_des", "state")}
        if self._held is not None:
            tickets.add(self.xd_ticket())
        self.DeclareVectorOutputPort(
            "activation",
            2 * self.batch_size,
            lambda ctx, out: out.SetFromVector(law(ctx).reshape(-1)),
            prerequisites_of_calc=tickets,
        )
        if smoothing_time > 0:
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)


class ActivationMux(BatchedSystem):
    """Inputs ``ankle`` [a1, a2] and ``hip`` [a3, a4]; output ``activation`` [a1, a2, a3, a4] per instance."""

    def __init__(self, batch_size: int = 1):
        super().__init__(batch_size)
        self.declare_input("ankle", 2)
        self.declare_input("hip", 2)
        self.declare_direct_output(
            "activation",
            4,
            lambda c: interleave(self.read(c, "ankle"), self.read(c, "hip")),
            ("ankle", "hip"),
        )
