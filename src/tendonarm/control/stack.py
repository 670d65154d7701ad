"""The layered tendon controller as one compiled step (chapter 4, Figures 4.4 to 4.8).

Every control period T the step runs, top to bottom:

1. **Joint angle control** (4.4.3): the reference through its 4th-order
   pre-filter gives ``q^d``; ``tau_j^d = tau_ff(q^d) + C_P (q^d - q) +
   Mn diag(Mn)^-1 C_D (q^d - q) + tau_env_hat`` with the seed's
   PD-with-filter per joint ``C_q = C_P + C_D = (Kp + Kd s) wc/(s + wc)``
   (gains from ``Mn_ii``) and the feed-forward of the arm dynamics (4.17).
   The matrix ``Mn diag(Mn)^-1`` (the identity for one joint) on the
   derivative part damps the arm's coupled modes as each joint's design
   assumes, despite the coupling inertia (``M12/M22 = 2.3`` for arm2x6):
   with the damping applied joint by joint, the seed's gains and the 27 ms
   of the tension loop's G_F let the coupled arm oscillate at 5 Hz. The
   proportional part stays diagonal, so the static stiffness of the joint
   controller is the seed's ``diag(Kp)``.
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
   (theta^d - theta) + r_m f_hat`` with the seed's triple-pole gains, then
   saturation. The closed loop ``G_m`` (:func:`motor_loop_s`) has the triple
   pole at -mTC and a zero near -mTC/3, so it follows the joint-motion term
   ``-J_j q`` of theta^d without a first-order lag; the pre-filter is the
   exact ``G_F G_m^-1`` of that loop. (With the derivative on the measured
   angle instead, G_m = (mTC/(s + mTC))^3 and its 7.5 ms lag on ``-J_j q``
   acts on the joints as a damping ten times their friction.)

The seed's 2nd-order ``DOBcut`` = 500 rad/s filter has no place in this
structure: the reaction-force observer already is the motor-side disturbance
observer (it sees every load torque, tension and friction error alike), so
it is not used; see :mod:`tendonarm.control.design` for every filter.

All of it is plain numeric Python compiled by numba, called by the
simulator's loop; :class:`ControllerArrays` packs the parameters.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tendonarm._jit import jit, jit_hot, jit_hot_inline
from tendonarm.control.design import ControllerDesign, design_controller
from tendonarm.control.filters import (
    FilterBank,
    filter_chain_init,
    filter_chain_n,
    filter_init,
    filter_step_n,
    filtered_derivative,
    lowpass,
    lowpass_sections,
    pd_with_filter,
    pseudo_derivative,
    tustin,
)
from tendonarm.control.force import (
    contact_state,
    controller_model,
    default_press_point,
    joint_disturbance_observer,
    normal_force_from_torque,
    penetration,
    press_target,
    two_link_ik,
)
from tendonarm.errors import ParameterError
from tendonarm.model.arm import (
    end_point_jacobian_sc,
    end_point_kernel,
    link_angles,
    rnea_kernel,
    rnea_work,
)
from tendonarm.model.environment import (
    ENV_JOINT,
    ENV_KIND_CODES,
    ENV_WALL,
    environment_torque_kernel,
)
from tendonarm.model.params import SystemParams, as_array
from tendonarm.model.spring import sat_force, sat_inverse

__all__ = [
    "CONTROLLER_CHANNELS",
    "ControllerArrays",
    "controller_arrays",
    "controller_channels",
    "controller_init",
    "controller_step",
]

REF_HOLD, REF_STEP, REF_SINE, REF_SQUARE = 0, 1, 2, 3
_REF_CODES = {"hold": REF_HOLD, "step": REF_STEP, "sine": REF_SINE, "square": REF_SQUARE}
ENV_COMP_OFF, ENV_COMP_FIXED, ENV_COMP_ONLINE = 0, 1, 2
_ENV_COMP_CODES = {"off": ENV_COMP_OFF, "fixed": ENV_COMP_FIXED, "online": ENV_COMP_ONLINE}

# per-channel groups of the controller log: (name, size key, unit)
CONTROLLER_CHANNELS = (
    ("q_ref", "N", "rad"),
    ("tau_j_ref", "N", "Nm"),
    ("tau_env_hat", "N", "Nm"),
    ("dq_hat", "N", "rad/s"),
    ("s_ref", "S", "Nm/rad"),
    ("f_ref", "M", "N"),
    ("f_hat", "M", "N"),
    ("f_dis_hat", "M", "N"),
    ("l_ref", "M", "m"),
    ("theta_m_ref", "M", "rad"),
    ("z_ref", "M", "N/m"),
    ("Ke_hat", "1", "Nm/rad"),
    ("De_hat", "1", "Nm s/rad"),
    ("P_Ke", "1", "(Nm/rad)^2"),
    ("P_De", "1", "(Nm s/rad)^2"),
    ("rls_updating", "1", "-"),
    ("infeasible", "1", "-"),
    ("F_ref", "1", "N"),
    ("F_n_hat", "1", "N"),
    ("F_n_used", "1", "N"),
    ("contact", "1", "-"),
    ("d_ref", "1", "m"),
    ("infeasible_excess", "1", "N"),
)

# the step's memory ``cs``: q^d, dq^d of the last step, the last motor torques, then the
# on-line estimator: alpha = (Ke, De), P (2 x 2, row-major), contact time, update counts
CS_KE, CS_DE, CS_P, CS_CONTACT, CS_UPDATES, CS_SKIPPED = 0, 1, 2, 6, 7, 8
CS_ESTIMATOR_SIZE = 9
# then the force loop's: contact detected, the force integral [N], the last f_hat (M)
CF_CONTACT, CF_INT, CF_FHAT = 0, 1, 2


def memory_size(N: int, M: int) -> int:
    """Length of the controller's memory vector ``cs``."""
    return 2 * N + M + CS_ESTIMATOR_SIZE + CF_FHAT + M


