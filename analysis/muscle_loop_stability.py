"""Local stability of the sampled-data muscle closed loop at the equilibrium.

The muscle loop mixes continuous state (the plant, and the muscles' effective
activations under activation dynamics) with the controller's discrete state
(the held sample, the ankle PID's integral, the smoothing filter's memory),
so Drake's Linearize, which needs one or the other, does not apply to it
whole. Instead the loop's one-period map z(t_k) -> z(t_k + h), z the
continuous state and the controller's discrete state, is differentiated by
central differences, each evaluation one control period of the very
Simulator and fixed-step integrator the studies use (so the result is the
stability of the loop that is actually simulated, discretization included).
Its eigenvalues lie inside the unit circle when the loop is locally stable;
log(lambda) / h are the continuous-time equivalents, whose real parts are then
negative.

The hip layer's design model itself comes from Drake's Linearize
(``systems.muscle_controller.muscle_hip_lqr.linearize_with_muscles``).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from logbalance.analysis.closed_loop_stability import SampledDataStability
from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.loop.muscle_closed_loop import build_muscle_closed_loop
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.torque_controller.controller_params import ControllerParams


def muscle_loop_stability(
    body: BodyParams = BodyParams(),
    controller: ControllerParams = ControllerParams(),
    muscles: MuscleControl = MuscleControl(enabled=True),
    *,
    scheme: str = "runge_kutta3",
    step: float = 1e-6,
) -> SampledDataStability:
    """Eigenvalues of the one-period map of the muscle closed loop at the equilibrium.

    Only ``layers = "case1"``: the switched layers' case is an integer state a
    difference quotient cannot perturb.

    Parameters
    ----------
    body : BodyParams
        The body; the map is taken at its equilibrium.
    controller : ControllerParams
        The controller; its control period is the map's period h [s].
    muscles : MuscleControl
        The muscles and their controller (``layers = "case1"``).
    scheme : str
        Drake's integrator scheme for the fixed-step period, as the studies use.
    step : float
        Perturbation of each state component in the central differences
        [the component's unit: rad, rad/s, 1].
    """
    if muscles.layers != "case1":
        raise ValueError(f"muscle_loop_stability: layers = {muscles.layers!r}; only 'case1' is supported")
    h = controller.control_period
    diagram = build_muscle_closed_loop(body=body, controller=controller, muscles=muscles)
    ctrl = diagram.GetSubsystemByName("controller")
    eq = dynamics.equilibrium(body)
    context = diagram.CreateDefaultContext()
    n_c = context.num_continuous_states()
    ctrl_groups = ctrl.CreateDefaultContext().num_discrete_state_groups()

    def pack(ctx) -> np.ndarray:
        c_ctx = ctrl.GetMyContextFromRoot(ctx)
        groups = [c_ctx.get_discrete_state(i).get_value() for i in range(ctrl_groups)]
        return np.concatenate([ctx.get_continuous_state_vector().CopyToVector(), *groups])

    def flow(z: np.ndarray) -> np.ndarray:
        ctx = diagram.CreateDefaultContext()
        ctx.SetContinuousState(z[:n_c])
        c_ctx = ctrl.GetMyMutableContextFromRoot(ctx)
        offset = n_c
        for i in range(ctrl_groups):
            size = c_ctx.get_discrete_state(i).size()
            c_ctx.SetDiscreteState(i, z[offset : offset + size])
            offset += size
        simulator = Simulator(diagram, ctx)
        integrator = ResetIntegratorFromFlags(simulator, scheme, h)
        integrator.set_fixed_step_mode(True)
        simulator.Initialize()
        simulator.AdvanceTo(h)
        return pack(ctx)

    z0 = pack(context)
    z0[:6] = eq.state
    # The hold starts holding the equilibrium (as BatchSimulator starts it on the initial state).
    z0[n_c : n_c + 6] = eq.state
    jac = np.zeros((len(z0), len(z0)))
    for j in range(len(z0)):
        dz = np.zeros(len(z0))
        dz[j] = step
        jac[:, j] = (flow(z0 + dz) - flow(z0 - dz)) / (2 * step)
    eig = np.linalg.eigvals(jac)
    with np.errstate(
        divide="ignore", invalid="ignore"
    ):  # the hold's pure-delay modes sit at 0 (log: -inf, decays at once)
        continuous = np.log(eig.astype(complex)) / h
    return SampledDataStability(eigenvalues=eig, continuous_equivalent=continuous, period=h)
