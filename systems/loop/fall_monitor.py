"""Falls, and the per-scenario metrics of a run, accumulated at every control sample.

Fallen, physically (checked in this order; the first that holds is the reason):

    lift_off          F_n <= 0: the log no longer pushes on the foot
    contact_off_foot  the contact point is behind the heel or past the toe
    ankle_dorsiflexion, ankle_plantarflexion, hip_extension, hip_flexion
                      a joint leaves its anatomical range (JointRanges)
    diverged          a non-finite state, a joint rate above max_rate, or the
                      contact within singular_margin of the ankle (Eq. (1) is
                      singular at l0 = r theta)

A fallen instance is latched and its ``frozen`` output goes to 1, so the plant
stops it and it neither slows nor breaks the rest of its batch. The metrics
are raw quantities (peaks, times, the final window's extremes) so that a
report can apply any stabilization criterion afterwards. Two describe how a
recovery settles (the paper: the muscle controller is "more oscillatory" and
back "after about 5 seconds"): ``settle_time``, the last time |COM_x| was
above SETTLE_BAND, and ``com_x_crossings``, how often COM_x changed sign
between excursions beyond CROSSING_BAND (a hysteresis, so the convergence to
0 +- 1e-12 m counts no crossings).

Validity (``plants.validity``): at each sample t_k the monitor evaluates the
margins of every limit at both ends of the period just held, (x(t_k-1),
tau, F_hip) and (x(t_k), tau, F_hip), where tau and F_hip are the torques
and hip force held over (t_k-1, t_k]; it keeps each limit's worst margin and
the first time it went below zero. Between the ends the state moves for one
period; the safety filter's own margins on friction and normal force cover
that interior.

Measured contact events (a plant with ``slip`` and ``lift`` outputs, the
MultibodyPlant twin, and ``events`` given): each sample also reads the slip
distance of the sole along the log and whether the sole touches it, and keeps
EVENT_METRICS (``events(context)``): the largest |slip distance|, the first
time it passed ``ContactEvents.slip_distance`` (a slip), the time without
contact and the first time contact had been lost for longer than
``ContactEvents.lift_off_time`` (a lift-off). There, a lift-off is that
measured event and not F_n <= 0 at a sample (a compliant sole may leave the
log for a step in a bounce); a slip is an event, not a fall: a body may slip
and recover, and one that does not falls by another reason. The validity
margins are then evaluated at each sample's end only, from the measured
contact (the period's start would need the reduced model's contact force).
Without ``events`` none of this exists and the monitor is the reduced
model's, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants import validity as vl
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import JOINT_ROWS, JointRanges
from logbalance.plants.validation import check_fields
from logbalance.systems.batched import BatchedSystem, apply_gain

FALL_REASONS = (
    "",
    "lift_off",
    "contact_off_foot",
    "ankle_dorsiflexion",
    "ankle_plantarflexion",
    "hip_extension",
    "hip_flexion",
    "diverged",
)

#: The supervisor's transitions (from, to), each counted in a metric "switches_<from><to>".
TRANSITIONS = ((1, 2), (1, 3), (2, 1), (2, 3), (3, 1), (3, 2))
TRANSITION_COUNTS = tuple(f"switches_{a}{b}" for a, b in TRANSITIONS)

#: Metrics of the time [s] each validity limit was first violated (NaN: never), in LIMIT_NAMES order.
FIRST_VIOLATION_TIMES = tuple(f"first_{name}" for name in vl.LIMIT_NAMES)

#: Per-instance layout of the monitor's discrete state.
METRICS = (
    "fallen",
    "fall_reason",
    "fall_time",
    "time_case1",
    "time_case2",
    "time_case3",
    "switches",
    *TRANSITION_COUNTS,
    "prev_case",
    "case2_episode",
    "case2_longest",
    "kicked",
    "case2_episode_kicked",
    "case2_longest_kicked",
    "last_entry_case1",
    "last_exit_case1",
    "peak_tau1",
    "peak_tau2",
    "tau1_min",
    "tau1_max",
    "tau2_min",
    "tau2_max",
    "peak_friction_demand",
    "time_friction_exceeded",
    "min_F_n",
    "theta_min",
    "theta_max",
    "tracking_sq",
    "window_max_com_x",
    "window_max_beta_tilde",
    "early_max_com_x",
    "late_max_com_x",
    "settle_time",
    "com_x_crossings",
    "com_x_sign",
    "samples",
    *vl.MARGIN_COLUMNS,
    *FIRST_VIOLATION_TIMES,
)
M = {name: i for i, name in enumerate(METRICS)}
#: |COM_x| [m] within which a run counts as settled, for ``settle_time``.
SETTLE_BAND = 2e-3
#: |COM_x| [m] an excursion must exceed to count for ``com_x_crossings``.
CROSSING_BAND = 5e-4


@dataclass(frozen=True)
class FallCriteria:
    """Thresholds of the fall test (fall_reason).

    Attributes
    ----------
    joint_ranges : JointRanges or None
        Anatomical ankle and hip ranges (its foot-tilt bound is the
        controller's, not a fall, and is not used here). None checks no
        joint range, as the paper's model has none.
    max_rate : float
        Joint rate [rad/s], > 0, above which a run counts as diverged.
    singular_margin : float
        Distance [m] along the foot, >= 0, of the contact from the ankle below
        which a run counts as diverged (Eq. (1) is singular at l0 = r theta).
        0 tests no margin: a run that reaches the singularity is then caught
        by its non-finite state.
    """

    joint_ranges: JointRanges | None = field(default_factory=JointRanges)
    max_rate: float = 50.0
    singular_margin: float = 0.01

    def __post_init__(self) -> None:
        if self.joint_ranges is not None and not isinstance(self.joint_ranges, JointRanges):
            raise TypeError("FallCriteria.joint_ranges must be a JointRanges or None")
        check_fields(self, "max_rate")
        check_fields(self, "singular_margin", bound="nonnegative")


#: Per-instance metrics of the measured contact events (``FallMonitor.events``): m, s, s, s.
EVENT_METRICS = ("max_slip", "slip_time", "time_without_contact", "lift_off_time")
_CONTACT_RUN = len(EVENT_METRICS)  # the events' state also holds the current run without contact [s]


@dataclass(frozen=True)
class ContactEvents:
    """Thresholds of the measured slip and lift-off events (a plant that measures them).

    Attributes
    ----------
    slip_distance : float
        |Slip distance| [m], > 0, of the sole along the log (relative to
        rolling without slip) beyond which a run has slipped. Default 5 mm:
        the compliant sole creeps by micrometres to tenths of a millimetre
        under load, so 5 mm is a slide of the foot, a fiftieth of its length.
    lift_off_time : float
        Time [s], > 0, without any contact beyond which the foot has lifted
        off. Default 20 ms: twenty plant steps, ten of the sole's relaxation
        times; a bounce of the compliant sole lasts a few steps, a foot
        turning off the log stays off.
    """

    slip_distance: float = 5e-3
    lift_off_time: float = 20e-3

    def __post_init__(self) -> None:
        check_fields(self, "slip_distance", "lift_off_time")


def _initial_events(n: int) -> np.ndarray:
    e = np.zeros((n, len(EVENT_METRICS) + 1))
    e[:, EVENT_METRICS.index("slip_time")] = np.nan
    e[:, EVENT_METRICS.index("lift_off_time")] = np.nan
    return e


def _initial_metrics(n: int) -> np.ndarray:
    m = np.zeros((n, len(METRICS)))
    m[:, M["prev_case"]] = 1.0
    m[:, M["fall_time"]] = np.nan
    m[:, M["last_entry_case1"]] = np.nan
    m[:, M["last_exit_case1"]] = np.nan
    m[:, M["min_F_n"]] = np.inf
    m[:, [M["tau1_min"], M["tau2_min"]]] = np.inf
    m[:, [M["tau1_max"], M["tau2_max"]]] = -np.inf
    m[:, M["theta_min"]] = np.inf
    m[:, M["theta_max"]] = -np.inf
    m[:, [M[c] for c in vl.MARGIN_COLUMNS]] = np.inf
    m[:, [M[c] for c in FIRST_VIOLATION_TIMES]] = np.nan
    return m


def fall_reason(
    x: np.ndarray,
    contact: np.ndarray,
    body: BodyParams,
    criteria: FallCriteria,
    lift_off: np.ndarray | None = None,
) -> np.ndarray:
    """Code into FALL_REASONS per instance (0: standing) from (N, 6) states and (N, 4) contacts.

    Parameters
    ----------
    x : array (N, 6)
        Plant states [theta, alpha, beta, rates] [rad, rad/s].
    contact : array (N, 4)
        The plant's contact output [F_n, F_t, friction demand, contact position on the foot] [N, N,
        1, m].
    body : BodyParams
        The body.
    criteria : FallCriteria
        The fall test's thresholds.
    lift_off : array (N,) of bool, optional
        A measured lift-off per instance; None: F_n <= 0.
    """
    if criteria.joint_ranges is None:
        joints = np.zeros((len(x), 4), dtype=bool)
    else:
        a, ub = criteria.joint_ranges.linear_bounds()
        joints = apply_gain(a[JOINT_ROWS], x[:, :3]) > ub[JOINT_ROWS]
    f_n, s = contact[:, 0], contact[:, 3]
    finite = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(contact), axis=1)
    rate = np.max(np.abs(x[:, 3:]), axis=1)
    diverged = ~finite | (rate > criteria.max_rate) | (np.abs(s) < criteria.singular_margin)
    tests = [
        f_n <= 0 if lift_off is None else lift_off,
        (s < -body.heel) | (s > body.toe),
        *joints.T,
        diverged,
    ]
    reason = np.zeros(len(x))
    for code in range(len(tests), 0, -1):  # the first test that holds names the fall
        reason[tests[code - 1]] = code
    return reason


class FallMonitor(BatchedSystem):
    """Inputs ``state``, ``contact``, ``com``, ``tau``, ``case``, ``theta_des``, ``hip_force``;
    output ``frozen``.

    Discrete state: METRICS per instance, read by metrics(context) after a
    run, and the state at the previous sample. ``validity`` is the verdict's
    limits (plants.validity.ValidityLimits). ``events`` (a ContactEvents)
    adds the inputs ``slip`` [slip distance m, slip velocity m/s] and
    ``lift`` [gap m, in_contact 1] and the measured events of the module
    docstring, read by events(context); None (the default) adds nothing.
    ``window_start`` [s] is when the final window (for the end-of-run
    extremes) begins and ``window_mid`` [s] where its later half does: the
    maxima of |COM_x| over the two halves show whether a run converges or
    circles in a limit cycle.
    """

    def __init__(
        self,
        body: BodyParams,
        criteria: FallCriteria,
        period: float,
        window_start: float,
        window_mid: float | None = None,
        batch_size: int = 1,
        validity: vl.ValidityLimits = vl.ValidityLimits(),
        events: ContactEvents | None = None,
    ):
        super().__init__(batch_size)
        n = self.batch_size
        for name, width in (
            ("state", 6),
            ("contact", 4),
            ("com", 4),
            ("tau", 2),
            ("case", 1),
            ("theta_des", 1),
            ("hip_force", 2),
        ):
            self.declare_input(name, width)
        self._events_criteria = events
        if events is not None:
            self.declare_input("slip", 2)
            self.declare_input("lift", 2)
        self._metrics = self.DeclareDiscreteState(_initial_metrics(n).reshape(-1))
        self._fallen = self.DeclareDiscreteState(np.zeros(n))
        self._previous = self.DeclareDiscreteState(np.zeros(6 * n))
        self.DeclareStateOutputPort("frozen", self._fallen)
        self._events = None if events is None else self.DeclareDiscreteState(_initial_events(n).reshape(-1))
        self._body, self._validity = body, validity

        def update(context, discrete_state):
            t = context.get_time()
            m = context.get_discrete_state(self._metrics).get_value().reshape(n, len(METRICS)).copy()
            x = self.read(context, "state")
            contact = self.read(context, "contact")
            com_x = self.read(context, "com")[:, 0]
            tau = self.read(context, "tau")
            case = self.read(context, "case")[:, 0]
            theta_des = self.read(context, "theta_des")[:, 0]
            hip_force = self.read(context, "hip_force")
            previous = context.get_discrete_state(self._previous).get_value().reshape(n, 6)
            live = m[:, M["fallen"]] == 0
            lift_off = None
            if events is not None:
                e = context.get_discrete_state(self._events).get_value().reshape(n, -1).copy()
                lift_off = self._measure_events(
                    e, live, t, self.read(context, "slip"), self.read(context, "lift")
                )
                discrete_state.get_mutable_vector(self._events).SetFromVector(e.reshape(-1))
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                reason = np.where(live, fall_reason(x, contact, body, criteria, lift_off), 0.0)
                falls = reason > 0
                # The sample that shows the fall still counts in the extremes (min F_n of a lift-off is <= 0).
                m[live & (np.abs(hip_force).sum(axis=1) > 0), M["kicked"]] = 1.0
                self._accumulate(m, live, t, x, contact, com_x, tau, case, theta_des, body)
                self._check_validity(m, live, t, x, contact, tau, hip_force, previous)
                m[falls, M["fallen"]] = 1.0
                m[falls, M["fall_reason"]] = reason[falls]
                m[falls, M["fall_time"]] = t
            discrete_state.get_mutable_vector(self._metrics).SetFromVector(m.reshape(-1))
            discrete_state.get_mutable_vector(self._fallen).SetFromVector(m[:, M["fallen"]])
            discrete_state.get_mutable_vector(self._previous).SetFromVector(x.reshape(-1))

        self._period = period
        self._window_start = window_start
        self._window_mid = window_start if window_mid is None else window_mid
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)

    def _measure_events(self, e, live, t, slip, lift) -> np.ndarray:
        """Update the events' state e (N, 5) in place; the instances whose lift-off this sample shows."""
        criteria = self._events_criteria
        h = self._period
        col = {name: j for j, name in enumerate(EVENT_METRICS)}
        distance = np.abs(slip[:, 0])
        e[live, col["max_slip"]] = np.maximum(e[live, col["max_slip"]], distance[live])
        slipped = live & (distance > criteria.slip_distance) & np.isnan(e[:, col["slip_time"]])
        e[slipped, col["slip_time"]] = t
        off = live & (lift[:, 1] < 0.5)
        e[off, col["time_without_contact"]] += h
        e[off, _CONTACT_RUN] += h
        e[live & ~off, _CONTACT_RUN] = 0.0
        lifted = off & (e[:, _CONTACT_RUN] > criteria.lift_off_time + 1e-12)
        e[lifted & np.isnan(e[:, col["lift_off_time"]]), col["lift_off_time"]] = t
        return lifted

    def events(self, context) -> np.ndarray:
        """(N, len(EVENT_METRICS)) measured contact events so far; needs ``events`` at construction."""
        if self._events is None:
            raise ValueError("this FallMonitor measures no contact events (built without events)")
        values = context.get_discrete_state(self._events).get_value().reshape(self.batch_size, -1)
        return values[:, : len(EVENT_METRICS)]

    def _check_validity(self, m, live, t, x, contact, tau, hip_force, previous) -> None:
        """Worst margins and first violation times, at the period's end and (after t = 0) its start."""
        body, limits = self._body, self._validity
        worst = vl.margins(x[:, :3], contact, tau, body, limits)
        # _accumulate has counted this sample already; a measured contact has no reduced-model start.
        started = live & (m[:, M["samples"]] > 1) & (self._events is None)
        if started.any():
            p = previous[started]
            start_contact = dynamics.contact_outputs(
                p[:, :3], p[:, 3:], tau[started], hip_force[started], body
            )
            at_start = vl.margins(p[:, :3], start_contact, tau[started], body, limits)
            worst[started] = np.minimum(worst[started], at_start)
        for j, (margin, first_time) in enumerate(zip(vl.MARGIN_COLUMNS, FIRST_VIOLATION_TIMES, strict=True)):
            column, first = M[margin], M[first_time]
            m[live, column] = np.minimum(m[live, column], worst[live, j])
            new = live & (worst[:, j] < 0) & np.isnan(m[:, first])
            m[new, first] = t

    def _accumulate(self, m, live, t, x, contact, com_x, tau, case, theta_des, body):
        h = self._period
        k = live
        for c in (1, 2, 3):
            m[k & (case == c), M[f"time_case{c}"]] += h
        prev = m[:, M["prev_case"]]
        switched = k & (case != prev)
        m[switched, M["switches"]] += 1
        for (a, b), name in zip(TRANSITIONS, TRANSITION_COUNTS, strict=True):
            m[switched & (prev == a) & (case == b), M[name]] += 1
        entered1 = switched & (case == 1)
        left1 = switched & (prev == 1)
        m[entered1, M["last_entry_case1"]] = t
        m[left1, M["last_exit_case1"]] = t
        in2 = k & (case == 2)
        # An episode that begins once a kick has acted counts as one a kick started.
        m[in2 & (prev != 2), M["case2_episode_kicked"]] = m[in2 & (prev != 2), M["kicked"]]
        m[in2, M["case2_episode"]] += h
        m[k & ~in2, M["case2_episode"]] = 0.0
        m[k & ~in2, M["case2_episode_kicked"]] = 0.0
        m[k, M["case2_longest"]] = np.maximum(m[k, M["case2_longest"]], m[k, M["case2_episode"]])
        kicked2 = k & (m[:, M["case2_episode_kicked"]] > 0)
        m[kicked2, M["case2_longest_kicked"]] = np.maximum(
            m[kicked2, M["case2_longest_kicked"]], m[kicked2, M["case2_episode"]]
        )
        m[k, M["prev_case"]] = case[k]
        m[k, M["peak_tau1"]] = np.maximum(m[k, M["peak_tau1"]], np.abs(tau[k, 0]))
        m[k, M["peak_tau2"]] = np.maximum(m[k, M["peak_tau2"]], np.abs(tau[k, 1]))
        for j, name in ((0, "tau1"), (1, "tau2")):
            m[k, M[f"{name}_min"]] = np.minimum(m[k, M[f"{name}_min"]], tau[k, j])
            m[k, M[f"{name}_max"]] = np.maximum(m[k, M[f"{name}_max"]], tau[k, j])
        demand = contact[:, 2]
        m[k, M["peak_friction_demand"]] = np.maximum(m[k, M["peak_friction_demand"]], demand[k])
        m[k & (demand > self._validity.mu), M["time_friction_exceeded"]] += h
        m[k, M["min_F_n"]] = np.minimum(m[k, M["min_F_n"]], contact[k, 0])
        m[k, M["theta_min"]] = np.minimum(m[k, M["theta_min"]], x[k, 0])
        m[k, M["theta_max"]] = np.maximum(m[k, M["theta_max"]], x[k, 0])
        m[k, M["tracking_sq"]] += h * (x[k, 0] - theta_des[k]) ** 2
        m[k & (np.abs(com_x) > SETTLE_BAND), M["settle_time"]] = t
        side = np.where(np.abs(com_x) > CROSSING_BAND, np.sign(com_x), 0.0)
        crossed = k & (side != 0) & (m[:, M["com_x_sign"]] != 0) & (side != m[:, M["com_x_sign"]])
        m[crossed, M["com_x_crossings"]] += 1
        m[k & (side != 0), M["com_x_sign"]] = side[k & (side != 0)]
        m[k, M["samples"]] += 1
        if t >= self._window_start - 1e-12:
            half = "late_max_com_x" if t >= self._window_mid - 1e-12 else "early_max_com_x"
            m[k, M[half]] = np.maximum(m[k, M[half]], np.abs(com_x[k]))
            m[k, M["window_max_com_x"]] = np.maximum(m[k, M["window_max_com_x"]], np.abs(com_x[k]))
            m[k, M["window_max_beta_tilde"]] = np.maximum(
                m[k, M["window_max_beta_tilde"]], np.abs(x[k, 2] - body.beta0)
            )

    def metrics(self, context) -> np.ndarray:
        """(N, len(METRICS)) array of the metrics so far."""
        return context.get_discrete_state(self._metrics).get_value().reshape(self.batch_size, len(METRICS))
