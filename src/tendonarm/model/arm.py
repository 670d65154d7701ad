"""Rigid-body dynamics of a planar serial arm of N revolute joints.

``M(q) ddq + h(q, dq) + g(q) + b dq = tau``  (4.5, Appendix A)

Joint i rotates link i about the z axis; the absolute angle of link i is
``phi_i = q_1 + ... + q_i``. Link i has mass ``m_i``, length ``L_i``, centre
of mass at ``lg_i`` along the link and inertia ``I_i`` about it. Gravity, when
on, acts along -y. For N = 2 these are the thesis's (A.10) with its errata
fixed: (A.3) reads ``x_g2 = l1 cos q1 + lg2 cos(q1 + q2)`` and (A.8)'s first
line has a plus sign.

The kernels (``*_kernel``) are numba-compiled and take plain arrays; the
wrappers take an :class:`~tendonarm.model.params.ArmParams`.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit, jit_hot, jit_hot_inline
from tendonarm.model.params import ArmParams, as_array

__all__ = [
    "bias_forces",
    "end_point",
    "end_point_jacobian",
    "gravity_torque",
    "inverse_dynamics",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
]


@jit_hot_inline
def link_angles(q, sn, cn):
    """Fill ``sn``, ``cn`` (N,) with sin and cos of the absolute link angles.

    ``phi_i = q_1 + ... + q_i``, summed in this order by every kernel below,
    so that the mass matrix, the bias forces and the end point share one
    evaluation of the sines and cosines per state (they are the arm's
    costliest arithmetic).
    """
    acc = 0.0
    for i in range(q.shape[0]):
        acc += q[i]
        sn[i] = math.sin(acc)
        cn[i] = math.cos(acc)


@jit
def new_link_angles(q):
    """:func:`link_angles` into new arrays: ``(sn, cn)``, each (N,)."""
    sn = np.empty(q.shape[0])
    cn = np.empty(q.shape[0])
    link_angles(q, sn, cn)
    return sn, cn


@jit_hot
def mass_matrix_sc(sn, cn, mass, length, com, inertia, out, W):
    """Fill ``out`` (N, N) with M(q) = sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i.

    ``sn``, ``cn`` (N,) come from :func:`link_angles`; ``W`` is scratch of at
    least 2 rows of N (no allocation in the hot loop). Two links run the same
    loops with a constant count, which LLVM unrolls: the same operations in the
    same order, a quarter of the instructions (421 -> 101 per call, issue 22); one
    link likewise (207 -> 48 per call).
    """
    n = sn.shape[0]
    if n == 2:
        mass_matrix_n(sn, cn, mass, length, com, inertia, out, W, 2)
    elif n == 1:
        mass_matrix_n(sn, cn, mass, length, com, inertia, out, W, 1)
    else:
        mass_matrix_n(sn, cn, mass, length, com, inertia, out, W, n)


@jit_hot_inline
def mass_matrix_n(sn, cn, mass, length, com, inertia, out, W, n):
    """:func:`mass_matrix_sc` for ``n`` links (a constant where the caller has one)."""
    for a in range(n):
        for b in range(n):
            out[a, b] = 0.0
    jx = W[0]
    jy = W[1]
    for i in range(n):
        # Jacobian of the centre of mass of link i, columns j <= i, summed from the tip
        sx = -com[i] * sn[i]
        sy = com[i] * cn[i]
        jx[i] = sx
        jy[i] = sy
        for j in range(i - 1, -1, -1):
            sx -= length[j] * sn[j]
            sy += length[j] * cn[j]
            jx[j] = sx
            jy[j] = sy
        for a in range(i + 1):
            for b in range(i + 1):
                out[a, b] += mass[i] * (jx[a] * jx[b] + jy[a] * jy[b]) + inertia[i]


@jit
def mass_matrix_kernel(q, mass, length, com, inertia, out):
    """Fill ``out`` (N, N) with M(q) from the joint angles (allocates its scratch)."""
    sn, cn = new_link_angles(q)
    mass_matrix_sc(sn, cn, mass, length, com, inertia, out, np.empty((2, q.shape[0])))


@jit_hot
def rnea_sc(sn, cn, dq, ddq, mass, length, com, inertia, g, W, tau):
    """Recursive Newton-Euler for the planar chain: ``tau = M ddq + h + g(q)`` (no friction).

    ``sn``, ``cn`` (N,) come from :func:`link_angles`; fills ``tau`` (N,);
    ``W`` is scratch of at least 3 rows of N.
    """
    rnea_n(sn, cn, dq, ddq, mass, length, com, inertia, g, W, tau, sn.shape[0])


@jit_hot_inline
def rnea_n(sn, cn, dq, ddq, mass, length, com, inertia, g, W, tau, n):
    """:func:`rnea_sc` for ``n`` links (a constant where the caller has one)."""
    al = W[0]
    acx = W[1]
    acy = W[2]
    s_w = 0.0
    s_al = 0.0
    # gravity as an upward acceleration of the base (the usual RNEA trick)
    ax = 0.0
    ay = g
    for i in range(n):
        s_w += dq[i]
        s_al += ddq[i]
        c = cn[i]
        s = sn[i]
        al[i] = s_al
        w2 = s_w * s_w
        acx[i] = ax - s_al * com[i] * s - w2 * com[i] * c
        acy[i] = ay + s_al * com[i] * c - w2 * com[i] * s
        ax = ax - s_al * length[i] * s - w2 * length[i] * c
        ay = ay + s_al * length[i] * c - w2 * length[i] * s
    fx = 0.0  # force that link i passes on to link i+1 (its reaction acts on link i)
    fy = 0.0
    nz = 0.0
    for i in range(n - 1, -1, -1):
        c = cn[i]
        s = sn[i]
        fcx = mass[i] * acx[i]
        fcy = mass[i] * acy[i]
        # torque about joint i: I alpha + r_c x m a_c + n_{i+1} + r_{i+1} x f_{i+1}
        nz = inertia[i] * al[i] + com[i] * (c * fcy - s * fcx) + nz + length[i] * (c * fy - s * fx)
        fx = fcx + fx
        fy = fcy + fy
        tau[i] = nz


@jit_hot
def rnea_work(q, dq, ddq, mass, length, com, inertia, g, W, tau):
    """:func:`rnea_sc` from the joint angles; ``W`` is scratch of at least 5 rows of N."""
    link_angles(q, W[3], W[4])
    rnea_sc(W[3], W[4], dq, ddq, mass, length, com, inertia, g, W, tau)


@jit
def rnea_kernel(q, dq, ddq, mass, length, com, inertia, g):
    """Recursive Newton-Euler (allocating version of :func:`rnea_work`); returns tau (N,)."""
    n = q.shape[0]
    tau = np.empty(n)
    rnea_work(q, dq, ddq, mass, length, com, inertia, g, np.empty((7, n)), tau)
    return tau


@jit
def end_point_kernel(q, length):
    """Cartesian position (2,) of the arm's end point [m]."""
    sn, cn = new_link_angles(q)
    out = np.zeros(2)
    for i in range(q.shape[0]):
        out[0] += length[i] * cn[i]
        out[1] += length[i] * sn[i]
    return out