# rows of the step's scratch array (see new_scratch): vectors, 5 rows for the RNEA, the
# sines and cosines of the link angles, and J(q) (2 rows)
CW_QD, CW_DQD, CW_DDQD, CW_DQH, CW_Y, CW_ENV, CW_UD, CW_FD, CW_TFF, CW_RNEA = range(10)
CW_SIN = CW_RNEA + 5
CW_COS = CW_SIN + 1
CW_JW = CW_COS + 1
# the workspace observer's filtered acceleration, velocity and disturbance torque
CW_ODD = CW_JW + 2
CW_OD = CW_ODD + 1
CW_OTAU = CW_OD + 1
CW_ROWS = CW_OTAU + 1


@jit
def new_scratch(N, M):
    """Scratch for :func:`controller_step`, so that the step allocates nothing."""
    S = N * (N + 1) // 2
    return np.zeros((CW_ROWS, max(N + S, M, 2)))


class ControllerArrays(NamedTuple):
    """The controller's parameters as arrays for the compiled step."""

    N: int
    M: int
    S: int
    T: float
    # references
    ref_kind: int
    q_base: np.ndarray
    q_amp: np.ndarray
    ref_start: float
    ref_period: float
    s_base: np.ndarray
    s_amp: float
    s_period: float
    # allocation (4.14)
    pinvJaT: np.ndarray  # (M, N + S)
    null: np.ndarray  # (M, K) orthonormal basis of the null space of J_a^T
    Hd: np.ndarray  # (S,)
    f_min: float
    f_max: float
    # the controller's spring model (4.6, 4.8)
    a1: np.ndarray
    a2: np.ndarray
    a3: np.ndarray
    c: np.ndarray
    d: np.ndarray
    # routing and motors
    Jj: np.ndarray
    r: np.ndarray
    tau_limit: float
    # nominal arm for the feed-forward (4.17)
    mass: np.ndarray
    length: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    friction: np.ndarray
    g: float
    feedforward: int
    pd_mix: np.ndarray  # (N, N) Mn diag(Mn)^-1: decouples the joint PDs
    # switches
    dob: int
    ideal_tension: int
    env_mode: int
    Ke_hat: float
    De_hat: float
    q_c_hat: float
    env_kind: int
    env_joint: int
    env_side: float
    wall: np.ndarray
    # on-line estimator (6.1, 6.2): SVF regression tau_f = Ke (q - q_c)_f + De (s q)_f
    est_beta: float
    est_P0: float
    est_start: float
    est_stop: float
    est_settle: float
    est_conditional: int
    # filter bank and the first row of each role
    fb: np.ndarray
    fa: np.ndarray
    forder: np.ndarray  # (K,) int64, each filter's own order
    i_qref: int
    i_sref: int
    i_qpd: int
    i_vel: int
    i_rfob_tau: int
    i_rfob_th: int
    i_dob: int
    i_pref: int
    i_mp_e: int
    i_mp_th: int
    i_svf_q: int
    i_svf_dq: int
    i_svf_tau: int
    # the interaction layer (tendonarm.control.force)
    task_space: int  # a wall or object: the observer runs, the RLS works in task space
    force_on: int
    force_obs: int  # 1: the force loop and the RLS use the observer's F_n_hat
    F_ref: float
    F_start: float
    F_thr: float
    F_rel: float
    F_Ki: float
    qmargin: float
    elbow: float
    press: np.ndarray  # (2,) the surface point pressed at [m]
    start_xy: np.ndarray  # (2,) the end point at q0 [m]
    i_fref: int
    i_sfil: int
    i_ftau: int
    i_wdd: int
    i_wd: int
    i_wf: int


def controller_channels(N: int, M: int) -> list[tuple[str, str]]:
    """Names and units of the controller's logged channels, in column order."""
    S = N * (N + 1) // 2
    sizes = {"N": N, "M": M, "S": S, "1": 1}
    out = []
    for name, key, unit in CONTROLLER_CHANNELS:
        n = sizes[key]
        if n == 1 and key == "1":
            out.append((name, unit))
        else:
            out.extend((f"{name}_{i + 1}", unit) for i in range(n))
    return out


