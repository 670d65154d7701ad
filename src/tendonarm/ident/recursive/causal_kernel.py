"""The compiled kernel of the causal on-line Hunt-Crossley estimator.

The free-motion tracker (the sensor's offset and noise, the learning window, the last
rise) keeps its state in one vector ``w`` whose entries are named by the ``W_*``
constants below, its settings in ``f`` (``F_*``; docs/develop.md, "Scratch arrays"), so
that :func:`_outside` updates them in place instead of taking 21 arguments and returning
eight.
:func:`causal_kernel` runs a whole log; :mod:`.hunt_crossley_causal` is its Python front.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit, jit_inline
from tendonarm.ident.recursive.hunt_crossley_online import two_stage_step
from tendonarm.ident.segmentation.thresholds import OFF_SHARE, ON_SIGMAS

__all__ = [
    "F_A_SLOW", "F_HAVE_PRIOR", "F_LEARN", "F_LEARN_S2", "F_PERSIST", "N_FREE_SETTINGS",
    "N_FREE_STATE", "W_BELOW", "W_D2", "W_HOLD", "W_I0", "W_N_FREE", "W_O", "W_Q_FREE", "W_Q_UP",
    "W_S2", "causal_kernel",
]  # fmt: skip

# The free-motion tracker's state ``w``: the sensor's offset o and noise variance s2, the
# first differences' level d2, the learning window (hold samples left, its start i0), the
# samples held far below the offset, the free samples since the first contact, the angle
# of the last rise out of the no-contact band and the angle below which the joint is free.
W_O, W_S2, W_D2, W_HOLD, W_I0, W_BELOW, W_N_FREE, W_Q_UP, W_Q_FREE = range(9)
N_FREE_STATE = 9
# Its settings ``f``: the learning window [samples], the samples below the offset that
# restart the learning, the slow follower's gain, whether the offset is given (a prior)
# and whether the noise is learned (1.0 / 0.0).
F_LEARN, F_PERSIST, F_A_SLOW, F_HAVE_PRIOR, F_LEARN_S2 = range(5)
N_FREE_SETTINGS = 5


@jit_inline
def _ekf_step(th, P, g, e, beta):
    """One extended-RLS step in place: ``th`` (4,), ``P`` (4, 4) symmetric, ``g`` (4,).

    ``e`` is the (weighted) a-priori error of the measurement, ``g`` the gradient
    of its prediction at the current estimate (weighted alike); forgetting ``beta``.
    """
    v = P @ g  # P gamma
    r = 0.0
    for a in range(4):
        r += g[a] * v[a]
    c = 1.0 / (beta + r)
    for a in range(4):
        th[a] += c * v[a] * e
    for a in range(4):
        for b in range(a, 4):
            p = (P[a, b] - c * v[a] * v[b]) / beta
            P[a, b] = p
            P[b, a] = p


@jit_inline
def _ekf_sample(th, P, g, q_l, F, dq, beta):
    """The single stage's update on one contact sample (angle, torque, rate); False: skipped.

    ``ln F = ln k + n ln(q - q_c) + ln(1 + (lambda/k) dq)``, each row weighted by F
    (the noise of ln F is the force noise over F).
    """
    delta = q_l - th[3]
    if not delta > 0.0:
        return False
    ln_d = math.log(delta)
    kd = math.exp(th[0] + th[1] * ln_d)  # k delta^n
    h = kd * (1.0 + th[2] * dq)
    g[0] = h
    g[1] = h * ln_d
    g[2] = kd * dq
    g[3] = -th[1] * h / delta
    _ekf_step(th, P, g, F - h, beta)
    if th[3] > q_l - 1e-12:  # the angle stays outside the current penetration
        th[3] = q_l - 1e-12
    return True


@jit
def _cost_and_normal(sh, qcs, sq, sF, sdq, sid, ns, m, wp, qp, H, b, Hsj, Hjj, bj, beta, o):
    """Weighted cost of the stored contact samples and the Gauss-Newton normal equations.

    ``sh`` (3,) = (ln k, n, lambda/k), ``qcs`` (m,) the contacts' angles, ``wp`` the
    weight of each angle's prior ``qp`` (m,), ``o`` the torque offset [Nm]. Fills
    ``H`` (3, 3), ``b`` (3,) for the shared parameters and ``Hsj`` (m, 3), ``Hjj``,
    ``bj`` (m,) per contact. Returns the cost (inf when a sample lies outside its
    contact: the step went too far).
    """
    H[:, :] = 0.0
    b[:] = 0.0
    Hsj[:m, :] = 0.0
    cost = 0.0
    for j in range(m):
        d = qcs[j] - qp[j]
        cost += wp * d * d
        Hjj[j] = wp
        bj[j] = -wp * d
    w_age = 1.0
    for i in range(ns - 1, -1, -1):
        j = sid[i]
        delta = sq[i] - qcs[j]
        if not delta > 0.0:
            return math.inf
        ln_d = math.log(delta)
        kd = math.exp(sh[0] + sh[1] * ln_d)  # k delta^n
        h = kd * (1.0 + sh[2] * sdq[i])
        r = sF[i] - o - h
        g0 = h
        g1 = h * ln_d
        g2 = kd * sdq[i]
        g3 = -sh[1] * h / delta
        cost += w_age * r * r
        H[0, 0] += w_age * g0 * g0
        H[0, 1] += w_age * g0 * g1
        H[0, 2] += w_age * g0 * g2
        H[1, 1] += w_age * g1 * g1
        H[1, 2] += w_age * g1 * g2
        H[2, 2] += w_age * g2 * g2
        b[0] += w_age * g0 * r
        b[1] += w_age * g1 * r
        b[2] += w_age * g2 * r
        Hsj[j, 0] += w_age * g0 * g3
        Hsj[j, 1] += w_age * g1 * g3
        Hsj[j, 2] += w_age * g2 * g3
        Hjj[j] += w_age * g3 * g3
        bj[j] += w_age * g3 * r
        w_age *= beta
    H[1, 0] = H[0, 1]
    H[2, 0] = H[0, 2]
    H[2, 1] = H[1, 2]
    return cost


@jit
def _refine(sh, qcs, sq, sF, sdq, sid, ns, m, wp, qp, beta, o, iters):
    """Gauss-Newton over the stored contact samples: shared parameters and every angle.

    The normal equations have an arrow shape (each contact's angle couples only
    to the shared parameters), so each angle is eliminated (Schur complement)
    and a 3 x 3 system remains; Levenberg-Marquardt damping. Updates
    ``sh``, ``qcs`` in place; returns the reduced normal matrix (3, 3), the
    shared parameters' information, and the cost.
    """
    H = np.zeros((3, 3))
    b = np.zeros(3)
    Hsj = np.zeros((m, 3))
    Hjj = np.zeros(m)
    bj = np.zeros(m)
    A = np.zeros((3, 3))
    sh1 = np.zeros(3)
    qc1 = np.zeros(m)
    for i in range(ns):  # a feasible start: every angle below its contact's samples
        qcs[sid[i]] = min(qcs[sid[i]], sq[i] - 1e-7)
    cost = _cost_and_normal(sh, qcs, sq, sF, sdq, sid, ns, m, wp, qp, H, b, Hsj, Hjj, bj, beta, o)
    mu = 1e-3
    for _ in range(iters):
        # Levenberg-Marquardt: the diagonal raised by (1 + mu), then the angles eliminated
        A[:, :] = H
        r = b.copy()
        for u in range(3):
            A[u, u] *= 1.0 + mu
        for j in range(m):
            hj = Hjj[j] * (1.0 + mu)
            for u in range(3):
                r[u] -= Hsj[j, u] * bj[j] / hj
                for v in range(3):
                    A[u, v] -= Hsj[j, u] * Hsj[j, v] / hj
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(r)) and np.linalg.det(A) > 0.0):
            break
        ds = np.linalg.solve(A, r)
        for u in range(3):
            sh1[u] = sh[u] + ds[u]
        for j in range(m):
            dj = bj[j] - (Hsj[j, 0] * ds[0] + Hsj[j, 1] * ds[1] + Hsj[j, 2] * ds[2])
            qc1[j] = qcs[j] + dj / (Hjj[j] * (1.0 + mu))
        c1 = _cost_and_normal(sh1, qc1, sq, sF, sdq, sid, ns, m, wp, qp, H, b, Hsj, Hjj,
                              bj, beta, o)  # fmt: skip
        if c1 <= cost:
            sh[:] = sh1
            qcs[:m] = qc1[:m]
            converged = cost - c1 < 1e-10 * cost
            cost = c1
            mu = max(mu / 3.0, 1e-9)
            if converged:
                break
        else:  # no descent: more damping, from the normal equations of the estimate
            mu *= 4.0
            _cost_and_normal(sh, qcs, sq, sF, sdq, sid, ns, m, wp, qp, H, b, Hsj, Hjj, bj, beta, o)
            if mu > 1e8:
                break
    # the information of the shared parameters, undamped
    A[:, :] = H
    for j in range(m):
        for u in range(3):
            for v in range(3):
                A[u, v] -= Hsj[j, u] * Hsj[j, v] / Hjj[j]
    return A, cost


@jit_inline
def _log_linear_start(sh, sq, sF, i0, i1, q_c, sid, o):
    """``ln F = ln k + n ln(q - q_c)`` by least squares over stored samples ``i0:i1``."""
    s0 = s1 = s11 = sy = s1y = 0.0
    for i in range(i0, i1):
        d = sq[i] - q_c[sid[i]]
        F = sF[i] - o
        if d > 0.0 and F > 0.0:
            x = math.log(d)
            y = math.log(F)
            s0 += 1.0
            s1 += x
            s11 += x * x
            sy += y
            s1y += x * y
    det = s0 * s11 - s1 * s1
    n = (s0 * s1y - s1 * sy) / det if det > 0.0 else 1.5
    n = min(max(n, 0.5), 3.0)
    sh[0] = (sy - n * s1) / s0 if s0 > 0.0 else 0.0
    sh[1] = n
    sh[2] = 0.0


@jit_inline
def _live_restart(th, P, shg, Pg, have_gn, q_l, F, q_c, prior_std, s2):
    """Put the live estimate back on the last refinement (or restart it on this sample)."""
    P[:, :] = 0.0
    if have_gn:
        th[:3] = shg
        P[:3, :3] = Pg
    else:
        th[1] = 1.5
        th[0] = math.log(max(F, 1e-12)) - 1.5 * math.log(max(q_l - q_c, 1e-12))
        th[2] = 0.0
        for j in range(3):
            P[j, j] = prior_std[j] ** 2 / s2
    th[3] = q_c
    P[3, 3] = prior_std[3] ** 2 / s2


@jit_inline
def _reported(th, two_stage, k2, n2, l2):
    """(k, n, lambda) of the chosen estimator: the two stage's, or the single stage's."""
    if two_stage:
        return k2, n2, l2
    k = math.exp(th[0]) if th[0] < 700.0 else math.inf
    return k, th[1], th[2] * k


@jit_inline
def _two_stage_replay(sq, sF, sdq, sid, ns, qcs, o, beta):
    """Diolaiti's two-stage RLS from its start over the stored samples, on the given angles.

    Returns its state ``(k, lambda, p00, p01, p11, n, p_n)``.
    """
    a0 = a1 = p00 = p01 = p11 = pn = 0.0
    n2 = 1.5
    started = False
    for i in range(ns):
        delta = sq[i] - qcs[sid[i]]
        F = sF[i] - o
        if not (delta > 0.0 and F > 0.0):
            continue
        ln_d = math.log(delta)
        if not started:  # start: n = 1.5, lambda = 0, k from this sample
            started = True
            a0 = F / math.exp(1.5 * ln_d)
            p00 = 1e6 / math.exp(3.0 * ln_d)
            p11 = p00
            pn = 1e6 / (ln_d * ln_d)
        a0, a1, p00, p01, p11, n2, pn = two_stage_step(
            a0, a1, p00, p01, p11, n2, pn, ln_d, sdq[i], F, beta
        )
    return a0, a1, p00, p01, p11, n2, pn


@jit_inline
def _outside(q, tau, i, x, x_prev, off, n_contacts, w, f):
    """One sample outside contact: offset and noise learned or followed, the last rise.

    Module docstring, step 1 and the crossing of step 3. Updates the tracker's state
    ``w`` (the ``W_*`` rows) in place; ``f`` holds its settings (``F_*``).
    """
    if i > 0:  # white-noise level of the first differences (a contact does not move it)
        w[W_D2] += (0.5 * (tau[i] - tau[i - 1]) ** 2 - w[W_D2]) / min(i, f[F_LEARN])
    if w[W_HOLD] > 0.0:  # learning the offset and noise from a window of samples
        w[W_HOLD] -= 1.0
        w[W_Q_UP] = math.nan  # a contact begins with a rise seen after the learning
        if w[W_HOLD] <= 0.0:  # the window is complete: the torque at its lowest fifth of
            # angles (the environment is entered towards +q, so these are the likeliest
            # free), median and MAD (robust to a contact among them)
            i0 = int(w[W_I0])
            order = np.argsort(q[i0 : i + 1], kind="mergesort")  # ties: stable
            ws = tau[i0 + order[: max(10, order.size // 5)]]
            if f[F_HAVE_PRIOR] == 0.0:
                w[W_O] = np.median(ws)
            if f[F_LEARN_S2] != 0.0:
                w[W_S2] = max((1.4826 * np.median(np.abs(ws - w[W_O]))) ** 2, 1e-24)
        return
    far = max(ON_SIGMAS * math.sqrt(w[W_D2]), 3.0 * math.sqrt(w[W_S2]))
    w[W_BELOW] = w[W_BELOW] + 1.0 if x < -far else 0.0
    if w[W_BELOW] > f[F_PERSIST] and f[F_HAVE_PRIOR] == 0.0:  # the offset was learned in contact
        w[W_HOLD], w[W_I0], w[W_BELOW] = f[F_LEARN], i, 0.0
        return
    s2 = w[W_S2]
    if (n_contacts == 0 and abs(x) < 3.0 * math.sqrt(s2)) or (
        n_contacts > 0 and q[i] < w[W_Q_FREE] and abs(x) < 5.0 * math.sqrt(s2)
    ):  # free motion: follow the offset and the noise (after the first contact, the
        # free samples beside the contacts replace the learning window's estimate,
        # which may hold a contact)
        w[W_N_FREE] += 1.0
        a = max(f[F_A_SLOW], 1.0 / w[W_N_FREE]) if n_contacts > 0 else f[F_A_SLOW]
        if f[F_HAVE_PRIOR] == 0.0:
            w[W_O] += a * x
        if f[F_LEARN_S2] != 0.0:
            w[W_S2] += a * (min(x * x, 9.0 * s2) - s2)
    if x_prev <= off < x:  # the last rise out of the no-contact band: its angle
        r = (off - x_prev) / (x - x_prev)
        w[W_Q_UP] = q[i - 1] + r * (q[i] - q[i - 1]) if i > 0 else q[i]


@jit_inline
def _new_contact(i, q_c, m, contacts, qps, qcs, th, P, prior_var):
    """Contact ``m`` begins at sample ``i`` with the crossing angle ``q_c``.

    The previous contact's angle leaves the estimate (marginalized: its row and
    column of P dropped); the new one enters with its prior, uncorrelated.
    """
    contacts[m, 0] = i
    contacts[m, 1] = q_c
    qps[m] = q_c
    qcs[m] = q_c
    th[3] = q_c
    for j in range(4):
        P[3, j] = 0.0
        P[j, 3] = 0.0
    P[3, 3] = prior_var


@jit_inline
def _refine_all(shg, Pg, have_gn, qcs, qps, qc2, sh2, sq, sF, sdq, sid, ns, m, wpr, beta, o,
                iters):  # fmt: skip
    """Module docstring, step 5: two starts, the lower cost kept. Returns ``have_gn``.

    The starts: the previous solution ``shg`` with its angles ``qcs``, and
    log-linear least squares over all stored samples at the crossing angles
    (the first alone can stay in a wrong valley of k, n and the angles). Updates
    ``shg``, its covariance ``Pg`` (3, 3) and ``qcs`` in place.
    """
    qc2[:m] = qps[:m]
    _log_linear_start(sh2, sq, sF, 0, ns, qps, sid, o)
    A, c2 = _refine(sh2, qc2, sq, sF, sdq, sid, ns, m, wpr, qps, beta, o, iters)
    sh = sh2
    if have_gn:
        sh1 = shg.copy()
        A1, c1 = _refine(sh1, qcs, sq, sF, sdq, sid, ns, m, wpr, qps, beta, o, iters)
        if c1 <= c2:
            sh = sh1
            A = A1
    if sh is sh2:
        qcs[:m] = qc2[:m]
    if np.all(np.isfinite(A)) and np.all(np.isfinite(sh)) and np.linalg.det(A) > 0.0:
        shg[:] = sh
        Pg[:, :] = np.linalg.inv(A)
        return True
    return have_gn


@jit_inline
def _first_sample(th, P, F, ln_d, prior_std, s2):
    """Both estimators' start on the first used sample: n = 1.5, lambda = 0, k from it.

    Sets the single stage's ``th[:3]`` and prior covariance; returns the two
    stage's ``(k, p00, p11, p_n)``.
    """
    th[0] = math.log(F) - 1.5 * ln_d
    th[1] = 1.5
    for j in range(3):
        P[j, j] = prior_std[j] ** 2 / s2
    p00 = 1e6 / math.exp(3.0 * ln_d)
    return F / math.exp(1.5 * ln_d), p00, p00, 1e6 / (ln_d * ln_d)


@jit_inline
def _store(sq, sF, sdq, sid, k, q_l, tau_l, dq, contact):
    """Keep used sample ``k``: angle, torque, rate and its contact's number."""
    sq[k] = q_l
    sF[k] = tau_l
    sdq[k] = dq
    sid[k] = contact


