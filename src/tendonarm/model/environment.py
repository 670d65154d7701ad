"""Kelvin-Voigt environments: joint-level contact, a Cartesian wall and a movable object.

Sign convention: ``tau_ext`` is the torque the arm exerts on the environment
(what a force sensor reads, positive while pressing into it); the arm feels
``tau_env = -tau_ext``. For the joint-level contact with side +1::

    tau_ext = Ke (q - q_c) + De dq    while q > q_c,   0 otherwise,

which is exactly the model identified in chapters 5 and 6. Note that a
Kelvin-Voigt contact can pull while leaving the surface quickly; the thesis's
model does too, and identification relies on it, so it is kept.

In task space the contact acts along the surface normal ``n`` (pointing out
of the surface, towards the arm). With the end point ``p``, the surface
point ``w`` and the surface displaced by ``s`` along ``-n`` (the movable
object of the thesis's ``mp.object = 1/(Me s + De)``), the penetration and
the normal force are::

    d = -(p - w) . n - s,    F_n = Ke d + De dd    while d > 0,

the arm feels ``F_n n`` and the object ``-F_n n``, so that
``Me dv = F_n - D_g v`` with ``v = ds/dt`` (:func:`object_acceleration`).
A wall is the object that never moves (s = 0).
"""

from __future__ import annotations

import numpy as np

from tendonarm._jit import jit, jit_hot, jit_hot_inline
from tendonarm.model.arm import (
    end_point,
    end_point_jacobian,
    end_point_jacobian_n,
    end_point_jacobian_sc,
)
from tendonarm.model.params import ArmParams, EnvironmentParams

__all__ = [
    "ENV_JOINT",
    "ENV_NONE",
    "ENV_OBJECT",
    "ENV_WALL",
    "environment_torque",
    "environment_torque_kernel",
    "lookup_parameters",
    "object_acceleration",
]

ENV_NONE = 0
ENV_JOINT = 1
ENV_WALL = 2
ENV_OBJECT = 3
ENV_KIND_CODES = {"none": ENV_NONE, "joint": ENV_JOINT, "wall": ENV_WALL, "object": ENV_OBJECT}


@jit_hot
def lookup_parameters(table, t):
    """``(Ke, De)`` in force at time ``t`` from a (K, 3) table of (time, Ke, De) rows."""
    i = 0
    for k in range(table.shape[0]):
        if table[k, 0] <= t:
            i = k
    return table[i, 1], table[i, 2]


@jit
def joint_contact_torque(q, dq, Ke, De, q_c, side):
    """``tau_ext`` of a joint-level contact [Nm]: ``side (Ke pen + De dpen)`` while pen > 0."""
    pen = side * (q - q_c)
    if pen <= 0.0:
        return 0.0
    return side * (Ke * pen + De * side * dq)


@jit
def wall_force(px, py, vx, vy, Ke, De, wx, wy, nx, ny, s=0.0, ds=0.0):
    """Force magnitude [N] of a wall through (wx, wy) with outward normal (nx, ny) on the point.

    ``s``, ``ds`` [m, m/s] displace the surface along ``-n`` (a movable
    object). Returns ``(F, penetration)``; F > 0 pushes the point out along
    the normal.
    """
    d = -((px - wx) * nx + (py - wy) * ny) - s
    if d <= 0.0:
        return 0.0, d
    dd = -(vx * nx + vy * ny) - ds
    return Ke * d + De * dd, d


@jit
def object_acceleration(F, v, mass, damping):
    """``dv/dt`` of the movable object [m/s^2]: ``Me dv = F_n - D_g v`` along ``-n``."""
    return (F - damping * v) / mass


@jit_hot_inline
def environment_torque_kernel(
    kind, joint, side, q_c, wall, length, sn, cn, q, dq, Ke, De, tau_ext, Jw, s, ds
):
    """Fill ``tau_ext`` (N,) with the torque the arm exerts on the environment [Nm].

    ``kind`` is ENV_NONE, ENV_JOINT (contact of joint ``joint`` at ``q_c`` on
    ``side``), ENV_WALL or ENV_OBJECT (``wall`` = point x, y and outward
    normal x, y of the surface, displaced by ``s`` [m] at ``ds`` [m/s] along
    ``-n``; ``length`` the link lengths; ``sn``, ``cn`` the sines and cosines
    of the link angles from :func:`~tendonarm.model.arm.link_angles`, read
    only in task space); ``Jw`` (2, N) is scratch. The plant and the
    controller's compensation share this one model.

    Returns the normal contact force ``F_n`` [N] of a task-space contact (0
    for the others).
    """
    N = q.shape[0]
    for j in range(N):
        tau_ext[j] = 0.0
    F = 0.0
    if kind == ENV_JOINT:
        tau_ext[joint] = joint_contact_torque(q[joint], dq[joint], Ke, De, q_c, side)
    elif kind == ENV_WALL or kind == ENV_OBJECT:
        px = 0.0
        py = 0.0
        for i in range(N):
            px += length[i] * cn[i]
            py += length[i] * sn[i]
        if N == 2:  # inlined at the constant size (see end_point_jacobian_sc)
            end_point_jacobian_n(sn, cn, length, Jw, 2)
        else:
            end_point_jacobian_sc(sn, cn, length, Jw)
        vx = 0.0
        vy = 0.0
        for i in range(N):
            vx += Jw[0, i] * dq[i]
            vy += Jw[1, i] * dq[i]
        F, _ = wall_force(px, py, vx, vy, Ke, De, wall[0], wall[1], wall[2], wall[3], s, ds)
        if F != 0.0:
            # the wall pushes the arm with F n; the arm pushes the wall with -F n
            for i in range(N):
                tau_ext[i] = -(Jw[0, i] * wall[2] + Jw[1, i] * wall[3]) * F
    return F


def environment_torque(
    env: EnvironmentParams, arm: ArmParams, q, dq, t: float = 0.0, s: float = 0.0, ds: float = 0.0
) -> np.ndarray:
    """``tau_ext`` (N,) [Nm] the arm exerts on the environment at ``(q, dq)`` and time ``t``.

    ``s``, ``ds`` [m, m/s]: displacement of a movable object along ``-n``.
    """
    q = np.asarray(q, dtype=np.float64)
    dq = np.asarray(dq, dtype=np.float64)
    Ke, De = env.parameters_at(t)
    out = np.zeros(q.size)
    if env.kind == "joint":
        j = env.joint
        out[j] = joint_contact_torque(q[j], dq[j], Ke, De, env.q_c, float(env.side))
    elif env.kind in ("wall", "object"):
        p = end_point(arm, q)
        J = end_point_jacobian(arm, q)
        v = J @ dq
        F, _ = wall_force(p[0], p[1], v[0], v[1], Ke, De, *env.wall_point, *env.wall_normal, s, ds)
        # the wall pushes the arm with F n; the arm pushes the wall with -F n
        out = -(J.T @ (F * np.asarray(env.wall_normal)))
    return out
