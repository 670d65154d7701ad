"""The layered tendon controller as one compiled step (chapter 4, Figures 4.4 to 4.8).

Every control period T the step runs, top to bottom:

1. **Joint angle control** (4.4.3): the reference through its 4th-order
   pre-filter gives ``q^d``; ``tau_j^d = tau_ff(q^d) + C_P (q^d - q) +
   Mn diag(Mn)^-1 C_D (q^d - q) + tau_env_hat`` with the thesis's
   PD-with-filter per joint ``C_q = C_P + C_D = (Kp + Kd s) wc/(s + wc)``
   (gains from ``Mn_ii``) and the feed-forward of the arm dynamics (4.17).
   The matrix ``Mn diag(Mn)^-1`` (the identity for one joint) on the
   derivative part damps the arm's coupled modes as each joint's design
   assumes, despite the coupling inertia (``M12/M22 = 2.3`` for arm2x6):
   with the damping applied joint by joint, the thesis's gains and the 27 ms
   of the tension loop's G_F let the coupled arm oscillate at 5 Hz. The
   proportional part stays diagonal, so the static stiffness of the joint
   controller is the thesis's ``diag(Kp)``.
2. **Stiffness** (4.3.5): the commanded joint stiffness ``s_j^d`` through its
   4th-order pre-filter.
3. **Tension allocation** (4.14): ``f^d = pinv(J_a^T) [tau_j^d; s_j^d - H d]``
   moved along the null space of ``J_a^T`` into ``[f_min, f_max]`` and
   clipped where no feasible point exists (counted).
4. **Equivalent tension control** (4.4.1): the reaction-force observer
   (4.15) ``f_hat = G_L (tau_m - J_m s^2 theta - D_m s theta) / r_m``,
   realised without differentiating twice as ``G_L tau_m - G_L (J s^2 + D s)
   theta`` (both proper); the disturbance observer ``f_dis_hat = G_L f_a(l) -
   f_hat`` (the same G_L on both inputs so that their phases match); the
   inverse spring model ``l^d = f_a^-1(f^d + f_dis_hat)``; the pre-filter
   ``G_F G_m^-1`` so that l follows ``G_F l^d``, unit gain below 150 rad/s;
   ``theta_m^d = r_m^-1 (l^d - J_j q)``. Then (4.16)
   ``f = G_F f^d - (1 - G_L G_F) f_dis - G_L G_F n``.
5. **Motor angle control** (4.4.2): ``tau_m = (Kp + Kd s) wc/(s + wc)
   (theta^d - theta) + r_m f_hat`` with the thesis's triple-pole gains, then
   saturation. The closed loop ``G_m``
   (:func:`~tendonarm.control.spec.motor_loop_s`) has the triple
   pole at -mTC and a zero near -mTC/3, so it follows the joint-motion term
   ``-J_j q`` of theta^d without a first-order lag; the pre-filter is the
   exact ``G_F G_m^-1`` of that loop. (With the derivative on the measured
   angle instead, G_m = (mTC/(s + mTC))^3 and its 7.5 ms lag on ``-J_j q``
   acts on the joints as a damping ten times their friction.)

Against a task-space contact (a wall or an object) the step first runs the
interaction layer of :mod:`tendonarm.control.force`: the workspace
reaction-force observer (4.18) gives ``F_n_hat``, the on-line estimate
regresses the contact force on the end point's penetration, and with
``[force]`` the end-point reference goes ``F_ref / Ke_hat`` beyond the
surface (inverse kinematics into ``q^d``), the contact force of that
reference and the force integral taking the place of ``tau_env_hat``.

The thesis's 2nd-order ``DOBcut`` = 500 rad/s filter has no place in this
structure: the reaction-force observer already is the motor-side disturbance
observer (it sees every load torque, tension and friction error alike), so
it is not run; :mod:`tendonarm.control.spec` lists every filter that runs
(with its origin in the thesis), :mod:`tendonarm.control.thesis` every
filter of the thesis's set-up code.

All of it is plain numeric Python compiled by numba, called by the
simulator's loop and by :class:`~tendonarm.control.controller.Controller`;
its parameters, bank rows (``C.i_<role>``), memory slots (``C.m_<slot>``)
and log columns (``C.o_<channel>``) come from
:class:`~tendonarm.control.spec.ControllerSpec`.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm import _layout
from tendonarm._jit import jit, jit_hot, jit_hot_inline, native_address
from tendonarm.control.filters import filter_chain_init, filter_init, filter_step_n
from tendonarm.control.force import (
    contact_state,
    guarded_reference,
    joint_disturbance_observer,
    normal_force_from_torque,
    penetration,
    press_target,
    two_link_ik,
)
from tendonarm.control.spec import (
    CONTROLLER_CHANNELS,
    ENV_COMP_OFF,
    ENV_COMP_ONLINE,
    REF_SINE,
    REF_SQUARE,
    REF_STEP,
    ROLE_ORDERS,
    SCRATCH_ROWS,
    SCRATCH_ROWS_TOTAL,
    ControllerArrays,
    controller_arrays,
    controller_channels,
    memory_size,
)
from tendonarm.ident.recursive.changes import change_test_step
from tendonarm.ident.recursive.rls import WINDUP_SCHEMES
from tendonarm.ident.recursive.rls_kernels import rls2_step
from tendonarm.model.arm import end_point_jacobian_sc, link_angles, rnea_kernel, rnea_work
from tendonarm.model.environment import ENV_JOINT, ENV_WALL, environment_torque_kernel
from tendonarm.model.spring import sat_force, sat_inverse

__all__ = [
    "CONTROLLER_BUFFERS",
    "CONTROLLER_CHANNELS",
    "ControllerArrays",
    "ControllerBuffers",
    "controller_arrays",
    "controller_buffers",
    "controller_channels",
    "controller_init",
    "controller_step",
    "memory_size",
]

# rows of the step's scratch array, as laid out in control.spec.SCRATCH
CW_QD, CW_DQD, CW_DDQD, CW_DQH, CW_Y, CW_ENV, CW_UD, CW_FD, CW_TFF = (
    SCRATCH_ROWS[k]
    for k in ("q_ref", "dq_ref", "ddq_ref", "dq_hat", "y", "tau_env", "u_d", "f_ref", "tau_ff")
)
CW_SIN, CW_COS = (SCRATCH_ROWS[k] for k in ("sin", "cos"))
CW_ODD, CW_OD, CW_OTAU = (SCRATCH_ROWS[k] for k in ("obs_ddq", "obs_dq", "obs_tau"))
CW_ROWS = SCRATCH_ROWS_TOTAL
# each role's filter order (spec.ROLE_ORDERS, checked against the designs): a constant at
# every call of bank_step, so that numba keeps one branch of filter_step_n per call
O_QREF, O_QPD_P, O_QPD_D, O_VEL, O_SREF = (
    ROLE_ORDERS[k] for k in ("qref", "qpd_p", "qpd_d", "vel", "sref")
)
O_RFOB_TAU, O_RFOB_TH, O_DOB, O_PREF, O_MPD = (
    ROLE_ORDERS[k] for k in ("rfob_tau", "rfob_th", "dob", "pref", "mpd")
)
O_SVF_Q, O_SVF_DQ, O_SVF_TAU = (ROLE_ORDERS[k] for k in ("svf_q", "svf_dq", "svf_tau"))
O_FREF, O_SFIL, O_FTAU, O_WRFOB = (ROLE_ORDERS[k] for k in ("fref", "sfil", "ftau", "wrfob_dd"))
# the in-loop RLS: no bound on trace(P) (only the thesis's conditional updating, 6.12)
_RLS_NONE = WINDUP_SCHEMES.index("none")
_RLS_CONDITIONAL = WINDUP_SCHEMES.index("conditional")


@jit
def new_scratch(N, M):
    """Scratch for :func:`controller_step`, so that the step allocates nothing."""
    S = N * (N + 1) // 2
    return np.zeros((CW_ROWS, max(N + S, M, 2)))


#: The controller's run-time buffers, the fields of :data:`ControllerBuffers`:
#: (name, shape, what). The step reads and writes nothing else but its arguments.
CONTROLLER_BUFFERS = (
    ("z", "(n_filters, max_order)", "filter states, one row per filter of the bank"),
    ("cs", "(memory_size(N, M),)", "the step's memory, slots C.m_<slot> (spec.MEMORY)"),
    ("cw", "(CW_ROWS, max(N + S, M, 2))", "scratch rows CW_* (spec.SCRATCH)"),
    ("rw", "(5, N)", "the RNEA's scratch (feed-forward, observer), C-contiguous"),
    ("jw", "(2, N)", "the end point's Jacobian J(q), scratch, C-contiguous"),
    ("step", "()", "controller_step's machine code for these bundles (0: not bound)"),
)

#: The controller's filter states, memory and scratch, one bundle for the compiled step.
ControllerBuffers = _layout.bundle_type(
    "ControllerBuffers",
    CONTROLLER_BUFFERS,
    __name__,
    "The controller's filter states z, memory cs and scratch cw (see CONTROLLER_BUFFERS).",
)


def controller_buffers(C, z=None, cs=None, *, bind: bool = True) -> ControllerBuffers:
    """The buffers :func:`controller_step` runs on, for controller arrays ``C``.

    Parameters
    ----------
    C : ControllerArrays
        The controller (its bank's size, N and M).
    z, cs : ndarray, optional
        Filter states (n_filters, max_order) and memory (memory_size(N, M),) to
        use (for example from :func:`controller_init`); default zeros.
    bind : bool
        Compile (or load from the cache) :func:`controller_step` for these bundles
        and keep its address in ``step``, through which the simulator's loop calls
        it (``tendonarm._jit.call_at``). ``False`` leaves ``step`` 0: buffers for
        a caller that calls the step directly (``Controller``), or only for their
        types (the warm-up of ``sim.startup``).

    Returns
    -------
    ControllerBuffers
        ``z``, ``cs``, fresh scratch ``cw``, ``rw``, ``jw`` and ``step``: the
        step's address (-1 when kernels are not compiled, 0 unbound).
    """
    if z is None:
        z = np.zeros((C.fb.shape[0], C.fb.shape[1] - 1))
    if cs is None:
        cs = np.zeros(memory_size(C.N, C.M))
    Z = ControllerBuffers(
        z=z, cs=cs, cw=new_scratch(C.N, C.M), rw=np.zeros((5, C.N)), jw=np.zeros((2, C.N)), step=0
    )
    if bind:
        # the loop's vectors: C-contiguous float64 rows (sim.kernel.plant_vectors, the logs)
        v = np.zeros(1)
        Z = Z._replace(step=native_address(controller_step, (C, Z, 0.0, v, v, v, 0.0, v, v, v, v)))
    return Z


# -- compiled pieces ------------------------------------------------------------------------
@jit_hot
def reference_shape(kind, t, start, period):
    """Unit shape of the joint reference at time ``t`` [s]."""
    if kind == REF_STEP:
        return 1.0 if t >= start else 0.0
    if kind == REF_SINE:
        return math.sin(2.0 * math.pi * (t - start) / period) if t >= start else 0.0
    if kind == REF_SQUARE:
        if t < start:
            return 0.0
        phase = ((t - start) / period) % 1.0
        return 1.0 if phase < 0.5 else 0.0
    return 0.0


@jit_hot_inline
def allocate_tensions(C, y, f):
    """:func:`allocate_tensions_excess` as a flag: 1 if the command was infeasible, else 0."""
    return 1 if allocate_tensions_excess(C, y, f) != 0.0 else 0


@jit_hot_inline
def allocate_tensions_excess(C, y, f):
    """Tension command ``f`` (M,) for ``y = [tau_j^d; s_j^d - H d]`` within the limits.

    The minimum-norm solution ``pinv(J_a^T) y`` is moved along the null
    space of J_a^T (where torque and stiffness do not change) into
    ``[f_min, f_max]``: exactly for a one-dimensional null space (the
    interval of feasible multiples, the one nearest zero), by alternating
    projections otherwise. What is still out of bounds is clipped.

    A non-finite command (NaN or inf anywhere in ``y``, or an overflow in the
    product) never reaches the motors: every tension is then set to the
    middle of the range and the command counts as infeasible.

    Returns how far the command was from feasible [N]: the largest clipped
    amount, positive above ``f_max``, negative below ``f_min``, 0 for a
    feasible command, inf for a non-finite one.
    """
    M = C.M
    K = C.null.shape[1]
    lo = C.f_min
    hi = C.f_max
    finite = True
    for i in range(M):
        s = 0.0
        for k in range(y.shape[0]):
            s += C.pinvJaT[i, k] * y[k]
        f[i] = s
        if not math.isfinite(s):
            finite = False
    if not finite:
        for i in range(M):
            f[i] = 0.5 * (lo + hi)
        return math.inf
    if K == 1:
        lam_lo = -1e300
        lam_hi = 1e300
        for i in range(M):
            n = C.null[i, 0]
            if abs(n) < 1e-12:
                continue
            a = (lo - f[i]) / n
            b = (hi - f[i]) / n
            if n < 0.0:
                a, b = b, a
            if a > lam_lo:
                lam_lo = a
            if b < lam_hi:
                lam_hi = b
        if lam_lo <= lam_hi:
            lam = 0.0
            if lam < lam_lo:
                lam = lam_lo
            if lam > lam_hi:
                lam = lam_hi
        else:
            lam = 0.5 * (lam_lo + lam_hi)
        for i in range(M):
            f[i] += lam * C.null[i, 0]
    elif K > 1:
        for _ in range(200):
            worst = 0.0
            for i in range(M):
                v = 0.0
                if f[i] < lo:
                    v = lo - f[i]
                elif f[i] > hi:
                    v = hi - f[i]
                if abs(v) > worst:
                    worst = abs(v)
            if worst < 1e-9:
                break
            for k in range(K):
                lam = 0.0
                for i in range(M):
                    fi = f[i]
                    ci = lo if fi < lo else (hi if fi > hi else fi)
                    lam += C.null[i, k] * (ci - fi)
                for i in range(M):
                    f[i] += lam * C.null[i, k]
    excess = 0.0
    tol = 1e-9 * (1.0 + hi)
    for i in range(M):
        if f[i] > hi + tol and f[i] - hi > abs(excess):
            excess = f[i] - hi
        elif f[i] < lo - tol and lo - f[i] > abs(excess):
            excess = f[i] - lo
        if f[i] < lo:
            f[i] = lo
        elif f[i] > hi:
            f[i] = hi
    return excess


@jit_hot_inline
def environment_estimate(C, q, dq, Ke, De, out, sn, cn, Jw):
    """``tau_env_hat`` (N,): the environment model the controller compensates.

    ``sn``, ``cn`` (N,) and ``Jw`` (2, N) are scratch.
    """
    if C.env_kind == ENV_WALL:
        link_angles(q, sn, cn)
    environment_torque_kernel(
        C.env_kind,
        C.env_joint,
        C.env_side,
        C.q_c_hat,
        C.wall,
        C.length,
        sn,
        cn,
        q,
        dq,
        Ke,
        De,
        out,
        Jw,
        0.0,
        0.0,
    )


@jit_hot_inline
def reference_contact_torque(C, qd, dqd, q, Ke, De, F_int, out, sn, cn, Jw):
    """``tau_env_hat`` (N,) of the force task: the contact force of the reference, along n.

    The model's normal force ``F = Ke d + De dd`` at the reference ``(qd,
    dqd)`` (the penetration the force loop asks for) plus the force
    integral ``F_int`` [N], applied along the surface normal through the
    Jacobian at the measured ``q``, so that the fed-forward force stays
    normal to the surface however far the arm is from its reference.
    ``sn``, ``cn`` (N,) and ``Jw`` (2, N) are scratch.
    """
    N = C.N
    link_angles(qd, sn, cn)
    end_point_jacobian_sc(sn, cn, C.length, Jw)
    px = 0.0
    py = 0.0
    vx = 0.0
    vy = 0.0
    for i in range(N):
        px += C.length[i] * cn[i]
        py += C.length[i] * sn[i]
        vx += Jw[0, i] * dqd[i]
        vy += Jw[1, i] * dqd[i]
    d, dd = penetration(px, py, vx, vy, C.wall)
    F = F_int + (Ke * d + De * dd if d > 0.0 else 0.0)
    link_angles(q, sn, cn)
    end_point_jacobian_sc(sn, cn, C.length, Jw)
    for i in range(N):
        out[i] = -(Jw[0, i] * C.wall[2] + Jw[1, i] * C.wall[3]) * F


@jit_hot_inline
def task_penetration(C, q):
    """Penetration [m] of the end point at ``q`` (N,) into the controller's surface ``C.wall``.

    At the measured angles it is the task-space RLS's regressor and the logged
    ``penetration``. ``C.wall`` is where the surface started: against a movable
    object (environment kind ``"object"``) this is the true penetration plus the
    object's displacement ``object_s``, so Ke and De identified from it are the
    contact's own only while the object stays put (the thesis's 1e6 kg object
    moves 4e-6 m under 2 N against a penetration of 0.035 m; ``tendonarm
    identify`` judges a folder poor when it moved more than 1 % of the span).
    """
    px = 0.0
    py = 0.0
    phi = 0.0
    for i in range(q.shape[0]):
        phi += q[i]
        px += C.length[i] * math.cos(phi)
        py += C.length[i] * math.sin(phi)
    return surface_penetration(C, px, py)


@jit_hot_inline
def surface_penetration(C, px, py):
    """Penetration [m] of the point ``(px, py)`` [m] into the controller's surface ``C.wall``."""
    return -((px - C.wall[0]) * C.wall[2] + (py - C.wall[1]) * C.wall[3])


