"""Case 3's capture filter: the hip torque that keeps the extrapolated COM inside its band.

Case 3 restores the torso, and braking the torso pushes the lower body the
other way (the C4 tau2 term of its model). Without this layer the extrapolated
centre of mass XCoM = COM_x + COM_x_dot / omega0 can leave the band that
sends Case 3 back to Case 2, and the supervisor then alternates 2 <-> 3 in
short episodes: a chattering (Filippov sliding) motion on the band's edge,
with Case 2's hip torque holding the XCoM and Case 3's restoring the torso in
turn. This layer makes that motion's equivalent control explicit (Utkin
1977): in Case 3 it changes tau2 as little as it must for the first-order
barrier condition of each edge of |XCoM| <= band,

    d/dt (band - XCoM) + lam (band - XCoM) >= 0,
    d/dt (band + XCoM) + lam (band + XCoM) >= 0,

to hold, so that the XCoM does not cross the band while Case 3 acts (Ames et
al. 2017, "Control barrier function based quadratic programs for safety
critical systems"). XCoM has relative degree one in the torques:

    XCoM' = COM_x_dot + COM_x'' / omega0,
    COM_x'' = (d COM_x / d q) q'' + (velocity terms),
    q'' = M^-1 (B tau - c - g),

affine in tau2 with tau1 as the ankle PID commands it (the hip force, which
the controller does not measure, taken as zero). Each condition is then a
bound on tau2; where the two conflict, tau2 is held nearest the command
between them (the least summed violation). Outside Case 3 the torque passes
unchanged, and so it does with |XCoM| at or beyond ``max_xcom``
(ControllerParams.capture_max_xcom, the supervisor's com_enter_case2, the
band of Case 1): the barrier keeps the XCoM in a band it is in, and a COM
handed over outside that band is falling, which is Case 2's work (3 -> 2).
The joint-range filter (range_filter.py) acts after this layer, so the
anatomical ranges keep priority over the band.
"""

from __future__ import annotations

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.batched import BatchedSystem
from logbalance.systems.torque_controller.controller_params import CaptureFilterParams


def xcom_rate_affine(
    x: np.ndarray, tau1: np.ndarray, body: BodyParams, omega0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The XCoM and its rate as an affine function of tau2: XCoM' = d0 + d1 tau2 [m/s].

    Parameters
    ----------
    x : (N, 6) array
        Plant states [theta, alpha, beta, rates] [rad, rad/s].
    tau1 : (N,) array
        The ankle torque [N m], held as given.
    body : BodyParams
        The body.
    omega0 : float
        sqrt(g / L) [1/s], the XCoM's extrapolation rate.

    Returns
    -------
    (xcom, d0, d1) : (N,) arrays
        XCoM [m], d0 [m/s] and d1 [m/(s N m)], with no hip force.
    """
    q, v = x[:, :3], x[:, 3:]
    no_force = np.zeros((x.shape[0], 2))
    drift, per_tau1, per_tau2 = dynamics.affine_in_torques(q, v, body)

    def com_x_accel(v: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        # Newton for the whole body (the foot is massless): COM_x'' = the log's F_x / total mass.
        return dynamics.contact_force(q, v, qdd, no_force, body)[0] / body.total_mass

    c = dynamics.com(q, v, body)
    com_x, com_x_dot = c[:, 0], c[:, 2]
    accel0 = com_x_accel(v, drift + per_tau1 * tau1[:, None])
    accel1 = com_x_accel(np.zeros_like(v), per_tau2)  # the linear part: no velocity terms
    return com_x + com_x_dot / omega0, com_x_dot + accel0 / omega0, accel1 / omega0


def capture_tau2(
    tau2: np.ndarray, xcom: np.ndarray, d0: np.ndarray, d1: np.ndarray, band: float, rate: float
) -> np.ndarray:
    """tau2 (N,) nearest the command with -rate (band + xcom) <= d0 + d1 tau2 <= rate (band - xcom).

    Parameters
    ----------
    tau2 : (N,) array
        The commanded hip torque [N m].
    xcom, d0, d1 : (N,) arrays
        xcom_rate_affine's XCoM [m] and XCoM' = d0 + d1 tau2 [m/s].
    band : float
        The band's half-width [m].
    rate : float
        The barrier's rate lam [1/s].
    """
    hi_rate, lo_rate = rate * (band - xcom), -rate * (band + xcom)
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (hi_rate - d0) / d1, (lo_rate - d0) / d1
    lower, upper = np.where(d1 > 0, b, a), np.where(d1 > 0, a, b)
    usable = np.isfinite(lower) & np.isfinite(upper) & (np.abs(d1) > 0)
    # An empty interval (lower > upper): every tau2 between its ends violates the pair by the same
    # total, so clipping to the ends in either order serves both cases.
    clipped = np.clip(tau2, np.minimum(lower, upper), np.maximum(lower, upper))
    return np.where(usable, clipped, tau2)


class CaptureFilter(BatchedSystem):
    """Inputs ``tau1``, ``tau2`` [N m], ``state``, ``case``; output ``tau2`` [N m]; see the module docstring.

    Parameters
    ----------
    body : BodyParams
        The body.
    params : CaptureFilterParams
        The band and the barrier's rate.
    omega0 : float
        The supervisor's sqrt(g / L) [1/s].
    max_xcom : float
        |XCoM| [m] at and beyond which the torque passes unchanged
        (ControllerParams.capture_max_xcom; inf: the filter acts at every XCoM).
    batch_size : int
        Instances N.
    """

    def __init__(
        self,
        body: BodyParams,
        params: CaptureFilterParams,
        omega0: float,
        max_xcom: float,
        batch_size: int = 1,
    ):
        super().__init__(batch_size)
        self.declare_input("tau1", 1)
        self.declare_input("tau2", 1)
        self.declare_input("state", 6)
        self.declare_input("case", 1)

        def law(context):
            tau2, state = self.read(context, "tau2")[:, 0], self.read(context, "state")
            in3 = self.read(context, "case")[:, 0] == 3
            if not in3.any():
                return tau2[:, None]
            xcom, d0, d1 = xcom_rate_affine(state[in3], self.read(context, "tau1")[in3, 0], body, omega0)
            bounded = capture_tau2(tau2[in3], xcom, d0, d1, params.band, params.rate)
            bounded = np.where(np.abs(xcom) < max_xcom, bounded, tau2[in3])
            out = tau2.copy()
            out[in3] = bounded
            return out[:, None]

        self.declare_direct_output("tau2", 1, law, ("tau1", "tau2", "state", "case"))
