"""The plant as one compiled ODE: arm, tendons, hysteretic springs, motors, environment.

State vector ``x`` (length ``2N + 3M + 1``, plus 2 with a movable object)::

    x = [q (N), dq (N), theta_m (M), dtheta_m (M), h (M), (s, v), W]

``h`` is each spring's hysteretic force [N], ``s`` and ``v`` the movable
object's displacement along ``-n`` [m] and its velocity [m/s] (environment
kind ``"object"`` only), and ``W`` the work done on the mechanical system
(arm, motors and object) by every non-conservative force (motor torques,
viscous friction, the contact, the object's damping and the hysteresis) [J],
integrated alongside the
state so that ``E_mech(t) - W(t)`` is constant up to integration error: the
power balance, checked in the tests.

Everything here is plain numeric Python compiled by numba; the parameters
come in a :class:`PlantArrays` named tuple of arrays.
"""

from __future__ import annotations

import numpy as np

from tendonarm import _layout
from tendonarm._jit import jit, jit_hot, jit_hot_inline
from tendonarm._libm import libm_exp
from tendonarm.control.force import plant_model
from tendonarm.model.arm import (
    link_angles,
    mass_matrix_n,
    mass_matrix_sc,
    potential_energy_sc,
    rnea_n,
    rnea_sc,
)
from tendonarm.model.environment import (
    ENV_KIND_CODES,
    ENV_OBJECT,
    environment_torque_kernel,
    object_acceleration,
)
from tendonarm.model.params import SystemParams, as_array
from tendonarm.model.spring import (
    hysteresis_hmax,
    hysteresis_rate_hmax,
    sat_taut_force_energy,
)

__all__ = [
    "PLANT_CHANNELS",
    "PLANT_DESCRIPTIONS",
    "PlantArrays",
    "mechanical_energy",
    "new_workspace",
    "plant_arrays",
    "plant_derivative",
    "rk4_step",
]

# rows of the scratch array W (shape (WS_ROWS, N)): 0-6 dynamics scratch, then these
WS_ZERO, WS_BIAS, WS_POWER, WS_SIN, WS_COS, WS_ENERGY, WS_FN = 7, 8, 9, 10, 11, 12, 13
WS_ROWS = 14


@jit
def new_workspace(N):
    """Scratch for :func:`plant_derivative` and :func:`rk4_step`, shape (WS_ROWS, N)."""
    return np.zeros((WS_ROWS, N))


# (name, size, unit) of the plant's logged channels, in column order; the kernels write
# group g at column P.o_<g> (see tendonarm._layout)
PLANT_CHANNELS = (
    ("q", "N", "rad"),
    ("dq", "N", "rad/s"),
    ("q_meas", "N", "rad"),
    ("theta_m", "M", "rad"),
    ("dtheta_m", "M", "rad/s"),
    ("theta_m_meas", "M", "rad"),
    ("f", "M", "N"),
    ("h", "M", "N"),
    ("tau_m", "M", "Nm"),
    ("tau_ext", "N", "Nm"),
    ("tau_ext_meas", "N", "Nm"),
    ("Ke", "1", "env"),
    ("De", "1", "env"),
    ("energy", "1", "J"),
    ("work", "1", "J"),
    ("F_n", "1", "N"),
    ("F_n_meas", "1", "N"),
    ("object_s", "1", "m"),
)
#: What a plant channel holds, where its name and unit do not say it (written into log.json).
PLANT_DESCRIPTIONS = {
    "F_n": "true normal contact force of a task-space contact (wall or object)",
    "F_n_meas": "the force sensor's normal contact force: F_n plus sensors.force_noise_std",
    "object_s": "the movable object's displacement along -n (environment kind object)",
}

_PLANT_FIELDS = (
    "N M mass length com inertia friction g Jj r Jm Dm tau_limit a1 a2 a3 "
    "hyst_width hyst_ratio hyst_rate env_kind env_joint env_side env_q_c "
    "wall "  # (4,): point x, y, normal x, y
    "env_table "  # (K, 3): time, Ke, De
    "obj_mass obj_damping"  # the movable object (ENV_OBJECT): [kg], to ground [N s/m]
).split()

