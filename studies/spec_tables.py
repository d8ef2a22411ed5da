"""The tables of a study spec and the dataclasses they map onto: the top-level settings, what to
record, and the sections that fix a closed-loop simulator (a ParameterSet).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import Any

from logbalance.analysis.edge_search import EdgeSearch
from logbalance.analysis.failure_recovery import FailureRecovery
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import TorqueLimits
from logbalance.plants.limit_presets import TORQUE_LIMIT_PRESETS
from logbalance.plants.twin_params import TwinParams
from logbalance.plants.validation import check_choice
from logbalance.plants.validity import ValidityLimits
from logbalance.studies.falsification_params import Falsification
from logbalance.studies.kinds import KIND_NAMES
from logbalance.studies.scenarios import InitialCondition, KickProtocol
from logbalance.systems.loop.fall_monitor import FallCriteria
from logbalance.systems.loop.simulation import BatchSimulator, IntegratorParams
from logbalance.systems.loop.stabilization import StabilizationCriterion
from logbalance.systems.muscle_controller.muscle_controller_params import MuscleControl
from logbalance.systems.sensorimotor.sensorimotor_params import SensorimotorParams
from logbalance.systems.torque_controller.controller_params import ControllerParams

#: The spelling of None for optional fields (TOML has no null).
NONE = "none"

#: Named values a spec may give for a dataclass-valued field.
#: The torque-limit sets are ``plants.limit_presets.TORQUE_LIMIT_PRESETS``.
PRESETS: dict[type, dict[str, Any]] = {TorqueLimits: dict(TORQUE_LIMIT_PRESETS)}

#: What a study computes: the kinds of ``studies.kinds.REGISTRY`` (closed-loop simulations, or
#: edges of the recoverable set with its ``[recoverable]`` table).
KINDS = KIND_NAMES

#: Seeds are unsigned 64-bit integers: 0 <= seed < SEED_END.
SEED_END = 2**64


@dataclass(frozen=True)
class StudySettings:
    """The top-level keys of a spec.

    Attributes
    ----------
    seed : int
        Seed of every random draw, 0 <= seed < 2^64 (required: a study states its seed).
    kind : str
        One of KINDS: "simulation" (default) or "recoverable_set".
    name, description : str
        For the manifest and reports.
    runs : int
        Scenarios per grid point, >= 1.
    horizon : float
        Simulated time per scenario [s], > 0; may be swept. Default: BatchSimulator's.
    chunk_size : int
        Scenarios per chunk, >= 1: the unit of work, of resumption and the
        simulator's batch size.
    common_random_numbers : bool
        Draw kicks and distributions per replicate, not per scenario, so
        every grid point sees the same random scenarios (a paired
        comparison; ``scenarios.draw_index``). Default False.
    """

    seed: int
    kind: str = "simulation"
    name: str = ""
    description: str = ""
    runs: int = 1
    horizon: float = inspect.signature(BatchSimulator).parameters["horizon"].default
    chunk_size: int = 100
    common_random_numbers: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.seed < SEED_END:
            raise ValueError(f"StudySettings.seed = {self.seed!r}: must be in [0, 2^64)")
        check_choice(self, "kind", KINDS)
        if self.runs < 1:
            raise ValueError(f"StudySettings.runs = {self.runs!r}: must be >= 1")
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"StudySettings.horizon = {self.horizon!r}: must be > 0")
        if self.chunk_size < 1:
            raise ValueError(f"StudySettings.chunk_size = {self.chunk_size!r}: must be >= 1")


@dataclass(frozen=True)
class RecordSettings:
    """Which trajectories to keep, as MCAP logs beside the results.

    Attributes
    ----------
    scenarios : tuple of int
        Scenario ids whose trajectories to record.
    period : float or None
        Sampling period [s], > 0; None: every control sample.
    """

    scenarios: tuple[int, ...] = ()
    period: float | None = None

    def __post_init__(self) -> None:
        if any(i < 0 for i in self.scenarios):
            raise ValueError(f"RecordSettings.scenarios = {list(self.scenarios)}: ids must be >= 0")
        if self.period is not None and not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"RecordSettings.period = {self.period!r}: must be > 0")


#: The plants a study may simulate: the paper's reduced model, or the MultibodyPlant twin.
PLANT_MODELS = ("reduced", "multibody")


@dataclass(frozen=True)
class PlantChoice:
    """The ``[plant]`` table: which plant the study's closed loops simulate.

    Attributes
    ----------
    model : str
        One of PLANT_MODELS: "reduced" (default), the paper's model
        (``plants.human_on_log``); "multibody", the MultibodyPlant twin
        (``plants.twin_adapter``) with the ``[twin]`` table's TwinParams.
    """

    model: str = "reduced"

    def __post_init__(self) -> None:
        check_choice(self, "model", PLANT_MODELS)


#: The tables of a spec and the dataclasses they map onto.
SECTIONS: dict[str, type] = {
    "body": BodyParams,
    "controller": ControllerParams,
    "muscles": MuscleControl,
    "criteria": FallCriteria,
    "validity": ValidityLimits,
    "integrator": IntegratorParams,
    "stabilization": StabilizationCriterion,
    "plant": PlantChoice,
    "twin": TwinParams,
    "sensorimotor": SensorimotorParams,
    "initial": InitialCondition,
    "kicks": KickProtocol,
    "record": RecordSettings,
    "recoverable": EdgeSearch,
    "explanation": FailureRecovery,
    "falsification": Falsification,
}

#: The tables that are ParameterSet's fields as they are, each built from its table.
SIMULATOR_TABLES = (
    "body",
    "controller",
    "muscles",
    "criteria",
    "validity",
    "integrator",
    "stabilization",
)
#: The tables that choose the plant: ``[plant]`` and, on the twin, ``[twin]`` (ParameterSet.twin).
PLANT_TABLES = ("plant", "twin")
#: The table of the nervous system in the loop (ParameterSet.sensorimotor), read only where given.
SENSORIMOTOR_TABLE = "sensorimotor"
#: What fixes a closed-loop diagram (BatchSimulator's keywords): scenarios that share these share a simulator.
PARAMETER_SET_KEYS = (*SIMULATOR_TABLES, *PLANT_TABLES, SENSORIMOTOR_TABLE, "horizon")


@dataclass(frozen=True)
class ParameterSet:
    """Everything a BatchSimulator is built from but its batch size; hashable, so it keys a cache.

    Attributes
    ----------
    body : BodyParams
        The body.
    controller : ControllerParams
        The torque controller.
    muscles : MuscleControl
        Whether muscles drive the plant, and their controller.
    criteria : FallCriteria
        When a run counts as fallen.
    validity : ValidityLimits
        The physical-validity limits (friction, contact, human limits).
    integrator : IntegratorParams
        The integration scheme.
    stabilization : StabilizationCriterion
        When a run counts as stabilized.
    horizon : float
        Simulated time [s].
    twin : TwinParams or None
        The MultibodyPlant twin's parameters when ``[plant] model =
        "multibody"``; None: the reduced model.
    sensorimotor : SensorimotorParams or None
        Delays, noise and their compensation when the spec has a
        ``[sensorimotor]`` table; None: none (the controller sees the state).
    """

    body: BodyParams
    controller: ControllerParams
    muscles: MuscleControl
    criteria: FallCriteria
    validity: ValidityLimits
    integrator: IntegratorParams
    stabilization: StabilizationCriterion
    horizon: float
    twin: TwinParams | None = None
    sensorimotor: SensorimotorParams | None = None


def section(path: str) -> str:
    """The table a key path lies in: "body" for "body.r", the key itself at the top level.

    Parameters
    ----------
    path : str
        A dotted key path.
    """
    return path.split(".", 1)[0]
