"""The case supervisor: which of the three controllers acts, with hysteresis.

It samples the plant's state at the control period and keeps the active case
(1, 2 or 3) per instance as discrete state; its output changes only at
samples. The transition table is SupervisorParams' docstring.
"""

from __future__ import annotations

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants.body_params import BodyParams
from logbalance.systems.batched import BatchedSystem
from logbalance.systems.torque_controller.controller_params import SupervisorParams
from logbalance.systems.torque_controller.design_models import paper_constants


def next_case(
    case: np.ndarray,
    com_x: np.ndarray,
    beta_tilde: np.ndarray,
    s: SupervisorParams,
    handover_band: float | None,
    xcom: np.ndarray | None = None,
    beta_tilde_dot: np.ndarray | None = None,
) -> np.ndarray:
    """One step of the transition table, elementwise over instances.

    Parameters
    ----------
    case : (N,) array
        The present case, 1, 2 or 3.
    com_x : (N,) array
        COM_x [m], the centre of mass's x relative to the log's axis.
    beta_tilde : (N,) array
        beta - beta0 [rad], the torso's deviation from its equilibrium angle.
    s : SupervisorParams
        The thresholds.
    handover_band : float or None
        |COM| [m] below which Case 2 may hand over (ControllerParams.com_handover_case3,
        the capture filter's band); None: no such test.
    xcom : (N,) array or None
        The extrapolated centre of mass [m] that "COM" means in the table when
        ``s.com_signal`` is "xcom"; None: com_x (a body at rest).
    beta_tilde_dot : (N,) array or None
        The torso's rate [rad/s], for ``s.beta_rate_exit_case3``; None: the torso counts as at rest.

    Returns
    -------
    (N,) array
        The case after this sample.
    """
    c, b = np.abs(com_x), np.abs(beta_tilde)
    out = c if s.com_signal == "com_x" or xcom is None else np.abs(xcom)
    everywhere = np.ones(np.shape(case), bool)

    def below(value: np.ndarray, threshold: float | None) -> np.ndarray:
        return everywhere if threshold is None else value < threshold

    # The torso is back when near beta0 and, with a rate threshold, nearly at rest there.
    still = everywhere if beta_tilde_dot is None else below(np.abs(beta_tilde_dot), s.beta_rate_exit_case3)
    torso_back = (b < s.beta_exit_case3) & still
    new = case.copy()
    in1, in2, in3 = case == 1, case == 2, case == 3
    new[in1 & (b > s.beta_enter_case3)] = 3
    new[in1 & (out > s.com_enter_case2)] = 2  # falling beats a bent torso
    # Case 2 waits for the XCoM to be inside the band Case 3 holds, unless the torso is bent so far that
    # waiting (Case 2 folds it further) would carry it to the hip's range.
    ready = below(out, handover_band) | ~below(b, s.beta_handover_case3)
    back = in2 & (c < s.com_exit_case2) & ready
    # Each return asks what the hand-over that undoes it does not (else 1 <-> 2 or 2 <-> 3 chatter,
    # sample by sample): 2 -> 1 the signal inside the exit band too, 3 -> 2 COM_x outside it.
    new[back & torso_back & (out < s.com_exit_case2)] = 1
    new[back & ~torso_back] = 3
    new[in3 & torso_back & below(out, s.com_exit_case3)] = 1
    new[in3 & (out > s.com_enter_case2) & (c >= s.com_exit_case2)] = 2
    return new


class CaseSupervisor(BatchedSystem):
    """Input ``state`` (the plant's, sampled); output ``case`` in {1, 2, 3} per instance.

    Discrete state: the case, starting at 1, updated every ``period`` by next_case.

    Parameters
    ----------
    body : BodyParams
        The body, for COM_x and the XCoM's omega0 (design_models.paper_constants).
    params : SupervisorParams
        The thresholds.
    period : float
        The control period [s].
    batch_size : int
        Instances N.
    handover_band : float or None
        next_case's hand-over band [m] (ControllerParams.com_handover_case3); None: no such test.
    """

    def __init__(
        self,
        body: BodyParams,
        params: SupervisorParams,
        period: float,
        batch_size: int = 1,
        *,
        handover_band: float | None,
    ):
        super().__init__(batch_size)
        self.params = params
        self.declare_input("state", 6)
        self._case = self.DeclareDiscreteState(np.ones(self.batch_size))
        self.DeclareStateOutputPort("case", self._case)

        omega0 = paper_constants(body).omega0

        def update(context, discrete_state):
            x = self.read(context, "state")
            com = dynamics.com(x[:, :3], x[:, 3:], body)
            xcom = com[:, 0] + com[:, 2] / omega0
            case = context.get_discrete_state(self._case).get_value()
            new = next_case(case, com[:, 0], x[:, 2] - body.beta0, params, handover_band, xcom, x[:, 5])
            discrete_state.get_mutable_vector(self._case).SetFromVector(new)

        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