#: The plant's parameters as arrays for the compiled kernels (see SystemParams), then
#: ``o_<channel>``, the first log column of each group of :data:`PLANT_CHANNELS`.
PlantArrays = _layout.arrays_type(
    "PlantArrays",
    (*_PLANT_FIELDS, *(f"o_{name}" for name, _, _ in PLANT_CHANNELS)),
    __name__,
    "The plant's parameters as arrays for the compiled kernels (see SystemParams).",
)


def plant_arrays(p: SystemParams) -> PlantArrays:
    """Pack a ``SystemParams`` plant for the kernels (off the nominal by ``p.plant_error``)."""
    p = plant_model(p)
    hyst = p.hysteresis
    width = as_array(hyst.width) if hyst.enabled else np.zeros(p.n_tendons)
    env = p.environment
    return PlantArrays(
        N=p.n_joints,
        M=p.n_tendons,
        mass=as_array(p.arm.mass),
        length=as_array(p.arm.length),
        com=as_array(p.arm.com),
        inertia=as_array(p.arm.inertia),
        friction=as_array(p.arm.friction),
        g=p.arm.g if p.arm.gravity else 0.0,
        Jj=np.ascontiguousarray(p.Jj_array),
        r=as_array(p.motor.radius),
        Jm=as_array(p.motor.inertia),
        Dm=as_array(p.motor.damping),
        tau_limit=float(p.motor.torque_limit),
        a1=as_array(p.plant_spring.a1),
        a2=as_array(p.plant_spring.a2),
        a3=as_array(p.plant_spring.a3),
        hyst_width=width,
        hyst_ratio=float(hyst.ratio),
        hyst_rate=float(hyst.rate),
        env_kind=ENV_KIND_CODES[env.kind],
        env_joint=int(env.joint),
        env_side=float(env.side),
        env_q_c=float(env.q_c),
        wall=np.array([*env.wall_point, *env.wall_normal], dtype=np.float64),
        env_table=np.ascontiguousarray(env.schedule()),
        obj_mass=float(env.object_mass),
        obj_damping=float(env.object_damping),
        **{
            f"o_{k}": v
            for k, v in _layout.offsets(
                PLANT_CHANNELS, _layout.sizes_of(p.n_joints, p.n_tendons)
            ).items()
        },
    )


@jit_hot_inline
def solve_2(A, b, out):
    """:func:`solve_small` for two unknowns, written out (the loop's operations in its order)."""
    m = A[1, 0] / A[0, 0]
    A[1, 1] -= m * A[0, 1]
    out1 = (b[1] - m * b[0]) / A[1, 1]
    out[0] = (b[0] - A[0, 1] * out1) / A[0, 0]
    out[1] = out1


@jit_hot
def solve_small(A, b, out):
    """Solve ``A out = b`` for a small SPD system (Gaussian elimination; A is overwritten).

    One and two unknowns (every one- and two-link arm) take the same operations
    written out, in the same order, so the result is the loop's to the bit at a tenth
    of its cost.
    """
    n = b.shape[0]
    if n == 1:
        out[0] = b[0] / A[0, 0]
        return
    if n == 2:
        solve_2(A, b, out)
        return
    for i in range(n):
        out[i] = b[i]
    for k in range(n):
        piv = A[k, k]
        for i in range(k + 1, n):
            m = A[i, k] / piv
            for j in range(k, n):
                A[i, j] -= m * A[k, j]
            out[i] -= m * out[k]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for j in range(i + 1, n):
            s -= A[i, j] * out[j]
        out[i] = s / A[i, i]


