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
        ankle puts the contact where asked at once; this one models how the
        ankle PID and the body respond.
    q_com : float
        LQR weight on COM_x [1/m^2], > 0.
    q_com_dot : float
        LQR weight on COM_x_dot [s^2/m^2], >= 0.
    r_contact : float
        LQR weight on the input x_contact (x_contact_des for "inner_loop")
        [1/m^2], > 0. The paper: state weights "on the order of 100 times" this one.
    hip_kp : float
        Hip PD stiffness on eta - eta0 [N m/rad], > 0, eta = beta - alpha.
    hip_kd : float
        Hip PD damping on eta_dot [N m s/rad], >= 0.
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

    The LQR's design model is the paper's COM_x'' = C1 tau2 on [COM_x,
    COM_x_dot]; its output tau2 = tau2_eq - K [COM_x, COM_x_dot], with a
    second gain (its own COM_x_dot weight, q_com_dot_forward) while COM_x > 0.
    The ankle maps the present COM_x through Eq. (ankle_nl) to theta_des.

    Attributes
    ----------
    q_com : float
        LQR weight on COM_x [1/m^2], > 0.
    q_com_dot : float
        LQR weight on COM_x_dot [s^2/m^2], >= 0.
    r_tau2 : float
        LQR weight on tau2 [1/(N m)^2], > 0. The paper: state weights ~1e8 times it.
    c2 : float
        The constant C2 of Eq. (ankle_nl) [rad], >= 0: an extra foot tilt that
        moves the contact beyond the COM. With the theta_des clip at
        ControllerParams.theta_des_limit, the default 0.5 rad makes Case 2's
        ankle all but bang-bang: the contact as far beyond the COM as the clip allows.
    q_com_dot_forward : float or None
        LQR weight on COM_x_dot [s^2/m^2], >= 0, of a second gain that acts
        while COM_x > 0 (the body ahead of the log: the hip recovers it by
        flexing, towards the hip's flexion range and, with the foot rolled,
        the ankle's dorsiflexion range); None: one gain in both directions.
    """

    q_com: float = 1e8
    q_com_dot: float = 1e6
    r_tau2: float = 1.0
    c2: float = 0.5
    q_com_dot_forward: float | None = 5e6

    def __post_init__(self) -> None:
        check_fields(self, "q_com", "r_tau2")
        check_fields(self, "q_com_dot", "c2", bound="nonnegative")
        check_fields(self, "q_com_dot_forward", bound="nonnegative", optional=True)


@dataclass(frozen=True)
class Case3Params:
    """Case 3: an LQR on (beta_tilde, COM_x) with inputs (tau2, x_contact).

    Attributes
    ----------
    q_beta : float
        Weight on beta_tilde [1/rad^2], > 0.
    q_beta_dot : float
        Weight on beta_tilde_dot [s^2/rad^2], >= 0.
    q_com : float
        Weight on COM_x [1/m^2], > 0.
    q_com_dot : float
        Weight on COM_x_dot [s^2/m^2], >= 0.
    r_tau2 : float
        Weight on tau2 [1/(N m)^2], > 0.
    r_contact : float
        Weight on x_contact [1/m^2], > 0. The paper: state weights 10-100 times the inputs'.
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
    """The lower-layer PID that tracks theta_des with the ankle torque (ankle_pid.AnklePID).

    tau1 = tau1_eq - (kp e + ki integral(e) - kd theta_dot), e = theta_des - theta
    [N m] (tau1 turns the foot clockwise, so a foot below its target needs less
    of it; the derivative acts on the measured theta, not on e).

    Attributes
    ----------
    kp : float
        Proportional gain [N m/rad], > 0.
    ki : float
        Integral gain [N m/(rad s)], >= 0.
    kd : float
        Derivative gain [N m s/rad], >= 0.
    integral_limit : float
        Bound on |integral(e)| [rad s], > 0, the anti-windup of last resort.
    contact_floor : float or None
        Least ankle torque [N m] the PID commands, >= 0, or None for none. The
        massless foot's moment balance is tau1 = (l0 - r theta) F_n, so an
        ankle torque below zero would need the log to pull on the foot: the
        floor keeps the contact unilateral. None is the paper's unconstrained law.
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

    Transition table (checked in this order at every sample; |.| of "COM"
    (com_signal) and of beta_tilde = beta - beta0):

        from  to  when
        1     2   |COM| > com_enter_case2
        1     3   |beta_tilde| > beta_enter_case3
        2     1   COM back and torso back, and |COM| < com_exit_case2
        2     3   COM back, torso not back
        3     2   |COM| > com_enter_case2 and |COM_x| >= com_exit_case2
        3     1   torso back and |COM| < com_exit_case3

    COM back: |COM_x| < com_exit_case2 and either |COM| inside the band that
    Case 3's capture filter holds (ControllerParams.com_handover_case3, with
    com_handover_in_band) or |beta_tilde| >= beta_handover_case3 (a torso so
    bent that Case 2, which folds it further while it waits, hands over at
    once). Torso back: |beta_tilde| < beta_exit_case3 and |beta_tilde_dot| <
    beta_rate_exit_case3, near its equilibrium angle and nearly at rest there,
    so that the next case does not have to brake it. A threshold set to None
    (or com_handover_in_band False) is not tested; with all four off and
    com_signal "com_x" this is the paper's table on COM_x and beta_tilde alone.

    "COM" is com_signal: COM_x itself, or the extrapolated centre of mass
    XCoM = COM_x + COM_x_dot / omega0 (Hof, Gazendam & Sinke 2005, "The
    condition for dynamic stability", J. Biomech. 38:1-8), omega0 = sqrt(g / L)
    [1/s] with L the COM's height above the contact at the equilibrium, so that
    a COM moving fast towards the band's edge counts as outside it.

    Attributes
    ----------
    com_enter_case2 : float
        [m], > 0: |COM| above which Case 1 (and Case 3) goes to Case 2.
    com_exit_case2 : float
        [m], > 0 and below com_enter_case2: |COM_x| below which Case 2 may be left.
    beta_enter_case3 : float
        [rad], > 0: |beta_tilde| above which Case 1 goes to Case 3.
    beta_exit_case3 : float
        [rad], > 0 and below beta_enter_case3: |beta_tilde| below which the torso may count as back.
    com_signal : str
        What "COM" is (COM_SIGNALS): "com_x", or "xcom", the extrapolated centre of mass.
    com_handover_in_band : bool
        Case 2 hands over only with |COM| inside the capture filter's band
        (CaptureFilterParams.band, which is the threshold's one owner); False: no such test.
    beta_handover_case3 : float or None
        [rad], > 0: |beta_tilde| from which Case 2 hands over whatever the COM; None: never.
    com_exit_case3 : float or None
        [m], > 0: |COM| below which Case 3 may hand over to Case 1; None: no such test.
    beta_rate_exit_case3 : float or None
        [rad/s], > 0: |beta_tilde_dot| below which the torso counts as back; None: no such test.
    """

    com_enter_case2: float = 0.02
    com_exit_case2: float = 0.005
    beta_enter_case3: float = 0.15
    beta_exit_case3: float = 0.1
    com_signal: str = "xcom"
    com_handover_in_band: bool = True
    beta_handover_case3: float | None = 0.5
    com_exit_case3: float | None = 0.01
    beta_rate_exit_case3: float | None = 0.2

    def __post_init__(self) -> None:
        check_fields(self, "com_enter_case2", "com_exit_case2", "beta_enter_case3", "beta_exit_case3")
        check_choice(self, "com_signal", COM_SIGNALS)
        check_fields(self, "beta_handover_case3", "com_exit_case3", "beta_rate_exit_case3", optional=True)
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


@dataclass(frozen=True)
class RangeFilterParams:
    """The joint-range conditions of the safety filter (systems/torque_controller/range_filter.py).

    Attributes
    ----------
    enabled : bool
        Filter the torques so that no ankle or hip range is crossed; False is
        the paper's controller, whose model has no joint ranges.
    rate : float
        The barrier's rate lam [1/s], > 0: h'' + 2 lam h' + lam^2 h >= 0 for
        each range's margin h [rad]. Larger lets a joint approach its range
        faster before the filter acts.
    margin : float
        [rad], >= 0: how far inside each range the filter holds the joint.
    """

    enabled: bool = True
    rate: float = 40.0
    margin: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "rate")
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

    The filter acts only while |XCoM| is below the supervisor's
    com_enter_case2 (ControllerParams.capture_max_xcom): a COM handed to
    Case 3 beyond it is left to Case 3's LQR and the 3 -> 2 return.

    Attributes
    ----------
    enabled : bool
        In Case 3, change tau2 as little as it must to keep the extrapolated
        COM inside +-band. False is the paper's Case 3 alone.
    band : float
        [m], > 0: the XCoM band Case 3 holds, and the one owner of the
        supervisor's hand-over band (ControllerParams.com_handover_case3);
        inside the supervisor's 3 -> 2 threshold com_enter_case2, so that
        Case 3 is left for Case 2 only where the filter cannot hold it.
    rate : float
        The barrier's rate lam [1/s], > 0: d/dt h + lam h >= 0 for each edge's
        margin h [m]. Larger lets the XCoM approach the edge faster.
    """

    enabled: bool = True
    band: float = 0.015
    rate: float = 5.0

    def __post_init__(self) -> None:
        check_fields(self, "band", "rate")


@dataclass(frozen=True)
class HipForceObserverParams:
    """The observer of a push on the hip (systems/torque_controller/hip_force_observer.py).

    Attributes
    ----------
    enabled : bool
        Estimate the external force on the hip from consecutive samples and the
        applied torque and give it to the safety filter, whose contact and
        range rows then account for a push one control period after it starts
        (and whose contact rows also hold without it, as the push may end
        within the period); False: they assume no push.
    threshold : float
        [N], >= 0: the detection threshold, below which no push is reported
        (it covers the estimate's own error, of order 1 N in fast motion).
    """

    enabled: bool = False
    threshold: float = 5.0

    def __post_init__(self) -> None:
        check_fields(self, "threshold", bound="nonnegative")


@dataclass(frozen=True)
class ControllerParams:
    """The switched multi-layer torque controller.

    Attributes
    ----------
    control_period : float
        Sample period of every layer [s], > 0.
    design_model : str
        Where the LQR design models come from (DESIGN_MODELS): "paper" (the
        reduced models with the paper's constants C1, C3, C4 and L) or
        "linearized" (the same structure with constants from Drake's Linearize
        of the plant).
    theta_des_limit : float
        Bound on |theta_des| [rad], in (0, pi/2). The paper clips to pi/6 in
        Case 2; the same bound on the foot applies in every case.
    literal_asin_sign : bool
        Use the text's theta_des = +asin(x_contact_des / r) in Cases 1 and 3
        (it pushes the contact the wrong way; see NOTES.md).
    case1 : Case1Params
        Case 1's hip PD and planner.
    case2 : Case2Params
        Case 2's hip LQR and ankle map.
    case3 : Case3Params
        Case 3's LQR.
    ankle : AnklePIDParams
        The ankle PID that tracks theta_des in every case.
    supervisor : SupervisorParams
        The case supervisor's thresholds.
    torque_limits : TorqueLimits or None
        Saturate the commanded torques (with anti-windup on the ankle PID);
        None: the paper's unlimited actuators.
    joint_ranges : JointRanges
        The anatomical ranges the controller respects (the fall monitor's
        default, FallCriteria().joint_ranges); used by ankle_range_margin and
        the range filter.
    ankle_range_margin : float or None
        [rad], in [0, min(ankle_dorsiflexion_max, ankle_plantarflexion_max)):
        bound theta_des, after the case selector, so that the ankle angle it
        implies with the present leg angle alpha stays this far inside the
        ankle's range (foot_angle.FootAngleLimits); 0 is on the range's edge.
        None: no bound.
    range_filter : RangeFilterParams
        The joint-range conditions of the safety filter.
    contact_filter : ContactFilterParams
        The contact's conditions and the verdict's torque limits in the safety filter.
    capture : CaptureFilterParams
        Case 3's capture filter on the hip torque.
    hip_force_observer : HipForceObserverParams
        The estimate of a push on the hip that the safety filter takes into account.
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
    range_filter: RangeFilterParams = field(default_factory=RangeFilterParams)
    contact_filter: ContactFilterParams = field(default_factory=ContactFilterParams)
    capture: CaptureFilterParams = field(default_factory=CaptureFilterParams)
    hip_force_observer: HipForceObserverParams = field(default_factory=HipForceObserverParams)

    @property
    def com_handover_case3(self) -> float | None:
        """|COM| [m] below which Case 2 may hand over: the capture filter's band, or None (no test).

        None when ``supervisor.com_handover_in_band`` is False.
        """
        return self.capture.band if self.supervisor.com_handover_in_band else None

    @property
    def capture_max_xcom(self) -> float:
        """|XCoM| [m] below which the capture filter acts: the supervisor's com_enter_case2."""
        return self.supervisor.com_enter_case2

    def __post_init__(self) -> None:
        check_fields(self, "control_period")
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
            "joint_ranges": JointRanges,
            "range_filter": RangeFilterParams,
            "contact_filter": ContactFilterParams,
            "capture": CaptureFilterParams,
            "hip_force_observer": HipForceObserverParams,
        }
        for name, expected in nested.items():
            if not isinstance(getattr(self, name), expected):
                raise TypeError(f"ControllerParams.{name} must be a {expected.__name__}")
        if self.torque_limits is not None and not isinstance(self.torque_limits, TorqueLimits):
            raise TypeError("ControllerParams.torque_limits must be a TorqueLimits or None")
        if self.ankle_range_margin is not None:
            check_fields(self, "ankle_range_margin", bound="nonnegative")
            top = min(self.joint_ranges.ankle_dorsiflexion_max, self.joint_ranges.ankle_plantarflexion_max)
            if not self.ankle_range_margin < top:
                raise ValueError(
                    f"ControllerParams.ankle_range_margin = {self.ankle_range_margin!r}: "
                    f"must lie in [0, {top:.6g}) rad (the ankle's smaller range)"
                )
        handover = self.com_handover_case3
        if handover is not None and handover < self.supervisor.com_exit_case2:
            raise ValueError(
                f"CaptureFilterParams.band = {handover}: must be at least "
                f"SupervisorParams.com_exit_case2 = {self.supervisor.com_exit_case2} (the supervisor's "
                "hand-over band), or set SupervisorParams.com_handover_in_band = False"
            )