@jit_hot_inline
def task_penetration_sc(C, sn, cn):
    """:func:`task_penetration` from the link angles' sines and cosines (N,) (``link_angles``).

    The same sums in the same order: equal to it to the bit.
    """
    px = 0.0
    py = 0.0
    for i in range(sn.shape[0]):
        px += C.length[i] * cn[i]
        py += C.length[i] * sn[i]
    return surface_penetration(C, px, py)


def _python(kernel):
    """The plain-Python function of a kernel (the function itself under NUMBA_DISABLE_JIT=1)."""
    return getattr(kernel, "py_func", kernel)


def _initial_tensions(C, q0, t0, f):
    """Allocation at rest: no joint torque beyond gravity, stiffness reference at ``t0``.

    Plain Python, once per run (as :func:`controller_init`): the step's allocation
    run as Python gives the compiled step's floats (the same operations in the same
    order), and a compiled copy of it here cost the first run 2-3 s of CPU.
    """
    N = C.N
    S = C.S
    y = np.empty(N + S)
    g = rnea_kernel(q0, np.zeros(N), np.zeros(N), C.mass, C.length, C.com, C.inertia, C.g)
    for j in range(N):
        y[j] = g[j]
    for s in range(S):
        y[N + s] = (
            C.s_base[s] * (1.0 + C.s_amp * math.sin(2.0 * math.pi * t0 / C.s_period)) - C.Hd[s]
        )
    return 1 if _python(allocate_tensions_excess)(C, y, f) != 0.0 else 0


