"""Insertion points, lengths and moment arms of the four muscles (paper Eq. (eom_muscle)).

Frames and angles are those of ``logbalance.plants.dynamics`` (x forward, y up,
angles counter-clockwise positive, the log's axis at the origin), and every
point is built from that module's kinematics, so the muscles sit on the same
body the plant integrates. With t = (cos theta, sin theta) along the foot,
u_a = (C - B) / l1 along the leg and w_b = (cos beta, sin beta) perpendicular to
the torso (pointing forward):

    B = ankle p0,  C = hip p1            (dynamics.positions)
    D = B + l4 t,   E = B - l4 t          toe-side and heel-side foot points
    G = B + l5 u_a                        shank point
    P = C - l6 u_a, Q = C + l6 u_a        leg-side points below and above the hip
    R = C + l7 w_b                        tip of the torso's lever

These are the paper's points with NOTES.md's correction E_y = B_y - l4 sin theta
(the text has l4 sin theta). The muscles, each from its origin O on the
proximal segment to its insertion I on the distal one, about joint J:

    muscle  O -> I   J   pulls the distal segment  i.e.
    1       D -> G   B   clockwise (tau1 < 0)       dorsiflexor (tibialis anterior)
    2       E -> G   B   counter-clockwise (> 0)    plantarflexor (soleus, Achilles)
    3       Q -> R   C   counter-clockwise (tau2>0) hip extensor: turns the torso back
    4       P -> R   C   clockwise (tau2 < 0)       hip flexor: turns the torso forward

(the directions hold while the muscle's line stays on its side of the joint,
|alpha - theta| < pi/2 at the ankle and |beta - alpha| < pi/2 at the hip).

Moment arms are geometric. The torque a muscle of unit tension exerts on its
distal segment about J is the signed lever r = (I - J) x (O - J) / |O - I|
(z component, counter-clockwise positive), whose magnitude is the distance of
the muscle's line from the joint. The paper writes the joint torques as

    tau1 = F2 h2 - F1 h1,    tau2 = F4 h4 - F3 h3,

so its h_i is r_i times the sign in front of it: h = (-r1, r2, -r3, r4). Thus
h1, h2 > 0 at the upright posture, while h3, h4 < 0 there (-0.100 m and
-0.173 m): in the paper's hip line muscle 3 is the one that holds the forward
lean, and the paper's own s_h = l6 l7 sin(pi - alpha - beta) is negative there
too. These h_i satisfy the virtual-work identity h_i = -s_i d(length_i)/d(phi)
with s = (-1, 1, -1, 1), phi the joint angle alpha - theta or beta - alpha.

Every function works on floats, on numpy arrays with a leading batch axis
(q of shape (..., 3)), and on object arrays of AutoDiffXd or symbolic
Expression: only arithmetic, sin, cos and sqrt, no np.linalg and no np.where.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from logbalance.plants import dynamics
from logbalance.plants import rolling_contact as rc
from logbalance.plants.body_params import BodyParams
from logbalance.plants.human_limits import TorqueLimits
from logbalance.plants.muscle_params import MuscleParams

Vec2 = rc.Vec2

#: Sign of each h_i in the paper's torque lines (tau1 = F2 h2 - F1 h1, tau2 = F4 h4 - F3 h3).
PAPER_SIGNS = (-1.0, 1.0, -1.0, 1.0)
#: Joint (0 ankle, 1 hip) each muscle spans; also its column of tau.
JOINT_OF_MUSCLE = (0, 0, 1, 1)
MUSCLE_NAMES = ("F1", "F2", "F3", "F4")


class InsertionPoints(NamedTuple):
    """World positions [m] of the points of Eq. (eom_muscle), each an (x, y) pair."""

    B: Vec2
    C: Vec2
    D: Vec2
    E: Vec2
    G: Vec2
    P: Vec2
    Q: Vec2
    R: Vec2


def _add(a: Vec2, b: Vec2, s: Any = 1.0) -> Vec2:
    """a + s b."""
    return a[0] + s * b[0], a[1] + s * b[1]


def _sub(a: Vec2, b: Vec2) -> Vec2:
    return a[0] - b[0], a[1] - b[1]


def _cross(a: Vec2, b: Vec2) -> Any:
    """z component of a x b."""
    return a[0] * b[1] - a[1] * b[0]


def _norm(a: Vec2) -> Any:
    return np.sqrt(a[0] * a[0] + a[1] * a[1])


def _stack(columns: list[Any]) -> Any:
    """Stack per-muscle arrays on a new last axis (as dynamics does for its outputs)."""
    shape = np.broadcast_shapes(*(np.shape(c) for c in columns))
    return np.stack([np.broadcast_to(c, shape) for c in columns], axis=-1)


def check_compatible(body: BodyParams, muscle: MuscleParams) -> None:
    """Raise ValueError if the insertions do not lie on the segments they belong to.

    G (at l5 from the ankle) and P (at l6 below the hip) must lie on the leg.

    Parameters
    ----------
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    for name in ("l5", "l6"):
        if getattr(muscle, name) >= body.l1:
            raise ValueError(
                f"MuscleParams.{name} = {getattr(muscle, name)!r}: must be < BodyParams.l1 = {body.l1!r}, "
                "or the insertion would leave the leg"
            )


