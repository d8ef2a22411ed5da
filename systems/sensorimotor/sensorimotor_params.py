"""Parameters of the nervous system in the loop: delays, noise, and the compensation of delay.

Delays are in seconds and must be whole multiples of the control period h: the
blocks are ring buffers updated once per period (``delay_steps``). Sensory
channels are the plant's state (theta, alpha, beta, theta', alpha', beta');
motor channels the torques (tau1, tau2). Sensory noise is drawn in sensor
coordinates, s = (beta, beta - alpha, alpha - theta) and their rates: the
torso's orientation in space (graviceptive, vestibular) and the hip and ankle
joint angles (proprioceptive); the noise on the absolute angles follows from
them. Defaults and their sources: docs/sensorimotor.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from logbalance.plants.validation import InputError, check_real

#: Sensor channels of the sensory noise, in order.
SENSOR_CHANNELS = ("beta", "hip", "ankle", "beta_dot", "hip_dot", "ankle_dot")


def _per_channel(owner: str, name: str, value: float | tuple[float, ...], width: int) -> np.ndarray:
    """``value`` (a number, or ``width`` numbers) as a (width,) float array of values >= 0."""
    values = (value,) * width if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    if not isinstance(values, (tuple, list)) or len(values) != width:
        raise InputError(f"{owner}.{name} = {value!r}: must be a number or {width} numbers")
    out = np.array([check_real(owner, name, v) for v in values])
    if (out < 0).any():
        raise InputError(f"{owner}.{name} = {value!r}: must be >= 0")
    return out


@dataclass(frozen=True)
class SensorimotorParams:
    """Delays, noise and compensation of the controller's view of the body.

    Attributes
    ----------
    sensory_delay : float or tuple of 6 floats
        Delay [s] of the sampled state, per state channel (theta, alpha, beta and
        their rates) or one for all; >= 0, a whole number of control periods.
    motor_delay : float or tuple of 2 floats
        Delay [s] of the torques (tau1, tau2) or one for both; >= 0, whole periods.
    sensory_noise : bool
        Whether sensory noise is added to each sample.
    sensory_noise_std : tuple of 6 floats
        Standard deviations of the sensory noise per sample, in SENSOR_CHANNELS
        order [rad, rad, rad, rad/s, rad/s, rad/s]: graviceptive (the torso's
        orientation in space) ten times proprioceptive (the joint angles).
    sensory_noise_tau : float
        Correlation time [s] of first-order coloured sensory noise
        (n[k+1] = a n[k] + sqrt(1 - a^2) std w[k], a = exp(-h / tau)); 0: white.
    motor_noise : bool
        Whether motor noise is added to the applied torques.
    motor_noise_additive : float
        Standard deviation [N m] of the additive motor noise, per torque and period.
    motor_noise_signal : float
        Coefficient of the signal-dependent motor noise [1]: standard deviation
        motor_noise_signal |tau| per torque and period.
    noise_scale : float
        Factor [1] on every noise standard deviation (sensory_noise_std,
        motor_noise_additive, motor_noise_signal), >= 0: the noise level a study
        sweeps with the sources' proportions kept (``sensory_std``, ``motor_std``).
    estimator_force_std : float
        Standard deviation [N] of the horizontal hip force, per period, that the Kalman
        filter's process noise allows for (the pushes its model does not know), >= 0;
        0: the motor noise only.
    estimator : bool
        Whether a Kalman filter (KalmanEstimator) estimates the measured sample's state from the
        noisy measurements before the predictor (or the layers) read it.
    predictor : bool
        Whether the controller acts on the state predicted from the delayed
        measurement by its internal model (StatePredictor), not on the measurement.
    predictor_substeps : int
        Integration steps of the predictor's model per control period, >= 1
        (with ``predictor_stride`` 1).
    predictor_stride : int
        Control periods per integration step of the predictor's model, >= 1: the
        rollout over D periods takes ceil(D / stride) steps, each with the torques of
        its periods averaged (1: one step per period, with ``predictor_substeps`` steps
        each; the prediction is then the plant's trajectory to rounding). A stride
        trades the rollout's accuracy for its cost (the cost of a period grows with D / stride).
    """

    sensory_delay: float | tuple[float, ...] = 0.0
    motor_delay: float | tuple[float, ...] = 0.0
    sensory_noise: bool = False
    sensory_noise_std: tuple[float, ...] = (5e-3, 5e-4, 5e-4, 5e-2, 5e-3, 5e-3)
    sensory_noise_tau: float = 0.0
    motor_noise: bool = False
    motor_noise_additive: float = 0.5
    motor_noise_signal: float = 0.01
    noise_scale: float = 1.0
    estimator_force_std: float = 0.0
    estimator: bool = False
    predictor: bool = False
    predictor_substeps: int = 1
    predictor_stride: int = 1

    def __post_init__(self) -> None:
        owner = type(self).__name__
        _per_channel(owner, "sensory_delay", self.sensory_delay, 6)
        _per_channel(owner, "motor_delay", self.motor_delay, 2)
        _per_channel(owner, "sensory_noise_std", self.sensory_noise_std, 6)
        for name in (
            "sensory_noise_tau",
            "motor_noise_additive",
            "motor_noise_signal",
            "noise_scale",
            "estimator_force_std",
        ):
            if check_real(owner, name, getattr(self, name)) < 0:
                raise InputError(f"{owner}.{name} = {getattr(self, name)!r}: must be >= 0")
        for name in ("sensory_noise", "motor_noise", "estimator", "predictor"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{owner}.{name} = {getattr(self, name)!r}: must be true or false")
        for name in ("predictor_substeps", "predictor_stride"):
            steps = getattr(self, name)
            if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
                raise InputError(f"{owner}.{name} = {steps!r}: must be an int >= 1")

    def sensory_std(self) -> np.ndarray:
        """(6,) standard deviations of the sensory noise in SENSOR_CHANNELS order, times noise_scale."""
        return self.noise_scale * np.asarray(self.sensory_noise_std, float)

    def motor_std(self) -> tuple[float, float]:
        """(additive [N m], signal-dependent coefficient [1]) of the motor noise, times noise_scale."""
        return self.noise_scale * self.motor_noise_additive, self.noise_scale * self.motor_noise_signal

    def delay_steps(self, period: float) -> tuple[np.ndarray, np.ndarray]:
        """(sensory (6,), motor (2,)) delays in whole control periods.

        InputError naming the field when a delay is not a whole multiple of the period.

        Parameters
        ----------
        period : float
            The control period h [s].
        """
        owner = type(self).__name__
        out = []
        for name, width in (("sensory_delay", 6), ("motor_delay", 2)):
            seconds = _per_channel(owner, name, getattr(self, name), width)
            steps = np.rint(seconds / period)
            if not np.all(np.abs(steps * period - seconds) <= 1e-9 * max(1.0, float(seconds.max()))):
                raise InputError(
                    f"{owner}.{name} = {getattr(self, name)!r}: must be a whole number of control "
                    f"periods ({period!r} s)"
                )
            out.append(steps.astype(int))
        return out[0], out[1]

    def is_identity(self, period: float) -> bool:
        """Whether these blocks change nothing: no delay, no noise, no estimator, no predictor.

        Parameters
        ----------
        period : float
            The control period h [s].
        """
        sensory, motor = self.delay_steps(period)
        noiseless = not self.sensory_noise and not self.motor_noise
        plain = not self.predictor and not self.estimator
        return noiseless and plain and not sensory.any() and not motor.any()

    def noise_coefficient(self, period: float) -> float:
        """a = exp(-h / sensory_noise_tau) of the coloured noise; 0 for white noise.

        Parameters
        ----------
        period : float
            The control period h [s].
        """
        return 0.0 if self.sensory_noise_tau == 0 else math.exp(-period / self.sensory_noise_tau)