def controller_init(C, q0, z, cs, l0):
    """Initialise filter states for an arm at rest at ``q0`` with pretensioned springs.

    Fills ``l0`` (M,) with the elongations the controller wants at rest
    (``f_a^-1`` of the initial allocation); the simulator starts the plant
    there. ``cs`` holds the step's memory: q^d and dq^d of the last step, the
    last applied motor torques. Plain Python calling the filters' kernels as
    Python, once per run: compiled, it and :func:`_initial_tensions` cost the first
    run 4-5 s of CPU, and about 0.3 ms a run as Python.
    """
    init, chain_init = _python(filter_init), _python(filter_chain_init)
    shape_at, penetration_at = _python(reference_shape), _python(task_penetration)
    N = C.N
    M = C.M
    f0 = np.empty(M)
    _initial_tensions(C, q0, 0.0, f0)
    shape0 = shape_at(C.ref_kind, 0.0, C.ref_start, C.ref_period)
    for j in range(N):
        u0 = C.q_base[j] + C.q_amp[j] * shape0
        if C.force_on == 1:
            u0 = C.start_xy[j]  # the force task filters its end-point reference (x, y)
        qd0 = chain_init(C.fb, C.fa, z, C.i_qref + 4 * j, 4, u0)
        if C.force_on == 1:
            qd0 = q0[j]
        init(C.fb, C.fa, z, C.i_vel + j, q0[j])
        init(C.fb, C.fa, z, C.i_qpd_p + j, 0.0)
        init(C.fb, C.fa, z, C.i_qpd_d + j, 0.0)
        cs[C.m_q_ref_prev + j] = qd0
        cs[C.m_dq_ref_prev + j] = 0.0
    for s in range(C.S):
        chain_init(C.fb, C.fa, z, C.i_sref + 4 * s, 4, C.s_base[s])
    for i in range(M):
        l0[i] = sat_inverse(f0[i], C.a1[i], C.a2[i], C.a3[i])
        th0 = l0[i] / C.r[i]
        for j in range(N):
            th0 -= C.Jj[i, j] * q0[j] / C.r[i]
        tau0 = C.r[i] * f0[i]
        init(C.fb, C.fa, z, C.i_rfob_tau + i, tau0)
        init(C.fb, C.fa, z, C.i_rfob_th + i, th0)
        init(C.fb, C.fa, z, C.i_dob + i, f0[i])
        init(C.fb, C.fa, z, C.i_pref + i, l0[i])
        init(C.fb, C.fa, z, C.i_mpd + i, 0.0)
        cs[C.m_tau_m_prev + i] = tau0
    cs[C.m_alpha] = C.Ke_hat
    cs[C.m_alpha + 1] = C.De_hat
    cs[C.m_P] = C.est_P0
    cs[C.m_P + 1] = 0.0
    cs[C.m_P + 2] = 0.0
    cs[C.m_P + 3] = C.est_P0
    cs[C.m_contact_time] = 0.0
    cs[C.m_updates] = 0.0
    cs[C.m_skipped] = 0.0
    for i in range(4):
        cs[C.m_chg + i] = 0.0
    cs[C.m_changes] = 0.0
    jc = C.env_joint if C.env_kind == ENV_JOINT else 0
    x0 = q0[jc] - C.q_c_hat
    if C.task_space == 1:
        x0 = penetration_at(C, q0)
    init(C.fb, C.fa, z, C.i_svf_q, x0)
    init(C.fb, C.fa, z, C.i_svf_dq, x0)
    init(C.fb, C.fa, z, C.i_svf_tau, 0.0)
    # the interaction layer
    cs[C.m_force_contact] = 0.0
    cs[C.m_force_int] = 0.0
    chain_init(C.fb, C.fa, z, C.i_fref, 4, 0.0)
    init(C.fb, C.fa, z, C.i_sfil, 0.0)
    init(C.fb, C.fa, z, C.i_ftau, 0.0)
    for i in range(M):
        cs[C.m_f_obs + i] = f0[i]
    for j in range(N):
        init(C.fb, C.fa, z, C.i_wrfob_dd + j, q0[j])
        init(C.fb, C.fa, z, C.i_wrfob_d + j, q0[j])
        jf = 0.0
        for i in range(M):
            jf += C.Jj[i, j] * f0[i]
        init(C.fb, C.fa, z, C.i_wrfob_f + j, jf)


