"""Simulating a batch of closed-loop scenarios, returning data.

One BatchSimulator holds one closed-loop Diagram for a parameter set and a
batch size and runs chunk after chunk on it: a Diagram holding a Python
system is never freed, so a study must not build one per chunk. Integration
is fixed-step (default third-order Runge-Kutta at the control period), so
scenario i's numbers do not depend on which other scenarios share its batch.

Progress within a run: while ``simulated_time`` holds a sink (a callable of
the simulated time t [s] and the horizon [s]), ``BatchSimulator.run`` calls it
at most every ``PROGRESS_PERIOD`` seconds of simulated time, from a Simulator
monitor that only reads the time (the steps taken are the same).

With ``twin`` (a ``TwinParams``) the plant is the MultibodyPlant twin
(``build_closed_loop(twin=...)``): ``run`` starts it with the twin's
``set_paper_state``, reads the final state from its ``state`` output, and the
table gains TWIN_EVENT_COLUMNS, the monitor's measured contact events.

With ``sensorimotor`` (a ``SensorimotorParams`` that changes something) the
controller is the switched controller with the nervous system's blocks
(``build_switched_controller(sensorimotor=...)``); ``run``'s ``noise_keys``
give each scenario its noise streams, (the study's seed, the scenario's draw
index), set on the blocks named in NOISE_KEYED_BLOCKS, so a scenario's noise
does not depend on its batch or chunk.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextvars import ContextVar
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import Diagram

from logbalance.plants import dynamics
from logbalance.plants import validity as vl
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_on_log import COM_NAMES, CONTACT_NAMES, STATE_NAMES
from logbalance.plants.twin_params import TwinParams
from logbalance.plants.validation import check_choice
from logbalance.systems.loop.closed_loop import build_closed_loop
from logbalance.systems.loop.fall_monitor import (
    EVENT_METRICS,
    FALL_REASONS,
    FIRST_VIOLATION_TIMES,
    METRICS,
    TRANSITION_COUNTS,
    FallCriteria,
    M,
)
from logbalance.systems.loop.stabilization import StabilizationCriterion, stabilized
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.torque_controller.controller_params import ControllerParams
from logbalance.systems.torque_controller.switched_controller import build_switched_controller

INTEGRATORS = ("runge_kutta2", "runge_kutta3", "runge_kutta5")

#: The trajectory contract: every column of a recorded trajectory, in recording order.
TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "t",
    *STATE_NAMES,
    *COM_NAMES,
    *CONTACT_NAMES,
    "tau1",
    "tau2",
    "case",
    "theta_des",
    "hip_force_x",
    "hip_force_y",
)

#: Extra columns of a trajectory recorded from the muscle closed loop: forces [N], activations [1].
MUSCLE_COLUMNS: tuple[str, ...] = ("F1", "F2", "F3", "F4", "a1", "a2", "a3", "a4")

#: Columns of a twin run's table: the monitor's EVENT_METRICS (max slip [m], slip time [s], time
#: without contact [s], lift-off time [s]; a time NaN where the event did not happen), prefixed "twin_".
TWIN_EVENT_COLUMNS: tuple[str, ...] = tuple(f"twin_{name}" for name in EVENT_METRICS)

#: The controller's subsystems that draw noise by key (systems.sensorimotor.noise_keyed.NoiseKeyed).
NOISE_KEYED_BLOCKS = ("sensory_delay", "motor_delay")

#: Least simulated time [s] between two calls of a run's progress sink.
PROGRESS_PERIOD = 0.5
#: The progress sink of the runs in this context, called with (t [s], horizon [s]); None: no reports.
simulated_time: ContextVar[Callable[[float, float], None] | None] = ContextVar(
    "logbalance_simulated_time", default=None
)


class _ProgressMonitor:
    """A Simulator monitor that passes the simulated time to ``sink`` every ``PROGRESS_PERIOD`` s."""

    def __init__(self, sink: Callable[[float, float], None], horizon: float):
        self.sink, self.horizon, self.next = sink, horizon, PROGRESS_PERIOD

    def __call__(self, context) -> None:
        t = context.get_time()
        if t >= self.next:
            self.next = t + PROGRESS_PERIOD
            self.sink(t, self.horizon)


@dataclass(frozen=True)
class IntegratorParams:
    """Fixed-step integration.

    Attributes
    ----------
    scheme : str
        One of INTEGRATORS (Drake's explicit Runge-Kutta integrators).
    steps_per_period : int
        Integration steps per control period, >= 1 (the step is the period over this).
    """

    scheme: str = "runge_kutta3"
    steps_per_period: int = 1

    def __post_init__(self) -> None:
        check_choice(self, "scheme", INTEGRATORS)
        if (
            isinstance(self.steps_per_period, bool)
            or not isinstance(self.steps_per_period, int)
            or (self.steps_per_period < 1)
        ):
            raise ValueError(
                f"IntegratorParams.steps_per_period = {self.steps_per_period!r}: must be an int >= 1"
            )


@dataclass
class BatchResult:
    """Per-scenario metrics (one row each) and the recorded trajectories by scenario index."""

    metrics: pd.DataFrame
    trajectories: dict[int, pd.DataFrame] = field(default_factory=dict)


class BatchSimulator:
    """Runs chunks of up to batch_size scenarios on one closed-loop diagram."""

    def __init__(
        self,
        *,
        body: BodyParams = BodyParams(),
        controller: ControllerParams = ControllerParams(),
        batch_size: int = 1,
        horizon: float = 10.0,
        max_kicks: int = 3,
        criteria: FallCriteria = FallCriteria(),
        integrator: IntegratorParams = IntegratorParams(),
        stabilization: StabilizationCriterion = StabilizationCriterion(),
        controller_diagram: Diagram | None = None,
        muscles: MuscleControl = MuscleControl(),
        validity: vl.ValidityLimits = vl.ValidityLimits(),
        twin: TwinParams | None = None,
        sensorimotor: SensorimotorParams | None = None,
    ):
        """``controller_diagram`` replaces the switched controller (e.g. the flat-ground
        baseline, or any System with a ``state`` input and a ``tau`` output); a ZeroOrderHold
        named "sample" on its ``state`` input, if it has one, starts holding the initial state.
        ``muscles.enabled`` builds the muscle closed loop instead (plant driven by
        MuscleActuators; ``controller_diagram`` must then be None), whose recorded
        trajectories carry MUSCLE_COLUMNS after TRAJECTORY_COLUMNS. ``validity`` is the
        verdict's limits (plants.validity): the monitor judges every run by them, the
        controller's safety filter keeps them, and a run succeeds when it is stabilized
        and valid. ``twin`` (a TwinParams) runs the MultibodyPlant twin as the plant (module
        docstring); None, the default, the reduced model. ``sensorimotor`` adds delays, noise and
        their compensation to the switched controller (module docstring); None, or parameters
        that change nothing (``SensorimotorParams.is_identity``), add nothing."""
        if not horizon > 0:
            raise ValueError(f"horizon = {horizon!r}: must be > 0")
        if twin is not None and muscles.enabled:
            raise ValueError("twin cannot be combined with muscles.enabled (the twin has no muscle loop)")
        self.body, self.controller, self.horizon = body, controller, horizon
        self.batch_size, self.integrator, self.stabilization = batch_size, integrator, stabilization
        self.muscles, self.validity, self.twin = muscles, validity, twin
        if sensorimotor is not None and not sensorimotor.is_identity(controller.control_period):
            if controller_diagram is not None or muscles.enabled:
                raise ValueError(
                    "sensorimotor acts on the switched torque controller: it cannot be combined with "
                    "controller_diagram or muscles.enabled"
                )
            controller_diagram = build_switched_controller(
                body=body,
                params=controller,
                batch_size=batch_size,
                validity=validity,
                sensorimotor=sensorimotor,
            )
        loop = dict(
            validity=validity,
            body=body,
            controller=controller,
            batch_size=batch_size,
            max_kicks=max_kicks,
            criteria=criteria,
            window_start=horizon - stabilization.window,
            window_mid=horizon - stabilization.window / 2,
        )
        if muscles.enabled:
            if controller_diagram is not None:
                raise ValueError("controller_diagram cannot be combined with muscles.enabled")
            # Imported here: the muscle loop is optional and imports the torque loop's pieces.
            from logbalance.systems.loop.muscle_closed_loop import build_muscle_closed_loop

            self.diagram = build_muscle_closed_loop(muscles=muscles, **loop)
        else:
            self.diagram = build_closed_loop(controller_diagram=controller_diagram, twin=twin, **loop)
        self.plant = self.diagram.GetSubsystemByName("plant")
        self.monitor = self.diagram.GetSubsystemByName("monitor")
        ctrl = self.diagram.GetSubsystemByName("controller")
        has_hold = isinstance(ctrl, Diagram) and ctrl.HasSubsystemNamed("sample")
        self.sample = ctrl.GetSubsystemByName("sample") if has_hold else None
        # The switched muscle controller nests the torque controller, whose own hold samples too.
        self._holds = [self.sample] if has_hold else []
        if muscles.enabled and ctrl.HasSubsystemNamed("torque_controller"):
            self._holds.append(ctrl.GetSubsystemByName("torque_controller").GetSubsystemByName("sample"))
        self.kicks = self.diagram.GetSubsystemByName("hip_kicks")
        self.equilibrium = dynamics.equilibrium(body)
        self._noise_keyed = [
            ctrl.GetSubsystemByName(name)
            for name in NOISE_KEYED_BLOCKS
            if isinstance(ctrl, Diagram) and ctrl.HasSubsystemNamed(name)
        ]

    def run(
        self,
        initial_states: np.ndarray,
        kicks: np.ndarray | None = None,
        *,
        record: Sequence[int] = (),
        record_period: float | None = None,
        noise_keys: np.ndarray | None = None,
    ) -> BatchResult:
        """Simulate n <= batch_size scenarios from (n, 6) initial states with (n, K, 4) kicks.

        ``record`` names the rows (0..n-1) whose trajectories to keep, sampled
        every ``record_period`` s (default: every control sample). A row at
        time t holds the state x(t) and the commands (tau, case, theta_des,
        hip_force) held over (t - h, t], the ones that brought the state there.
        The context's ``simulated_time`` sink, if any, hears how far the run is.

        Parameters
        ----------
        initial_states : array (n, 6)
            Initial plant states [theta, alpha, beta, rates], n <= batch_size.
        kicks : array (n, K, 4) or None
            Kicks [t_start, t_end, F_x, F_y] [s, s, N, N] per scenario; None: none.
        record : sequence of int
            Rows whose trajectories to keep.
        record_period : float or None
            Their sample period [s]; None: the control period.
        noise_keys : int array (n, 2) or None
            Per scenario, the key (the study's seed, the scenario's draw index) of its noise
            streams; None: the blocks' defaults, (0, row). Unused rows of a short chunk take (0, 0).
        """
        x0 = np.asarray(initial_states, dtype=float)
        n, big_n = len(x0), self.batch_size
        if x0.ndim != 2 or x0.shape[1] != 6 or not 0 < n <= big_n:
            raise ValueError(f"initial_states must have shape (n, 6) with 1 <= n <= {big_n}, not {x0.shape}")
        h = self.controller.control_period
        # Unused rows of a short chunk start at the equilibrium, frozen from the start.
        padded = np.tile(self.equilibrium.state, (big_n, 1))
        padded[:n] = x0
        context = self.diagram.CreateDefaultContext()
        # The plant's state only: under activation dynamics the muscles hold continuous state too
        # (it starts at zero activation, the equilibrium's).
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        if self.twin is None:
            plant_context.SetContinuousState(padded.reshape(-1))
        else:
            self.plant.set_paper_state(plant_context, padded)
        # The controller's sample-and-hold starts holding the initial state, not zeros, so the
        # layers' outputs before the first sample are those of the true initial state.
        for hold in self._holds:
            hold.GetMyMutableContextFromRoot(context).SetDiscreteState(padded.reshape(-1))
        kick_array = np.zeros((big_n, 1, 4)) if kicks is None else np.asarray(kicks, dtype=float)
        if kicks is not None:
            full = np.zeros((big_n, kick_array.shape[1], 4))
            full[:n] = kick_array
            kick_array = full
        self.kicks.set_schedule(self.kicks.GetMyMutableContextFromRoot(context), kick_array)
        if noise_keys is not None:
            keys = np.asarray(noise_keys, dtype=np.int64)
            if keys.shape != (n, 2) or (keys < 0).any():
                raise ValueError(f"noise_keys must be (n, 2) = ({n}, 2) ints >= 0, not {keys.shape}")
            padded_keys = np.zeros((big_n, 2), dtype=np.int64)
            padded_keys[:n] = keys
            for block in self._noise_keyed:
                block.set_noise_keys(block.GetMyMutableContextFromRoot(context), padded_keys)
        if n < big_n:
            monitor_context = self.monitor.GetMyMutableContextFromRoot(context)
            frozen = np.zeros(big_n)
            frozen[n:] = 1.0
            monitor_context.SetDiscreteState(1, frozen)

        simulator = Simulator(self.diagram, context)
        integrator = ResetIntegratorFromFlags(
            simulator, self.integrator.scheme, h / self.integrator.steps_per_period
        )
        integrator.set_fixed_step_mode(True)
        sink = simulated_time.get()
        if sink is not None:
            simulator.set_monitor(_ProgressMonitor(sink, self.horizon))
        simulator.Initialize()
        rows = list(record)
        trajectories: dict[int, list[np.ndarray]] = {i: [] for i in rows}
        if rows:
            period = h if record_period is None else record_period
            steps = max(1, round(period / h))
            # Stop short of the horizon: a second AdvanceTo(horizon) would process the sample at the
            # horizon, so recording would change the metrics.
            for t in np.arange(0, round(self.horizon / h), steps) * h:
                simulator.AdvanceTo(float(t))
                self._record(context, rows, trajectories)
        simulator.AdvanceTo(self.horizon)
        if rows:
            self._record(context, rows, trajectories)
        metrics = self.monitor.metrics(self.monitor.GetMyContextFromRoot(context))[:n]
        if self.twin is None:
            final = plant_context.get_continuous_state_vector().CopyToVector().reshape(big_n, 6)[:n]
            table = self._table(metrics, final)
        else:
            final = self.diagram.GetOutputPort("state").Eval(context).reshape(big_n, 6)[:n]
            com = self.diagram.GetOutputPort("com").Eval(context).reshape(big_n, 4)[:n]
            table = self._table(metrics, final, final_com_x=com[:, 0])
            events = self.monitor.events(self.monitor.GetMyContextFromRoot(context))[:n]
            for j, name in enumerate(TWIN_EVENT_COLUMNS):
                table[name] = events[:, j]
        return BatchResult(metrics=table, trajectories={i: self._frame(trajectories[i], i) for i in rows})

    def _record(self, context, rows, trajectories) -> None:
        names = ["state", "com", "contact", "tau", "case", "theta_des", "hip_force"]
        if self.muscles.enabled:
            names += ["muscle_force", "activation"]
        out = {
            name: self.diagram.GetOutputPort(name).Eval(context).reshape(self.batch_size, -1)
            for name in names
        }
        t = context.get_time()
        for i in rows:
            trajectories[i].append(np.concatenate([[t], *(out[k][i] for k in out)]))

    def _frame(self, samples: list[np.ndarray], index: int) -> pd.DataFrame:
        columns = list(TRAJECTORY_COLUMNS) + (list(MUSCLE_COLUMNS) if self.muscles.enabled else [])
        frame = pd.DataFrame(np.array(samples), columns=columns)
        frame["case"] = frame["case"].astype(int)
        frame.attrs["scenario"] = index
        return frame

    def _table(
        self, metrics: np.ndarray, final: np.ndarray, final_com_x: np.ndarray | None = None
    ) -> pd.DataFrame:
        """The run's table; ``final_com_x`` [m] the plant's measured final COM_x (None: from ``final``)."""
        s = self.stabilization
        sup = self.controller.supervisor
        com_band = sup.com_enter_case2 if s.com_band is None else s.com_band
        beta_band = sup.beta_enter_case3 if s.beta_band is None else s.beta_band
        first_times = metrics[:, [M[c] for c in FIRST_VIOLATION_TIMES]]
        table = pd.DataFrame(metrics, columns=METRICS).drop(
            columns=[
                "prev_case",
                "case2_episode",
                "kicked",
                "case2_episode_kicked",
                "com_x_sign",
                "samples",
                *FIRST_VIOLATION_TIMES,
            ]
        )
        table["fallen"] = table["fallen"].astype(bool)
        # The final window's extremes mean nothing for a run that fell before it ended.
        window = ["window_max_com_x", "window_max_beta_tilde", "early_max_com_x", "late_max_com_x"]
        table.loc[table["fallen"], [*window, "settle_time"]] = np.nan
        table["com_x_crossings"] = table["com_x_crossings"].astype(int)
        table["fall_reason"] = [FALL_REASONS[int(c)] for c in table["fall_reason"]]
        for name in ("switches", *TRANSITION_COUNTS):
            table[name] = table[name].astype(int)
        table["final_case"] = metrics[:, M["prev_case"]].astype(int)
        samples = np.maximum(metrics[:, M["samples"]], 1)
        table["theta_tracking_rms"] = np.sqrt(
            metrics[:, M["tracking_sq"]] / (samples * self.controller.control_period)
        )
        table = table.drop(columns=["tracking_sq"])
        for j, name in enumerate(STATE_NAMES):
            table[f"final_{name}"] = final[:, j]
        if final_com_x is None:
            final_com_x = dynamics.com(final[:, :3], final[:, 3:], self.body)[:, 0]
        table["final_COM_x"] = final_com_x
        table["stabilized"] = stabilized(table, com_band=com_band, beta_band=beta_band, settled=s.settled)
        table["valid"] = vl.is_valid(table[list(vl.MARGIN_COLUMNS)].to_numpy(float))
        table["first_violation"], table["first_violation_time"] = vl.first_violation(first_times)
        table["success"] = vl.is_success(table["stabilized"], table["valid"])
        return table