def insertion_points(q: Any, body: BodyParams, muscle: MuscleParams) -> InsertionPoints:
    """B, C, D, E, G, P, Q, R [m], world frame, for q = (theta, alpha, beta) [rad] on the last axis.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    ankle, hip, head = dynamics.positions(q, body)
    (tx, ty), _ = rc.contact_frame(q[..., 0])
    # Unit vectors from the plant's own points, so no kinematic formula is typed twice.
    u_a = ((hip[0] - ankle[0]) / body.l1, (hip[1] - ankle[1]) / body.l1)
    u_b = ((head[0] - hip[0]) / body.l2, (head[1] - hip[1]) / body.l2)
    w_b = (u_b[1], -u_b[0])  # u_b turned clockwise: (cos beta, sin beta)
    return InsertionPoints(
        B=ankle,
        C=hip,
        D=_add(ankle, (tx, ty), muscle.l4),
        E=_add(ankle, (tx, ty), -muscle.l4),
        G=_add(ankle, u_a, muscle.l5),
        P=_add(hip, u_a, -muscle.l6),
        Q=_add(hip, u_a, muscle.l6),
        R=_add(hip, w_b, muscle.l7),
    )


def _muscle_lines(pts: InsertionPoints) -> tuple[tuple[Vec2, Vec2, Vec2], ...]:
    """(origin, insertion, joint) of muscles 1..4; see the module's table."""
    return (
        (pts.D, pts.G, pts.B),
        (pts.E, pts.G, pts.B),
        (pts.Q, pts.R, pts.C),
        (pts.P, pts.R, pts.C),
    )


def muscle_lengths(q: Any, body: BodyParams, muscle: MuscleParams) -> Any:
    """Origin-to-insertion lengths [m] of muscles 1..4, shape (..., 4): |G-D|, |G-E|, |R-Q|, |R-P|.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    lines = _muscle_lines(insertion_points(q, body, muscle))
    return _stack([_norm(_sub(i, o)) for o, i, _ in lines])


def lever_arms(q: Any, body: BodyParams, muscle: MuscleParams) -> Any:
    """Signed levers r_i = (I - J) x (O - J) / |O - I| [m], shape (..., 4).

    r_i [N m per N] is the torque that unit tension in muscle i exerts on its
    distal segment (the leg for 1, 2; the torso for 3, 4) about its joint,
    counter-clockwise positive: the sign the plant's tau1, tau2 carry.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    body : BodyParams
        The body.
    """
    lines = _muscle_lines(insertion_points(q, body, muscle))
    return _stack([_cross(_sub(i, j), _sub(o, j)) / _norm(_sub(o, i)) for o, i, j in lines])


def moment_arms(q: Any, body: BodyParams, muscle: MuscleParams) -> Any:
    """The paper's h1..h4 [m], shape (..., 4), computed geometrically.

    h_i = PAPER_SIGNS[i] * r_i, so that tau1 = F2 h2 - F1 h1 and
    tau2 = F4 h4 - F3 h3 hold exactly. At the default equilibrium
    h = (0.12, 0.12, -0.100, -0.173) m.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    r = lever_arms(q, body, muscle)
    return r * np.asarray(PAPER_SIGNS)


def joint_torques(forces: Any, h: Any) -> Any:
    """[tau1, tau2] [N m], shape (..., 2), from forces F1..F4 [N] and the paper's h1..h4 [m].

    tau1 acts on the leg and, reversed, on the foot; tau2 on the torso and,
    reversed, on the leg: the plant's ``tau`` input.

    Parameters
    ----------
    forces : array (..., 4)
        Muscle tensions [N], >= 0.
    h : array (..., 4)
        Moment arms [m] (moment_arms).
    """
    f = [forces[..., i] * h[..., i] for i in range(4)]
    return _stack([f[1] - f[0], f[3] - f[2]])


