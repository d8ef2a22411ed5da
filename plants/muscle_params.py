"""Parameters of the four straight-line muscles of the paper's muscle model.

The only place the muscle defaults live. Forces in N, lengths in m, times in s.
Muscles 1 and 2 span the ankle (foot to shank), muscles 3 and 4 the hip (leg to
a lever on the torso); the insertion points and the sign conventions are in
``logbalance.plants.muscle_geometry``. Each muscle's force follows the paper's
Eq. (muscle_activation),

    F_i = a_i F_i^max + F_i^0,    a_i in [0, 1],

with F_i^0 >= 0, so a muscle only ever pulls.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from logbalance.plants.validation import check_fields, check_real

#: Accepted values of ``MuscleParams.activation_policy``.
ACTIVATION_POLICIES = ("clip", "raise")


@dataclass(frozen=True)
class MuscleParams:
    """Strength, insertion geometry and activation behaviour of the four muscles.

    Attributes
    ----------
    F1_max, F2_max, F3_max, F4_max : float
        Maximum active force F_i^max of muscles 1..4 [N], > 0. Paper
        (Sec. "Simulations", muscle controller): 800 N each.
    l4 : float
        Distance along the foot from the ankle B to the insertions D (toe side,
        muscle 1) and E (heel side, muscle 2) [m], > 0. Paper: 0.15 m.
    l5 : float
        Distance along the leg from the ankle B up to the shank insertion G of
        muscles 1 and 2 [m], > 0 and < l1. Paper: 0.2 m.
    l6 : float
        Distance along the leg's axis from the hip C to the leg-side origins P
        (below C, muscle 4) and Q (above C, muscle 3) [m], > 0 and < l1.
        Paper: 0.2 m.
    l7 : float
        Length of the torso's lever C-R, perpendicular to the torso, to the
        insertion R of muscles 3 and 4 [m], > 0. Paper: 0.2 m.
    F1_0, F2_0, F3_0, F4_0 : float or None
        Force F_i^0 at zero activation [N], >= 0. None (the default) means
        "derive it from the equilibrium torques and the geometry"
        (``muscle_geometry.equilibrium_forces``). The paper quotes 0, 572,
        602 and 0 N; its 602 N cannot be reproduced from its text
        (shared/paper/NOTES.md), hence the derivation.
    activation_dynamics : bool
        False (default, the paper's model): the force follows the activation
        input at once (direct feedthrough). True: an effective activation e_i
        per muscle is continuous state, de/dt = (u - e) / tau with tau =
        tau_act while u > e and tau_deact otherwise (the first-order model of
        MuJoCo's muscle actuator and OpenSim's FirstOrderActivationDynamics,
        without their activation-dependent scaling, so tau is a true time
        constant).
    tau_act : float
        Activation time constant [s], > 0. 0.01 s (MuJoCo's default; Thelen
        2003 and Millard et al. 2013 use 0.01-0.015 s).
    tau_deact : float
        Deactivation time constant [s], > 0. 0.04 s (MuJoCo's default; Thelen
        2003 and Millard et al. 2013 use 0.04-0.05 s).
    activation_smoothing : float
        Width [1] of a tanh blend between the two time constants, >= 0.
        0 (default) switches sharply at u = e, as MuJoCo (``tausmooth`` = 0)
        and OpenSim do; a positive width makes de/dt smooth in (u, e), which
        symbolic differentiation needs (see ``muscle_actuators``).
    activation_policy : str
        What an activation input outside [0, 1] does. "clip" (default): it is
        clipped to [0, 1] and flagged on the ``clipped`` output port, so a
        logger can count it; a batch study keeps running and reports how
        often its controller asked for the impossible. "raise": a ValueError
        naming the instance and the muscle (to debug a controller; a NaN
        input raises too). Clipping at 0 is what keeps a muscle from pushing:
        a < 0 would make F_i < F_i^0 and, for F_i^0 = 0, negative.
    """

    F1_max: float = 800.0
    F2_max: float = 800.0
    F3_max: float = 800.0
    F4_max: float = 800.0
    l4: float = 0.15
    l5: float = 0.2
    l6: float = 0.2
    l7: float = 0.2
    F1_0: float | None = None
    F2_0: float | None = None
    F3_0: float | None = None
    F4_0: float | None = None
    activation_dynamics: bool = False
    tau_act: float = 0.01
    tau_deact: float = 0.04
    activation_smoothing: float = 0.0
    activation_policy: str = "clip"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "activation_dynamics":
                if not isinstance(value, bool):
                    raise TypeError(f"MuscleParams.activation_dynamics = {value!r}: must be True or False")
                continue
            if f.name == "activation_policy":
                if value not in ACTIVATION_POLICIES:
                    raise ValueError(
                        f"MuscleParams.activation_policy = {value!r}: must be one of {ACTIVATION_POLICIES}"
                    )
                continue
            if value is None and f.name.endswith("_0"):
                continue
            check_real("MuscleParams", f.name, value)
        check_fields(
            self, "F1_max", "F2_max", "F3_max", "F4_max", "l4", "l5", "l6", "l7", "tau_act", "tau_deact"
        )
        for name in ("F1_0", "F2_0", "F3_0", "F4_0"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(
                    f"MuscleParams.{name} = {value!r}: must be >= 0 (a muscle only pulls) or None (derive)"
                )
        if self.activation_smoothing < 0:
            raise ValueError(
                f"MuscleParams.activation_smoothing = {self.activation_smoothing!r}: must be >= 0"
            )

    @property
    def F_max(self) -> tuple[float, float, float, float]:
        """(F1_max, F2_max, F3_max, F4_max) [N]."""
        return (self.F1_max, self.F2_max, self.F3_max, self.F4_max)

    @property
    def F0(self) -> tuple[float | None, float | None, float | None, float | None]:
        """(F1_0, F2_0, F3_0, F4_0) [N]; None where the value is to be derived."""
        return (self.F1_0, self.F2_0, self.F3_0, self.F4_0)