@jit_hot_inline
def plant_derivative(P, x, tau_m, Ke, De, dx, f, tau_ext, Mq, Jw, rhs, ddq, W, energy_out=True):
    """``dx = F(x)`` for held motor torques ``tau_m`` (M,) and environment ``(Ke, De)``.

    ``f`` (M,) receives the spring tensions and ``tau_ext`` (N,) the
    environment torque at ``x``; ``Mq``, ``Jw``, ``rhs``, ``ddq`` and ``W``
    (:func:`new_workspace`, its zero row kept zero) are scratch, so that the
    hot loop allocates nothing; ``W[WS_ENERGY, 0]`` receives the mechanical
    energy at ``x`` (:func:`mechanical_energy`) [J] when ``energy_out`` (the
    RK4 stages pass False: only the control instant's energy is logged), and
    ``W[WS_FN, 0]`` the normal contact force of a task-space contact [N].
    """
    N = P.N
    M = P.M
    n = x.shape[0]
    q = x[0:N]
    dq = x[N : 2 * N]
    power = 0.0
    energy = 0.0  # mechanical energy at x, for the log (see mechanical_energy)
    # The springs in three passes over the tendons, each libm call (two per spring) at
    # the end of a pass's body with every float it needs afterwards stored, so that
    # nothing is spilled around the call: the same operations in the same order as
    # one pass (issue 22). Until the last pass, f and the motors' three rows of dx
    # hold the passes' intermediates.
    th_x = x[2 * N : 2 * N + M]
    dth_x = x[2 * N + M : 2 * N + 2 * M]
    h_x = x[2 * N + 2 * M : 2 * N + 3 * M]
    dth_dx = dx[2 * N : 2 * N + M]  # exp(a2 l), then f_b; last dth
    ddth_dx = dx[2 * N + M : 2 * N + 2 * M]  # the hysteresis's exp; last ddth
    dh_dx = dx[2 * N + 2 * M : 2 * N + 3 * M]  # dl; last dh
    for i in range(M):
        l = P.r[i] * th_x[i]
        dl = P.r[i] * dth_x[i]
        for j in range(N):
            l += P.Jj[i, j] * q[j]
            dl += P.Jj[i, j] * dq[j]
        f[i] = l
        dh_dx[i] = dl
        if not l <= 0.0:  # (as sat_force_energy decides)
            dth_dx[i] = libm_exp(P.a2[i] * l)
    for i in range(M):
        l = f[i]
        fb = 0.0
        eb = 0.0
        if not l <= 0.0:
            fb, eb = sat_taut_force_energy(dth_dx[i], l, P.a1[i], P.a2[i], P.a3[i])
        if energy_out:
            dth = dth_x[i]
            energy += eb + 0.5 * P.Jm[i] * dth * dth
        fi = 0.0
        if l > 0.0:
            fi = fb + h_x[i]
            if fi < 0.0:
                fi = 0.0
        f[i] = fi
        dth_dx[i] = fb
        width = P.hyst_width[i]
        if not width <= 0.0:
            ddth_dx[i] = libm_exp(-2.0 * P.hyst_ratio * fb / width)
    for i in range(M):
        dth = dth_x[i]
        dl = dh_dx[i]
        fb = dth_dx[i]
        fi = f[i]
        width = P.hyst_width[i]
        dh = 0.0
        if not width <= 0.0:
            dh = hysteresis_rate_hmax(hysteresis_hmax(ddth_dx[i], width), dl, h_x[i], P.hyst_rate)
        dh_dx[i] = dh
        # motors (the held command is already saturated)
        dth_dx[i] = dth
        ddth_dx[i] = (tau_m[i] - P.Dm[i] * dth - P.r[i] * fi) / P.Jm[i]
        power += -P.Dm[i] * dth * dth + (fb - fi) * dl
    # one sine and cosine per link, shared by the wall, the bias forces and M(q)
    sn = W[WS_SIN]
    cn = W[WS_COS]
    link_angles(q, sn, cn)
    s_obj = 0.0
    v_obj = 0.0
    if P.env_kind == ENV_OBJECT:
        s_obj = x[2 * N + 3 * M]
        v_obj = x[2 * N + 3 * M + 1]
    F_n = environment_torque_kernel(
        P.env_kind,
        P.env_joint,
        P.env_side,
        P.env_q_c,
        P.wall,
        P.length,
        sn,
        cn,
        q,
        dq,
        Ke,
        De,
        tau_ext,
        Jw,
        s_obj,
        v_obj,
    )
    W[WS_FN, 0] = F_n
    if P.env_kind == ENV_OBJECT:
        # the arm pushes the object with F_n along -n; its energy and its damping's power
        dx[2 * N + 3 * M] = v_obj
        dx[2 * N + 3 * M + 1] = object_acceleration(F_n, v_obj, P.obj_mass, P.obj_damping)
        if energy_out:
            energy += 0.5 * P.obj_mass * v_obj * v_obj
        power += F_n * v_obj - P.obj_damping * v_obj * v_obj
    bias = W[WS_BIAS]
    if N == 2:
        # two links inline the arm's kernels at their constant size: no call passing
        # ~20 arrays on the stack (issue 22); the same operations
        rnea_n(sn, cn, dq, W[WS_ZERO], P.mass, P.length, P.com, P.inertia, P.g, W, bias, 2)
        mass_matrix_n(sn, cn, P.mass, P.length, P.com, P.inertia, Mq, W, 2)
    else:
        rnea_sc(sn, cn, dq, W[WS_ZERO], P.mass, P.length, P.com, P.inertia, P.g, W, bias)
        mass_matrix_sc(sn, cn, P.mass, P.length, P.com, P.inertia, Mq, W)
    if energy_out:
        for a in range(N):
            for b in range(N):
                energy += 0.5 * dq[a] * Mq[a, b] * dq[b]
        W[WS_ENERGY, 0] = energy + potential_energy_sc(sn, P.mass, P.length, P.com, P.g)
    for j in range(N):
        tj = 0.0
        for i in range(M):
            tj -= P.Jj[i, j] * f[i]  # (4.2) tau_j = -Jj^T f
        rhs[j] = tj - tau_ext[j] - bias[j] - P.friction[j] * dq[j]
        power -= P.friction[j] * dq[j] * dq[j] + tau_ext[j] * dq[j]
    if N == 2:
        solve_2(Mq, rhs, ddq)
    else:
        solve_small(Mq, rhs, ddq)
    for j in range(N):
        dx[j] = dq[j]
        dx[N + j] = ddq[j]
    # the motors' power last, so that set_motor_torque can redo it exactly
    W[WS_POWER, 0] = power
    dx[n - 1] = power + motor_power(P, x, tau_m)


