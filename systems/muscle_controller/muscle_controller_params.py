"""Every gain and constant of the muscle controller, in one place.

The paper's muscle controller (Sec. "Muscle controller") drives four
activations a1..a4 instead of the torques tau1, tau2, and covers Case 1 only:
a hip LQR designed on the linearized hip-with-muscles model gives F3_des,
F4_des, which the softplus filter of Eq. (lqr_filter) turns into a3, a4; the
Case 1 ankle planner's theta_des is tracked by a PID whose output F_ankle_des
Eq. (pid_filter) splits into F1_des, F2_des and normalizes to a1, a2. As with
the torque controller, the paper publishes no gains: the defaults are this
project's choices (see the module ``logbalance.systems.loop.muscle_closed_loop``).

Both filters read a = min{., 1}, not the text's max{., 1} (NOTES.md). The
desired forces here are the *active* parts F_i - F_i^0 = a_i F_i^max [N] of
Eq. (muscle_activation), so F_des = 0 means "hold the equilibrium force".

Units: forces N, angles rad, times s. LQR weights are in the units of their
states and inputs squared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from logbalance.plants.muscle_params import MuscleParams
from logbalance.plants.validation import check_choice, check_fields

#: Accepted values of ``MuscleControl.layers``.
MUSCLE_LAYERS = ("case1", "switched")
#: Accepted values of ``MuscleAnkleParams.planner_design``.
PLANNER_DESIGNS = ("pendulum", "inner_loop")


@dataclass(frozen=True)
class MuscleHipParams:
    """The hip LQR on the linearized hip with muscles 3 and 4, and Eq. (lqr_filter).

    The design model is the (eta, eta_dot) block of Drake's Linearize of plant
    plus actuators at the equilibrium, eta = beta - alpha the hip angle, with
    inputs the active forces (F3 - F3^0, F4 - F4^0) [N]: the hip alone, the
    other joints held at the equilibrium, as the paper's "no information
    exchange" between hip and ankle asks.

    Attributes
    ----------
    q_eta : float
        LQR weight on eta - eta0 [1/rad^2], > 0.
    q_eta_dot : float
        LQR weight on eta_dot [s^2/rad^2], >= 0.
    r_force : float
        LQR weight on each of F3_des, F4_des [1/N^2], > 0.
    sharpness : float
        k [1/N] of the softplus ln(1 + exp(k F)) / k of Eq. (lqr_filter), > 0;
        the paper's filter is k = 1/N (a corner about 1 N wide).
    co_contraction : float
        Active force c4 [N] added to F4_des, >= 0, with c3 = c4 |r4| / |r3|
        added to F3_des (r the levers at the equilibrium), so the pair's
        torque at the equilibrium is unchanged. 0: the paper's filter, each
        direction of eta held by one muscle; > 0: both muscles pull about the
        equilibrium, so both rows of K act (the hip twice as stiff about
        eta0) until one desired force reaches zero.
    """

    q_eta: float = 1e4
    q_eta_dot: float = 1e2
    r_force: float = 1e-4
    sharpness: float = 1.0
    co_contraction: float = 200.0

    def __post_init__(self) -> None:
        check_fields(self, "q_eta", "r_force", "sharpness")
        check_fields(self, "q_eta_dot", "co_contraction", bound="nonnegative")


@dataclass(frozen=True)
class MuscleAnkleParams:
    """The ankle PID giving F_ankle_des, and Eq. (pid_filter).

    F_ankle_des = kp e + ki integral(e) + kd e_dot, e = theta_des - theta, is
    the force [N] of an idealized bidirectional actuator along muscle 1: > 0
    pulls the foot clockwise (muscle 1, tau1 down), < 0 counter-clockwise
    (muscle 2). Eq. (pid_filter) gives F1_des = max(F_ankle_des, 0) and
    F2_des = max(-F_ankle_des, 0); its SmoothingFunction is a first-order
    low-pass of time constant ``smoothing_time``; a_i = min{F_i_des / F_i^max, 1}.

    Attributes
    ----------
    kp : float  [N/rad], > 0
    ki : float  [N/(rad s)], >= 0
    kd : float  [N s/rad], >= 0
    integral_limit : float
        Bound on |integral(e)| [rad s], > 0 (anti-windup of last resort).
    smoothing_time : float
        Time constant [s] of the low-pass SmoothingFunction, >= 0; 0 (no
        smoothing) passes the split forces through.
    contact_floor : float or None
        Least ankle torque [N m] the ankle asks for, >= 0, or None for none:
        F1_des is capped so that F2^0 h2 - F1 h1 stays above it (the massless
        foot's contact force is tau1 / (l0 - r theta), so tau1 < 0 would need
        the log to pull). Same role as ``AnklePIDParams.contact_floor``.
    passive_feedforward : bool
        True: F_ankle_des gains the feed-forward (tau_p(q) - tau1_eq) / h1(q)
        [N], tau_p(q) the ankle torque of the muscles at zero activation at
        the held posture and tau1_eq the equilibrium's, so the passive
        forces' anti-spring (tau_p falls as theta - alpha grows) is cancelled
        and the PID alone sets the ankle's stiffness. False: the PID's force
        alone (the paper's text).
    planner_design : str
        The Case 1 planner's design model (PLANNER_DESIGNS). "pendulum": the
        torque controller's single inverted pendulum (the paper's "same LQR").
        "inner_loop": a discrete LQR on the muscle loop's own linearization
        with the lower layers closed (the hip LQR through its softplus, this
        PID's proportional and derivative terms, the feed-forward, the
        linearized asin), feeding back every feature
        (``muscle_planner_design.muscle_inner_loop_gain``), with the weights of
        ``Case1Params`` (q_com, q_com_dot, r_contact).
    theta_des_limit : float or None
        Bound on |theta_des| [rad] of the muscle planner's foot angle, in (0,
        pi/2), or None for ``ControllerParams.theta_des_limit``. A foot tilted
        by theta asks the contact for |F_t| / F_n >= tan|theta| even at rest,
        so the bound keeps the static friction demand below the verdict's mu
        with room for the dynamics (tan 0.45 = 0.48 against mu = 0.6).
    """

    kp: float = 2500.0
    ki: float = 420.0
    kd: float = 290.0
    integral_limit: float = 0.5
    smoothing_time: float = 0.0
    contact_floor: float | None = 25.0
    passive_feedforward: bool = True
    planner_design: str = "inner_loop"
    theta_des_limit: float | None = 0.45

    def __post_init__(self) -> None:
        if not isinstance(self.passive_feedforward, bool):
            raise TypeError(
                f"MuscleAnkleParams.passive_feedforward = {self.passive_feedforward!r}: must be True or False"
            )
        check_choice(self, "planner_design", PLANNER_DESIGNS)
        if self.theta_des_limit is not None and not 0 < self.theta_des_limit < math.pi / 2:
            raise ValueError(
                f"MuscleAnkleParams.theta_des_limit = {self.theta_des_limit!r}: must lie in (0, pi/2) or None"
            )
        check_fields(self, "kp", "integral_limit")
        check_fields(self, "ki", "kd", "smoothing_time", bound="nonnegative")
        if self.contact_floor is not None:
            check_fields(self, "contact_floor", bound="nonnegative")


@dataclass(frozen=True)
class MuscleControl:
    """Whether the closed loop is driven by muscles, and the muscle controller's numbers.

    Attributes
    ----------
    enabled : bool
        False (default): the torque closed loop (``build_closed_loop``), this
        dataclass otherwise ignored. True: the muscle closed loop
        (``build_muscle_closed_loop``): plant, MuscleActuators, muscle controller.
    actuators : MuscleParams
        The four muscles (strengths, insertions, activation dynamics).
    layers : str
        One of MUSCLE_LAYERS. "case1" (the paper): the hip LQR and the Case 1
        ankle at every sample, Case 1 only. "switched" (the paper's future
        work): the switched torque controller's (tau1, tau2), each joint's
        deviation from the torque of the muscles at zero activation carried by
        its agonist through the current moment arms, filtered like Eq. (lqr_filter).
    hip : MuscleHipParams
        The hip LQR and its softplus ("case1").
    ankle : MuscleAnkleParams
        The ankle PID and Eq. (pid_filter) ("case1").
    map_sharpness : float
        k [1/N] of the softplus of the torque-to-activation map ("switched"), > 0.
    """

    enabled: bool = False
    actuators: MuscleParams = field(default_factory=MuscleParams)
    layers: str = "case1"
    hip: MuscleHipParams = field(default_factory=MuscleHipParams)
    ankle: MuscleAnkleParams = field(default_factory=MuscleAnkleParams)
    map_sharpness: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise TypeError(f"MuscleControl.enabled = {self.enabled!r}: must be True or False")
        if self.layers not in MUSCLE_LAYERS:
            raise ValueError(f"MuscleControl.layers = {self.layers!r}: must be one of {MUSCLE_LAYERS}")
        for name, expected in (
            ("actuators", MuscleParams),
            ("hip", MuscleHipParams),
            ("ankle", MuscleAnkleParams),
        ):
            if not isinstance(getattr(self, name), expected):
                raise TypeError(
                    f"MuscleControl.{name} = {getattr(self, name)!r}: must be a {expected.__name__}"
                )
        check_fields(self, "map_sharpness")
