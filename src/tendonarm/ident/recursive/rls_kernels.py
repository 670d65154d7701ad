"""The compiled kernels of recursive least squares (thesis 5.4-5.6).

:func:`rls_kernel` (n parameters) and :func:`rls2_kernel` (two, in scalars, through
:func:`rls2_step`, which the controller's in-loop estimator also inlines), their
status codes and the change-detection arguments switched off (:func:`no_detection`).
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit, jit_hot, jit_inline
from tendonarm.ident.recursive.changes import change_test_step

__all__ = [
    "STATUS_CHANGED",
    "STATUS_NOT_FINITE",
    "STATUS_NOT_PD",
    "STATUS_OK",
    "STOP_AT_CHANGE",
    "STREAM",
    "STREAM_DIVERGED",
    "STREAM_NON_FINITE",
    "STREAM_NOT_PD",
    "is_spd",
    "joseph_update",
    "no_detection",
    "rls2_kernel",
    "rls2_step",
    "rls2_update",
    "rls_kernel",
]

#: Status codes the kernels return.
STATUS_OK, STATUS_NOT_PD, STATUS_NOT_FINITE, STATUS_CHANGED = 0, 1, 2, 3


def no_detection(n: int):
    """The kernels' change-detection arguments (det, dstate, P_reset, c_out) switched off."""
    return np.zeros(5), np.zeros(4), np.zeros((n, n)), np.zeros(0, dtype=np.bool_)


#: det[4] of the kernels: 1 stops the run after the row of an alarm (status STATUS_CHANGED).
STOP_AT_CHANGE = 4

#: The slots of the streaming state of :func:`rls2_update` (one float64 array): the estimate,
#: the covariance, the counters, the settings, the last status and the rejected covariance.
STREAM = {
    name: i
    for i, name in enumerate(
        "a0 a1 p00 p01 p11 k skipped n_updates max_trace beta mode threshold P_max status "
        "q00 q01 q11".split()
    )
}
#: Status codes of :func:`rls2_update`: P not positive definite (finite, or with a non-finite
#: value), or a non-finite estimate with P positive definite.
STREAM_NOT_PD, STREAM_DIVERGED, STREAM_NON_FINITE = 1, 2, 4