def motor_loop_s(J: float, D: float, Kp: float, Kd: float, wc: float):
    """The closed motor-angle loop ``G_m(s) = theta / theta^d`` (4.4.2), as (num, den) in s.

    With the PD-with-filter ``C = (Kp + Kd s) wc/(s + wc)`` on the error and the
    motor ``1/(J s^2 + D s)`` (the tension compensated):
    ``G_m = wc (Kd s + Kp) / (J s^3 + (D + J wc) s^2 + wc (D + Kd) s + wc Kp)``.
    With the triple-pole gains its denominator is ``J (s + mTC)^3``; its zero
    at ``-Kp/Kd`` (about -mTC/3) is why the loop follows a ramp without the
    first-order lag of ``(mTC/(s + mTC))^3``.
    """
    num = np.array([wc * Kd, wc * Kp])
    den = np.array([J, D + J * wc, wc * (D + Kd), wc * Kp])
    return num, den


def motor_prefilter(J, D, Kp, Kd, wc, fCcut, T):
    """Tustin of ``G_F G_m^-1`` (4.4.1); G_F = (fCcut/(s + fCcut))^4 makes it proper."""
    num_m, den_m = motor_loop_s(J, D, Kp, Kd, wc)
    gf_num = fCcut**4
    gf_den = np.poly(np.full(4, -fCcut))
    return tustin(gf_num * den_m, np.polymul(gf_den, num_m), T)


def _null_space(A: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > rtol * sv[0]))
    return np.ascontiguousarray(vt[rank:].T)


