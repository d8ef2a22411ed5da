"""The muscle closed loop: plant, muscles, muscle controller, hip kicks and fall monitor.

    hip_kicks --hip_force--> plant --state--> controller --activation--> actuators --tau--> plant
                                  \\--state--> actuators
                                  \\--state, com, contact--> monitor --frozen--> plant

The controller (``build_muscle_controller``) is one of two layer sets
(``MuscleControl.layers``):

"case1", the paper's muscle controller (Sec. "Muscle controller"), Case 1 only:

    state -> [sample] -> features -+-> hip_lqr -> hip_filter ------------------------> a3, a4
                                   +-> case1_lqr -> contact_to_theta -> theta_des
                                   |                      ankle_pid -> ankle_filter --> a1, a2
    (hip_lqr: ``muscle_hip_lqr``; ankle_pid: ``muscle_ankle``; filters: ``muscle_filters``)

"switched": the switched torque controller's (tau1, tau2) carried by the
muscles through the held posture's moment arms (``muscle_torque_map``):

    state -> torque_controller (its own sample) -> tau -> torque_to_activation -> a1..a4
    state -> [sample] ---------------------------------/

Both hold the state with a ZeroOrderHold named "sample" at the control
period (in "switched" the torque controller's own hold samples at the same
instants, so the two hold the same value). The exported and monitored
``tau`` is the muscles' actual torque, not a command.

Exported outputs: as ``build_closed_loop`` (``state``, ``com``, ``contact``,
``positions``, ``tau``, ``case``, ``theta_des``, ``hip_force``), plus
``muscle_force`` [N] and ``activation`` (the commanded a1..a4 [1]).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold

from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import HumanOnLog, check_batch_size
from logbalance.plants.muscle_actuators import MuscleActuators
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.body_features import BodyFeatures
from logbalance.systems.loop.disturbances import HipForceSchedule
from logbalance.systems.loop.fall_monitor import FallCriteria, FallMonitor
from logbalance.systems.muscle_controller.muscle_ankle import MuscleAnklePID
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.muscle_controller.muscle_filters import (
    ActivationMux,
    AnkleForceFilter,
    SoftplusActivation,
)
from logbalance.systems.muscle_controller.muscle_hip_lqr import (
    MuscleHipLQR,
    co_contraction_bias,
    hip_lqr_gain,
)
from logbalance.systems.muscle_controller.muscle_planner_design import muscle_inner_loop_gain
from logbalance.systems.muscle_controller.muscle_torque_map import TorqueToActivation
from logbalance.systems.torque_controller.case1 import Case1Planner
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import LqrGains, lqr_gains
from logbalance.systems.torque_controller.foot_angle import ContactToFootAngle, FootAngleLimits
from logbalance.systems.torque_controller.switched_controller import build_switched_controller


def case1_design_controller(controller: ControllerParams) -> ControllerParams:
    """The controller parameters the muscle controller's Case 1 planner is designed with.

    The torque controller's inner-loop design closes the torque ankle PID, not
    the muscle ankle, so the muscle planner's "pendulum" design keeps the
    paper's pendulum model whatever ``controller.case1.design`` says.

    Parameters
    ----------
    controller : ControllerParams
        The torque controller's parameters.
    """
    return replace(controller, case1=replace(controller.case1, design="pendulum"))


def muscle_controller_gains(
    body: BodyParams, controller: ControllerParams, muscles: MuscleControl
) -> list[np.ndarray]:
    """The gains the muscle controller's Case 1 layers are built with: the hip LQR, the planner's LQR.

    Parameters
    ----------
    body : BodyParams
        The body.
    controller : ControllerParams
        The torque controller's parameters (the Case 1 planner's weights).
    muscles : MuscleControl
        The muscles and the hip layer's weights.
    """
    hip = hip_lqr_gain(body, muscles.actuators, muscles.hip)
    return [hip, case1_planner_gain(body, controller, muscles)]


def case1_planner_gain(
    body: BodyParams, controller: ControllerParams, muscles: MuscleControl, gains: LqrGains | None = None
) -> np.ndarray:
    """The muscle controller's Case 1 planner gain, by ``muscles.ankle.planner_design``.

    "pendulum": the torque controller's pendulum LQR (``gains.case1`` when
    ``gains`` were designed that way, else designed here); "inner_loop":
    ``muscle_planner_design.muscle_inner_loop_gain``.

    Parameters
    ----------
    body : BodyParams
        The body.
    controller : ControllerParams
        The torque controller's parameters (the Case 1 weights).
    muscles : MuscleControl
        The muscles and their lower layers.
    gains : LqrGains or None
        Gains already designed for ``controller``, reused when they fit.
    """
    if muscles.ankle.planner_design == "inner_loop":
        return muscle_inner_loop_gain(body, controller, muscles)
    pendulum = case1_design_controller(controller)
    if gains is None or pendulum != controller:
        gains = lqr_gains(body, pendulum)
    return gains.case1


def build_muscle_controller(
    *,
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
    muscles: MuscleControl = MuscleControl(enabled=True),
    batch_size: int = 1,
    gains: LqrGains | None = None,
    validity: ValidityLimits = ValidityLimits(),
) -> Diagram:
    """The muscle controller for N instances.

    Input ``state``; outputs ``activation``, ``case``, ``theta_des``.

    ``controller`` supplies the control period, the Case 1 ankle planner's
    weights and theta_des limit ("case1"), or the whole switched torque
    controller ("switched"). ``gains`` defaults to lqr_gains(body, controller); the
    Case 1 planner's gain is ``case1_planner_gain`` (``muscles.ankle.planner_design``).
    ``controller.ankle_range_margin`` bounds theta_des by the ankle's range as in the
    torque controller (FootAngleLimits). ``validity`` (the verdict's limits) goes to the
    nested torque controller's safety filter ("switched").

    Parameters
    ----------
    body : BodyParams
        The body.
    muscles : MuscleControl
        The muscle controller's layers and parameters.
    batch_size : int
        Instances N.
    """
    n = check_batch_size(batch_size)
    m = muscles.actuators
    h = controller.control_period
    b = DiagramBuilder()
    add = b.AddNamedSystem
    sample = add("sample", ZeroOrderHold(h, 6 * n))
    b.ExportInput(sample.get_input_port(), "state")
    if muscles.layers == "switched":
        torque = add(
            "torque_controller",
            build_switched_controller(
                body=body, params=controller, batch_size=n, gains=gains, validity=validity
            ),
        )
        mapping = add("torque_to_activation", TorqueToActivation(body, m, muscles.map_sharpness, n))
        b.ConnectInput("state", torque.GetInputPort("state"))
        b.Connect(torque.GetOutputPort("tau"), mapping.GetInputPort("tau"))
        b.Connect(sample.get_output_port(), mapping.GetInputPort("state"))
        b.ExportOutput(mapping.GetOutputPort("activation"), "activation")
        b.ExportOutput(torque.GetOutputPort("case"), "case")
        b.ExportOutput(torque.GetOutputPort("theta_des"), "theta_des")
    else:
        features = add("features", BodyFeatures(body, n))
        hip = add(
            "hip_lqr",
            MuscleHipLQR(hip_lqr_gain(body, m, muscles.hip), n, co_contraction_bias(body, m, muscles.hip)),
        )
        hip_filter = add("hip_filter", SoftplusActivation(np.array(m.F_max[2:]), muscles.hip.sharpness, n))
        planner = add("case1_lqr", Case1Planner(case1_planner_gain(body, controller, muscles, gains), n))
        a = muscles.ankle
        limit = controller.theta_des_limit if a.theta_des_limit is None else a.theta_des_limit
        nl = add("contact_to_theta", ContactToFootAngle(body.r, limit, controller.literal_asin_sign, n))
        pid = add("ankle_pid", MuscleAnklePID(a, m.F1_max, m.F2_max, h, n))
        ankle_filter = add(
            "ankle_filter",
            AnkleForceFilter(
                body, m, h, a.smoothing_time, a.contact_floor, n, passive_feedforward=a.passive_feedforward
            ),
        )
        mux = add("activations", ActivationMux(n))
        case = add("case", ConstantVectorSource(np.ones(n)))
        c = b.Connect
        c(sample.get_output_port(), features.GetInputPort("state"))
        for layer in (hip, planner, pid):
            c(features.GetOutputPort("features"), layer.GetInputPort("features"))
        c(hip.GetOutputPort("F_des"), hip_filter.GetInputPort("F_des"))
        c(planner.GetOutputPort("x_contact_des"), nl.GetInputPort("x_contact_des"))
        theta_des = nl.GetOutputPort("theta_des")
        if controller.ankle_range_margin is not None:
            bound = add(
                "ankle_range", FootAngleLimits(controller.joint_ranges, controller.ankle_range_margin, n)
            )
            c(theta_des, bound.GetInputPort("theta_des"))
            c(sample.get_output_port(), bound.GetInputPort("state"))
            theta_des = bound.GetOutputPort("theta_des")
        c(theta_des, pid.GetInputPort("theta_des"))
        c(pid.GetOutputPort("F_ankle_des"), ankle_filter.GetInputPort("F_ankle_des"))
        c(sample.get_output_port(), ankle_filter.GetInputPort("state"))
        c(ankle_filter.GetOutputPort("activation"), mux.GetInputPort("ankle"))
        c(hip_filter.GetOutputPort("activation"), mux.GetInputPort("hip"))
        b.ExportOutput(mux.GetOutputPort("activation"), "activation")
        b.ExportOutput(case.get_output_port(), "case")
        b.ExportOutput(theta_des, "theta_des")
    diagram = b.Build()
    diagram.set_name(f"muscle_controller_{muscles.layers}")
    return diagram


def build_muscle_closed_loop(
    *,
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
    muscles: MuscleControl = MuscleControl(enabled=True),
    batch_size: int = 1,
    max_kicks: int = 3,
    criteria: FallCriteria = FallCriteria(),
    window_start: float = 0.0,
    window_mid: float | None = None,
    gains: LqrGains | None = None,
    validity: ValidityLimits = ValidityLimits(),
) -> Diagram:
    """Plant, muscles, muscle controller, kicks and monitor for N = batch_size instances.

    Parameters as ``build_closed_loop``; ``muscles`` chooses the layers and
    the muscles (``muscles.enabled`` is not consulted: this builder is the
    muscle loop).

    Parameters
    ----------
    body : BodyParams
        The body.
    controller : ControllerParams
        As build_muscle_controller's.
    muscles : MuscleControl
        The muscle controller's layers and the muscles.
    batch_size : int
        Instances N.
    max_kicks : int
        Kicks per scenario the schedule holds.
    criteria : FallCriteria
        The monitor's fall test.
    window_start : float
        Start [s] of the final window (FallMonitor).
    window_mid : float or None
        Start [s] of the window's later half (FallMonitor).
    gains : LqrGains or None
        As build_muscle_controller's.
    validity : ValidityLimits
        The verdict's limits, for the monitor and the nested safety filter.
    """
    n = check_batch_size(batch_size)
    b = DiagramBuilder()
    plant = b.AddNamedSystem("plant", HumanOnLog(body, n))
    actuators = b.AddNamedSystem("actuators", MuscleActuators(body, muscles.actuators, n))
    ctrl = b.AddNamedSystem(
        "controller",
        build_muscle_controller(
            body=body, controller=controller, muscles=muscles, batch_size=n, gains=gains, validity=validity
        ),
    )
    kicks = b.AddNamedSystem("hip_kicks", HipForceSchedule(max_kicks, controller.control_period, n))
    monitor = b.AddNamedSystem(
        "monitor",
        FallMonitor(body, criteria, controller.control_period, window_start, window_mid, n, validity),
    )
    c = b.Connect
    c(plant.GetOutputPort("state"), ctrl.GetInputPort("state"))
    c(plant.GetOutputPort("state"), actuators.get_state_input_port())
    c(ctrl.GetOutputPort("activation"), actuators.get_activation_input_port())
    c(actuators.get_tau_output_port(), plant.get_tau_input_port())
    c(kicks.GetOutputPort("hip_force"), plant.get_hip_force_input_port())
    c(monitor.GetOutputPort("frozen"), plant.get_frozen_input_port())
    for name in ("state", "contact", "com"):
        c(plant.GetOutputPort(name), monitor.GetInputPort(name))
    c(actuators.get_tau_output_port(), monitor.GetInputPort("tau"))
    c(kicks.GetOutputPort("hip_force"), monitor.GetInputPort("hip_force"))
    for name in ("case", "theta_des"):
        c(ctrl.GetOutputPort(name), monitor.GetInputPort(name))
    for name in ("state", "com", "contact", "positions"):
        b.ExportOutput(plant.GetOutputPort(name), name)
    b.ExportOutput(actuators.get_tau_output_port(), "tau")
    for name in ("case", "theta_des", "activation"):
        b.ExportOutput(ctrl.GetOutputPort(name), name)
    b.ExportOutput(kicks.GetOutputPort("hip_force"), "hip_force")
    b.ExportOutput(actuators.GetOutputPort("muscle_force"), "muscle_force")
    diagram = b.Build()
    diagram.set_name(f"muscle_closed_loop_{muscles.layers}")
    return diagram
