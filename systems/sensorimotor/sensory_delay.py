"""The sensory channel: the plant's state sampled once per control period, noised and delayed.

    y_j[k] = x_j((k - d_j) h) + n_j[k - d_j]       (state channel j, delay d_j periods)

A ring buffer in discrete state holds the last max(d) + 1 samples; it is
updated every period h from t = 0 and filled with the initial state at
initialization, so before d_j samples have been taken channel j reads x_j(0)
(the body held still before its release at t = 0). Noise (optional) is drawn in
sensor coordinates (SensorimotorParams) from the stream "sensory" of each
instance's key (noise_streams), white or first-order coloured.

.. pydrake_system::
    name: SensoryDelay
    input_ports:
    - state        [theta, alpha, beta, rates] per instance (the plant's, continuous)
    output_ports:
    - measurement  y[k], held over [k h, (k + 1) h)
    - next         y[k + 1] from the present input: what ``measurement`` holds after the
                   next sample (read by systems that update at the same instant, as the
                   undelayed supervisor reads the plant's state)
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues

from logbalance.systems.sensorimotor.noise_keyed import NoiseKeyed
from logbalance.systems.sensorimotor.noise_streams import NoiseStream
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams


def sensor_to_state(noise: np.ndarray) -> np.ndarray:
    """(N, 6) state-channel noise from (N, 6) noise in sensor coordinates.

    s = (beta, beta - alpha, alpha - theta) and rates, so beta = s0,
    alpha = s0 - s1, theta = s0 - s1 - s2 (each for angles and for rates).

    Parameters
    ----------
    noise : array (N, 6)
        Noise in SENSOR_CHANNELS order.
    """
    out = np.empty_like(noise)
    for base in (0, 3):
        s0, s1, s2 = noise[:, base], noise[:, base + 1], noise[:, base + 2]
        out[:, base + 2] = s0
        out[:, base + 1] = s0 - s1
        out[:, base] = s0 - s1 - s2
    return out


class SensoryDelay(NoiseKeyed):
    """The module docstring's system for N instances.

    Parameters
    ----------
    params : SensorimotorParams
        Delays and noise.
    period : float
        The control period h [s].
    batch_size : int
        Instances N.
    noise_keys : int array (N, 2) or None
        Default per-instance keys (seed, draw index) of the noise; None: (0, i).
    """

    def __init__(self, params: SensorimotorParams, period: float, batch_size: int = 1, noise_keys=None):
        super().__init__(batch_size, noise_keys)
        n = self.batch_size
        delays, _ = params.delay_steps(period)
        self.delays = delays
        slots = int(delays.max()) + 1
        self.declare_input("state", 6)
        self._buffer = self.DeclareDiscreteState(np.zeros(n * slots * 6))
        self._colour = self.DeclareDiscreteState(np.zeros(n * 6))
        self._count = self.DeclareDiscreteState(np.zeros(1))
        std = params.sensory_std()
        a = params.noise_coefficient(period)
        stream = NoiseStream("sensory", 6)
        columns = np.arange(6)

        def buffer(context: Context) -> np.ndarray:
            return context.get_discrete_state(self._buffer).get_value().reshape(n, slots, 6)

        def advanced(context: Context) -> tuple[np.ndarray, np.ndarray, float]:
            """(buffer, colour state, count) after the sample at this instant."""
            x = self.read(context, "state")
            colour = context.get_discrete_state(self._colour).get_value().reshape(n, 6)
            count = context.get_discrete_state(self._count).get_value()[0]
            if params.sensory_noise:
                w = stream.at(self.noise_keys(context), int(count))
                colour = a * colour + np.sqrt(1.0 - a * a) * std * w
                x = x + sensor_to_state(colour)
            new = np.concatenate([x[:, None, :], buffer(context)[:, :-1, :]], axis=1)
            return new, colour, count + 1.0

        def measurement(context: Context) -> np.ndarray:
            return buffer(context)[:, delays, columns]

        def following(context: Context) -> np.ndarray:
            return advanced(context)[0][:, delays, columns]

        def update(context: Context, state: DiscreteValues) -> None:
            new, colour, count = advanced(context)
            state.get_mutable_vector(self._buffer).SetFromVector(new.reshape(-1))
            state.get_mutable_vector(self._colour).SetFromVector(colour.reshape(-1))
            state.get_mutable_vector(self._count).SetFromVector([count])

        def initialize(context: Context, state: DiscreteValues) -> None:
            x = self.read(context, "state")
            state.get_mutable_vector(self._buffer).SetFromVector(
                np.repeat(x[:, None, :], slots, 1).reshape(-1)
            )
            state.get_mutable_vector(self._colour).SetZero()
            state.get_mutable_vector(self._count).SetZero()

        held = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "measurement", 6 * n, lambda c, o: o.SetFromVector(measurement(c).reshape(-1)), held
        )
        live = {self.xd_ticket(), self.all_parameters_ticket(), self._inputs["state"][0].ticket()}
        self.DeclareVectorOutputPort(
            "next", 6 * n, lambda c, o: o.SetFromVector(following(c).reshape(-1)), live
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
        self.DeclareInitializationDiscreteUpdateEvent(initialize)
