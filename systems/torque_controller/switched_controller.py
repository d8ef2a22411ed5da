"""The paper's switched multi-layer torque controller (its Figure 2) as one Drake Diagram.

    state -> [sample] -> features -+-> hip_pd -----------------------> tau2 (Case 1)
                                   +-> case1_lqr -> contact_to_theta_1 -> theta_des (Case 1)
                                   +-> case2_lqr -> tau2 (Case 2)
                                   |            \\-> com_to_theta_2 ---> theta_des (Case 2)
                                   +-> case3_lqr -> tau2 (Case 3)
                                   |            \\-> contact_to_theta_3 -> theta_des (Case 3)
    state -> supervisor -> case -> selector -> tau2, theta_des -> [ankle_range] -> ankle_pid -> tau1
                                   tau1, tau2 -> [case3_capture] -> [safety_filter] -> joint_torques -> tau

The state is sampled once, by a ZeroOrderHold at the control period; every
layer is a direct function of that sample, with discrete state only where
there is memory (the supervisor's case, the PID's integral). So the whole
chain adds one sample-and-hold, not one sample of delay per layer.

With ``params.ankle_range_margin`` set, ``ankle_range`` (FootAngleLimits)
bounds the selected theta_des so that the ankle angle it implies with the
sampled alpha stays that margin inside ``params.joint_ranges``. With
``params.capture.enabled`` (the default), ``case3_capture`` (CaptureFilter)
changes Case 3's hip torque as little as it must to keep the extrapolated
COM inside its band. With ``params.contact_filter.enabled`` or
``params.range_filter.enabled`` (both the default), ``safety_filter``
(SafetyFilter) changes the torques as little as it must to keep, in this
order, the verdict's torque limits, the contact's friction cone and normal
force (from ``validity``, the verdict's limits), and every joint in its range.
With ``params.hip_force_observer.enabled`` as well, ``hip_force_observer``
(HipForceObserver) estimates a push on the hip from the sample and the
torque applied over the last period, and the safety filter's rows include it.

.. pydrake_system::
    name: SwitchedController
    input_ports:
    - state      [theta, alpha, beta, rates] per instance
    output_ports:
    - tau        [tau1, tau2] N m per instance
    - case       1, 2 or 3 per instance
    - theta_des  rad per instance
"""

from __future__ import annotations

from functools import partialmethod

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import check_batch_size
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.body_features import BodyFeatures
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.sensorimotor.wiring import add_nervous_system
from logbalance.systems.torque_controller.ankle_pid import AnklePID
from logbalance.systems.torque_controller.capture_filter import CaptureFilter
from logbalance.systems.torque_controller.case1 import Case1Planner, HipPD
from logbalance.systems.torque_controller.case2 import Case2Planner
from logbalance.systems.torque_controller.case3 import Case3Planner
from logbalance.systems.torque_controller.case_selector import CaseSelector
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import LqrGains, lqr_gains, paper_constants
from logbalance.systems.torque_controller.foot_angle import (
    ComToFootAngle,
    ContactToFootAngle,
    FootAngleLimits,
)
from logbalance.systems.torque_controller.hip_force_observer import HipForceObserver
from logbalance.systems.torque_controller.joint_torques import JointTorques, torque_bounds
from logbalance.systems.torque_controller.safety_filter import SafetyFilter
from logbalance.systems.torque_controller.supervisor import CaseSupervisor


class SwitchedController(Diagram):
    """The Diagram of ``build_switched_controller``, its ports also reached by accessor as Drake's are:
    ``get_state_input_port()``, ``get_tau_output_port()``, ``get_case_output_port()``,
    ``get_theta_des_output_port()`` (the ports of the module docstring)."""

    get_state_input_port = partialmethod(Diagram.GetInputPort, "state")
    get_tau_output_port = partialmethod(Diagram.GetOutputPort, "tau")
    get_case_output_port = partialmethod(Diagram.GetOutputPort, "case")
    get_theta_des_output_port = partialmethod(Diagram.GetOutputPort, "theta_des")


