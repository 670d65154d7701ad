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

from tendonarm import _layout
from tendonarm._jit import call_at, jit_hot, jit_hot_inline
from tendonarm.control.stack import controller_step
from tendonarm.model.environment import ENV_OBJECT, lookup_parameters
from tendonarm.model.sensors import quantize_scalar
from tendonarm.sim.plant import (
    PLANT_CHANNELS,
    WS_ENERGY,
    WS_FN,
    WS_ROWS,
    plant_derivative,
    rk4_step,
    set_motor_torque,
)

__all__ = [
    "CHUNK_FIELDS",
    "PLANT_BUFFERS",
    "PLANT_CHANNELS",
    "STATUS_UNBOUND",
    "LoopChunk",
    "PlantBuffers",
    "loop_chunk",
    "plant_buffers",
    "run_loop",
]

#: ``IO.status[0]`` of a closed loop given controller buffers without the step's address
STATUS_UNBOUND = -2

# rows of the plant's vector scratch V: k1-k4, xt, f, tau_ext, rhs, ddq, q_m, th_m,
# tau_m, tau_ext_m, F_n_m (the force sensor's normal force, one entry)
N_VECTORS = 14


# the vectors of plant_vectors, by index
K1, K2, K3, K4, XT, F, TAU_EXT, RHS, DDQ, Q_M, TH_M, TAU_M, TAU_EXT_M, F_N_M = range(N_VECTORS)

#: The plant side of the closed loop, the fields of :data:`PlantBuffers`: (name, shape,
#: what). Shapes are in the size keys of :func:`plant_buffers` (``n`` the state length,
#: ``w = max(n, M, N)``); a shape ``()`` is a setting of the run, not an array.
PLANT_BUFFERS = (
    ("x", ("n",), "the plant state (sim.simulator.state_names), advanced in place"),
    ("V", ("vectors", "w"), "the period's vectors, rows K1 .. F_N_M (plant_vectors)"),
    ("Mq", ("N", "N"), "the mass matrix M(q), scratch"),
    ("Jw", ("2", "N"), "the end point's Jacobian, scratch"),
    ("W", ("ws", "N"), "the dynamics' scratch, rows WS_* (sim.plant)"),
    ("n_sub", (), "RK4 steps per control period"),
    ("dt", (), "RK4 step T / n_sub [s]"),
    ("joint_step", (), "joint encoder resolution [rad] (0: ideal)"),
    ("motor_step", (), "motor encoder resolution [rad] (0: ideal)"),
)

#: The plant's state, scratch and settings, one bundle for the compiled kernels.
PlantBuffers = _layout.bundle_type(
    "PlantBuffers",
    PLANT_BUFFERS,
    __name__,
    "The plant's state x, its scratch and the run's integration and encoder settings "
    "(see PLANT_BUFFERS).",
)

#: What one call of :func:`run_loop` reads and writes, the fields of :data:`LoopChunk`:
#: (name, shape, what), rows from the chunk's first period.
CHUNK_FIELDS = (
    ("tau_ol", "(rows, M) or (1, M)", "open-loop motor torques [Nm]"),
    ("noise", "(rows, 2N + 1 + M)", "sensor noise, see model.sensors.sensor_noise"),
    ("excite", "(rows, N)", "excitation added to the joint torque command [Nm]"),
    ("plog", "(rows, n_plant)", "receives the plant's log rows (PLANT_CHANNELS)"),
    ("clog", "(rows, n_controller)", "receives the controller's log rows"),
    ("status", "(3,) int64", "receives k_fail, i_fail, n_infeasible"),
    ("open_loop", "int", "1: apply tau_ol instead of the controller"),
)

#: The inputs and logs of one chunk of periods, one bundle for :func:`run_loop`.
LoopChunk = _layout.bundle_type(
    "LoopChunk",
    CHUNK_FIELDS,
    __name__,
    "The inputs, logs and status of one chunk of control periods (see CHUNK_FIELDS).",
)