@jit_hot_inline
def bank_step(C, z, i, u, n):
    """Advance filter ``i`` of the controller's bank, of order ``n`` (see filter_step_n).

    ``n`` is its role's order, a constant (``O_<ROLE>``, from spec.ROLE_ORDERS), so
    that the compiled step keeps only that order's branch.
    """
    return filter_step_n(C.fb, C.fa, z, i, u, n)


@jit_hot_inline
def bank_chain(C, z, i0, count, u, n):
    """Pass ``u`` through the ``count`` sections ``i0 ..`` of the bank, each of order ``n``.

    ``filters.filter_chain_n`` at a constant order (see :func:`bank_step`).
    """
    y = u
    for k in range(i0, i0 + count):
        y = filter_step_n(C.fb, C.fa, z, k, y, n)
    return y


@jit_hot_inline
def estimator_step(C, t, q_m, tau_ext_m, z, cs, F_n=0.0, d_m=math.nan):
    """The on-line environment estimator of chapter 6, every control period.

    The measured joint angle and external torque pass through the
    state-variable filter F = wf^2/(s + wf)^2, giving the continuous-time
    regression ``tau_f = Ke (q - q_c)_f + De (s q)_f`` (design.md section 5: the
    thesis's discrete inverted model is badly conditioned at 1 kHz). Against a
    task-space contact (wall or object) the regression is the contact's own,
    ``F_n,f = Ke d_f + De (s d)_f`` with the penetration ``d`` of the
    measured end point along the normal and the contact force ``F_n`` [N]
    (sensor or observer): Ke [N/m], De [N s/m]; ``d_m`` [m] is that penetration
    when the caller has it (``controller_step`` computes and logs it), NaN to
    compute it here. The RLS adapts while
    ``est_start <= t < est_stop`` and the arm has been in contact for longer
    than the filter's settling time.

    With ``est_detect`` the change test of :mod:`tendonarm.ident.recursive.changes` runs on
    the a-priori error ``e = y - gamma^T alpha`` and ``r = gamma^T P gamma``
    before each update, as in ``ident.recursive.RecursiveLeastSquares``: on an
    alarm the covariance becomes ``est_P_reset`` I before this sample's update,
    and after it the state-variable filters restart from the current sample
    (their memory holds the old environment's torque), so the estimator waits
    the filters' settling time again.

    Returns 1 if the estimate was updated in this period, 2 if a change was
    detected (and the estimate updated from the reset covariance).
    """
    j = C.env_joint if C.env_kind == ENV_JOINT else 0
    if C.task_space == 1:
        qc = task_penetration(C, q_m) if math.isnan(d_m) else d_m
        y_in = F_n
        side = 1.0
    else:
        qc = q_m[j] - C.q_c_hat
        y_in = tau_ext_m[j]
        side = C.env_side
    gamma0 = bank_step(C, z, C.i_svf_q, qc, O_SVF_Q)
    gamma1 = bank_step(C, z, C.i_svf_dq, qc, O_SVF_DQ)
    y = bank_step(C, z, C.i_svf_tau, y_in, O_SVF_TAU)
    if side * qc > 0.0:
        cs[C.m_contact_time] += C.T
    else:
        cs[C.m_contact_time] = 0.0
    active = t >= C.est_start and (C.est_stop <= 0.0 or t < C.est_stop)
    if not active or cs[C.m_contact_time] < C.est_settle:
        return 0
    a = C.m_alpha
    p = C.m_P
    # (5.2)-(5.4), (6.12): the step RecursiveLeastSquares runs (erratum of 5.4 fixed)
    mode = _RLS_CONDITIONAL if C.est_conditional == 1 else _RLS_NONE
    p00 = cs[p]
    p01 = cs[p + 1]
    p11 = cs[p + 3]
    alarm = False
    if C.est_detect == 1:
        r = gamma0 * (p00 * gamma0 + p01 * gamma1) + gamma1 * (p01 * gamma0 + p11 * gamma1)
        d = C.m_chg
        alarm, cs[d], cs[d + 1], cs[d + 2], cs[d + 3] = change_test_step(
            cs[d], cs[d + 1], cs[d + 2], cs[d + 3], y - (gamma0 * cs[a] + gamma1 * cs[a + 1]),
            r, C.est_det[0], C.est_det[1], C.est_det[2], C.est_det[3],
        )  # fmt: skip
        if alarm:  # a change: start afresh from the reset covariance
            p00 = C.est_P_reset
            p01 = 0.0
            p11 = C.est_P_reset
            cs[C.m_changes] += 1.0
            filter_init(C.fb, C.fa, z, C.i_svf_q, qc)
            filter_init(C.fb, C.fa, z, C.i_svf_dq, qc)
            filter_init(C.fb, C.fa, z, C.i_svf_tau, y_in)
            cs[C.m_contact_time] = 0.0
    _, updated, a0, a1, q00, q01, q11 = rls2_step(
        cs[a], cs[a + 1], p00, p01, p11, gamma0, gamma1, y, C.est_beta, mode,
        2.0 * (1.0 - C.est_beta), 0.0,
    )  # fmt: skip
    if not updated:
        cs[C.m_skipped] += 1.0
        if alarm:  # the reset covariance stands for the next update
            cs[p] = p00
            cs[p + 1] = 0.0
            cs[p + 2] = 0.0
            cs[p + 3] = p11
            return 2
        return 0
    cs[a] = a0
    cs[a + 1] = a1
    cs[p] = q00
    cs[p + 1] = q01
    cs[p + 2] = q01
    cs[p + 3] = q11
    cs[C.m_updates] += 1.0
    return 2 if alarm else 1


