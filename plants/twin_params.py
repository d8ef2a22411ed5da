"""Parameters of the MultibodyPlant twin that the paper's reduced model does not have.

The reduced model (``plants.dynamics``) has a massless, rigid foot that rolls
on a rigid log without slipping or lifting. The twin (``plants.multibody_twin``)
gives the foot a small mass and inertia, a compliant sole and Coulomb
friction, integrated by Drake's discrete SAP solver; these are its numbers.
``BodyParams`` still owns the body (lengths, masses, the log's radius, the
foot's heel and toe).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from logbalance.plants.validation import check_fields
from logbalance.plants.validity import ValidityLimits


@dataclass(frozen=True)
class TwinParams:
    """The twin's foot, sole, friction and time step.

    Attributes
    ----------
    foot_mass : float
        Mass of the foot [kg], > 0. Default 0.1 kg: small against the body's
        70 kg (0.14 %) so the twin stays the paper's body, yet non-zero, since
        a massless free body makes the mass matrix singular. It is an extra
        mass: the paper's m0, m1, m2 stay where they are.
    foot_inertia : float
        The foot's rotational inertia about its centre of mass, about every
        axis [kg m^2], > 0. Default 5.6e-4 kg m^2: a thin plank of 0.1 kg and
        the foot's 0.26 m length, m L^2 / 12. It is what the foot's own
        rocking on the log has to accelerate; the reduced model has none.
    contact_stiffness : float
        Normal stiffness of the sole's point contact with the log [N/m], > 0;
        the log is rigid (Drake's infinite point stiffness), so the sole
        carries all the compliance. Default 7e6 N/m: under the body's weight
        (687 N) the sole sinks weight / contact_stiffness = 0.098 mm into the
        log (``static_penetration``; the tests measure it), stiff like a shoe
        sole on wood and small against the contact geometry (foot 0.26 m, log
        radius 0.1 m).
    relaxation_time : float
        SAP's dissipation time scale of the sole [s], >= 0: the normal force
        is k (delta - relaxation_time * delta_dot) (Drake's
        ("material", "relaxation_time"), summed over the pair; the log has 0).
        Default 2 ms, two time steps: enough to damp the sole's bounce within
        a few steps, short against the body's motion (its time constant
        1 / omega0 is about 0.3 s).
    mu_static, mu_dynamic : float
        Coulomb friction coefficients of sole on log [1], > 0, mu_dynamic <=
        mu_static. Default ``ValidityLimits.mu`` (0.6) both, the friction the
        verdict assumes. Drake's discrete solvers use mu_dynamic only;
        mu_static is carried into the CoulombFriction for other solvers.
    time_step : float
        The plant's discrete step [s], > 0. Default 1 ms: the controller's
        default control period, so each control sample holds its torque over
        whole steps.
    sole_radius : float
        Radius of the sole's capsule [m], > 0, the capsule lying along the foot
        from heel to toe with its lowest line on the sole. Default 5 mm.
    copy_spacing : float
        Distance between the copies of a batch along the log's axis [m], >
        log_length. Default 1 m.
    log_length : float
        Length of each log's collision cylinder [m], > 0. Default 0.3 m, wider
        than a pair of feet; the twin is planar, so only the spacing matters.
    """

    foot_mass: float = 0.1
    foot_inertia: float = 5.6e-4
    contact_stiffness: float = 7e6
    relaxation_time: float = 2e-3
    mu_static: float = ValidityLimits.mu
    mu_dynamic: float = ValidityLimits.mu
    time_step: float = 1e-3
    sole_radius: float = 5e-3
    copy_spacing: float = 1.0
    log_length: float = 0.3

    def __post_init__(self) -> None:
        check_fields(self, *(f.name for f in fields(self)), bound="any")
        check_fields(self, *(f.name for f in fields(self) if f.name != "relaxation_time"))
        check_fields(self, "relaxation_time", bound="nonnegative")
        if self.mu_dynamic > self.mu_static:
            raise ValueError(
                f"TwinParams.mu_dynamic = {self.mu_dynamic!r} exceeds mu_static = {self.mu_static!r}"
            )
        if self.copy_spacing <= self.log_length:
            raise ValueError(
                f"TwinParams.copy_spacing = {self.copy_spacing!r}: "
                f"must exceed log_length = {self.log_length!r}"
            )
