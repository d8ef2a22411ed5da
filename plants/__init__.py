"""Physics: body parameters, the rolling contact, the human-on-log plant."""

from logbalance.plants.body_params import BodyParams
from logbalance.plants.dynamics import Equilibrium, equilibrium
from logbalance.plants.human_on_log import HumanOnLog, HumanOnLog_, SingularFootError

__all__ = ["BodyParams", "Equilibrium", "HumanOnLog", "HumanOnLog_", "SingularFootError", "equilibrium"]
