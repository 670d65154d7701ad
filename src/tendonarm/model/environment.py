"""Kelvin-Voigt environments: joint-level contact and a Cartesian wall.

Sign convention: ``tau_ext`` is the torque the arm exerts on the environment
(what a force sensor reads, positive while pressing into it); the arm feels
``tau_env = -tau_ext``. For the joint-level contact with side +1::

    tau_ext = Ke (q - q_c) + De dq    while q > q_c,   0 otherwise,

which is exactly the model identified in chapters 5 and 6. Note that a
Kelvin-Voigt contact can pull while leaving the surface quickly; the seed's
model does too, and identification relies on it, so it is kept.
"""

from __future__ import annotations

import numpy as np

from tendonarm._jit import jit, jit_hot, jit_hot_inline
from tendonarm.model.arm import end_point, end_point_jacobian, end_point_jacobian_sc
from tendonarm.model.params import ArmParams, EnvironmentParams

__all__ = [
    "ENV_JOINT",
    "ENV_NONE",
    "ENV_WALL",
    "environment_torque",
    "environment_torque_kernel",
    "lookup_parameters",
]

ENV_NONE = 0
ENV_JOINT = 1
ENV_WALL = 2
ENV_KIND_CODES = {"none": ENV_NONE, "joint": ENV_JOINT, "wall": ENV_WALL}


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
def wall_force(px, py, vx, vy, Ke, De, wx, wy, nx, ny):
    """Force magnitude [N] of a wall through (wx, wy) with outward normal (nx, ny) on the point.

    Returns ``(F, penetration)``; F > 0 pushes the point out along the normal.
    """
    d = -((px - wx) * nx + (py - wy) * ny)
    if d <= 0.0:
        return 0.0, d
    dd = -(vx * nx + vy * ny)
    return Ke * d + De * dd, d


@jit_hot_inline
def environment_torque_kernel(
    kind, joint, side, q_c, wall, length, sn, cn, q, dq, Ke, De, tau_ext, Jw
):
    """Fill ``tau_ext`` (N,) with the torque the arm exerts on the environment [Nm].

    ``kind`` is ENV_NONE, ENV_JOINT (contact of joint ``joint`` at ``q_c`` on
    ``side``) or ENV_WALL (``wall`` = point x, y and outward normal x, y of the
    plane; ``length`` the link lengths; ``sn``, ``cn`` the sines and cosines
    of the link angles from :func:`~tendonarm.model.arm.link_angles`, read
    only by the wall); ``Jw`` (2, N) is scratch. The plant and the
    controller's compensation share this one model.
    """
    N = q.shape[0]
    for j in range(N):
        tau_ext[j] = 0.0
    if kind == ENV_JOINT:
        tau_ext[joint] = joint_contact_torque(q[joint], dq[joint], Ke, De, q_c, side)
    elif kind == ENV_WALL:
        px = 0.0
        py = 0.0
        for i in range(N):
            px += length[i] * cn[i]
            py += length[i] * sn[i]
        end_point_jacobian_sc(sn, cn, length, Jw)
        vx = 0.0
        vy = 0.0
        for i in range(N):
            vx += Jw[0, i] * dq[i]
            vy += Jw[1, i] * dq[i]
        F, _ = wall_force(px, py, vx, vy, Ke, De, wall[0], wall[1], wall[2], wall[3])
        if F != 0.0:
            # the wall pushes the arm with F n; the arm pushes the wall with -F n
            for i in range(N):
                tau_ext[i] = -(Jw[0, i] * wall[2] + Jw[1, i] * wall[3]) * F


def environment_torque(
    env: EnvironmentParams, arm: ArmParams, q, dq, t: float = 0.0
) -> np.ndarray:
    """``tau_ext`` (N,) [Nm] the arm exerts on the environment at ``(q, dq)`` and time ``t``."""
    q = np.asarray(q, dtype=np.float64)
    dq = np.asarray(dq, dtype=np.float64)
    Ke, De = env.parameters_at(t)
    out = np.zeros(q.size)
    if env.kind == "joint":
        j = env.joint
        out[j] = joint_contact_torque(q[j], dq[j], Ke, De, env.q_c, float(env.side))
    elif env.kind == "wall":
        p = end_point(arm, q)
        J = end_point_jacobian(arm, q)
        v = J @ dq
        F, _ = wall_force(p[0], p[1], v[0], v[1], Ke, De, *env.wall_point, *env.wall_normal)
        # the wall pushes the arm with F n; the arm pushes the wall with -F n
        out = -(J.T @ (F * np.asarray(env.wall_normal)))
    return out