def controller_arrays(p: SystemParams, design: ControllerDesign | None = None) -> ControllerArrays:
    """Pack the controller of ``p`` for the compiled step; ``design`` as from design_controller."""
    p = controller_model(p)  # the controller's own model: off by model_error
    d = design_controller(p) if design is None else design
    cp = p.controller
    N, M = p.n_joints, p.n_tendons
    S = N * (N + 1) // 2
    T = cp.T
    Jj = p.Jj_array
    r = as_array(p.motor.radius)
    Jm = as_array(p.motor.inertia)
    Dm = as_array(p.motor.damping)
    filters: list[tuple[np.ndarray, np.ndarray]] = []
    names: list[str] = []

    def add(role: str, items) -> int:
        first = len(filters)
        for k, ba in enumerate(items):
            filters.append(ba)
            names.append(f"{role}_{k + 1}")
        return first

    # the 4th-order reference filters as cascades of first-order sections: as one
    # 4th-order filter at 5 rad/s and 1 kHz, float64 leaves a DC error of 5e-7
    i_qref = add("qref", lowpass_sections(cp.qrefcut, 4, T) * N)
    i_sref = add("sref", lowpass_sections(cp.srefcut, 4, T) * S)
    Kp = np.atleast_1d(d.joint_Kp)
    Kd = np.atleast_1d(d.joint_Kd)
    wc = np.atleast_1d(d.joint_cut)
    # the PD as its P and D parts, so that only the D part is decoupled (see step 1)
    i_qpd = add(
        "qpd",
        [tustin([Kp[j] * wc[j]], [1.0, wc[j]], T) for j in range(N)]
        + [tustin([Kd[j] * wc[j], 0.0], [1.0, wc[j]], T) for j in range(N)],
    )
    i_vel = add("vel", [pseudo_derivative(cp.velocity_cut, T)] * N)
    g_l = lowpass(cp.RFOBcut, 2, T)
    i_rfob_tau = add("rfob_tau", [g_l] * M)
    # G_L (J s^2 + D s) = J * s^2 G_L + D * s G_L, both proper
    s2 = filtered_derivative(cp.RFOBcut, 2, T, 2)
    s1 = filtered_derivative(cp.RFOBcut, 2, T, 1)
    i_rfob_th = add("rfob_th", [(Jm[i] * s2[0] + Dm[i] * s1[0], s2[1]) for i in range(M)])
    i_dob = add("dob", [g_l] * M)
    mKp = np.atleast_1d(d.motor_Kp)
    mKd = np.atleast_1d(d.motor_Kd)
    mcut = np.atleast_1d(d.motor_cut)
    i_pref = add(
        "pref",
        [motor_prefilter(Jm[i], Dm[i], mKp[i], mKd[i], mcut[i], cp.fCcut, T) for i in range(M)],
    )
    i_mp_e = add("mp_e", [pd_with_filter(mKp[i], mKd[i], mcut[i], T) for i in range(M)])
    i_mp_th = i_mp_e  # kept for the layout: the PD acts on the error only
    # state-variable filter F = wf^2/(s + wf)^2 and s F for the on-line regression
    wf = cp.estimator_svf_cut
    i_svf_q = add("svf_q", [lowpass(wf, 2, T)])
    i_svf_dq = add("svf_dq", [filtered_derivative(wf, 2, T, 1)])
    i_svf_tau = add("svf_tau", [lowpass(wf, 2, T)])
    # the interaction layer: reference pre-filter, force sensor, force loop, observer (4.18)
    i_fref = add("fref", lowpass_sections(cp.frefcut, 4, T))
    i_sfil = add("sfil", [lowpass(cp.Sfilcut, 2, T)])
    i_ftau = add("ftau", [lowpass(cp.ftaucut, 2, T)])
    i_wdd = add("wrfob_dd", [filtered_derivative(cp.WRFOBcut, 3, T, 2)] * N)
    i_wd = add("wrfob_d", [filtered_derivative(cp.WRFOBcut, 3, T, 1)] * N)
    i_wf = add("wrfob_f", [lowpass(cp.WRFOBcut, 3, T)] * N)
    bank = FilterBank(filters, names)

    ref = p.reference
    q0 = as_array(p.arm.q0)
    offset = as_array(ref.offset) if ref.offset else np.zeros(N)
    amp = as_array(ref.amplitude) if ref.amplitude else np.zeros(N)
    s_base = (
        as_array(cp.stiffness_ref) if cp.stiffness_ref is not None else np.asarray(d.medisj, float)
    )
    env = p.environment
    task_space = env.kind in ("wall", "object")
    wall = np.array([*env.wall_point, *env.wall_normal])
    force = p.force
    start_xy = end_point_kernel(q0, as_array(p.arm.length)) if N >= 1 else np.zeros(2)
    press = np.zeros(2)
    if force.enabled:
        try:
            press = default_press_point(wall, start_xy, as_array(p.arm.length), force.qmargin)
        except ValueError as exc:
            raise ParameterError(f"force.reference: {exc}") from None
    spring = cp.spring
    a1, a2, a3 = as_array(spring.a1), as_array(spring.a2), as_array(spring.a3)
    return ControllerArrays(
        N=N,
        M=M,
        S=S,
        T=T,
        ref_kind=_REF_CODES[ref.kind],
        q_base=q0 + offset,
        q_amp=amp,
        ref_start=ref.start,
        ref_period=ref.period,
        s_base=np.ascontiguousarray(s_base),
        s_amp=ref.stiffness_amplitude,
        s_period=ref.stiffness_period,
        pinvJaT=np.ascontiguousarray(d.pinvJaT),
        null=_null_space(np.asarray(d.JaT)),
        Hd=np.ascontiguousarray(np.asarray(d.Hd, float)),
        f_min=float(d.fmin),
        f_max=float(d.fmax),
        a1=a1,
        a2=a2,
        a3=a3,
        c=a2.copy(),
        d=-a2 * a3,
        Jj=np.ascontiguousarray(Jj),
        r=r,
        tau_limit=float(p.motor.torque_limit),
        mass=as_array(p.arm.mass),
        length=as_array(p.arm.length),
        com=as_array(p.arm.com),
        inertia=as_array(p.arm.inertia),
        friction=as_array(p.arm.friction),
        g=p.arm.g if p.arm.gravity else 0.0,
        feedforward=int(cp.feedforward),
        pd_mix=np.ascontiguousarray(np.asarray(d.Mn) / np.diag(d.Mn)[None, :]),
        dob=int(cp.dob),
        ideal_tension=int(cp.tension_feedback == "ideal"),
        env_mode=_ENV_COMP_CODES[cp.env_compensation],
        Ke_hat=cp.Ke_hat,
        De_hat=cp.De_hat,
        q_c_hat=env.q_c if cp.q_c_hat is None else cp.q_c_hat,
        env_kind=ENV_WALL if env.kind == "object" else ENV_KIND_CODES[env.kind],
        env_joint=env.joint,
        env_side=float(env.side),
        wall=wall,
        est_beta=math.exp(-T / cp.estimator_Tf),
        est_P0=cp.estimator_P0,
        est_start=cp.estimator_start,
        est_stop=cp.estimator_stop,
        est_settle=6.0 / wf,
        est_conditional=int(cp.estimator_conditional),
        fb=bank.b,
        fa=bank.a,
        forder=bank.orders,
        i_qref=i_qref,
        i_sref=i_sref,
        i_qpd=i_qpd,
        i_vel=i_vel,
        i_rfob_tau=i_rfob_tau,
        i_rfob_th=i_rfob_th,
        i_dob=i_dob,
        i_pref=i_pref,
        i_mp_e=i_mp_e,
        i_mp_th=i_mp_th,
        i_svf_q=i_svf_q,
        i_svf_dq=i_svf_dq,
        i_svf_tau=i_svf_tau,
        task_space=int(task_space),
        force_on=int(force.enabled),
        force_obs=int(cp.force_estimate == "observer"),
        F_ref=float(force.reference),
        F_start=float(force.start),
        F_thr=float(force.threshold),
        F_rel=float(force.release_level),
        F_Ki=float(force.integral_gain),
        qmargin=float(force.qmargin),
        elbow=1.0 if N < 2 or q0[1] >= 0.0 else -1.0,
        press=press,
        start_xy=np.ascontiguousarray(start_xy),
        i_fref=i_fref,
        i_sfil=i_sfil,
        i_ftau=i_ftau,
        i_wdd=i_wdd,
        i_wd=i_wd,
        i_wf=i_wf,
    )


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