@jit
def joseph_update(P, v, g, c, bc, A, M):
    """P <- A P A^T + bc v v^T with A = I - c v g^T, then symmetrized (in place)."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            A[i, j] = -c * v[i] * g[j]
        A[i, i] += 1.0
    for i in range(n):
        for j in range(n):
            s = 0.0
            for l in range(n):
                s += A[i, l] * P[l, j]
            M[i, j] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for l in range(n):
                s += M[i, l] * A[j, l]
            s += bc * v[i] * v[j]
            P[i, j] = s
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s


@jit
def is_spd(P, L):
    """Cholesky test of positive definiteness (L is scratch); False on NaN too."""
    n = P.shape[0]
    for j in range(n):
        s = P[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = P[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True


@jit
def rls_kernel(G, y, alpha, P, beta, mode, threshold, trace_max, record, a_out, pd_out,
                tr_out, e_out, u_out, det, dstate, P_reset, c_out):  # fmt: skip
    """RLS over the rows of G (n_samples, n); alpha (n,) and P (n, n) updated in place.

    With ``det[0] > 0`` the change detector
    :func:`~tendonarm.ident.recursive.changes.change_test_step`
    (settings ``det``, state ``dstate`` updated in place) runs on every a-priori
    error; on an alarm P becomes ``P_reset`` before the update and ``c_out[k]`` is set.

    Returns (status, row, skipped, max_trace, n_updates): status 0 ok, 1 lost positive
    definiteness at ``row``, 2 non-finite values at ``row``.
    """
    N = G.shape[0]
    n = G.shape[1]
    g = np.empty(n)
    v = np.empty(n)
    A = np.empty((n, n))
    M = np.empty((n, n))
    L = np.zeros((n, n))
    skipped = 0
    n_upd = 0
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    max_tr = tr
    for k in range(N):
        for i in range(n):
            g[i] = G[k, i]
        e = y[k]  # (6.4) a-priori prediction error
        for i in range(n):
            e -= g[i] * alpha[i]
        r = 0.0  # r = gamma^T P(t-1) gamma, v = P(t-1) gamma
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += P[i, j] * g[j]
            v[i] = s
            r += g[i] * s
        if det[0] > 0.0:
            alarm, dstate[0], dstate[1], dstate[2], dstate[3] = change_test_step(
                dstate[0], dstate[1], dstate[2], dstate[3], e, r, det[0], det[1], det[2],
                det[3],
            )  # fmt: skip
            c_out[k] = alarm
            if alarm:  # a change: start afresh from the reset covariance
                r = 0.0
                for i in range(n):
                    s = 0.0
                    for j in range(n):
                        P[i, j] = P_reset[i, j]
                        s += P_reset[i, j] * g[j]
                    v[i] = s
                    r += g[i] * s
        updated = True
        if mode == 1 and not r > threshold:  # (6.12) conditional updating
            updated = False
        elif mode == 2:  # directional forgetting
            if r > 0.0:
                ed = beta - (1.0 - beta) / r
                c = ed / (beta * (1.0 + r))
                for i in range(n):
                    alpha[i] += v[i] * e / (1.0 + r)
                if c >= 0.0:  # a downdate: Joseph-stabilized
                    joseph_update(P, v, g, c, c * (1.0 - c * r), A, M)
                else:  # forgetting exceeds the new information: add c |v v^T|
                    for i in range(n):
                        for j in range(n):
                            P[i, j] -= c * v[i] * v[j]
            else:
                updated = False
        else:
            b = beta
            if mode == 3 and tr / beta > trace_max:  # bounded: suspend forgetting
                b = 1.0
            c = 1.0 / (b + r)  # k(t) = P(t-1) gamma / (beta + r)   (6.2)
            for i in range(n):
                alpha[i] += c * v[i] * e  # (6.1)
            # (6.3) with k(t) (erratum of 5.4), Joseph form: (A P A^T + beta k k^T) / beta
            joseph_update(P, v, g, c, c * b * c, A, M)
            if b != 1.0:
                for i in range(n):
                    for j in range(n):
                        P[i, j] /= b
        if updated:
            n_upd += 1
        else:
            skipped += 1
        tr = 0.0
        ok = True
        for i in range(n):
            tr += P[i, i]
            if not (math.isfinite(alpha[i]) and math.isfinite(P[i, i])):
                ok = False
        if not (ok and math.isfinite(tr)):
            return STATUS_NOT_FINITE, k, skipped, max_tr, n_upd
        if updated and not is_spd(P, L):
            return STATUS_NOT_PD, k, skipped, max_tr, n_upd
        if tr > max_tr:
            max_tr = tr
        if record:
            for i in range(n):
                a_out[k, i] = alpha[i]
                pd_out[k, i] = P[i, i]
            tr_out[k] = tr
            e_out[k] = e
            u_out[k] = updated
        if det[0] > 0.0 and det[4] > 0.0 and c_out[k]:
            return STATUS_CHANGED, k, skipped, max_tr, n_upd
    return STATUS_OK, -1, skipped, max_tr, n_upd


@jit_inline
def rls2_step(a0, a1, p00, p01, p11, g0, g1, y, beta, mode, threshold, trace_max):
    """One two-parameter RLS step in scalars (P = [[p00, p01], [p01, p11]]).

    The single source of the n = 2 arithmetic: :func:`rls2_kernel` inlines
    it, :meth:`RecursiveLeastSquares.update` runs it as plain Python.

    Returns ``(e, updated, a0, a1, q00, q01, q11)``: the a-priori error, whether
    the estimate was updated (False: skipped by the anti-wind-up scheme,
    values unchanged) and the new estimate and covariance, not yet checked.
    """
    e = y - (g0 * a0 + g1 * a1)  # (6.4)
    v0 = p00 * g0 + p01 * g1  # P(t-1) gamma
    v1 = p01 * g0 + p11 * g1
    r = g0 * v0 + g1 * v1  # gamma^T P(t-1) gamma
    updated = True
    joseph = True
    c = 0.0
    bc = 0.0
    b = 1.0
    q00 = p00
    q01 = p01
    q11 = p11
    if mode == 1 and not r > threshold:  # (6.12) conditional updating
        updated = False
        joseph = False
    elif mode == 2:  # directional forgetting
        if r > 0.0:
            ed = beta - (1.0 - beta) / r
            c = ed / (beta * (1.0 + r))
            a0 += v0 * e / (1.0 + r)
            a1 += v1 * e / (1.0 + r)
            if c >= 0.0:
                bc = c * (1.0 - c * r)
            else:
                q00 = p00 - c * v0 * v0
                q01 = p01 - c * v0 * v1
                q11 = p11 - c * v1 * v1
                joseph = False
        else:
            updated = False
            joseph = False
    else:
        b = beta
        if mode == 3 and (p00 + p11) / beta > trace_max:  # bounded: suspend forgetting
            b = 1.0
        c = 1.0 / (b + r)  # (6.2)
        a0 += c * v0 * e  # (6.1)
        a1 += c * v1 * e
        bc = c * b * c
    if joseph:
        # (6.3) with k(t) (erratum of 5.4) in Joseph form: (A P A^T + beta k k^T) / beta
        A00 = 1.0 - c * v0 * g0
        A01 = -c * v0 * g1
        A10 = -c * v1 * g0
        A11 = 1.0 - c * v1 * g1
        M00 = A00 * p00 + A01 * p01
        M01 = A00 * p01 + A01 * p11
        M10 = A10 * p00 + A11 * p01
        M11 = A10 * p01 + A11 * p11
        q00 = M00 * A00 + M01 * A01 + bc * v0 * v0
        q01 = 0.5 * (
            (M00 * A10 + M01 * A11 + bc * v0 * v1) + (M10 * A00 + M11 * A01 + bc * v1 * v0)
        )
        q11 = M10 * A10 + M11 * A11 + bc * v1 * v1
        if b != 1.0:
            q00 /= b
            q01 /= b
            q11 /= b
    return e, updated, a0, a1, q00, q01, q11


@jit_hot
def rls2_update(st, g0, g1, y):
    """One streaming step of :meth:`RecursiveLeastSquares.update` on the state ``st`` (STREAM).

    :func:`rls2_step`, then the checks of the result: on a failure ``st`` keeps
    its estimate, covariance and counters, ``st[status]`` says which check failed
    (``st[q00..q11]`` the rejected covariance) and NaN is returned; otherwise the
    a-priori error (NaN only from NaN data on a skipped step, ``st[status]`` 0).
    """
    e, updated, a0, a1, q00, q01, q11 = rls2_step(
        st[0], st[1], st[2], st[3], st[4], g0, g1, y, st[9], int(st[10]), st[11], st[12]
    )
    st[13] = 0.0
    if not updated:
        st[5] += 1.0
        st[6] += 1.0
        return e
    if not (q00 > 0.0 and q11 > 0.0 and q00 * q11 - q01 * q01 > 0.0):
        finite = (
            math.isfinite(a0)
            and math.isfinite(a1)
            and math.isfinite(q00)
            and math.isfinite(q01)
            and math.isfinite(q11)
        )
        st[13] = STREAM_NOT_PD if finite else STREAM_DIVERGED
        st[14] = q00
        st[15] = q01
        st[16] = q11
        return math.nan
    if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(q00 + q11)):
        st[13] = STREAM_NON_FINITE
        return math.nan
    st[0] = a0
    st[1] = a1
    st[2] = q00
    st[3] = q01
    st[4] = q11
    st[5] += 1.0
    st[7] += 1.0
    tr = q00 + q11
    if tr > st[8]:
        st[8] = tr
    return e


@jit
def rls2_kernel(G, y, alpha, P, beta, mode, threshold, trace_max, record, a_out, pd_out,
                 tr_out, e_out, u_out, det, dstate, P_reset, c_out):  # fmt: skip
    """:func:`rls_kernel` for two parameters, in scalars (:func:`rls2_step`).

    Positive definiteness by the leading minors;
    five times faster than the general kernel, whose loops over n and
    Cholesky test dominate at n = 2.
    """
    N = G.shape[0]
    a0 = alpha[0]
    a1 = alpha[1]
    p00 = P[0, 0]
    p01 = 0.5 * (P[0, 1] + P[1, 0])
    p11 = P[1, 1]
    skipped = 0
    n_upd = 0
    max_tr = p00 + p11
    for k in range(N):
        if det[0] > 0.0:
            g0 = G[k, 0]
            g1 = G[k, 1]
            r = g0 * (p00 * g0 + p01 * g1) + g1 * (p01 * g0 + p11 * g1)
            alarm, dstate[0], dstate[1], dstate[2], dstate[3] = change_test_step(
                dstate[0], dstate[1], dstate[2], dstate[3], y[k] - (g0 * a0 + g1 * a1), r,
                det[0], det[1], det[2], det[3],
            )  # fmt: skip
            c_out[k] = alarm
            if alarm:  # a change: start afresh from the reset covariance
                p00 = P_reset[0, 0]
                p01 = P_reset[0, 1]
                p11 = P_reset[1, 1]
        e, updated, a0, a1, q00, q01, q11 = rls2_step(
            a0, a1, p00, p01, p11, G[k, 0], G[k, 1], y[k], beta, mode, threshold, trace_max
        )
        tr = q00 + q11
        if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(q00)
                and math.isfinite(q11) and math.isfinite(tr)):  # fmt: skip
            return STATUS_NOT_FINITE, k, skipped, max_tr, n_upd
        if updated and not (q00 > 0.0 and q00 * q11 - q01 * q01 > 0.0):
            return STATUS_NOT_PD, k, skipped, max_tr, n_upd
        if updated:
            n_upd += 1
        else:
            skipped += 1
        p00 = q00
        p01 = q01
        p11 = q11
        alpha[0] = a0
        alpha[1] = a1
        P[0, 0] = p00
        P[0, 1] = p01
        P[1, 0] = p01
        P[1, 1] = p11
        if tr > max_tr:
            max_tr = tr
        if record:
            a_out[k, 0] = a0
            a_out[k, 1] = a1
            pd_out[k, 0] = p00
            pd_out[k, 1] = p11
            tr_out[k] = tr
            e_out[k] = e
            u_out[k] = updated
        if det[0] > 0.0 and det[4] > 0.0 and c_out[k]:
            return STATUS_CHANGED, k, skipped, max_tr, n_upd
    return STATUS_OK, -1, skipped, max_tr, n_upd