@jit_hot
def end_point_jacobian_sc(sn, cn, length, out):
    """Fill ``out`` (2, N) with d(end point)/dq (4.4), from :func:`link_angles`.

    Two links run the loops with a constant count (see :func:`mass_matrix_sc`).
    """
    n = sn.shape[0]
    if n == 2:
        end_point_jacobian_n(sn, cn, length, out, 2)
    else:
        end_point_jacobian_n(sn, cn, length, out, n)


@jit_hot_inline
def end_point_jacobian_n(sn, cn, length, out, n):
    """:func:`end_point_jacobian_sc` for ``n`` links (a constant where the caller has one)."""
    for j in range(n):
        sx = 0.0
        sy = 0.0
        for k in range(j, n):
            sx -= length[k] * sn[k]
            sy += length[k] * cn[k]
        out[0, j] = sx
        out[1, j] = sy


@jit
def end_point_jacobian_kernel(q, length, out):
    """Fill ``out`` (2, N) with d(end point)/dq (4.4) from the joint angles."""
    sn, cn = new_link_angles(q)
    end_point_jacobian_sc(sn, cn, length, out)


@jit_hot
def potential_energy_sc(sn, mass, length, com, g):
    """Gravitational potential energy ``sum m_i g y_ci`` [J] from :func:`link_angles`' sines."""
    y = 0.0
    u = 0.0
    for i in range(sn.shape[0]):
        u += mass[i] * g * (y + com[i] * sn[i])
        y += length[i] * sn[i]
    return u


