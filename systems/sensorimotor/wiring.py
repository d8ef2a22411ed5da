"""The sensorimotor blocks added to a controller Diagram: what its layers read, what its plant receives.

    state -> sensory_delay -> [kalman_estimator] -> [state_predictor] -> layers (instead of the sample)
                 (each block's ``next`` output, likewise chained)          -> supervisor (updates at samples)
    layers -> tau (commanded) -> [state_predictor's buffer]
                              -> [motor_delay] -> tau (applied, the Diagram's output)

Nothing is added when the parameters change nothing (``SensorimotorParams.is_identity``),
so such a controller is the same Diagram as one built without them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort

from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import TorqueLimits
from logbalance.systems.sensorimotor.kalman_estimator import KalmanEstimator
from logbalance.systems.sensorimotor.motor_delay import MotorDelay
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.sensorimotor.sensory_delay import SensoryDelay
from logbalance.systems.sensorimotor.state_predictor import StatePredictor


@dataclass
class NervousSystem:
    """The added blocks' ports.

    Attributes
    ----------
    sensed : OutputPort
        The state the layers act on, held over each period (the sample's stand-in).
    following : OutputPort
        Its value after the next sample, for a layer that updates at the samples (the supervisor).
    sensory : SensoryDelay
        The sensory channel.
    estimator : KalmanEstimator or None
        The filter, if any.
    predictor : StatePredictor or None
        The internal model, if any.
    motor : MotorDelay or None
        The motor channel, if any.
    """

    sensed: OutputPort
    following: OutputPort
    sensory: SensoryDelay
    estimator: KalmanEstimator | None
    predictor: StatePredictor | None
    motor: MotorDelay | None

    def wire(
        self, builder: DiagramBuilder, state_name: str, sampler: InputPort, tau: OutputPort
    ) -> OutputPort:
        """Connect the Diagram's input ``state_name``, the sampling layer and the commands; return
        the applied torques' port (the Diagram's ``tau``).

        Parameters
        ----------
        builder : DiagramBuilder
            The controller's builder, its input ``state_name`` already exported.
        state_name : str
            The exported input carrying the plant's state.
        sampler : InputPort
            The state input of the layer that updates at the samples (the supervisor's).
        tau : OutputPort
            The commanded torques.
        """
        builder.ConnectInput(state_name, self.sensory.GetInputPort("state"))
        builder.Connect(self.following, sampler)
        if self.estimator is not None:
            builder.ConnectInput(state_name, self.estimator.GetInputPort("state"))
            builder.Connect(tau, self.estimator.GetInputPort("tau"))
        if self.predictor is not None:
            builder.ConnectInput(state_name, self.predictor.GetInputPort("state"))
            builder.Connect(tau, self.predictor.GetInputPort("tau"))
        if self.motor is None:
            return tau
        builder.Connect(tau, self.motor.GetInputPort("tau"))
        return self.motor.GetOutputPort("tau")


def add_nervous_system(
    builder: DiagramBuilder,
    params: SensorimotorParams | None,
    body: BodyParams,
    period: float,
    batch_size: int,
    tau_eq: np.ndarray,
    model: BodyParams | None = None,
    torque_limits: TorqueLimits | None = None,
) -> NervousSystem | None:
    """Add the blocks ``params`` asks for (sensory_delay, kalman_estimator, state_predictor,
    motor_delay); None when it asks for none.

    Parameters
    ----------
    builder : DiagramBuilder
        The controller's builder.
    params : SensorimotorParams or None
        Delays, noise, compensation; None: none.
    body : BodyParams
        The plant's body (the predictor's model unless ``model`` is given).
    period : float
        The control period h [s].
    batch_size : int
        Instances N.
    tau_eq : array (2,)
        The torques [N m] held before t = 0.
    model : BodyParams or None
        The predictor's internal model of the body; None: ``body`` (a perfect model).
    torque_limits : TorqueLimits or None
        The torque capacity motor noise cannot push past (MotorDelay); None: unbounded.
    """
    if params is None or params.is_identity(period):
        return None
    sensory = builder.AddNamedSystem("sensory_delay", SensoryDelay(params, period, batch_size))
    sensed, following = sensory.GetOutputPort("measurement"), sensory.GetOutputPort("next")
    model = body if model is None else model
    estimator = None
    if params.estimator:
        estimator = builder.AddNamedSystem(
            "kalman_estimator", KalmanEstimator(params, period, model, tau_eq, batch_size)
        )
        builder.Connect(following, estimator.GetInputPort("measurement"))
        sensed, following = estimator.GetOutputPort("state"), estimator.GetOutputPort("next")
    predictor = None
    if params.predictor:
        predictor = builder.AddNamedSystem(
            "state_predictor",
            StatePredictor(params, period, model, tau_eq, batch_size),
        )
        builder.Connect(following, predictor.GetInputPort("measurement"))
        sensed, following = predictor.GetOutputPort("state"), predictor.GetOutputPort("next")
    _, motor_steps = params.delay_steps(period)
    motor = None
    if motor_steps.any() or params.motor_noise:
        motor = builder.AddNamedSystem(
            "motor_delay", MotorDelay(params, period, tau_eq, batch_size, limits=torque_limits)
        )
    return NervousSystem(sensed, following, sensory, estimator, predictor, motor)
