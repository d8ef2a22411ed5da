"""Physics: body parameters, the rolling contact, the human-on-log plant, human limits, muscles."""

from logbalance.plants.body_params import BodyParams
from logbalance.plants.dynamics import Equilibrium, equilibrium
from logbalance.plants.human_limits import (
    HUMAN,
    HUMAN_PER_LEG,
    JointRanges,
    TorqueLimits,
    joint_range_violation,
)
from logbalance.plants.human_on_log import (
    HumanOnLog,
    HumanOnLog_,
    SingularFootError,
    linearize_at_equilibrium,
)
from logbalance.plants.muscle_actuators import MuscleActuators, MuscleActuators_
from logbalance.plants.muscle_params import MuscleParams
from logbalance.plants.validity import LIMIT_NAMES, ValidityLimits

__all__ = [
    "HUMAN",
    "HUMAN_PER_LEG",
    "LIMIT_NAMES",
    "BodyParams",
    "Equilibrium",
    "HumanOnLog",
    "HumanOnLog_",
    "JointRanges",
    "MuscleActuators",
    "MuscleActuators_",
    "MuscleParams",
    "SingularFootError",
    "TorqueLimits",
    "ValidityLimits",
    "equilibrium",
    "joint_range_violation",
    "linearize_at_equilibrium",
]