@jit_hot_inline
def contact_force(C, Z, q_m, F_n_m):
    """The interaction layer's sensing: the contact force of a task-space contact.

    The workspace reaction-force observer (4.18) gives ``F_hat`` [N] from the
    joint encoders ``q_m`` (N,) [rad] and the tensions of the last period; the
    force sensor's ``F_n_m`` [N] passes its low-pass. Returns ``(F_hat,
    F_used, d_m)``: the observer's force, the one the force loop reads, and the
    measured end point's penetration [m] (the RLS's regressor, logged); zeros
    without a task-space contact.
    """
    N = C.N
    M = C.M
    z = Z.z
    cs = Z.cs
    cw = Z.cw
    if C.task_space != 1:
        return 0.0, 0.0, 0.0
    # one sine and cosine per link for the penetration and the Jacobian
    sn = cw[CW_SIN, :N]
    cn = cw[CW_COS, :N]
    link_angles(q_m, sn, cn)
    d_m = task_penetration_sc(C, sn, cn)
    tau_dis = cw[CW_OTAU, :N]
    joint_disturbance_observer(
        C.fb, C.fa, O_WRFOB, z, C.i_wrfob_dd, C.i_wrfob_d, C.i_wrfob_f, q_m,
        cs[C.m_f_obs : C.m_f_obs + M], C.Jj, C.mass, C.length, C.com, C.inertia,
        C.friction, C.g, Z.rw, cw[CW_ODD, :N], cw[CW_OD, :N],
        tau_dis,
    )  # fmt: skip
    Jw = Z.jw
    end_point_jacobian_sc(sn, cn, C.length, Jw)
    # the environment's torque on the arm is -tau_ext: tau_ext_hat = -tau_dis
    F_hat = -normal_force_from_torque(tau_dis, Jw, C.wall[2], C.wall[3])
    F_sensor = bank_step(C, z, C.i_sfil, F_n_m, O_SFIL)
    F_used = F_hat if C.force_obs == 1 else F_sensor
    return F_hat, F_used, d_m


