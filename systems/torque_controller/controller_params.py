"""Every gain, weight, threshold and constant of the switched controller, in one place.

The paper publishes the structure of its controller but not its numbers: only
the ratios of its LQR weights (Case 1 state/input ~ 100, Case 2 ~ 1e8, Case 3
~ 10-100) and the form of each law. The defaults below are this project's
choices, made with the study harness (see docs/controller.md for how), and
every one can be set from a study spec.

Units: lengths m, angles rad, torques N m, times s. LQR weights are in the
units of their states and inputs squared (e.g. Case 1's COM_x weight is per
m^2, its x_contact weight per m^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from logbalance.plants.human_limits import JointRanges, TorqueLimits
from logbalance.plants.validation import check_choice, check_fields

DESIGN_MODELS = ("paper", "linearized")
CASE1_DESIGNS = ("pendulum", "inner_loop")
CASE2_MODELS = ("com", "torso")
COM_SIGNALS = ("com_x", "xcom")


@dataclass(frozen=True)
class Case1Params:
    """Case 1: a stiff hip PD and an LQR planner giving the desired contact point.

    Attributes
    ----------
    design : str
        The planner's design model (CASE1_DESIGNS). "pendulum": the paper's
        single inverted pendulum COM_x'' = (g/L)(COM_x - x_contact) on
        [COM_x, COM_x_dot], with constants from ControllerParams.design_model.
        "inner_loop": a discrete-time LQR on Drake's Linearize of the plant,
        sampled with the zero-order hold, with the lower layers closed (the
        hip PD below, the ankle PID's proportional and derivative terms, and
        the linearized asin from x_contact_des to theta_des), so the planner's
        input is x_contact_des itself and it feeds back every feature
        (design_models.case1_inner_loop_gain). The pendulum model assumes the
        ankle puts the contact where asked at once; this one knows how the
        ankle PID and the body respond, so Case 1 is stable with any ankle
        gains the design converges for.
    q_com, q_com_dot : float
        LQR weights on COM_x [1/m^2] and COM_x_dot [s^2/m^2].
    r_contact : float
        LQR weight on the input x_contact (x_contact_des for "inner_loop")
        [1/m^2]. The paper: state weights "on the order of 100 times" this one.
    hip_kp : float
        Hip PD stiffness on eta - eta0 [N m/rad], eta = beta - alpha.
    hip_kd : float
        Hip PD damping on eta_dot [N m s/rad].
    """

    design: str = "inner_loop"
    q_com: float = 10.0
    q_com_dot: float = 1.0
    r_contact: float = 1.0
    hip_kp: float = 1500.0
    hip_kd: float = 150.0

    def __post_init__(self) -> None:
        check_choice(self, "design", CASE1_DESIGNS)
        check_fields(self, "q_com", "r_contact", "hip_kp")
        check_fields(self, "q_com_dot", "hip_kd", bound="nonnegative")


@dataclass(frozen=True)
class Case2Params:
    """Case 2: an aggressive hip LQR driving the COM, and Eq. (ankle_nl) at the ankle.

    Attributes
    ----------
    model : str
        The LQR's design model (CASE2_MODELS). "com": the paper's literal
        COM_x'' = C1 tau2 on [COM_x, COM_x_dot]. "torso": Case 3's model with
        tau2 as its only input (the contact held where it is),
        beta_tilde'' = C3 tau2, COM_x'' = (g/L) COM_x + C1 tau2, on
        [beta_tilde, beta_tilde_dot, COM_x, COM_x_dot], so that the LQR trades
        the COM's recovery against the torso's excursion.
    q_com, q_com_dot : float
        LQR weights on COM_x [1/m^2] and COM_x_dot [s^2/m^2].
    q_beta, q_beta_dot : float
        LQR weights on beta_tilde [1/rad^2] and its rate [s^2/rad^2]; used
        only by the "torso" model.
    r_tau2 : float
        LQR weight on tau2 [1/(N m)^2]. The paper: state weights ~1e8 times it.
    c2 : float
        The constant C2 of Eq. (ankle_nl) [rad], >= 0: an extra foot tilt that
        moves the contact beyond the desired COM. The default 0.5 is not the
        paper's "small" constant: with the theta_des clip at pi/6 it makes
        Case 2's ankle all but bang-bang (contact as far beyond the COM as the
        clip allows), which the weak ankle PID needs (docs/controller.md);
        0.05 is the small value used before.
    preview : float
        How far ahead [s] the LQR's closed-loop model is run to give COM_x_des
        (the paper's "closed-loop optimal state"), >= 0; 0 (default) uses the
        present COM_x.
    """

    model: str = "com"
    q_com: float = 1e8
    q_com_dot: float = 1e6
    q_beta: float = 0.0
    q_beta_dot: float = 0.0
    contact_ratio: float = 0.0
    r_tau2: float = 1.0
    c2: float = 0.5
    preview: float = 0.0

    def __post_init__(self) -> None:
        check_choice(self, "model", CASE2_MODELS)
        check_fields(self, "q_com", "r_tau2")
        check_fields(
            self, "q_com_dot", "q_beta", "q_beta_dot", "contact_ratio", "c2", "preview", bound="nonnegative"
        )
        if self.model == "torso":
            if not self.q_beta > 0:
                raise ValueError(f"Case2Params.q_beta = {self.q_beta!r}: the torso model needs it > 0")
            if abs(self.contact_ratio - 1.0) < 1e-3:
                raise ValueError(
                    f"Case2Params.contact_ratio = {self.contact_ratio!r}: "
                    "at 1 the torso model is not controllable"
                )


@dataclass(frozen=True)
class Case3Params:
    """Case 3: an LQR on (beta_tilde, COM_x) with inputs (tau2, x_contact).

    Attributes
    ----------
    q_beta, q_beta_dot : float
        Weights on beta_tilde [1/rad^2] and its rate [s^2/rad^2].
    q_com, q_com_dot : float
        Weights on COM_x [1/m^2] and its rate [s^2/m^2].
    r_tau2 : float
        Weight on tau2 [1/(N m)^2].
    r_contact : float
        Weight on x_contact [1/m^2]. The paper: state weights 10-100 times the inputs'.
    """

    q_beta: float = 250.0
    q_beta_dot: float = 25.0
    q_com: float = 3.0
    q_com_dot: float = 12.5
    r_tau2: float = 1e-3
    r_contact: float = 7.0

    def __post_init__(self) -> None:
        check_fields(self, "q_beta", "q_com", "r_tau2", "r_contact")
        check_fields(self, "q_beta_dot", "q_com_dot", bound="nonnegative")


@dataclass(frozen=True)
class AnklePIDParams:
    """The lower-layer PID that tracks theta_des with the ankle torque.

    tau1 = tau1_eq - (kp e + ki integral(e) + kd e_dot), e = theta_des - theta
    (tau1 turns the foot clockwise, so a foot below its target needs less of it).
    The defaults (kp 300, ki 50, kd 35) came from a sweep on the kick study
    with Case 1's inner-loop design (docs/controller.md); with the paper's
    pendulum design, much stiffer gains make Case 1 unstable.

    Attributes
    ----------
    kp : float  [N m/rad]
    ki : float  [N m/(rad s)]
    kd : float  [N m s/rad]
    integral_limit : float
        Bound on |integral(e)| [rad s], the anti-windup of last resort.

    contact_floor : float or None
        Least ankle torque [N m] the PID commands, >= 0, or None for none. The
        massless foot's moment balance is tau1 = (l0 - r theta) F_n, so an
        ankle torque below zero would need the log to pull on the foot: the
        floor keeps the contact unilateral. None reproduces the paper's
        unconstrained law (and its runs then lift off).
    """

    kp: float = 300.0
    ki: float = 50.0
    kd: float = 35.0
    integral_limit: float = 0.5
    contact_floor: float | None = 5.0

    def __post_init__(self) -> None:
        check_fields(self, "kp", "integral_limit")
        check_fields(self, "ki", "kd", bound="nonnegative")
        if self.contact_floor is not None:
            check_fields(self, "contact_floor", bound="nonnegative")


@dataclass(frozen=True)
class SupervisorParams:
    """Switching thresholds of the case supervisor, with hysteresis.

    Transition table (checked in this order at every sample; |.| of COM_x and
    beta_tilde = beta - beta0):

        from  to  when
        1     2   |COM| > com_enter_case2
        1     3   |beta_tilde| > beta_enter_case3
        2     1   COM back and torso back, and |COM| < com_exit_case2
        2     3   COM back, torso not back
        3     2   |COM| > com_return_case2 (None: com_enter_case2) and |COM_x| >= com_exit_case2
        3     1   torso back and |COM| < com_exit_case3

    COM back: |COM_x| < com_exit_case2 and either |COM| < com_handover_case3
    (the band Case 3's capture filter holds, CaptureFilterParams.band) or
    |beta_tilde| >= beta_handover_case3 (a torso so bent that Case 2, which
    folds it further while it waits, must hand over at once). Torso
    back: |beta_tilde| < beta_exit_case3 and |beta_tilde_dot| <
    beta_rate_exit_case3, near its equilibrium angle and nearly at rest
    there, so that the next case does not have to brake it (braking the
    torso throws the COM the other way). A threshold set to None is not
    tested; with all four None and com_signal "com_x" this is the paper's
    table on COM_x and beta_tilde alone.

    "COM" is com_signal: COM_x itself, or (the default) the extrapolated
    centre of mass XCoM = COM_x + COM_x_dot / omega0 (Hof, Gazendam & Sinke
    2005, "The condition for dynamic stability", J. Biomech. 38:1-8),
    omega0 = sqrt(g / L) with L the COM's height above the contact at the
    equilibrium, so that a COM moving fast towards the band's edge counts as
    outside it.

    with two minimum dwell times (a hysteresis in time against the 2 <-> 3
    chatter): Case 2 is left only after dwell_case2 in it, and Case 3 for
    Case 2 only after dwell_case3 in it. 0 (the default of both) is the plain
    table.

    Attributes
    ----------
    com_enter_case2, com_exit_case2 : float  [m], exit < enter
    beta_enter_case3, beta_exit_case3 : float  [rad], exit < enter
    com_return_case2 : float or None
        [m], > com_exit_case2: the COM_x that sends Case 3 back to Case 2;
        None (default) is com_enter_case2, the threshold of Case 1.
    dwell_case2, dwell_case3 : float  [s], >= 0
    com_signal : str
        What "COM" is (COM_SIGNALS): "com_x", or "xcom" (the default), the
        extrapolated centre of mass.
    com_handover_case3 : float or None
        [m], >= com_exit_case2: |COM| below which Case 2 may hand over
        (default 0.015, the capture filter's band).
    beta_handover_case3 : float or None
        [rad], > 0: |beta_tilde| from which Case 2 hands over whatever the
        XCoM (default 0.5; None: never).
    com_exit_case3 : float or None
        [m], > 0: |COM| below which Case 3 may hand over to Case 1 (default
        0.01).
    beta_rate_exit_case3 : float or None
        [rad/s], > 0: |beta_tilde_dot| below which the torso counts as back
        (default 0.2).

    The four defaults are the values above, which with Case 3's capture
    filter pass the cases in the paper's order (docs/controller.md); all four
    None is the table without them (the project's default before, whose
    kicks alternate 2 <-> 3 on the way).
    """

    com_enter_case2: float = 0.02
    com_exit_case2: float = 0.005
    beta_enter_case3: float = 0.15
    beta_exit_case3: float = 0.1
    com_return_case2: float | None = None
    dwell_case2: float = 0.0
    dwell_case3: float = 0.0
    com_signal: str = "xcom"
    com_handover_case3: float | None = 0.015
    beta_handover_case3: float | None = 0.5
    com_exit_case3: float | None = 0.01
    beta_rate_exit_case3: float | None = 0.2

    @property
    def com_return_threshold(self) -> float:
        """|COM_x| [m] above which Case 3 returns to Case 2."""
        return self.com_enter_case2 if self.com_return_case2 is None else self.com_return_case2

    def __post_init__(self) -> None:
        check_fields(self, "com_enter_case2", "com_exit_case2", "beta_enter_case3", "beta_exit_case3")
        check_fields(self, "dwell_case2", "dwell_case3", bound="nonnegative")
        check_choice(self, "com_signal", COM_SIGNALS)
        check_fields(
            self,
            "com_handover_case3",
            "beta_handover_case3",
            "com_exit_case3",
            "beta_rate_exit_case3",
            optional=True,
        )
        if self.com_return_case2 is not None:
            check_fields(self, "com_return_case2")
            if self.com_return_case2 <= self.com_exit_case2:
                raise ValueError(
                    f"SupervisorParams.com_return_case2 = {self.com_return_case2}: must be above "
                    f"com_exit_case2 = {self.com_exit_case2} (hysteresis)"
                )
        if self.com_exit_case2 >= self.com_enter_case2:
            raise ValueError(
                f"SupervisorParams.com_exit_case2 = {self.com_exit_case2}: must be below "
                f"com_enter_case2 = {self.com_enter_case2} (hysteresis)"
            )
        if self.beta_exit_case3 >= self.beta_enter_case3:
            raise ValueError(
                f"SupervisorParams.beta_exit_case3 = {self.beta_exit_case3}: must be below "
                f"beta_enter_case3 = {self.beta_enter_case3} (hysteresis)"
            )
        if self.com_handover_case3 is not None and self.com_handover_case3 < self.com_exit_case2:
            raise ValueError(
                f"SupervisorParams.com_handover_case3 = {self.com_handover_case3}: must be at least "
                f"com_exit_case2 = {self.com_exit_case2}"
            )


@dataclass(frozen=True)
class RangeFilterParams:
    """The joint-range safety filter on the joint torques (systems/torque_controller/range_filter.py).

    Attributes
    ----------
    enabled : bool
        Filter the torques so that no ankle or hip range is crossed. Default
        True (docs/controller.md: it is what carries the backward edge past
        5 cm); False is the paper's controller, whose model has no joint ranges.
    rate : float
        The barrier's rate lam [1/s], > 0: h'' + 2 lam h' + lam^2 h >= 0 for
        each range's margin h [rad]. Larger lets a joint approach its range
        faster before the filter acts.
    margin : float
        [rad], >= 0: how far inside each range the filter holds the joint.
    tau1_scale, tau2_scale : float
        [N m], > 0: the filter changes the command as little as it can in the
        norm sum ((tau_i - tau_cmd_i) / scale_i)^2, so a larger scale makes
        that torque the readier to change.
    """

    enabled: bool = True
    rate: float = 40.0
    margin: float = 0.0
    tau1_scale: float = 1.0
    tau2_scale: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, "rate", "tau1_scale", "tau2_scale")
        check_fields(self, "margin", bound="nonnegative")


@dataclass(frozen=True)
class ContactFilterParams:
    """The contact's conditions in the safety filter (systems/torque_controller/safety_filter.py).

    The filter keeps |F_t| <= mu_c F_n and F_n >= F_min_c, with mu_c and
    F_min_c derived from the verdict's limits (plants.validity.ValidityLimits)
    so that the two cannot disagree: mu_c = (1 - friction_margin) mu and
    F_min_c = min_normal_force + normal_margin. The margins cover what the
    filter does not see: the state's motion within a control period and the
    hip force of a kick, which the controller does not measure.

    Attributes
    ----------
    enabled : bool
        Keep the contact's conditions and the verdict's torque limits, first
        in priority (before the joint ranges and the planners' commands).
    friction_margin : float
        [1], in [0, 1): the share of mu the filter leaves unused.
    normal_margin : float
        [N], >= 0: how far above the verdict's minimum the filter holds F_n.
    """

    enabled: bool = True
    friction_margin: float = 0.15
    normal_margin: float = 50.0

    def __post_init__(self) -> None:
        check_fields(self, "friction_margin", "normal_margin", bound="nonnegative")
        if not self.friction_margin < 1:
            raise ValueError(
                f"ContactFilterParams.friction_margin = {self.friction_margin!r}: must lie in [0, 1)"
            )


@dataclass(frozen=True)
class CaptureFilterParams:
    """Case 3's capture filter on the hip torque (systems/torque_controller/capture_filter.py).

    Attributes
    ----------
    enabled : bool
        In Case 3, change tau2 as little as it must to keep the extrapolated
        COM inside +-band. Default True: with it (and the supervisor's
        hand-over tests that go with it) the kicks pass the cases in the
        paper's order; False is the paper's Case 3 alone, whose braking of
        the torso throws the COM back out, to Case 2 (docs/controller.md).
    band : float
        [m], > 0: the XCoM band Case 3 holds; inside the supervisor's
        3 -> 2 threshold, so that Case 3 is left for Case 2 only where the
        filter cannot hold it.
    rate : float
        The barrier's rate lam [1/s], > 0: d/dt h + lam h >= 0 for each edge's
        margin h [m]. Larger lets the XCoM approach the edge faster.
    max_beta_tilde : float or None
        [rad], > 0: the filter acts only while |beta_tilde| is below this (a
        torso bent further is restored first). None (default): at every bend.
    max_xcom : float or None
        [m], > 0: the filter acts only while |XCoM| is below this; a COM
        handed to Case 3 beyond it is left to Case 3's LQR and the 3 -> 2
        return. Default 0.02, the supervisor's com_enter_case2. None: at
        every XCoM (the IC sweep then ends at -4.8 cm backwards).
    """

    enabled: bool = True
    band: float = 0.015
    rate: float = 5.0
    max_beta_tilde: float | None = None
    max_xcom: float | None = 0.02

    def __post_init__(self) -> None:
        check_fields(self, "band", "rate")
        check_fields(self, "max_beta_tilde", "max_xcom", optional=True)


@dataclass(frozen=True)
class ControllerParams:
    """The switched multi-layer torque controller.

    Attributes
    ----------
    control_period : float
        Sample period of every layer [s], > 0. Default 1 ms (1 kHz).
    design_model : str
        Where the LQR design models come from: "paper" (the reduced models
        with the paper's constants C1, C3, C4 and L) or "linearized" (the same
        structure with constants from Drake's Linearize of the plant).
    theta_des_limit : float
        Bound on |theta_des| [rad], in (0, pi/2). The paper clips to pi/6 in
        Case 2; the same bound on the foot is physical in every case.
    literal_asin_sign : bool
        Use the text's theta_des = +asin(x_contact_des / r) in Cases 1 and 3
        (it pushes the contact the wrong way; see NOTES.md). Default False.
    torque_limits : TorqueLimits or None
        Saturate the commanded torques (with anti-windup on the ankle PID).
        None (default) keeps the paper's unlimited actuators.
    joint_ranges : JointRanges
        The anatomical ranges the controller respects (the fall monitor's
        default, FallCriteria().joint_ranges); used by ankle_range_margin.
    ankle_range_margin : float or None
        [rad], in [0, min(ankle_dorsiflexion_max, ankle_plantarflexion_max)):
        bound theta_des, after the case selector, so that the ankle angle it
        implies with the present leg angle alpha stays this far inside the
        ankle's range (foot_angle.FootAngleLimits). Default 0: on the range's
        edge, so the stiff ankle PID is never asked beyond it. None: no bound.
    ankle_hold_when_limited : bool
        Freeze the ankle PID's integral while that bound holds theta_des
        (an anti-windup for it). Default False.
    range_filter : RangeFilterParams
        The joint-range conditions of the safety filter (on by default).
    contact_filter : ContactFilterParams
        The contact's conditions and the verdict's torque limits in the safety
        filter (on by default).
    capture : CaptureFilterParams
        Case 3's capture filter on the hip torque.
    """

    control_period: float = 1e-3
    design_model: str = "paper"
    theta_des_limit: float = math.pi / 6
    literal_asin_sign: bool = False
    case1: Case1Params = field(default_factory=Case1Params)
    case2: Case2Params = field(default_factory=Case2Params)
    case3: Case3Params = field(default_factory=Case3Params)
    ankle: AnklePIDParams = field(default_factory=AnklePIDParams)
    supervisor: SupervisorParams = field(default_factory=SupervisorParams)
    torque_limits: TorqueLimits | None = None
    joint_ranges: JointRanges = field(default_factory=JointRanges)
    ankle_range_margin: float | None = 0.0
    ankle_hold_when_limited: bool = False
    range_filter: RangeFilterParams = field(default_factory=RangeFilterParams)
    contact_filter: ContactFilterParams = field(default_factory=ContactFilterParams)
    capture: CaptureFilterParams = field(default_factory=CaptureFilterParams)

    def __post_init__(self) -> None:
        check_fields(self, "control_period")
        if not isinstance(self.joint_ranges, JointRanges):
            raise TypeError("ControllerParams.joint_ranges must be a JointRanges")
        if self.ankle_range_margin is not None:
            check_fields(self, "ankle_range_margin", bound="nonnegative")
            top = min(self.joint_ranges.ankle_dorsiflexion_max, self.joint_ranges.ankle_plantarflexion_max)
            if not self.ankle_range_margin < top:
                raise ValueError(
                    f"ControllerParams.ankle_range_margin = {self.ankle_range_margin!r}: "
                    f"must lie in [0, {top:.6g}) rad (the ankle's smaller range)"
                )
        check_choice(self, "design_model", DESIGN_MODELS)
        if not 0 < self.theta_des_limit < math.pi / 2:
            raise ValueError(
                f"ControllerParams.theta_des_limit = {self.theta_des_limit!r}: must lie in (0, pi/2)"
            )
        nested = {
            "case1": Case1Params,
            "case2": Case2Params,
            "case3": Case3Params,
            "ankle": AnklePIDParams,
            "supervisor": SupervisorParams,
            "range_filter": RangeFilterParams,
            "contact_filter": ContactFilterParams,
            "capture": CaptureFilterParams,
        }
        for name, expected in nested.items():
            if not isinstance(getattr(self, name), expected):
                raise TypeError(f"ControllerParams.{name} must be a {expected.__name__}")
