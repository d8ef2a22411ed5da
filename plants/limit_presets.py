"""The named joint-torque limit sets a study spec, a report or a user may refer to.

The names are the ones a spec gives (``torque_limits = "human"``) and a
results table holds; the sets themselves are defined where their sources are
(``plants.human_limits`` for the human sets, ``plants.muscle_geometry`` for
the muscles' capacity). The dict lives in its own module because
``muscle_geometry`` imports ``human_limits``: defining it in ``human_limits``
would make the two import each other.
"""

from __future__ import annotations

from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import HUMAN, HUMAN_PER_LEG, TorqueLimits
from logbalance.plants.muscle_geometry import torque_capacity
from logbalance.plants.muscle_params import MuscleParams

#: Torque-limit sets by name [N m]:
#:
#: - "human": both legs in parallel, ``HUMAN`` (tau1 in [-80, 260] N m,
#:   tau2 in [-240, 300] N m);
#: - "human_per_leg": one leg, ``HUMAN_PER_LEG`` (half of "human");
#: - "human_2x": twice ``HUMAN``;
#: - "muscles": what the default muscles can produce near upright,
#:   ``muscle_geometry.torque_capacity(BodyParams(), MuscleParams())``
#:   (tau1 in [-27.3, 164.7] N m, tau2 in [-69.9, 148.7] N m).
TORQUE_LIMIT_PRESETS: dict[str, TorqueLimits] = {
    "human": HUMAN,
    "human_per_leg": HUMAN_PER_LEG,
    "human_2x": HUMAN.scaled(2.0),
    "muscles": torque_capacity(BodyParams(), MuscleParams()),
}