def plant_buffers(p, x: np.ndarray) -> PlantBuffers:
    """The plant side of a run of ``p`` from state ``x`` (used, not copied).

    Parameters
    ----------
    p : SystemParams
        The run (sizes, control period, substeps, encoder resolutions).
    x : ndarray, shape (2N + 3M + 1,), 2 more with a movable object
        The initial state, advanced in place by the kernels.

    Returns
    -------
    PlantBuffers
        ``x`` and zeroed scratch, shaped as :data:`PLANT_BUFFERS` declares.
    """
    N, M, n = p.n_joints, p.n_tendons, x.shape[0]
    sizes = {"n": n, "w": max(n, M, N), "vectors": N_VECTORS, "ws": WS_ROWS, "N": N, "M": M}
    arrays = {
        name: np.zeros(tuple(_layout.group_size(k, sizes) for k in shape))
        for name, shape, _ in PLANT_BUFFERS[1:]
        if shape
    }
    s = p.sensors
    return PlantBuffers(
        x=x, **arrays, n_sub=int(p.substeps), dt=p.controller.T / p.substeps,
        joint_step=float(s.joint_encoder_step), motor_step=float(s.motor_encoder_step),
    )  # fmt: skip


def loop_chunk(tau_ol, noise, excite, plog, clog, status, open_loop: int) -> LoopChunk:
    """One chunk's :data:`LoopChunk` (the arrays as given: views into a run's arrays).

    Parameters
    ----------
    tau_ol : ndarray, shape (rows, M) or (1, M)
        Open-loop motor torques [Nm].
    noise : ndarray, shape (rows, 2N + 1 + M)
        Sensor noise rows (see ``sensor_noise``): the force sensor's torque [Nm] (N
        columns), its normal force [N] (1), the joint encoders' [rad] (N), the
        motor encoders' [rad] (M; rows of 2N + 1 read the motor encoders without
        noise).
    excite : ndarray, shape (rows, N)
        Excitation of the joint torque command [Nm].
    plog, clog : ndarray, shape (rows, n_plant), (rows, n_controller)
        Receive the log rows.
    status : ndarray of int64, shape (3,)
        Receives ``[k_fail, i_fail, n_infeasible]`` (see :func:`run_loop`).
    open_loop : int
        1: apply ``tau_ol`` instead of the controller.

    Returns
    -------
    LoopChunk
    """
    return LoopChunk(tau_ol, noise, excite, plog, clog, status, int(open_loop))


@jit_hot_inline
def plant_vectors(P, B):
    """The rows of ``B.V`` as the period's vectors, made once (a tuple, indexed by K1 .. F_N_M).

    k1-k4, xt: RK4 stages and trial state (n,); f: tensions (M,); tau_ext,
    rhs, ddq (N,); q_m (N,), th_m (M,): the encoders; tau_m (M,): the held
    motor torques; tau_ext_m (N,): the force sensor; F_n_m (1,): its normal force.
    """
    N = P.N
    M = P.M
    V = B.V
    n = B.x.shape[0]
    return (V[0, :n], V[1, :n], V[2, :n], V[3, :n], V[4, :n], V[5, :M], V[6, :N], V[7, :N],
            V[8, :N], V[9, :N], V[10, :M], V[11, :M], V[12, :N], V[13, :1])  # fmt: skip