@jit_inline
def _from_refinement(th, P, shg, Pg, q_c):
    """The live estimate continues from the refinement (its covariance, the angle's row 0)."""
    th[:3] = shg
    th[3] = q_c
    for u in range(4):
        for v in range(4):
            P[u, v] = Pg[u, v] if u < 3 and v < 3 else 0.0


@jit_inline
def _write(out, i, k, n, lam, q_c, o, state):
    """Row ``i`` of the track."""
    out[i, 0] = k
    out[i, 1] = n
    out[i, 2] = lam
    out[i, 3] = q_c
    out[i, 4] = o
    out[i, 5] = state


@jit
def causal_kernel(q, tau, Ad, Bd, lag, two_stage, beta, on_fixed, off_prior, s2_prior, learn,
                   persist, refine, floor, prior_std, out, contacts):  # fmt: skip
    """The causal estimator over the whole log (module docstring).

    ``out`` (N, 6) gets the track, ``contacts`` (N, 2) the sample number and angle
    of each contact's start. ``on_fixed``, ``off_prior``, ``s2_prior``: NaN when
    learned; ``floor``: a share of the on-threshold (0: no floor); ``persist``
    and ``learn`` in samples; ``refine`` iterations. ``prior_std``
    (4,): prior standard deviations of ln k, n, lambda/k [s/rad] and each
    contact angle [rad]. Returns ``(status, row, n_contacts, n_used)``: status 0
    ok, 2 non-finite estimates at ``row``.
    """
    N = q.shape[0]
    zq0, zq1 = q[0], 0.0  # the angle's filter: value and rate
    # the free-motion tracker: its state w (W_*) and settings f (F_*), module constants
    have_prior = math.isfinite(off_prior)
    learn_s2 = not math.isfinite(s2_prior)
    f = np.empty(N_FREE_SETTINGS)
    f[F_LEARN], f[F_PERSIST], f[F_A_SLOW] = learn, persist, 0.2 / max(learn, 1.0)  # 5 learn times
    f[F_HAVE_PRIOR], f[F_LEARN_S2] = (1.0 if have_prior else 0.0), (1.0 if learn_s2 else 0.0)
    w = np.empty(N_FREE_STATE)
    w[W_O] = off_prior if have_prior else tau[0]
    w[W_S2] = 0.0 if learn_s2 else s2_prior
    w[W_I0], w[W_BELOW], w[W_D2], w[W_Q_FREE], w[W_N_FREE] = 0.0, 0.0, 0.0, -math.inf, 0.0
    w[W_HOLD] = -1.0 if have_prior and not learn_s2 else learn  # -1: nothing to learn
    w[W_Q_UP] = math.nan
    # contacts: pen the current one's largest penetration
    inside, ended, x_prev, pen = False, False, 0.0, 0.0
    n_contacts = n_used = ns = nb = 0  # ns used samples stored, nb of the current contact
    # single stage, extended: theta = [ln k, n, lambda/k, q_c of the current contact]
    th, P, g, started = np.zeros(4), np.zeros((4, 4)), np.zeros(4), False
    sq, sF, sdq, sid = np.empty(N), np.empty(N), np.empty(N), np.empty(N, np.int64)
    qcs, qps = np.empty(N), np.empty(N)  # each contact's angle: estimate, prior (crossing)
    # the refinement: its last solution and covariance, and a second start's arrays
    have_gn, shg, Pg, sh2, qc2 = False, np.zeros(3), np.zeros((3, 3)), np.zeros(3), np.empty(N)
    # two stage (k, lambda; n), on the single stage's contact angle
    a0 = a1 = p00 = p01 = p11 = pn = 0.0
    n2 = 1.5
    k_est = n_est = l_est = math.nan
    for i in range(N):
        # the causal filter of the angle (zero-order-hold discretization of the SVF)
        zq0, zq1 = (
            Ad[0, 0] * zq0 + Ad[0, 1] * zq1 + Bd[0] * q[i],
            (Ad[1, 0] * zq0 + Ad[1, 1] * zq1 + Bd[1] * q[i]),
        )
        x = tau[i] - w[W_O]
        on = on_fixed if math.isfinite(on_fixed) else ON_SIGMAS * math.sqrt(w[W_S2])
        off = OFF_SHARE * on
        state = 0.0
        if not inside:
            _outside(q, tau, i, x, x_prev, off, n_contacts, w, f)
            if x > on and math.isfinite(w[W_Q_UP]):  # a contact begins
                inside = True
                _new_contact(
                    i, w[W_Q_UP], n_contacts, contacts, qps, qcs, th, P,
                    prior_std[3] ** 2 / w[W_S2],
                )  # fmt: skip
                w[W_Q_UP] = math.nan
                n_contacts += 1
        elif x < off:
            inside = False
            ended = True
        o, s2 = w[W_O], w[W_S2]  # the offset and noise as now known
        if inside and i > lag + 1.0:
            state = 1.0
            # angle and torque lag as the filtered rate does (interpolated, causal)
            j0 = i - int(lag)
            fr = lag - int(lag)
            q_l = (1.0 - fr) * q[j0] + fr * q[j0 - 1]
            F = (1.0 - fr) * tau[j0] + fr * tau[j0 - 1] - o
            delta = q_l - th[3]
            pen = max(pen, delta)
            fl = floor * on if floor > 0.0 else -math.inf
            if F > fl and delta > 0.0 and (started or F > 0.0):
                state = 2.0
                ln_d = math.log(delta)
                if not started:
                    started = True
                    a0, p00, p11, pn = _first_sample(th, P, F, ln_d, prior_std, s2)
                # stored for the refinement, the torque itself (offset as then known)
                _store(sq, sF, sdq, sid, ns, q_l, F + o, zq1, n_contacts - 1)
                ns += 1
                nb += 1
                _ekf_sample(th, P, g, q_l, F, zq1, beta)
                if not (0.1 < th[1] < 10.0 and math.isfinite(th[0] + th[2] + th[3])):
                    # the live step left the sane range: back to the last refinement
                    _live_restart(th, P, shg, Pg, have_gn, q_l, F, qps[n_contacts - 1], prior_std,
                                  s2)  # fmt: skip
                if two_stage and F > 0.0:
                    ln_d = math.log(max(q_l - th[3], 1e-12))
                    a0, a1, p00, p01, p11, n2, pn = two_stage_step(
                        a0, a1, p00, p01, p11, n2, pn, ln_d, zq1, F, beta
                    )
                k_est, n_est, l_est = _reported(th, two_stage, a0, n2, a1)
                n_used += 1
                if not (math.isfinite(k_est) and math.isfinite(n_est) and math.isfinite(l_est)
                        and math.isfinite(th[3])):  # fmt: skip
                    return 2, i, n_contacts, n_used
        if (ended or (inside and i == N - 1)) and nb > 0 and refine > 0:
            # the contact is over: refine over all stored contacts, every angle revised
            have_gn = _refine_all(
                shg, Pg, have_gn, qcs, qps, qc2, sh2, sq, sF, sdq, sid, ns, n_contacts,
                s2 / prior_std[3] ** 2, beta, o, refine,
            )  # fmt: skip
            if have_gn:
                _from_refinement(th, P, shg, Pg, qcs[n_contacts - 1])
                if two_stage:  # its pass again, on the refined angles
                    a0, a1, p00, p01, p11, n2, pn = _two_stage_replay(
                        sq, sF, sdq, sid, ns, qcs, o, beta
                    )
                k_est, n_est, l_est = _reported(th, two_stage, a0, n2, a1)
        if ended:
            nb = 0
            # surely outside the environment: below the last three contacts' angles
            w[W_Q_FREE] = np.min(qcs[max(0, n_contacts - 3) : n_contacts]) - 0.1 * pen
            pen = 0.0
            ended = False
        x_prev = x
        _write(out, i, k_est, n_est, l_est, th[3] if n_contacts > 0 else math.nan, o, state)
    return 0, -1, n_contacts, n_used
