"""The interaction layer's pure pieces: observer, kinematics and the force loop's logic.

The force task (:class:`~tendonarm.model.params.ForceParams`, the thesis's
Appendix B ``sp.Fref``, ``sp.Fthr``, ``cp.FKi``, ``sp.xy_marg``,
``sp.qmargin``) is indirect force control through the identified stiffness
(chapter 3.5.2): the end-point reference is placed

    d_ref = F_ref_f / Ke_hat

beyond the contact surface along ``-n`` (the thesis's ``sp.xy_marg =
sp.Fref / mp.Kae``), where ``F_ref_f`` is the force reference through its
4th-order pre-filter (``frefcut``). The compensation of the contact torque
is the environment model evaluated along that reference, ``Ke_hat d(q^d) +
De_hat dd(q^d)``, applied along the normal through the Jacobian at the
measured angles, plus ``F_I``, the integral of the force error (``FKi``,
parallel force/position control) fed forward directly. With a stiffness
estimate equal to the object's the arm's reference and the object meet at
``F_ref``; a wrong ``Ke_hat`` leaves the compliant position loop (about 3 to
10 N/m at the end point for arm2x6) holding the difference, and the
integral removes it. The thesis's compensation at the measured state would,
with ``Ke_hat`` above the object's ``Ke`` plus that loop's stiffness, be a
positive feedback.

The approach is the same reference from the start position, through the
joint reference's 4th-order pre-filter (``qrefcut``) applied to the end
point's x and y, and the inverse kinematics of the two-link arm; the
contact is detected when the force estimate passes ``threshold``, with
hysteresis (``release``); the integral runs only in contact.

Sensorless, the contact force comes from the workspace reaction-force
observer: the joint disturbance (4.18)

    tau_dis = M(q) ddq + C(q, dq) dq + g(q) + b dq + J_j^T f

from the measured motion (filtered derivatives through the 3rd-order
``WRFOBcut`` low-pass G_W, so nothing is differentiated twice) and the
tension estimates ``f_a(l) - f_dis_hat`` (the controller's spring model at
the measured elongation, corrected by the disturbance observer's estimate
of its error; the RFOB's ``f_hat`` of (4.15) lags by G_L, which at an impact
leaves the arm's deceleration unexplained: 13 % RMS error against 6 % in
E6), is the torque the
environment exerts on the arm, ``-tau_ext``; the end-point force along the
normal follows from ``tau_ext = -J(q)^T n F_n`` by least squares.

Everything here is plain numeric Python compiled by numba; the controller's
step (:mod:`tendonarm.control.stack`) calls it every period.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit_hot_inline
from tendonarm.control.filters import filter_step_n
from tendonarm.model.arm import rnea_work

__all__ = [
    "contact_state",
    "controller_model",
    "default_press_point",
    "guarded_reference",
    "joint_disturbance_observer",
    "normal_force_from_torque",
    "penetration",
    "plant_model",
    "press_target",
    "reach_limit",
    "two_link_ik",
]


@jit_hot_inline
def two_link_ik(x, y, L1, L2, elbow, qmargin):
    """Joint angles ``(q1, q2)`` [rad] that put a two-link arm's end point at ``(x, y)`` [m].

    ``elbow`` (+1 or -1) chooses the branch (the sign of ``q2``). A target
    beyond reach, or one that needs the elbow within ``qmargin`` [rad] of
    the stretched (singular) configuration, is held at ``|q2| = qmargin``
    in the direction of the target: the closest configuration allowed.
    """
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    cmax = math.cos(qmargin)
    if c2 > cmax:
        c2 = cmax
    elif c2 < -1.0:
        c2 = -1.0
    q2 = elbow * math.acos(c2)
    q1 = math.atan2(y, x) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return q1, q2


@jit_hot_inline
def penetration(px, py, vx, vy, wall):
    """Penetration ``d`` [m] and its rate [m/s] of the point (px, py) into the surface ``wall``.

    ``wall`` (4,): a point of the surface and its outward unit normal. ``d``
    is negative outside.
    """
    d = -((px - wall[0]) * wall[2] + (py - wall[1]) * wall[3])
    dd = -(vx * wall[2] + vy * wall[3])
    return d, dd


@jit_hot_inline
def normal_force_from_torque(tau_ext, Jw, nx, ny):
    """Normal force ``F_n`` [N] that best explains ``tau_ext`` (N,) [Nm] at the end point.

    ``tau_ext = -J^T n F_n`` (the arm presses along ``-n``), solved by least
    squares: ``F_n = -(J^T n) . tau_ext / |J^T n|^2``; ``Jw`` (2, N) is the
    end-point Jacobian. Returns 0 where ``J^T n`` vanishes (a singular arm
    cannot feel the normal force in its joints).
    """
    num = 0.0
    den = 0.0
    for j in range(tau_ext.shape[0]):
        a = Jw[0, j] * nx + Jw[1, j] * ny
        num -= a * tau_ext[j]
        den += a * a
    if den < 1e-12:
        return 0.0
    return num / den


@jit_hot_inline
def contact_state(in_contact, F, threshold, release):
    """Contact detection with hysteresis: 1 from ``F > threshold`` until ``F < release``."""
    if in_contact == 1:
        return 0 if F < release else 1
    return 1 if F > threshold else 0


@jit_hot_inline
def press_target(wall, point_x, point_y, depth):
    """The end-point reference ``depth`` [m] beyond the surface point, along ``-n``."""
    return point_x - depth * wall[2], point_y - depth * wall[3]


@jit_hot_inline
def guarded_reference(wall, px, py, d_prev, contact, step, standoff, lag):
    """The guarded approach: the end-point reference ``(px, py)`` [m] held back along ``n``.

    ``d_prev`` [m] is the penetration of the last period's reference into the
    surface ``wall`` (4,). Out of contact, the penetration grows by at most
    ``step`` [m] per period once it is deeper than ``-standoff`` [m] (the
    approach speed near and beyond the surface); in contact (``contact`` 1)
    it moves towards that of ``(px, py)`` by the share ``lag`` of the
    distance per period (a first-order lag). A reference that withdraws is
    never held back. Returns the reference ``(x, y)`` [m].
    """
    d = -((px - wall[0]) * wall[2] + (py - wall[1]) * wall[3])
    if contact == 1:
        allowed = d_prev + lag * (d - d_prev)
    else:
        allowed = max(d_prev + step, -standoff)
    if d > allowed:
        back = d - allowed
        return px + back * wall[2], py + back * wall[3]
    return px, py


def reach_limit(length: np.ndarray, qmargin: float) -> float:
    """Largest distance [m] from the base that a two-link arm reaches with ``|q2| >= qmargin``."""
    L1, L2 = float(length[0]), float(length[1])
    return math.sqrt(L1 * L1 + L2 * L2 + 2.0 * L1 * L2 * math.cos(qmargin))


#: How much deeper than ``reference / Ke_hat`` the press point leaves reachable: the on-line
#: estimate may fall to 1 / PRESS_DEPTH_MARGIN of its start value (E6's falls by 9 %)
PRESS_DEPTH_MARGIN = 1.5


def default_press_point(
    wall: np.ndarray, length: np.ndarray, qmargin: float, depth: float
) -> np.ndarray:
    """The surface point the force task presses at, shape (2,) [m].

    The surface point ``wall[:2]`` (the thesis's contact point ``mp.xye0`` =
    (0.2, -0.4) m), moved along the surface towards the foot of the base's
    perpendicular just as far as the reference, ``PRESS_DEPTH_MARGIN *
    depth`` [m] beyond it along ``-n``, needs to be within the reach with
    ``|q2| >= qmargin``. The thesis's point itself is 0.447 m from the base
    of a 0.4455 m arm (its x = 0.2 surface is reachable down to y = -0.398
    m), so its reference ``depth`` beyond the surface would hold the elbow
    at its margin: the point is moved by no more than the press depth and
    its margin ask (E6: to y = -0.370 m for 2 N on Ke_hat = 62.75 N/m).
    Raises ``ValueError`` if that depth beyond the surface is out of reach
    altogether.

    Parameters
    ----------
    wall : ndarray, shape (4,)
        A point of the surface [m] and its outward unit normal.
    length : ndarray, shape (2,)
        Link lengths [m].
    qmargin : float
        Elbow margin [rad].
    depth : float
        The reference's depth beyond the surface [m] (``reference / Ke_hat``).
    """
    w = np.asarray(wall[:2], dtype=float)
    n = np.asarray(wall[2:4], dtype=float)
    tangent = np.array([-n[1], n[0]])
    foot = np.dot(w, n) * n  # the surface point nearest to the base
    deep = foot - PRESS_DEPTH_MARGIN * depth * n  # the deepest reference, on the normal
    r = reach_limit(length, qmargin)
    dist = float(np.linalg.norm(deep))
    if dist >= r:
        raise ValueError(
            f"the press target {PRESS_DEPTH_MARGIN * depth:.3f} m beyond the contact surface is "
            f"{dist:.3f} m from the arm's base, beyond its reach {r:.3f} m: move the surface "
            "closer"
        )
    along = float(np.dot(w - foot, tangent))
    half = math.sqrt(r * r - dist * dist)
    along = min(max(along, -half), half)
    return foot + along * tangent


@jit_hot_inline
def joint_disturbance_observer(
    fb, fa, order, z, i_dd, i_d, i_f, q, f_hat, Jj, mass, length, com, inertia, friction, g,
    work, ddq_f, dq_f, tau_dis,
):  # fmt: skip
    """Fill ``tau_dis`` (N,) with the filtered joint disturbance (4.18) [Nm].

    ``tau_dis = M(q) s^2 G_W q + C(q, s G_W q) s G_W q + g(q) + b s G_W q +
    G_W (J_j^T f_hat)``: the torque the environment exerts on the arm, seen
    through the observer's low-pass G_W (filters ``i_dd + j``, ``i_d + j``,
    ``i_f + j`` of the bank ``fb``, ``fa``: ``s^2 G_W``, ``s G_W``, ``G_W``, all of
    order ``order``).
    ``q`` (N,) are the measured joint angles [rad], ``f_hat`` (M,) the
    tension estimates [N], ``Jj`` (M, N) the tendon Jacobian (4.2: the
    tendons' joint torque is ``-J_j^T f``); the arm's nominal model
    ``mass`` ... ``g``; ``work`` (>= 5, N), ``ddq_f``, ``dq_f`` (N,) scratch.
    The environment torque on the arm is ``-tau_ext``, so
    ``tau_ext_hat = -tau_dis``.
    """
    N = q.shape[0]
    for j in range(N):
        ddq_f[j] = filter_step_n(fb, fa, z, i_dd + j, q[j], order)
        dq_f[j] = filter_step_n(fb, fa, z, i_d + j, q[j], order)
    rnea_work(q, dq_f, ddq_f, mass, length, com, inertia, g, work, tau_dis)
    for j in range(N):
        jf = 0.0
        for i in range(f_hat.shape[0]):
            jf += Jj[i, j] * f_hat[i]
        tau_dis[j] += friction[j] * dq_f[j] + filter_step_n(fb, fa, z, i_f + j, jf, order)


def _perturbed(p, error: float, stream: int):
    """``p`` with its masses, link inertias, frictions, motor inertias, viscosities scaled.

    Each group by ``1 - error * randn``, one draw per group from the generator
    seeded ``[p.seed, stream]`` (the thesis's ``(1 - 0.05 randn sp.wm)``).
    """
    r = np.random.default_rng([p.seed, stream]).standard_normal(5)
    arm, motor = p.arm, p.motor

    def scaled(values, k):
        return tuple(float(v) * (1.0 - error * r[k]) for v in values)

    return p.with_changes(
        **{
            "arm.mass": scaled(arm.mass, 0),
            "arm.inertia": scaled(arm.inertia, 1),
            "arm.friction": scaled(arm.friction, 2),
            "motor.inertia": scaled(motor.inertia, 3),
            "motor.damping": scaled(motor.damping, 4),
        }
    )


def controller_model(p):
    """``p`` with its controller's model off by ``controller.model_error``.

    The link masses and inertias, joint frictions, motor inertias and
    viscosities of what the controller is designed on, one seeded draw per
    group (``p.seed``), while the plant keeps the preset's values. This is
    not the thesis's ``sp.wm``, which perturbs the plant (``mp.ma = cp.ma
    (1 - 0.05 randn sp.wm)``) under a nominal controller: that is
    :func:`plant_model` (``SystemParams.plant_error``). Returns ``p`` itself
    when ``model_error`` is 0.

    Parameters
    ----------
    p : SystemParams

    Returns
    -------
    SystemParams
        What the controller believes the arm and motors to be.
    """
    e = p.controller.model_error
    return p if e == 0.0 else _perturbed(p, e, 3)


def plant_model(p):
    """``p`` as the plant is: off the nominal values by ``plant_error`` (the thesis's ``sp.wm``).

    ``mp.ma``, ``mp.Ja``, ``mp.la``, ``mp.D``, ``mp.J`` of Appendix B: the
    link masses, link inertias, joint frictions, motor viscosities and motor
    inertias, each group scaled by ``1 - plant_error * randn`` (one seeded
    draw per group, a generator of its own, ``[p.seed, 4]``); the controller
    is designed on ``p`` itself. Returns ``p`` itself when ``plant_error`` is 0.

    Parameters
    ----------
    p : SystemParams

    Returns
    -------
    SystemParams
        What the simulated plant is.
    """
    e = p.plant_error
    return p if e == 0.0 else _perturbed(p, e, 4)