@jit
def _initial_tensions(C, q0, t0, f):
    """Allocation at rest: no joint torque beyond gravity, stiffness reference at ``t0``."""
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
    return allocate_tensions(C, y, f)


@jit
def controller_init(C, q0, z, cs, l0):
    """Initialise filter states for an arm at rest at ``q0`` with pretensioned springs.

    Fills ``l0`` (M,) with the elongations the controller wants at rest
    (``f_a^-1`` of the initial allocation); the simulator starts the plant
    there. ``cs`` holds the step's memory: q^d and dq^d of the last step, the
    last applied motor torques.
    """
    N = C.N
    M = C.M
    f0 = np.empty(M)
    _initial_tensions(C, q0, 0.0, f0)
    shape0 = reference_shape(C.ref_kind, 0.0, C.ref_start, C.ref_period)
    for j in range(N):
        u0 = C.q_base[j] + C.q_amp[j] * shape0
        if C.force_on == 1:
            u0 = C.start_xy[j]  # the force task filters its end-point reference (x, y)
        qd0 = filter_chain_init(C.fb, C.fa, z, C.i_qref + 4 * j, 4, u0)
        if C.force_on == 1:
            qd0 = q0[j]
        filter_init(C.fb, C.fa, z, C.i_vel + j, q0[j])
        filter_init(C.fb, C.fa, z, C.i_qpd + j, 0.0)
        filter_init(C.fb, C.fa, z, C.i_qpd + N + j, 0.0)
        cs[j] = qd0
        cs[N + j] = 0.0
    for s in range(C.S):
        filter_chain_init(C.fb, C.fa, z, C.i_sref + 4 * s, 4, C.s_base[s])
    for i in range(M):
        l0[i] = sat_inverse(f0[i], C.a1[i], C.a2[i], C.a3[i])
        th0 = l0[i] / C.r[i]
        for j in range(N):
            th0 -= C.Jj[i, j] * q0[j] / C.r[i]
        tau0 = C.r[i] * f0[i]
        filter_init(C.fb, C.fa, z, C.i_rfob_tau + i, tau0)
        filter_init(C.fb, C.fa, z, C.i_rfob_th + i, th0)
        filter_init(C.fb, C.fa, z, C.i_dob + i, f0[i])
        filter_init(C.fb, C.fa, z, C.i_pref + i, l0[i])
        filter_init(C.fb, C.fa, z, C.i_mp_e + i, 0.0)
        cs[2 * N + i] = tau0
    e = 2 * N + M
    cs[e + CS_KE] = C.Ke_hat
    cs[e + CS_DE] = C.De_hat
    cs[e + CS_P] = C.est_P0
    cs[e + CS_P + 1] = 0.0
    cs[e + CS_P + 2] = 0.0
    cs[e + CS_P + 3] = C.est_P0
    cs[e + CS_CONTACT] = 0.0
    cs[e + CS_UPDATES] = 0.0
    cs[e + CS_SKIPPED] = 0.0
    jc = C.env_joint if C.env_kind == ENV_JOINT else 0
    x0 = q0[jc] - C.q_c_hat
    if C.task_space == 1:
        x0 = task_penetration(C, q0)
    filter_init(C.fb, C.fa, z, C.i_svf_q, x0)
    filter_init(C.fb, C.fa, z, C.i_svf_dq, x0)
    filter_init(C.fb, C.fa, z, C.i_svf_tau, 0.0)
    fo = e + CS_ESTIMATOR_SIZE
    cs[fo + CF_CONTACT] = 0.0
    cs[fo + CF_INT] = 0.0
    filter_chain_init(C.fb, C.fa, z, C.i_fref, 4, 0.0)
    filter_init(C.fb, C.fa, z, C.i_sfil, 0.0)
    filter_init(C.fb, C.fa, z, C.i_ftau, 0.0)
    for i in range(M):
        cs[fo + CF_FHAT + i] = f0[i]
    for j in range(N):
        filter_init(C.fb, C.fa, z, C.i_wdd + j, q0[j])
        filter_init(C.fb, C.fa, z, C.i_wd + j, q0[j])
        jf = 0.0
        for i in range(M):
            jf += C.Jj[i, j] * f0[i]
        filter_init(C.fb, C.fa, z, C.i_wf + j, jf)


@jit_hot_inline
def task_penetration(C, q):
    """Penetration [m] of the end point at ``q`` (N,) into the controller's surface ``C.wall``."""
    px = 0.0
    py = 0.0
    phi = 0.0
    for i in range(q.shape[0]):
        phi += q[i]
        px += C.length[i] * math.cos(phi)
        py += C.length[i] * math.sin(phi)
    return -((px - C.wall[0]) * C.wall[2] + (py - C.wall[1]) * C.wall[3])


