"""The hip layer of the muscle controller: an LQR on the linearized hip with muscles 3 and 4.

Design model: Drake's Linearize of the plant driven by MuscleActuators (no
activation dynamics) at the equilibrium, a = 0 (every muscle at F_i^0),

    x' = A x + B a,    x = (theta, alpha, beta, rates),

rewritten in the coordinates (theta, alpha, eta), eta = beta - alpha the hip
angle, with the inputs scaled to the active forces F_i - F_i^0 = a_i F_i^max
[N]. The hip model is the (eta_tilde, eta_tilde_dot) block with the inputs
(F3, F4): the hip alone, the other joints held at the equilibrium, so the
hip and ankle layers share no information (paper Sec. "Muscle controller").
Its LQR gives

    [F3_des, F4_des] = [c3, c4] - K [eta_tilde, eta_tilde_dot]     [N]

which Eq. (lqr_filter) (``muscle_filters.SoftplusActivation``) turns into
a3, a4. Each muscle only pulls, so the filter keeps only the positive part
of each desired force. Without co-contraction (c = 0) each direction of eta
is held by one muscle alone, with its own row of K: for the default body and
muscles about 1600 N m/rad of hip stiffness (muscle 4, the longer lever)
when eta rises and 540 N m/rad (muscle 3) when it falls. The co-contraction
bias [c3, c4] (``co_contraction_bias``, r3 c3 + r4 c4 = 0, so the
equilibrium torque is unchanged) keeps both muscles pulling about the
equilibrium, where both rows act together (about 2140 N m/rad), until the
deviation drives one desired force to zero.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Linearize, LinearSystem

from logbalance.plants import dynamics
from logbalance.plants import muscle_geometry as mg
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import HumanOnLog
from logbalance.plants.muscle_actuators import MuscleActuators
from logbalance.plants.muscle_params import MuscleParams
from logbalance.systems.batched import BatchedSystem, apply_gain
from logbalance.systems.body_features import F
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleHipParams

#: (theta, alpha, beta) -> (theta, alpha, eta = beta - alpha).
_TO_HIP_ANGLE = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 1.0]])


def linearize_with_muscles(
    body: BodyParams = BodyParams(), muscle: MuscleParams = MuscleParams()
) -> LinearSystem:
    """Drake's Linearize of plant + MuscleActuators at the equilibrium, a = 0.

    Input: the activations [a1..a4] [1]; output: the plant state. Activation
    dynamics, if set in ``muscle``, are left out (the design model takes
    the activation as the force's input directly).

    Parameters
    ----------
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    muscle = dataclasses.replace(muscle, activation_dynamics=False)
    b = DiagramBuilder()
    plant = b.AddNamedSystem("plant", HumanOnLog(body))
    actuators = b.AddNamedSystem("actuators", MuscleActuators(body, muscle))
    b.Connect(plant.GetOutputPort("state"), actuators.get_state_input_port())
    b.Connect(actuators.get_tau_output_port(), plant.get_tau_input_port())
    b.ExportInput(actuators.get_activation_input_port(), "activation")
    b.ExportOutput(plant.GetOutputPort("state"), "state")
    diagram = b.Build()
    context = diagram.CreateDefaultContext()
    context.SetContinuousState(dynamics.equilibrium(body).state)
    diagram.get_input_port(0).FixValue(context, np.zeros(4))
    return Linearize(diagram, context)


def hip_design_model(
    body: BodyParams = BodyParams(), muscle: MuscleParams = MuscleParams()
) -> tuple[np.ndarray, np.ndarray]:
    """(A_h (2, 2), B_h (2, 2)): the hip model on (eta_tilde, eta_tilde_dot), inputs (F3, F4) [N].

    Parameters
    ----------
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    lin = linearize_with_muscles(body, muscle)
    t = np.kron(np.eye(2), _TO_HIP_ANGLE)
    a = t @ lin.A() @ np.linalg.inv(t)
    b = t @ lin.B() / np.asarray(muscle.F_max)  # per newton of active force
    rows = [2, 5]
    return a[np.ix_(rows, rows)], b[np.ix_(rows, [2, 3])]


def hip_lqr_gain(
    body: BodyParams = BodyParams(),
    muscle: MuscleParams = MuscleParams(),
    params: MuscleHipParams = MuscleHipParams(),
) -> np.ndarray:
    """K (2, 2) [N/rad, N s/rad]: [F3_des, F4_des] = -K [eta_tilde, eta_tilde_dot].

    Parameters
    ----------
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    params : MuscleHipParams
        The LQR's weights.
    """
    a, b = hip_design_model(body, muscle)
    k, _ = LinearQuadraticRegulator(
        a, b, np.diag([params.q_eta, params.q_eta_dot]), params.r_force * np.eye(2)
    )
    return k


def co_contraction_bias(
    body: BodyParams = BodyParams(),
    muscle: MuscleParams = MuscleParams(),
    params: MuscleHipParams = MuscleHipParams(),
) -> np.ndarray:
    """[c3, c4] [N]: the active forces added to [F3_des, F4_des], torque-neutral at the equilibrium.

    c4 = params.co_contraction and c3 = c4 |r4| / |r3|, r the levers at the
    equilibrium (``muscle_geometry.lever_arms``), so r3 c3 + r4 c4 = 0.

    Parameters
    ----------
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    params : MuscleHipParams
        The co-contraction force c4.
    """
    r = np.asarray(mg.lever_arms(dynamics.equilibrium(body).q, body, muscle), dtype=float)
    c4 = params.co_contraction
    return np.array([c4 * abs(r[3]) / abs(r[2]), c4])


class MuscleHipLQR(BatchedSystem):
    """Input ``features``; output ``F_des`` = bias - K [eta_tilde, eta_tilde_dot] [N], active forces.

    ``bias`` is [c3, c4] of ``co_contraction_bias`` (zero by default).
    """

    def __init__(self, gain: np.ndarray, batch_size: int = 1, bias: np.ndarray | None = None):
        super().__init__(batch_size)
        k = np.asarray(gain, dtype=float).reshape(2, 2)
        c = np.zeros(2) if bias is None else np.asarray(bias, dtype=float).reshape(2)
        self.declare_input("features", len(F))

        def law(context):
            f = self.read(context, "features")
            return c - apply_gain(k, f[:, [F["eta_tilde"], F["eta_tilde_dot"]]])

        self.declare_direct_output("F_des", 2, law, ("features",))