def build_switched_controller(
    *,
    body: BodyParams = BodyParams(),
    params: ControllerParams = ControllerParams(),
    batch_size: int = 1,
    gains: LqrGains | None = None,
    validity: ValidityLimits = ValidityLimits(),
    sensorimotor: SensorimotorParams | None = None,
) -> Diagram:
    """The controller Diagram for N = batch_size instances; see the module docstring.

    ``gains`` defaults to lqr_gains(body, params); pass them to share one design
    across many diagrams. ``validity`` is the verdict's limits, which the
    safety filter keeps when ``params.contact_filter.enabled``. ``sensorimotor`` adds delays, noise
    and a state predictor between the plant and the layers (systems.sensorimotor.wiring); None or
    an identity adds nothing.
    """
    n = check_batch_size(batch_size)
    gains = lqr_gains(body, params) if gains is None else gains
    eq = dynamics.equilibrium(body)
    tau1_eq, tau2_eq = float(eq.tau[0]), float(eq.tau[1])
    h = params.control_period
    b = DiagramBuilder()

    def add(name, system):
        return b.AddNamedSystem(name, system)

    sample = add("sample", ZeroOrderHold(h, 6 * n))
    nerves = add_nervous_system(
        b, sensorimotor, body, h, n, np.array([tau1_eq, tau2_eq]), torque_limits=validity.torque_limits
    )
    sensed = sample.get_output_port() if nerves is None else nerves.sensed
    features = add("features", BodyFeatures(body, n))
    supervisor = add(
        "supervisor", CaseSupervisor(body, params.supervisor, h, n, handover_band=params.com_handover_case3)
    )
    hip_pd = add("case1_hip_pd", HipPD(params.case1.hip_kp, params.case1.hip_kd, tau2_eq, n))
    case1 = add("case1_lqr", Case1Planner(gains.case1, n))
    nl1 = add(
        "case1_contact_to_theta",
        ContactToFootAngle(body.r, params.theta_des_limit, params.literal_asin_sign, n),
    )
    case2 = add("case2_lqr", Case2Planner(gains.case2, tau2_eq, n, forward_gain=gains.case2_forward))
    nl2 = add("case2_com_to_theta", ComToFootAngle(body.r, params.case2.c2, params.theta_des_limit, n))
    case3 = add("case3_lqr", Case3Planner(gains.case3, tau2_eq, n))
    nl3 = add(
        "case3_contact_to_theta",
        ContactToFootAngle(body.r, params.theta_des_limit, params.literal_asin_sign, n),
    )
    selector = add("selector", CaseSelector(n))
    pid = add("ankle_pid", AnklePID(params.ankle, tau1_eq, h, params.torque_limits, n))
    torques = add(
        "joint_torques", JointTorques(params.torque_limits, n, period=h, tau_eq=np.array([tau1_eq, tau2_eq]))
    )

    c = b.Connect
    c(sensed, features.GetInputPort("state"))
    for layer in (hip_pd, case1, case2, case3):
        c(features.GetOutputPort("features"), layer.GetInputPort("features"))
    c(features.GetOutputPort("features"), pid.GetInputPort("features"))
    c(case1.GetOutputPort("x_contact_des"), nl1.GetInputPort("x_contact_des"))
    c(case2.GetOutputPort("com_x_des"), nl2.GetInputPort("com_x_des"))
    c(case3.GetOutputPort("x_contact_des"), nl3.GetInputPort("x_contact_des"))
    c(supervisor.GetOutputPort("case"), selector.GetInputPort("case"))
    c(hip_pd.GetOutputPort("tau2"), selector.GetInputPort("tau2_case1"))
    c(case2.GetOutputPort("tau2"), selector.GetInputPort("tau2_case2"))
    c(case3.GetOutputPort("tau2"), selector.GetInputPort("tau2_case3"))
    c(nl1.GetOutputPort("theta_des"), selector.GetInputPort("theta_des_case1"))
    c(nl2.GetOutputPort("theta_des"), selector.GetInputPort("theta_des_case2"))
    c(nl3.GetOutputPort("theta_des"), selector.GetInputPort("theta_des_case3"))
    theta_des = selector.GetOutputPort("theta_des")
    if params.ankle_range_margin is not None:
        bound = add("ankle_range", FootAngleLimits(params.joint_ranges, params.ankle_range_margin, n))
        c(selector.GetOutputPort("theta_des"), bound.GetInputPort("theta_des"))
        c(sensed, bound.GetInputPort("state"))
        theta_des = bound.GetOutputPort("theta_des")
    c(theta_des, pid.GetInputPort("theta_des"))
    tau1, tau2 = pid.GetOutputPort("tau1"), selector.GetOutputPort("tau2")
    if params.capture.enabled:
        omega0 = paper_constants(body).omega0  # the supervisor's
        capture = add(
            "case3_capture", CaptureFilter(body, params.capture, omega0, params.capture_max_xcom, n)
        )
        c(tau1, capture.GetInputPort("tau1"))
        c(tau2, capture.GetInputPort("tau2"))
        c(sensed, capture.GetInputPort("state"))
        c(supervisor.GetOutputPort("case"), capture.GetInputPort("case"))
        tau2 = capture.GetOutputPort("tau2")
    if params.range_filter.enabled or params.contact_filter.enabled:
        lower, upper = torque_bounds(params.torque_limits, params.ankle.contact_floor)
        if params.contact_filter.enabled:
            body_lower, body_upper = torque_bounds(validity.torque_limits)
            lower, upper = np.maximum(lower, body_lower), np.minimum(upper, body_upper)
        safe = add(
            "safety_filter",
            SafetyFilter(
                body,
                params.joint_ranges,
                params.range_filter,
                params.contact_filter,
                validity,
                lower,
                upper,
                n,
                observed_hip_force=params.hip_force_observer.enabled,
            ),
        )
        c(tau1, safe.GetInputPort("tau1"))
        c(tau2, safe.GetInputPort("tau2"))
        c(sensed, safe.GetInputPort("state"))
        if params.hip_force_observer.enabled:
            observer = add(
                "hip_force_observer", HipForceObserver(body, h, params.hip_force_observer.threshold, n)
            )
            c(sensed, observer.GetInputPort("state"))
            c(torques.GetOutputPort("tau"), observer.GetInputPort("tau"))
            c(observer.GetOutputPort("hip_force"), safe.GetInputPort("hip_force"))
        tau1, tau2 = safe.GetOutputPort("tau1"), safe.GetOutputPort("tau2")
    c(tau1, torques.GetInputPort("tau1"))
    c(tau2, torques.GetInputPort("tau2"))

    b.ExportInput(sample.get_input_port(), "state")
    tau = torques.GetOutputPort("tau")
    if nerves is None:
        b.ConnectInput("state", supervisor.GetInputPort("state"))
    else:
        tau = nerves.wire(b, "state", supervisor.GetInputPort("state"), tau)
    b.ExportOutput(tau, "tau")
    b.ExportOutput(supervisor.GetOutputPort("case"), "case")
    b.ExportOutput(theta_des, "theta_des")
    diagram = SwitchedController()
    b.BuildInto(diagram)
    diagram.set_name("switched_controller")
    return diagram