@jit_hot_inline
def rls_step(alpha, P, gamma0, gamma1, y, beta, conditional):
    """One RLS update of two parameters with exponential forgetting (5.2)-(5.4), (6.12).

    ``alpha`` (2,) and ``P`` (4,) row-major are updated in place. The
    covariance update is the seed's (5.4) with its erratum fixed (k(t), not
    k(t-1)) and symmetrised, which keeps P positive definite in float64.

    Returns 1 if the update was made, 0 if conditional updating skipped it.
    """
    # P gamma and gamma^T P gamma
    pg0 = P[0] * gamma0 + P[1] * gamma1
    pg1 = P[2] * gamma0 + P[3] * gamma1
    gpg = gamma0 * pg0 + gamma1 * pg1
    if conditional == 1 and gpg <= 2.0 * (1.0 - beta):  # (6.12) not enough excitation
        return 0
    den = beta + gpg
    k0 = pg0 / den  # (5.3) k = P gamma / (beta + gamma^T P gamma)
    k1 = pg1 / den
    eps = y - (gamma0 * alpha[0] + gamma1 * alpha[1])  # innovation
    alpha[0] += k0 * eps  # (5.2)
    alpha[1] += k1 * eps
    # (5.4) P = (P - k gamma^T P) / beta, symmetrised
    p00 = (P[0] - k0 * pg0) / beta
    p11 = (P[3] - k1 * pg1) / beta
    p01 = 0.5 * ((P[1] - k0 * pg1) + (P[2] - k1 * pg0)) / beta
    P[0] = p00
    P[1] = p01
    P[2] = p01
    P[3] = p11
    return 1


@jit_hot_inline
def bank_step(C, z, i, u):
    """Advance filter ``i`` of the controller's bank at its own order (see filter_step_n)."""
    return filter_step_n(C.fb, C.fa, z, i, u, C.forder[i])


@jit_hot_inline
def estimator_step(C, t, q_m, tau_ext_m, F_n, z, cs):
    """The on-line environment estimator of chapter 6, every control period.

    The measured joint angle and external torque pass through the
    state-variable filter F = wf^2/(s + wf)^2, giving the continuous-time
    regression ``tau_f = Ke (q - q_c)_f + De (s q)_f`` (design.md section 5: the
    seed's discrete inverted model is badly conditioned at 1 kHz). Against a
    task-space contact (wall or object) the regression is the contact's own,
    ``F_n,f = Ke d_f + De (s d)_f`` with the penetration ``d`` of the
    measured end point along the normal and the contact force ``F_n`` [N]
    (sensor or observer): Ke [N/m], De [N s/m]. The RLS adapts while
    ``est_start <= t < est_stop`` and the arm has been in contact for longer
    than the filter's settling time.

    Returns 1 if the estimate was updated in this period.
    """
    N = C.N
    M = C.M
    e = 2 * N + M
    j = C.env_joint if C.env_kind == ENV_JOINT else 0
    if C.task_space == 1:
        qc = task_penetration(C, q_m)
        y_in = F_n
        side = 1.0
    else:
        qc = q_m[j] - C.q_c_hat
        y_in = tau_ext_m[j]
        side = C.env_side
    gamma0 = bank_step(C, z, C.i_svf_q, qc)
    gamma1 = bank_step(C, z, C.i_svf_dq, qc)
    y = bank_step(C, z, C.i_svf_tau, y_in)
    if side * qc > 0.0:
        cs[e + CS_CONTACT] += C.T
    else:
        cs[e + CS_CONTACT] = 0.0
    active = t >= C.est_start and (C.est_stop <= 0.0 or t < C.est_stop)
    if not active or cs[e + CS_CONTACT] < C.est_settle:
        return 0
    alpha = cs[e + CS_KE : e + CS_KE + 2]
    P = cs[e + CS_P : e + CS_P + 4]
    done = rls_step(alpha, P, gamma0, gamma1, y, C.est_beta, C.est_conditional)
    if done == 1:
        cs[e + CS_UPDATES] += 1.0
    else:
        cs[e + CS_SKIPPED] += 1.0
    return done


