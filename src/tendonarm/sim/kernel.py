"""The fixed-step closed loop, compiled: controller every T, plant integrated inside.

At each control instant ``t_k = k T`` the loop measures the plant (noisy,
quantised encoders, noisy force sensor), runs the controller (or takes an open-loop
torque), logs every channel, then holds the motor torques (zero-order hold)
while ``n_sub`` RK4 steps integrate the plant over the period. It stops at
the first non-finite state and reports the step and the state index, so a
diverging run is caught within one control period.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit, jit_hot, jit_hot_inline
from tendonarm.control.stack import controller_step, new_scratch
from tendonarm.model.environment import ENV_OBJECT, lookup_parameters
from tendonarm.model.sensors import quantize_scalar
from tendonarm.sim.plant import (
    PLANT_CHANNELS,
    WS_ENERGY,
    WS_FN,
    new_workspace,
    plant_derivative,
    rk4_step,
    set_motor_torque,
)

__all__ = ["PLANT_CHANNELS", "run_loop", "run_loop_core"]

# rows of run_loop_core's vector scratch V: k1-k4, xt, f, tau_ext, rhs, ddq, q_m, th_m,
# tau_m, tau_ext_m, F_n_m (the force sensor's normal force, one entry)
N_VECTORS = 14


# the vectors of plant_vectors, by index
K1, K2, K3, K4, XT, F, TAU_EXT, RHS, DDQ, Q_M, TH_M, TAU_M, TAU_EXT_M, F_N_M = range(N_VECTORS)


@jit_hot_inline
def plant_vectors(P, x, V):
    """The rows of ``V`` as the period's vectors, made once (a tuple, indexed by K1 .. TAU_EXT_M).

    k1-k4, xt: RK4 stages and trial state (n,); f: tensions (M,); tau_ext,
    rhs, ddq (N,); q_m (N,), th_m (M,): the encoders; tau_m (M,): the held
    motor torques; tau_ext_m (N,): the force sensor; F_n_m (1,): its normal force.
    """
    N = P.N
    M = P.M
    n = x.shape[0]
    return (V[0, :n], V[1, :n], V[2, :n], V[3, :n], V[4, :n], V[5, :M], V[6, :N], V[7, :N],
            V[8, :N], V[9, :N], V[10, :M], V[11, :M], V[12, :N], V[13, :1])  # fmt: skip


@jit_hot_inline
def sample_plant(P, x, t, joint_step, motor_step, noise_row, vec, Mq, Jw, W):
    """The plant at ``t`` under the torque ``vec[TAU_M]`` still held, and what its sensors read.

    One derivative evaluation at ``x`` fills ``vec`` (:func:`plant_vectors`):
    ``k1 = F(x)``, the true tensions ``f``, the environment torque
    ``tau_ext``, the quantised encoders ``q_m``, ``th_m`` and the force
    sensor ``tau_ext_m = tau_ext + noise_row`` [Nm] and its normal force
    ``F_n_m`` [N] of a task-space contact; ``W[WS_ENERGY, 0]``
    the mechanical energy, ``W[WS_FN, 0]`` the true normal force. The encoders
    read ``x + noise_row[N + 1:]``, the joint encoders the next N entries and
    the motor encoders the last M (see ``sensor_noise``). Returns the
    environment ``(Ke, De)`` in force at ``t``.
    """
    N = P.N
    M = P.M
    tau_ext = vec[TAU_EXT]
    q_m = vec[Q_M]
    th_m = vec[TH_M]
    tau_ext_m = vec[TAU_EXT_M]
    Ke, De = lookup_parameters(P.env_table, t)
    plant_derivative(
        P, x, vec[TAU_M], Ke, De, vec[K1], vec[F], tau_ext, Mq, Jw, vec[RHS], vec[DDQ], W
    )
    for j in range(N):
        q_m[j] = quantize_scalar(x[j] + noise_row[N + 1 + j], joint_step)
        tau_ext_m[j] = tau_ext[j] + noise_row[j]
    vec[F_N_M][0] = W[WS_FN, 0] + noise_row[N]
    # the motor encoders' noise: the row's last M entries (rows of 2N + 1 have none)
    has_motor_noise = noise_row.shape[0] >= 2 * N + 1 + M
    for i in range(M):
        e = noise_row[2 * N + 1 + i] if has_motor_noise else 0.0
        th_m[i] = quantize_scalar(x[2 * N + i] + e, motor_step)
    return Ke, De


@jit_hot_inline
def log_plant_row(P, x, vec, W, Ke, De, row):
    """Write the plant channels of this period into ``row`` (after :func:`sample_plant`)."""
    N = P.N
    M = P.M
    f = vec[F]
    tau_ext = vec[TAU_EXT]
    q_m = vec[Q_M]
    th_m = vec[TH_M]
    tau_m = vec[TAU_M]
    tau_ext_m = vec[TAU_EXT_M]
    for j in range(N):
        row[P.o_q + j] = x[j]
        row[P.o_dq + j] = x[N + j]
        row[P.o_q_meas + j] = q_m[j]
        row[P.o_tau_ext + j] = tau_ext[j]
        row[P.o_tau_ext_meas + j] = tau_ext_m[j]
    for i in range(M):
        row[P.o_theta_m + i] = x[2 * N + i]
        row[P.o_dtheta_m + i] = x[2 * N + M + i]
        row[P.o_theta_m_meas + i] = th_m[i]
        row[P.o_f + i] = f[i]
        row[P.o_h + i] = x[2 * N + 2 * M + i]
        row[P.o_tau_m + i] = tau_m[i]
    row[P.o_Ke] = Ke
    row[P.o_De] = De
    row[P.o_energy] = W[WS_ENERGY, 0]  # from the evaluation of sample_plant
    row[P.o_work] = x[x.shape[0] - 1]
    row[P.o_F_n] = W[WS_FN, 0]
    row[P.o_F_n_meas] = vec[F_N_M][0]
    row[P.o_object_s] = x[2 * N + 3 * M] if P.env_kind == ENV_OBJECT else 0.0


@jit_hot_inline
def advance_plant(P, x, Ke, De, n_sub, dt, vec, Mq, Jw, W):
    """Hold ``vec[TAU_M]`` over one period: ``n_sub`` RK4 steps of ``dt`` from ``x`` (in place).

    ``vec[K1]`` holds ``k1 = F(x)`` from :func:`sample_plant` under the
    previous torque; its torque-dependent part is redone first. Returns the
    index of the first non-finite state entry afterwards, or -1.
    """
    tau_m = vec[TAU_M]
    k1 = vec[K1]
    f = vec[F]
    set_motor_torque(P, x, tau_m, k1, f, W)
    for s in range(n_sub):
        rk4_step(
            P, x, tau_m, Ke, De, dt, k1, vec[K2], vec[K3], vec[K4], vec[XT], f, vec[TAU_EXT],
            Mq, Jw, vec[RHS], vec[DDQ], W, s == 0,
        )  # fmt: skip
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return i
    return -1


@jit_hot
def run_loop_core(
    V,
    Mq,
    Jw,
    W,
    cw,
    status,
    P,
    C,
    x,
    k0,
    n_steps,
    n_sub,
    joint_step,
    motor_step,
    open_loop,
    tau_ol,
    noise,
    excite,
    z,
    cs,
    plog,
    clog,
):
    """:func:`run_loop` on scratch it is given (no allocation, no reference counting).

    ``V`` (N_VECTORS, max(n, M, N)) holds the vectors, ``Mq``, ``Jw``, ``W``,
    ``cw`` the matrices (W and cw zero); the other parameters are
    :func:`run_loop`'s. The result goes into ``status`` (3,), as run_loop
    returns it: a kernel without reference counting must not return an
    array, its caller would free it. Each period: :func:`sample_plant`, the
    controller (or the open-loop torque), :func:`log_plant_row`,
    :func:`advance_plant` (what :class:`~tendonarm.sim.steppable.Plant` runs too).
    """
    M = P.M
    T = C.T
    dt = T / n_sub
    vec = plant_vectors(P, x, V)
    f = vec[F]
    q_m = vec[Q_M]
    th_m = vec[TH_M]
    tau_m = vec[TAU_M]
    tau_ext_m = vec[TAU_EXT_M]
    for i in range(3):
        status[i] = -1
    for i in range(M):
        tau_m[i] = 0.0
    n_infeasible = 0
    for k in range(n_steps):
        t = (k0 + k) * T
        Ke, De = sample_plant(P, x, t, joint_step, motor_step, noise[k], vec, Mq, Jw, W)
        if open_loop == 1:
            kk = k if tau_ol.shape[0] > 1 else 0
            for i in range(M):
                u = tau_ol[kk, i]
                tau_m[i] = min(max(u, -P.tau_limit), P.tau_limit)
        else:
            F_n_m = vec[F_N_M][0]
            n_infeasible += controller_step(
                C, t, q_m, th_m, tau_ext_m, F_n_m, f, excite[k], z, cs, tau_m, clog[k], cw
            )
        log_plant_row(P, x, vec, W, Ke, De, plog[k])
        bad = advance_plant(P, x, Ke, De, n_sub, dt, vec, Mq, Jw, W)
        if bad >= 0:
            status[0] = k
            status[1] = bad
            status[2] = n_infeasible
            return
    status[2] = n_infeasible


@jit
def run_loop(
    P,
    C,
    x,
    k0,
    n_steps,
    n_sub,
    joint_step,
    motor_step,
    open_loop,
    tau_ol,
    noise,
    excite,
    z,
    cs,
    plog,
    clog,
):
    """Run ``n_steps`` control periods from state ``x`` (updated in place).

    Parameters
    ----------
    P : PlantArrays
    C : ControllerArrays
    x : ndarray, shape (2N + 3M + 1,), 2 more with a movable object
    k0 : int
        Index of the first period (time ``k0 T``), so that a run can be split in chunks.
    n_steps, n_sub : int
        Control periods; RK4 steps per period.
    joint_step, motor_step : float
        Encoder resolutions [rad] (0: ideal).
    open_loop : int
        1: apply ``tau_ol[k]`` instead of the controller.
    tau_ol : ndarray, shape (n_steps, M) or (1, M)
    noise : ndarray, shape (n_steps, 2N + 1 + M)
        Sensor noise: the force sensor's converted to torque [Nm] (N
        columns), the same in newtons on the normal force ``F_n`` [N] (1),
        the joint encoders' [rad] (N), the motor encoders' [rad] (M; rows of
        2N + 1 read the motor encoders without noise); see ``sensor_noise``.
    excite : ndarray, shape (n_steps, N)
        Excitation added to the joint torque command [Nm].
    z, cs : ndarray
        Controller filter states and memory (from ``controller_init``).
    plog, clog : ndarray, shape (n_steps, n_plant), (n_steps, n_controller)
        Filled row by row.

    Returns
    -------
    status : ndarray of int64, shape (3,)
        ``[k_fail, i_fail, n_infeasible]``: the step after which the state
        became non-finite and the index of the first bad state entry (-1, -1
        if the run completed), and the number of infeasible tension commands.
    """
    N = P.N
    M = P.M
    n = x.shape[0]
    V = np.zeros((N_VECTORS, max(n, M, N)))
    Mq = np.zeros((N, N))
    Jw = np.zeros((2, N))
    W = new_workspace(N)
    cw = new_scratch(N, M)
    status = np.empty(3, dtype=np.int64)
    run_loop_core(
        V,
        Mq,
        Jw,
        W,
        cw,
        status,
        P,
        C,
        x,
        k0,
        n_steps,
        n_sub,
        joint_step,
        motor_step,
        open_loop,
        tau_ol,
        noise,
        excite,
        z,
        cs,
        plog,
        clog,
    )
    return status