@jit_hot_inline
def force_task(C, Z, t, F_used, Ke_hat, De_hat):
    """The force task (:mod:`tendonarm.control.force`): approach, detect the contact, press.

    Writes the joint reference ``q^d`` (N,) [rad] into its scratch row (the
    filtered end-point target through the inverse kinematics, held back by the
    guarded approach when ``approach_speed`` > 0) and updates the contact flag
    and the force integral in ``Z.cs``. Returns ``(f_r, depth, contact)``: the
    filtered force reference [N], the reference's penetration ``f_r / Ke_hat``
    [m] and the contact state (0 or 1).
    """
    z = Z.z
    cs = Z.cs
    qd = Z.cw[CW_QD, : C.N]
    active = t >= C.F_start
    f_r = bank_chain(C, z, C.i_fref, 4, C.F_ref if active else 0.0, O_FREF)
    F_loop = bank_step(C, z, C.i_ftau, F_used, O_FTAU)
    contact = contact_state(int(cs[C.m_force_contact]), F_loop, C.F_thr, C.F_rel)
    cs[C.m_force_contact] = float(contact)
    if contact == 1 and active and C.F_Ki > 0.0:
        f_i = cs[C.m_force_int] + C.T * C.F_Ki * (f_r - F_loop)
        # anti wind-up: the integral never asks for more than the reference itself
        cs[C.m_force_int] = min(max(f_i, -C.F_ref), C.F_ref)
    elif contact == 0:
        cs[C.m_force_int] = 0.0
    depth = f_r / (Ke_hat if Ke_hat > 1e-9 else 1e-9)
    tx = C.start_xy[0]
    ty = C.start_xy[1]
    if active:
        tx, ty = press_target(C.wall, C.press[0], C.press[1], depth)
    px = bank_chain(C, z, C.i_qref, 4, tx, O_QREF)
    py = bank_chain(C, z, C.i_qref + 4, 4, ty, O_QREF)
    if C.approach_speed > 0.0 and active:
        # the guarded approach: the penetration of the last reference, held back
        d_prev = task_penetration(C, cs[C.m_q_ref_prev : C.m_q_ref_prev + C.N])
        lag = C.T * Ke_hat / (De_hat + C.T * Ke_hat) if Ke_hat > 0.0 else 1.0
        px, py = guarded_reference(
            C.wall, px, py, d_prev, contact, C.approach_speed * C.T, C.approach_standoff, lag
        )
    qd[0], qd[1] = two_link_ik(px, py, C.length[0], C.length[1], C.elbow, C.qmargin)
    return f_r, depth, contact


@jit_hot_inline
def joint_reference(C, Z, t):
    """The joint reference ``q^d`` (N,) [rad] through its 4th-order pre-filter (4.4.3).

    Written into its scratch row of ``Z.cw``.
    """
    qd = Z.cw[CW_QD, : C.N]
    shape = reference_shape(C.ref_kind, t, C.ref_start, C.ref_period)
    for j in range(C.N):
        qd[j] = bank_chain(C, Z.z, C.i_qref + 4 * j, 4, C.q_base[j] + C.q_amp[j] * shape, O_QREF)


@jit_hot_inline
def environment_compensation(C, Z, q_m, dq_hat, Ke_hat, De_hat):
    """``tau_env_hat`` (N,) [Nm] into its scratch row: the environment torque fed forward.

    The force task feeds forward the contact force of its reference (with the
    force integral); otherwise the environment model at the measured state
    (``env_compensation`` "fixed" or "online"), or nothing ("off").
    """
    N = C.N
    cw = Z.cw
    qd = cw[CW_QD, :N]
    dqd = cw[CW_DQD, :N]
    tau_env_hat = cw[CW_ENV, :N]
    for j in range(N):
        tau_env_hat[j] = 0.0
    if C.force_on == 1:
        # the force task compensates the contact along its reference: Ke_hat d_ref =
        # F_ref is fed forward however far the compliant position loop lags (at the
        # measured state a Ke_hat above Ke + the loop's stiffness would be positive
        # feedback), with the force integral; without a contact model ("off") only that
        on = 0.0 if C.env_mode == ENV_COMP_OFF else 1.0
        reference_contact_torque(
            C, qd, dqd, q_m, on * Ke_hat, on * De_hat, Z.cs[C.m_force_int], tau_env_hat,
            cw[CW_SIN, :N], cw[CW_COS, :N], Z.jw,
        )  # fmt: skip
    elif C.env_mode != ENV_COMP_OFF:
        environment_estimate(
            C, q_m, dq_hat, Ke_hat, De_hat, tau_env_hat,
            cw[CW_SIN, :N], cw[CW_COS, :N], Z.jw,
        )  # fmt: skip


