"""The closed loop: plant, switched controller, hip kicks and fall monitor in one Diagram.

    hip_kicks --hip_force--> plant --state--> controller --tau--> plant
                                  \\--state, com, contact--> monitor --frozen--> plant

Exported outputs: the plant's ``state``, ``com``, ``contact``, ``positions``;
the controller's ``tau``, ``case``, ``theta_des``; the kicks' ``hip_force``.

A controller needs only an input ``state`` and an output ``tau`` (e.g. an LQR
of one's own). Where it has no ``case`` output, a constant source
"fixed_case" gives 1 for every instance: such a run counts all its time in
Case 1 and no switch. Where it has no ``theta_des`` output, a constant
source "fixed_theta_des" gives the equilibrium's foot tilt
(``dynamics.equilibrium(body)``, 0 rad for a level foot), so the monitor's
tracking error is the foot's tilt away from it. Both are exported as
``case`` and ``theta_des`` as a switched controller's would be.
Builders return, they do not run: simulation is logbalance.systems.loop.simulation.

With ``twin`` (a ``TwinParams``) the plant is the MultibodyPlant twin
(``plants.twin_adapter.TwinPlant``) instead of HumanOnLog: the same ports
(a frozen copy is made passive rather than held), and its ``slip`` and
``lift`` outputs feed the monitor's measured slip and lift-off events
(``FallMonitor``'s ``events``).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import ConstantVectorSource

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import HumanOnLog, check_batch_size
from logbalance.plants.twin_adapter import TwinPlant
from logbalance.plants.twin_params import TwinParams
from logbalance.plants.validity import ValidityLimits
from logbalance.systems.loop.disturbances import HipForceSchedule
from logbalance.systems.loop.fall_monitor import ContactEvents, FallCriteria, FallMonitor
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.design_models import LqrGains
from logbalance.systems.torque_controller.switched_controller import build_switched_controller


def build_closed_loop(
    *,
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
    batch_size: int = 1,
    max_kicks: int = 3,
    criteria: FallCriteria = FallCriteria(),
    window_start: float = 0.0,
    window_mid: float | None = None,
    gains: LqrGains | None = None,
    controller_diagram: System | None = None,
    validity: ValidityLimits = ValidityLimits(),
    twin: TwinParams | None = None,
    events: ContactEvents = ContactEvents(),
) -> Diagram:
    """Plant, controller, kicks and monitor for N = batch_size instances.

    Parameters
    ----------
    max_kicks : int
        Kicks per scenario the schedule can hold (set per context).
    window_start, window_mid : float
        Start [s] of the final window whose extremes the monitor records, and
        of its later half (default: window_start).
    controller_diagram : System, optional
        Any controller with an input ``state`` and an output ``tau`` for the
        same batch size (e.g. the flat-ground baseline, or an LQR); its
        outputs ``case`` and ``theta_des``, where it has them, go to the
        monitor, and where not, the constants of the module docstring do.
        Default: the switched controller of ``controller``.
    validity : ValidityLimits
        The verdict's limits: the monitor judges every sample by them, and the
        switched controller's safety filter keeps them.
    twin : TwinParams or None
        None: the reduced model HumanOnLog; a TwinParams: the MultibodyPlant
        twin with these parameters (joint limits from ``criteria.joint_ranges``).
    events : ContactEvents
        The thresholds of the monitor's measured slip and lift-off (twin only).
    body : BodyParams
        The body.
    criteria : FallCriteria
        The monitor's fall test.
    gains : LqrGains or None
        The switched controller's LQR gains; None: lqr_gains(body, controller).
    """
    n = check_batch_size(batch_size)
    b = DiagramBuilder()
    if twin is None:
        plant = b.AddNamedSystem("plant", HumanOnLog(body, n))
    else:
        plant = b.AddNamedSystem("plant", TwinPlant(body, twin, n, criteria.joint_ranges))
    ctrl = controller_diagram or build_switched_controller(
        body=body, params=controller, batch_size=n, gains=gains, validity=validity
    )
    b.AddNamedSystem("controller", ctrl)
    kicks = b.AddNamedSystem("hip_kicks", HipForceSchedule(max_kicks, controller.control_period, n))
    monitor = b.AddNamedSystem(
        "monitor",
        FallMonitor(
            body,
            criteria,
            controller.control_period,
            window_start,
            window_mid,
            n,
            validity,
            None if twin is None else events,
        ),
    )
    b.Connect(plant.GetOutputPort("state"), ctrl.GetInputPort("state"))
    b.Connect(ctrl.GetOutputPort("tau"), plant.GetInputPort("tau"))
    b.Connect(kicks.GetOutputPort("hip_force"), plant.GetInputPort("hip_force"))
    b.Connect(monitor.GetOutputPort("frozen"), plant.GetInputPort("frozen"))
    for name in ("state", "contact", "com") + (() if twin is None else ("slip", "lift")):
        b.Connect(plant.GetOutputPort(name), monitor.GetInputPort(name))
    commands = {"tau": ctrl.GetOutputPort("tau")}
    fixed = {"case": 1.0, "theta_des": float(dynamics.equilibrium(body).state[0])}
    for name, value in fixed.items():
        if ctrl.HasOutputPort(name):
            commands[name] = ctrl.GetOutputPort(name)
        else:
            source = b.AddNamedSystem(f"fixed_{name}", ConstantVectorSource(np.full(n, value)))
            commands[name] = source.get_output_port()
    for name, port in commands.items():
        b.Connect(port, monitor.GetInputPort(name))
    b.Connect(kicks.GetOutputPort("hip_force"), monitor.GetInputPort("hip_force"))
    for name in ("state", "com", "contact", "positions"):
        b.ExportOutput(plant.GetOutputPort(name), name)
    for name, port in commands.items():
        b.ExportOutput(port, name)
    b.ExportOutput(kicks.GetOutputPort("hip_force"), "hip_force")
    diagram = b.Build()
    diagram.set_name("closed_loop")
    return diagram