@jit_hot_inline
def controller_step(C, t, q_m, th_m, tau_ext_m, F_n_m, f_true, excite, z, cs, tau_m, log, cw):
    """One control period: measurements in, saturated motor torques ``tau_m`` (M,) out.

    Parameters
    ----------
    C : ControllerArrays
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
    z, cs : ndarray
        Filter states and step memory (updated in place).
    tau_m : ndarray, shape (M,)
        Receives the motor torques [Nm].
    log : ndarray, shape (n_controller_channels,)
        Receives this step's controller channels (see CONTROLLER_CHANNELS).
    cw : ndarray
        Scratch from :func:`new_scratch`.

    Returns
    -------
    infeasible : int
        1 if the tension command had to be clipped.
    """
    N = C.N
    M = C.M
    S = C.S
    T = C.T
    b = C.fb
    a = C.fa
    # 1. joint reference, velocity estimate, joint control (4.4.3)
    shape = reference_shape(C.ref_kind, t, C.ref_start, C.ref_period)
    qd = cw[CW_QD, :N]
    dqd = cw[CW_DQD, :N]
    ddqd = cw[CW_DDQD, :N]
    dq_hat = cw[CW_DQH, :N]
    e = 2 * N + M
    fo = e + CS_ESTIMATOR_SIZE
    # 0. the contact force: the workspace reaction-force observer (4.18) and the sensor
    F_hat = 0.0
    F_used = 0.0
    if C.task_space == 1:
        tau_dis = cw[CW_OTAU, :N]
        joint_disturbance_observer(
            b, a, C.forder, z, C.i_wdd, C.i_wd, C.i_wf, q_m, cs[fo + CF_FHAT : fo + CF_FHAT + M],
            C.Jj, C.mass, C.length, C.com, C.inertia, C.friction, C.g,
            cw[CW_RNEA : CW_RNEA + 5, :N], cw[CW_ODD, :N], cw[CW_OD, :N], tau_dis,
        )  # fmt: skip
        Jw = cw[CW_JW : CW_JW + 2, :N]
        link_angles(q_m, cw[CW_SIN, :N], cw[CW_COS, :N])
        end_point_jacobian_sc(cw[CW_SIN, :N], cw[CW_COS, :N], C.length, Jw)
        # the environment's torque on the arm is -tau_ext: tau_ext_hat = -tau_dis
        F_hat = -normal_force_from_torque(tau_dis, Jw, C.wall[2], C.wall[3])
        F_sensor = bank_step(C, z, C.i_sfil, F_n_m)
        F_used = F_hat if C.force_obs == 1 else F_sensor
    updating = 0
    if C.env_mode == ENV_COMP_ONLINE:
        F_rls = F_hat if C.force_obs == 1 else F_n_m
        updating = estimator_step(C, t, q_m, tau_ext_m, F_rls, z, cs)
    Ke_hat = cs[e + CS_KE]
    De_hat = cs[e + CS_DE]
    # the force task: approach, detect the contact, press (tendonarm.control.force)
    f_r = 0.0
    depth = 0.0
    contact = 0
    if C.force_on == 1:
        active = t >= C.F_start
        f_r = filter_chain_n(b, a, z, C.forder, C.i_fref, 4, C.F_ref if active else 0.0)
        F_loop = bank_step(C, z, C.i_ftau, F_used)
        contact = contact_state(int(cs[fo + CF_CONTACT]), F_loop, C.F_thr, C.F_rel)
        cs[fo + CF_CONTACT] = float(contact)
        if contact == 1 and active and C.F_Ki > 0.0:
            f_i = cs[fo + CF_INT] + T * C.F_Ki * (f_r - F_loop)
            # anti wind-up: the integral never asks for more than the reference itself
            cs[fo + CF_INT] = min(max(f_i, -C.F_ref), C.F_ref)
        elif contact == 0:
            cs[fo + CF_INT] = 0.0
        depth = f_r / (Ke_hat if Ke_hat > 1e-9 else 1e-9)
        tx = C.start_xy[0]
        ty = C.start_xy[1]
        if active:
            tx, ty = press_target(C.wall, C.press[0], C.press[1], depth)
        px = filter_chain_n(b, a, z, C.forder, C.i_qref, 4, tx)
        py = filter_chain_n(b, a, z, C.forder, C.i_qref + 4, 4, ty)
        qd[0], qd[1] = two_link_ik(px, py, C.length[0], C.length[1], C.elbow, C.qmargin)
    else:
        for j in range(N):
            qd[j] = filter_chain_n(
                b, a, z, C.forder, C.i_qref + 4 * j, 4, C.q_base[j] + C.q_amp[j] * shape
            )
    for j in range(N):
        dqd[j] = (qd[j] - cs[j]) / T
        ddqd[j] = (dqd[j] - cs[N + j]) / T
        cs[j] = qd[j]
        cs[N + j] = dqd[j]
        dq_hat[j] = bank_step(C, z, C.i_vel + j, q_m[j])
    y = cw[CW_Y, : N + S]
    if C.feedforward == 1:
        tff = cw[CW_TFF, :N]
        rnea_work(
            qd,
            dqd,
            ddqd,
            C.mass,
            C.length,
            C.com,
            C.inertia,
            C.g,
            cw[CW_RNEA : CW_RNEA + 5, :N],
            tff,
        )
        for j in range(N):
            y[j] = tff[j] + C.friction[j] * dqd[j]
    else:
        for j in range(N):
            y[j] = 0.0
    tau_env_hat = cw[CW_ENV, :N]
    for j in range(N):
        tau_env_hat[j] = 0.0
    if C.force_on == 1:
        # the force task compensates the contact along its reference: Ke_hat d_ref =
        # F_ref + F_I is fed forward however far the compliant position loop lags (at the
        # measured state a Ke_hat above Ke + the loop's stiffness would be positive feedback)
        # without a contact model ("off") only the force integral is fed forward
        on = 0.0 if C.env_mode == ENV_COMP_OFF else 1.0
        reference_contact_torque(
            C, qd, dqd, q_m, on * Ke_hat, on * De_hat, cs[fo + CF_INT], tau_env_hat,
            cw[CW_SIN, :N], cw[CW_COS, :N], cw[CW_JW : CW_JW + 2, :N],
        )  # fmt: skip
    elif C.env_mode != ENV_COMP_OFF:
        environment_estimate(
            C,
            q_m,
            dq_hat,
            Ke_hat,
            De_hat,
            tau_env_hat,
            cw[CW_SIN, :N],
            cw[CW_COS, :N],
            cw[CW_JW : CW_JW + 2, :N],
        )
    u_d = cw[CW_UD, :N]
    for j in range(N):
        ej = qd[j] - q_m[j]
        y[j] += bank_step(C, z, C.i_qpd + j, ej)
        u_d[j] = bank_step(C, z, C.i_qpd + N + j, ej)
    for j in range(N):
        s_d = 0.0
        for k in range(N):
            s_d += C.pd_mix[j, k] * u_d[k]
        y[j] += s_d + tau_env_hat[j] + excite[j]
        log[j] = qd[j]
        log[N + j] = y[j]
        log[2 * N + j] = tau_env_hat[j]
        log[3 * N + j] = dq_hat[j]
    o = 4 * N
    # 2. stiffness reference (4.3.5)
    wave = 1.0 + C.s_amp * math.sin(2.0 * math.pi * t / C.s_period)
    for s in range(S):
        sd = filter_chain_n(b, a, z, C.forder, C.i_sref + 4 * s, 4, C.s_base[s] * wave)
        log[o + s] = sd
        y[N + s] = sd - C.Hd[s]
    o += S
    # 3. tension allocation (4.14)
    fd = cw[CW_FD, :M]
    excess = allocate_tensions_excess(C, y, fd)
    infeasible = 1 if excess != 0.0 else 0
    # 4. equivalent tension control (4.4.1) and 5. motor angle control (4.4.2)
    for i in range(M):
        l_m = C.r[i] * th_m[i]
        for j in range(N):
            l_m += C.Jj[i, j] * q_m[j]
        f_a = sat_force(l_m, C.a1[i], C.a2[i], C.a3[i])
        if C.ideal_tension == 1:
            # the ideal sensor passes through the same G_L so the DOB's inputs stay in phase
            f_hat = bank_step(C, z, C.i_rfob_tau + i, C.r[i] * f_true[i]) / C.r[i]
            bank_step(C, z, C.i_rfob_th + i, 0.0)
        else:
            # (4.15): f = r^-1 (tau_m - J ddtheta - D dtheta), through G_L, no double difference
            f_hat = (
                bank_step(C, z, C.i_rfob_tau + i, cs[2 * N + i])
                - bank_step(C, z, C.i_rfob_th + i, th_m[i])
            ) / C.r[i]
        f_dis = bank_step(C, z, C.i_dob + i, f_a) - f_hat
        # the workspace observer's tension (next period): the spring model at the measured
        # elongation, corrected by the DOB's estimate of its error; unlike f_hat it has no
        # G_L lag, which at an impact would leave the arm's deceleration unexplained
        cs[fo + CF_FHAT + i] = f_a - f_dis
        comp = f_dis if C.dob == 1 else 0.0
        ld = sat_inverse(fd[i] + comp, C.a1[i], C.a2[i], C.a3[i])
        ld_f = bank_step(C, z, C.i_pref + i, ld)  # G_F G_m^-1
        thd = ld_f
        for j in range(N):
            thd -= C.Jj[i, j] * q_m[j]
        thd /= C.r[i]
        u = bank_step(C, z, C.i_mp_e + i, thd - th_m[i]) + C.r[i] * f_hat
        if u > C.tau_limit:
            u = C.tau_limit
        elif u < -C.tau_limit:
            u = -C.tau_limit
        tau_m[i] = u
        cs[2 * N + i] = u
        log[o + i] = fd[i]
        log[o + M + i] = f_hat
        log[o + 2 * M + i] = f_dis
        log[o + 3 * M + i] = ld
        log[o + 4 * M + i] = thd
        log[o + 5 * M + i] = C.c[i] * fd[i] + C.d[i]
    o += 6 * M
    log[o] = Ke_hat
    log[o + 1] = De_hat
    log[o + 2] = cs[e + CS_P]
    log[o + 3] = cs[e + CS_P + 3]
    log[o + 4] = float(updating)
    log[o + 5] = float(infeasible)
    log[o + 6] = f_r
    log[o + 7] = F_hat
    log[o + 8] = F_used
    log[o + 9] = float(contact)
    log[o + 10] = depth
    log[o + 11] = excess
    return infeasible