@jit_hot
def sample_plant(P, B, t, noise_row, vec):
    """The plant at ``t`` under the torque ``vec[TAU_M]`` still held, and what its sensors read.

    Called, not inlined into the loop, as :func:`~tendonarm.control.stack.controller_step`
    (its plant derivative is then compiled once more, not inside ``run_loop_core``).

    One derivative evaluation at ``B.x`` fills ``vec`` (:func:`plant_vectors`):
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
    x = B.x
    W = B.W
    tau_ext = vec[TAU_EXT]
    q_m = vec[Q_M]
    th_m = vec[TH_M]
    tau_ext_m = vec[TAU_EXT_M]
    Ke, De = lookup_parameters(P.env_table, t)
    plant_derivative(
        P, x, vec[TAU_M], Ke, De, vec[K1], vec[F], tau_ext, B.Mq, B.Jw, vec[RHS], vec[DDQ], W
    )
    for j in range(N):
        q_m[j] = quantize_scalar(x[j] + noise_row[N + 1 + j], B.joint_step)
        tau_ext_m[j] = tau_ext[j] + noise_row[j]
    vec[F_N_M][0] = W[WS_FN, 0] + noise_row[N]
    # the motor encoders' noise: the row's last M entries (rows of 2N + 1 have none)
    has_motor_noise = noise_row.shape[0] >= 2 * N + 1 + M
    for i in range(M):
        e = noise_row[2 * N + 1 + i] if has_motor_noise else 0.0
        th_m[i] = quantize_scalar(x[2 * N + i] + e, B.motor_step)
    return Ke, De


@jit_hot_inline
def log_plant_row(P, B, vec, Ke, De, row):
    """Write the plant channels of this period into ``row`` (after :func:`sample_plant`)."""
    N = P.N
    M = P.M
    x = B.x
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
    row[P.o_energy] = B.W[WS_ENERGY, 0]  # from the evaluation of sample_plant
    row[P.o_work] = x[x.shape[0] - 1]
    row[P.o_F_n] = B.W[WS_FN, 0]
    row[P.o_F_n_meas] = vec[F_N_M][0]
    row[P.o_object_s] = x[2 * N + 3 * M] if P.env_kind == ENV_OBJECT else 0.0


@jit_hot_inline
def advance_plant(P, B, Ke, De, vec):
    """Hold ``vec[TAU_M]`` over one period: ``B.n_sub`` RK4 steps of ``B.dt`` (``B.x`` in place).

    ``vec[K1]`` holds ``k1 = F(x)`` from :func:`sample_plant` under the
    previous torque; its torque-dependent part is redone first. Returns the
    index of the first non-finite state entry afterwards, or -1.
    """
    x = B.x
    W = B.W
    tau_m = vec[TAU_M]
    k1 = vec[K1]
    f = vec[F]
    set_motor_torque(P, x, tau_m, k1, f, W)
    for s in range(B.n_sub):
        rk4_step(
            P, x, tau_m, Ke, De, B.dt, k1, vec[K2], vec[K3], vec[K4], vec[XT], f, vec[TAU_EXT],
            B.Mq, B.Jw, vec[RHS], vec[DDQ], W, s == 0,
        )  # fmt: skip
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return i
    return -1


@jit_hot
def run_loop(P, C, B, Z, IO, k0, n_steps):
    """Run ``n_steps`` control periods from the state ``B.x`` (updated in place).

    Each period: :func:`sample_plant`, the controller (or the open-loop
    torque), :func:`log_plant_row`, :func:`advance_plant` (what
    :class:`~tendonarm.sim.steppable.Plant` runs too). Compiled without
    numba's runtime: it allocates nothing and returns nothing, the result goes
    into ``IO.status``.

    Parameters
    ----------
    P : PlantArrays
    C : ControllerArrays
    B : PlantBuffers
        The plant's state, scratch and settings (:func:`plant_buffers`).
    Z : ControllerBuffers
        The controller's filter states, memory and scratch (from ``controller_init``).
    IO : LoopChunk
        This chunk's inputs (rows from period ``k0``) and logs, filled row by row
        (:func:`loop_chunk`).
    k0 : int
        Index of the first period (time ``k0 T``), so that a run can be split in chunks.
    n_steps : int
        Control periods.

    Returns
    -------
    None
        ``IO.status`` (3,) receives ``[k_fail, i_fail, n_infeasible]``: the step
        after which the state became non-finite and the index of the first bad
        state entry (-1, -1 if the run completed), and the number of infeasible
        tension commands; ``[STATUS_UNBOUND, -1, -1]`` and nothing run for a
        closed loop whose ``Z`` does not hold the step's address (``Z.step`` 0:
        ``controller_buffers(..., bind=False)``).
    """
    M = P.M
    T = C.T
    vec = plant_vectors(P, B)
    tau_m = vec[TAU_M]
    status = IO.status
    tau_ol = IO.tau_ol
    for i in range(3):
        status[i] = -1
    if IO.open_loop != 1 and Z.step == 0:
        status[0] = STATUS_UNBOUND  # buffers of controller_buffers(..., bind=False)
        return
    for i in range(M):
        tau_m[i] = 0.0
    n_infeasible = 0
    for k in range(n_steps):
        t = (k0 + k) * T
        Ke, De = sample_plant(P, B, t, IO.noise[k], vec)
        if IO.open_loop == 1:
            kk = k if tau_ol.shape[0] > 1 else 0
            for i in range(M):
                u = tau_ol[kk, i]
                tau_m[i] = min(max(u, -P.tau_limit), P.tau_limit)
        else:
            n_infeasible += call_at(
                controller_step, Z.step, C, Z, t, vec[Q_M], vec[TH_M], vec[TAU_EXT_M],
                vec[F_N_M][0], vec[F], IO.excite[k], tau_m, IO.clog[k],
            )  # fmt: skip
        log_plant_row(P, B, vec, Ke, De, IO.plog[k])
        bad = advance_plant(P, B, Ke, De, vec)
        if bad >= 0:
            status[0] = k
            status[1] = bad
            status[2] = n_infeasible
            return
    status[2] = n_infeasible