@jit_hot_inline
def joint_control(C, Z, q_m, excite, Ke_hat, De_hat, log):
    """1. Joint angle control (4.4.3): the joint torque command ``tau_j^d`` (N,) [Nm].

    From ``q^d`` in its scratch row: its differences ``dq^d``, ``ddq^d``, the
    velocity estimate, the feed-forward of the arm dynamics (4.17), the
    environment compensation, the PD with filter (the D parts mixed by
    ``Mn diag(Mn)^-1``) and the excitation ``excite`` (N,) [Nm]; written into
    the first N entries of the allocation's input row, and logged.
    """
    N = C.N
    T = C.T
    z = Z.z
    cs = Z.cs
    cw = Z.cw
    qd = cw[CW_QD, :N]
    dqd = cw[CW_DQD, :N]
    ddqd = cw[CW_DDQD, :N]
    dq_hat = cw[CW_DQH, :N]
    for j in range(N):
        dqd[j] = (qd[j] - cs[C.m_q_ref_prev + j]) / T
        ddqd[j] = (dqd[j] - cs[C.m_dq_ref_prev + j]) / T
        cs[C.m_q_ref_prev + j] = qd[j]
        cs[C.m_dq_ref_prev + j] = dqd[j]
        dq_hat[j] = bank_step(C, z, C.i_vel + j, q_m[j], O_VEL)
    y = cw[CW_Y, : N + C.S]
    if C.feedforward == 1:
        tff = cw[CW_TFF, :N]
        rnea_work(
            qd, dqd, ddqd, C.mass, C.length, C.com, C.inertia, C.g,
            Z.rw, tff,
        )  # fmt: skip
        for j in range(N):
            y[j] = tff[j] + C.friction[j] * dqd[j]
    else:
        for j in range(N):
            y[j] = 0.0
    environment_compensation(C, Z, q_m, dq_hat, Ke_hat, De_hat)
    tau_env_hat = cw[CW_ENV, :N]
    u_d = cw[CW_UD, :N]
    for j in range(N):
        ej = qd[j] - q_m[j]
        y[j] += bank_step(C, z, C.i_qpd_p + j, ej, O_QPD_P)
        u_d[j] = bank_step(C, z, C.i_qpd_d + j, ej, O_QPD_D)
    for j in range(N):
        s_d = 0.0
        for k in range(N):
            s_d += C.pd_mix[j, k] * u_d[k]
        y[j] += s_d + tau_env_hat[j] + excite[j]
        log[C.o_q_ref + j] = qd[j]
        log[C.o_tau_j_ref + j] = y[j]
        log[C.o_tau_env_hat + j] = tau_env_hat[j]
        log[C.o_dq_hat + j] = dq_hat[j]


@jit_hot_inline
def stiffness_reference(C, Z, t, log):
    """2. The joint stiffness reference ``s_j^d`` (S,) [Nm/rad] through its pre-filter (4.3.5).

    Written, less ``H d``, after the torque command in the allocation's input row; logged.
    """
    N = C.N
    y = Z.cw[CW_Y, : N + C.S]
    wave = 1.0 + C.s_amp * math.sin(2.0 * math.pi * t / C.s_period)
    for s in range(C.S):
        sd = bank_chain(C, Z.z, C.i_sref + 4 * s, 4, C.s_base[s] * wave, O_SREF)
        log[C.o_s_ref + s] = sd
        y[N + s] = sd - C.Hd[s]


@jit_hot_inline
def tension_control(C, Z, q_m, th_m, f_true, tau_m, log):
    """4. Equivalent tension control (4.4.1) and 5. motor angle control (4.4.2).

    From the tension command ``f^d`` in its scratch row and the encoders
    ``q_m`` (N,), ``th_m`` (M,) [rad]: the reaction-force observer (4.15) (or
    the true tensions ``f_true`` (M,) [N] through the same G_L with the ideal
    sensor), the disturbance observer, the inverse spring model, the
    pre-filter ``G_F G_m^-1`` and the motor PD give the saturated motor
    torques ``tau_m`` (M,) [Nm]; logged.
    """
    N = C.N
    z = Z.z
    cs = Z.cs
    fd = Z.cw[CW_FD, : C.M]
    for i in range(C.M):
        l_m = C.r[i] * th_m[i]
        for j in range(N):
            l_m += C.Jj[i, j] * q_m[j]
        f_a = sat_force(l_m, C.a1[i], C.a2[i], C.a3[i])
        if C.ideal_tension == 1:
            # the ideal sensor passes through the same G_L so the DOB's inputs stay in phase
            f_hat = bank_step(C, z, C.i_rfob_tau + i, C.r[i] * f_true[i], O_RFOB_TAU) / C.r[i]
            bank_step(C, z, C.i_rfob_th + i, 0.0, O_RFOB_TH)
        else:
            # (4.15): f = r^-1 (tau_m - J ddtheta - D dtheta), through G_L, no double difference
            f_hat = (
                bank_step(C, z, C.i_rfob_tau + i, cs[C.m_tau_m_prev + i], O_RFOB_TAU)
                - bank_step(C, z, C.i_rfob_th + i, th_m[i], O_RFOB_TH)
            ) / C.r[i]
        f_dis = bank_step(C, z, C.i_dob + i, f_a, O_DOB) - f_hat
        # the workspace observer's tension (next period): the spring model at the measured
        # elongation, corrected by the DOB's estimate of its error; unlike f_hat it has no
        # G_L lag, which at an impact would leave the arm's deceleration unexplained
        cs[C.m_f_obs + i] = f_a - f_dis
        comp = f_dis if C.dob == 1 else 0.0
        ld = sat_inverse(fd[i] + comp, C.a1[i], C.a2[i], C.a3[i])
        ld_f = bank_step(C, z, C.i_pref + i, ld, O_PREF)  # G_F G_m^-1
        thd = ld_f
        for j in range(N):
            thd -= C.Jj[i, j] * q_m[j]
        thd /= C.r[i]
        u = bank_step(C, z, C.i_mpd + i, thd - th_m[i], O_MPD) + C.r[i] * f_hat
        if u > C.tau_limit:
            u = C.tau_limit
        elif u < -C.tau_limit:
            u = -C.tau_limit
        tau_m[i] = u
        cs[C.m_tau_m_prev + i] = u
        log[C.o_f_ref + i] = fd[i]
        log[C.o_f_hat + i] = f_hat
        log[C.o_f_dis_hat + i] = f_dis
        log[C.o_l_ref + i] = ld
        log[C.o_theta_m_ref + i] = thd
        log[C.o_z_ref + i] = C.c[i] * fd[i] + C.d[i]