def paper_ankle_moment_arms(q: Any, body: BodyParams, muscle: MuscleParams) -> Any:
    """The paper's literal h1, h2 [m], shape (..., 2): s_a / |G - D|, s_a / |G - E|.

    s_a = l4 l5 sin(pi/2 - theta + alpha). The text's |F - D| and |F - E| name
    an undefined point F; G is meant (NOTES.md). Equal to ``moment_arms``.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    theta, alpha = q[..., 0], q[..., 1]
    s_a = muscle.l4 * muscle.l5 * np.sin(0.5 * np.pi - theta + alpha)
    pts = insertion_points(q, body, muscle)
    return _stack([s_a / _norm(_sub(pts.G, pts.D)), s_a / _norm(_sub(pts.G, pts.E))])


def paper_hip_moment_arms(q: Any, body: BodyParams, muscle: MuscleParams) -> Any:
    """The paper's literal h3, h4 [m], shape (..., 2): s_h / |R - Q|, s_h / |P - R|.

    s_h = l6 l7 sin(pi - alpha - beta). Not the geometry: the angle between
    C->Q and C->R is pi/2 + alpha - beta (NOTES.md), so at the equilibrium
    this gives h3 = -0.058 m where the geometry gives -0.100 m. Kept only to
    show the difference.

    Parameters
    ----------
    q : array (..., 3)
        Generalized coordinates (theta, alpha, beta) [rad] on the last axis.
    body : BodyParams
        The body.
    muscle : MuscleParams
        The muscles' geometry and strengths.
    """
    alpha, beta = q[..., 1], q[..., 2]
    s_h = muscle.l6 * muscle.l7 * np.sin(np.pi - alpha - beta)
    pts = insertion_points(q, body, muscle)
    return _stack([s_h / _norm(_sub(pts.R, pts.Q)), s_h / _norm(_sub(pts.P, pts.R))])


def equilibrium_forces(body: BodyParams, muscle: MuscleParams) -> np.ndarray:
    """F1^0..F4^0 [N], shape (4,): the forces that hold ``dynamics.equilibrium(body)`` at a = 0.

    Per joint, with its equilibrium torque tau_j and the levers r at the
    equilibrium: if both F0 fields of the pair are None, the muscle whose
    lever has tau_j's sign carries tau_j / r alone and its antagonist 0 (no
    co-contraction, the paper's pattern F1^0 = F4^0 = 0); if one is given, the
    other balances tau_j with it; if both are given they are used as they are.
    Default body and muscles: (0, 572.25, 686.70, 0) N.

    Raises
    ------
    ValueError
        If balancing would need a muscle to push (a negative F0).
    """
    check_compatible(body, muscle)
    eq = dynamics.equilibrium(body)
    r = np.asarray(lever_arms(eq.q, body, muscle), dtype=float)
    out = [0.0 if f is None else float(f) for f in muscle.F0]
    for joint, (a, b) in enumerate(((0, 1), (2, 3))):
        tau, fa, fb = float(eq.tau[joint]), muscle.F0[a], muscle.F0[b]
        if fa is not None and fb is not None:
            continue
        if fa is None and fb is None:
            if abs(tau) < 1e-12:
                continue
            # The agonist is the muscle whose lever turns the joint tau's way; prefer the longer lever.
            candidates = [k for k in (a, b) if r[k] * tau > 0]
            if not candidates:
                raise ValueError(
                    f"no muscle of the pair {MUSCLE_NAMES[a]}, {MUSCLE_NAMES[b]} turns joint {joint} the way "
                    f"its equilibrium torque {tau:.4g} N m needs"
                )
            k = max(candidates, key=lambda m: abs(r[m]))
            out[k] = tau / r[k]
            continue
        given, free = (a, b) if fa is not None else (b, a)
        value = (tau - r[given] * out[given]) / r[free]
        if value < 0:
            raise ValueError(
                f"MuscleParams.{MUSCLE_NAMES[free]}_0 = None: with {MUSCLE_NAMES[given]}_0 = "
                f"{out[given]!r} N the equilibrium would need {value:.4g} N, a pushing muscle"
            )
        out[free] = value
    return np.array(out)


def torque_capacity(body: BodyParams, muscle: MuscleParams) -> TorqueLimits:
    """The joint torques [N m] the muscles can produce at the equilibrium posture, as TorqueLimits.

    With every force F_i in [F_i^0, F_i^0 + F_i^max] (activation in [0, 1]) and
    the levers r_i of ``lever_arms`` at ``dynamics.equilibrium(body)``, joint
    j's torque sum_i r_i F_i spans [min, max] over its two muscles. The levers
    change with the posture, so this is the muscles' capacity near upright, a
    torque-limit set to compare the muscle controller with the recoverable set
    (default muscles: tau1 in [-27.3, 164.7] N m, tau2 in [-69.9, 148.7] N m).
    """
    eq = dynamics.equilibrium(body)
    r = np.asarray(lever_arms(eq.q, body, muscle), dtype=float)
    f0, f_max = equilibrium_forces(body, muscle), np.asarray(muscle.F_max, dtype=float)
    low, high = [], []
    for a, b in ((0, 1), (2, 3)):
        ends = [(r[k] * f0[k], r[k] * (f0[k] + f_max[k])) for k in (a, b)]
        low.append(float(sum(min(e) for e in ends)))
        high.append(float(sum(max(e) for e in ends)))
    return TorqueLimits(tau1_max=high[0], tau2_max=high[1], tau1_min=low[0], tau2_min=low[1])