@jit_hot_inline
def motor_power(P, x, tau_m):
    """Power of the motor torques ``sum tau_m dtheta_m`` [W]."""
    N = P.N
    M = P.M
    p = 0.0
    for i in range(M):
        p += tau_m[i] * x[2 * N + M + i]
    return p


@jit_hot_inline
def set_motor_torque(P, x, tau_m, dx, f, W):
    """Redo the torque-dependent entries of ``dx = F(x)`` for new motor torques.

    ``dx``, ``f`` and ``W`` come from :func:`plant_derivative` at the same
    ``x``; the result equals a fresh evaluation bit for bit, at a fraction of
    the cost (only the motor accelerations and the motor power depend on
    ``tau_m``).
    """
    N = P.N
    M = P.M
    for i in range(M):
        dth = x[2 * N + M + i]
        dx[2 * N + M + i] = (tau_m[i] - P.Dm[i] * dth - P.r[i] * f[i]) / P.Jm[i]
    dx[x.shape[0] - 1] = W[WS_POWER, 0] + motor_power(P, x, tau_m)


@jit_hot
def rk4_step(
    P, x, tau_m, Ke, De, dt, k1, k2, k3, k4, xt, f, tau_ext, Mq, Jw, rhs, ddq, W, have_k1
):
    """One classical Runge-Kutta step of length ``dt`` [s], in place on ``x``.

    With ``have_k1`` the caller already holds ``k1 = F(x)`` (the loop evaluates
    it at each control instant for the measurements), saving one evaluation.
    The four stages run in one loop around one :func:`plant_derivative`, so that
    the derivative is compiled once here, not four times (the arithmetic, and so
    every result, is that of the stages written out).
    """
    n = x.shape[0]
    for stage in range(4):
        src = x if stage == 0 else xt
        if stage == 0:
            dst = k1
        elif stage == 1:
            dst = k2
        elif stage == 2:
            dst = k3
        else:
            dst = k4
        if stage > 0 or not have_k1:
            plant_derivative(P, src, tau_m, Ke, De, dst, f, tau_ext, Mq, Jw, rhs, ddq, W, False)
        if stage < 3:
            h = dt if stage == 2 else 0.5 * dt
            for i in range(n):
                xt[i] = x[i] + h * dst[i]
    for i in range(n):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def mechanical_energy(P: PlantArrays, x: np.ndarray) -> float:
    """Mechanical energy of state ``x`` [J] (hysteretic force excluded: it is not a potential)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    N, M = P.N, P.M
    W = new_workspace(N)
    # the energy is a by-product of the derivative (it depends on neither torque nor Ke, De)
    plant_derivative(
        P, x, np.zeros(M), 0.0, 0.0, np.empty_like(x), np.empty(M), np.empty(N),
        np.empty((N, N)), np.empty((2, N)), np.empty(N), np.empty(N), W,
    )  # fmt: skip
    return float(W[WS_ENERGY, 0])