@jit_hot
def controller_step(C, Z, t, q_m, th_m, tau_ext_m, F_n_m, f_true, excite, tau_m, log):
    """One control period: measurements in, saturated motor torques ``tau_m`` (M,) out.

    The layers in the order of :data:`~tendonarm.control.spec.LAYERS`'s step:
    the contact force (:func:`contact_force`), the on-line estimate
    (:func:`estimator_step`), the joint reference (:func:`force_task` or
    :func:`joint_reference`), :func:`joint_control`,
    :func:`stiffness_reference`, the allocation
    (:func:`allocate_tensions_excess`), :func:`tension_control`; each is
    inlined here. They pass vectors through the scratch rows of ``Z.cw``. The
    step itself is called, once per period, not inlined into the loop: the
    first run compiles it once instead of re-typing it inside ``run_loop_core``
    (issue 22: cold compile 108 -> 66 s of CPU, peak 1.46 GB -> 0.39 GB, for
    +7 % instructions per arm2x6 period, +14 % arm1x2, the flattened arguments).

    Parameters
    ----------
    C : ControllerArrays
    Z : ControllerBuffers
        Filter states, step memory (updated in place) and scratch
        (:func:`controller_buffers`).
    t : float
        Time of this sample [s].
    q_m, th_m : ndarray, shape (N,), (M,)
        Joint and motor encoder readings [rad].
    tau_ext_m : ndarray, shape (N,)
        External torque from the force sensor [Nm] (on-line estimation).
    F_n_m : float
        The force sensor's normal contact force of a task-space contact [N].
    f_true : ndarray, shape (M,)
        True tensions [N], used only with the ideal tension sensor.
    excite : ndarray, shape (N,)
        Additive excitation of the joint torque command [Nm].
    tau_m : ndarray, shape (M,)
        Receives the motor torques [Nm].
    log : ndarray, shape (n_controller_channels,)
        Receives this step's controller channels (see CONTROLLER_CHANNELS).

    Returns
    -------
    infeasible : int
        1 if the tension command had to be clipped.
    """
    cs = Z.cs
    # 0. the contact force: the workspace reaction-force observer (4.18) and the sensor
    F_hat, F_used, d_m = contact_force(C, Z, q_m, F_n_m)
    updating = 0
    if C.env_mode == ENV_COMP_ONLINE:
        F_rls = F_hat if C.force_obs == 1 else F_n_m
        updating = estimator_step(C, t, q_m, tau_ext_m, Z.z, cs, F_rls, d_m)
    Ke_hat = cs[C.m_alpha]
    De_hat = cs[C.m_alpha + 1]
    f_r = 0.0
    depth = 0.0
    contact = 0
    if C.force_on == 1:
        f_r, depth, contact = force_task(C, Z, t, F_used, Ke_hat, De_hat)
    else:
        joint_reference(C, Z, t)
    # 1. joint control (4.4.3), 2. stiffness reference (4.3.5)
    joint_control(C, Z, q_m, excite, Ke_hat, De_hat, log)
    stiffness_reference(C, Z, t, log)
    # 3. tension allocation (4.14)
    excess = allocate_tensions_excess(C, Z.cw[CW_Y, : C.N + C.S], Z.cw[CW_FD, : C.M])
    infeasible = 1 if excess != 0.0 else 0
    # 4. equivalent tension control (4.4.1) and 5. motor angle control (4.4.2)
    tension_control(C, Z, q_m, th_m, f_true, tau_m, log)
    log[C.o_Ke_hat] = Ke_hat
    log[C.o_De_hat] = De_hat
    log[C.o_P_Ke] = cs[C.m_P]
    log[C.o_P_De] = cs[C.m_P + 3]
    log[C.o_rls_updating] = float(updating)
    log[C.o_infeasible] = float(infeasible)
    log[C.o_F_ref] = f_r
    log[C.o_F_n_hat] = F_hat
    log[C.o_F_n_used] = F_used
    log[C.o_penetration] = d_m
    log[C.o_contact] = float(contact)
    log[C.o_d_ref] = depth
    log[C.o_infeasible_excess] = excess
    return infeasible


@jit_hot
def controller_step_kernel(C, Z, t, q_m, th_m, tau_ext_m, F_n_m, f_true, excite, tau_m, log):
    """:func:`controller_step` as a kernel of its own (for ``control.controller.Controller``)."""
    return controller_step(C, Z, t, q_m, th_m, tau_ext_m, F_n_m, f_true, excite, tau_m, log)
