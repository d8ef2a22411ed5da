"""Physics: body parameters, the rolling contact, the human-on-log plant, human limits, muscles.

The initial-condition families (``rigid_lean``, ``foot_roll``; ``FAMILIES`` by
name, ``initial_state(family, com_x, body)``) give a plant state with a chosen
COM_x [m].
"""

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
from logbalance.plants.initial_conditions import FAMILIES, foot_roll, initial_state, rigid_lean
from logbalance.plants.muscle_actuators import MuscleActuators, MuscleActuators_
from logbalance.plants.muscle_params import MuscleParams
from logbalance.plants.validity import LIMIT_NAMES, ValidityLimits

__all__ = [
    "FAMILIES",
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
    "foot_roll",
    "initial_state",
    "joint_range_violation",
    "linearize_at_equilibrium",
    "rigid_lean",
]