@jit
def potential_energy_kernel(q, mass, length, com, g):
    """Gravitational potential energy ``sum m_i g y_ci`` [J] from the joint angles."""
    sn, _ = new_link_angles(q)
    return potential_energy_sc(sn, mass, length, com, g)


def _arrays(arm: ArmParams):
    return (as_array(arm.mass), as_array(arm.length), as_array(arm.com), as_array(arm.inertia))


def _gravity(arm: ArmParams) -> float:
    return arm.g if arm.gravity else 0.0


def mass_matrix(arm: ArmParams, q) -> np.ndarray:
    """Inertia matrix M(q), shape (N, N) [kg m^2]; symmetric positive definite."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    out = np.empty((q.size, q.size))
    mass_matrix_kernel(q, *_arrays(arm), out)
    return out


def inverse_dynamics(arm: ArmParams, q, dq, ddq) -> np.ndarray:
    """``M(q) ddq + h(q, dq) + g(q) + b dq``, shape (N,) [Nm]."""
    q, dq, ddq = (np.ascontiguousarray(v, dtype=np.float64) for v in (q, dq, ddq))
    tau = rnea_kernel(q, dq, ddq, *_arrays(arm), _gravity(arm))
    return tau + as_array(arm.friction) * dq


def bias_forces(arm: ArmParams, q, dq) -> np.ndarray:
    """Centrifugal and Coriolis torques ``h(q, dq)`` (gravity excluded), shape (N,) [Nm]."""
    q, dq = (np.ascontiguousarray(v, dtype=np.float64) for v in (q, dq))
    return rnea_kernel(q, dq, np.zeros_like(q), *_arrays(arm), 0.0)


def gravity_torque(arm: ArmParams, q) -> np.ndarray:
    """Gravity torques ``g(q)``, shape (N,) [Nm] (zero when ``arm.gravity`` is off)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    z = np.zeros_like(q)
    return rnea_kernel(q, z, z, *_arrays(arm), _gravity(arm))


def kinetic_energy(arm: ArmParams, q, dq) -> float:
    """``dq^T M(q) dq / 2`` [J]."""
    dq = np.asarray(dq, dtype=np.float64)
    return 0.5 * float(dq @ mass_matrix(arm, q) @ dq)


def potential_energy(arm: ArmParams, q) -> float:
    """Gravitational potential energy [J] (zero when gravity is off)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    m, L, c, _ = _arrays(arm)
    return float(potential_energy_kernel(q, m, L, c, _gravity(arm)))


def end_point(arm: ArmParams, q) -> np.ndarray:
    """End-point position (2,) [m] (4.3)."""
    return end_point_kernel(np.ascontiguousarray(q, dtype=np.float64), as_array(arm.length))


def end_point_jacobian(arm: ArmParams, q) -> np.ndarray:
    """End-point Jacobian J(q), shape (2, N) [m/rad] (4.4)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    out = np.empty((2, q.size))
    end_point_jacobian_kernel(q, as_array(arm.length), out)
    return out
