"""Tendon routing of an arm with N joints and M tendons (thesis 4.3, Appendix B).

Every tendon k runs from motor pulley k (radius ``r_m[k]``) over the joint
pulleys; the (M, N) tendon Jacobian ``Jj`` holds the signed pulley radii
(``cp.Jj``). From it follow

- the spring elongations ``l = r_m theta_m + Jj q``  (4.1),
- the joint torques ``tau_j = -Jj^T f``  (4.2),
- the joint stiffness ``K_j = Jj^T diag(z) Jj``  (4.10), with ``z = df/dl``
  the tendon stiffnesses,
- its N(N+1)/2 independent entries ``s_j = H z``  (4.13), in the order of the
  thesis's loop (upper triangle row by row: k11, k12, k22 for N = 2),
- and, with the affine stiffness law ``z = c f + d`` of the SAT spring (4.8),
  the extended Jacobian ``J_a^T = [-Jj^T; H diag(c)]``  (4.14), so that
  ``[tau_j; s_j - H d] = J_a^T f``.

All functions are pure numpy. Those taking per-sample vectors also accept
time-major stacks (leading axes are broadcast), e.g. ``f`` of shape
(n_steps, M) gives ``tau_j`` of shape (n_steps, N).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "elongation",
    "extended_jacobian_T",
    "joint_stiffness_matrix",
    "joint_torque",
    "stiffness_map",
    "stiffness_vector",
    "upper_triangle_indices",
]


def _jacobian(Jj) -> np.ndarray:
    Jj = np.asarray(Jj, dtype=np.float64)
    if Jj.ndim != 2:
        raise ValueError(f"Jj must be an (M, N) matrix, got shape {Jj.shape}")
    return Jj


def upper_triangle_indices(n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the N(N+1)/2 stiffness entries, in the thesis's order.

    The thesis's loop (Appendix B, "Equation 4.13") runs ``(1,1), (1,2), ...,
    (1,N), (2,2), ...``: the upper triangle row by row, which is
    :func:`numpy.triu_indices` order.

    Returns
    -------
    rows, cols : ndarray of int, shape (N(N+1)/2,)
    """
    return np.triu_indices(int(n_joints))


def elongation(theta_m, q, r_m, Jj) -> np.ndarray:
    """Spring elongations ``l = r_m theta_m + Jj q``  (4.1).

    Parameters
    ----------
    theta_m : array_like, shape (..., M)
        Motor angles [rad].
    q : array_like, shape (..., N)
        Joint angles [rad].
    r_m : array_like, shape (M,)
        Motor pulley radii [m].
    Jj : array_like, shape (M, N)
        Tendon Jacobian [m].

    Returns
    -------
    l : ndarray, shape (..., M)
        Elongations [m]; negative means a slack tendon.
    """
    Jj = _jacobian(Jj)
    theta_m = np.asarray(theta_m, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    return np.asarray(r_m, dtype=np.float64) * theta_m + q @ Jj.T  # (4.1)


def joint_torque(f, Jj) -> np.ndarray:
    """Joint torques from tendon tensions ``tau_j = -Jj^T f``  (4.2).

    Parameters
    ----------
    f : array_like, shape (..., M)
        Tendon tensions [N].
    Jj : array_like, shape (M, N)
        Tendon Jacobian [m].

    Returns
    -------
    tau_j : ndarray, shape (..., N)
        Joint torques [Nm].
    """
    Jj = _jacobian(Jj)
    return -(np.asarray(f, dtype=np.float64) @ Jj)  # (4.2)


def joint_stiffness_matrix(z, Jj) -> np.ndarray:
    """Joint stiffness matrix ``K_j = Jj^T diag(z) Jj``  (4.10).

    Parameters
    ----------
    z : array_like, shape (..., M)
        Tendon stiffnesses ``df/dl`` [N/m].
    Jj : array_like, shape (M, N)
        Tendon Jacobian [m].

    Returns
    -------
    K_j : ndarray, shape (..., N, N)
        Symmetric joint stiffness [Nm/rad]; positive definite when every
        ``z > 0`` and ``rank(Jj) = N``.
    """
    Jj = _jacobian(Jj)
    z = np.asarray(z, dtype=np.float64)
    K = np.einsum("ka,...k,kb->...ab", Jj, z, Jj)  # (4.10)
    # the products round differently above and below the diagonal: make K exactly symmetric
    return 0.5 * (K + np.swapaxes(K, -1, -2))


def stiffness_map(Jj) -> np.ndarray:
    """The matrix ``H`` with ``s_j = H z``  (4.13), built as the thesis's loop.

    Row t belongs to the stiffness entry ``k_ab`` (``a <= b``, upper triangle
    row by row, :func:`upper_triangle_indices`) and holds
    ``H[t, k] = Jj[k, a] Jj[k, b]``: the thesis's
    ``cp.H(t,:) = cp.Jj(:,i2)' * diag(cp.Jj(:,i1))``.

    Parameters
    ----------
    Jj : array_like, shape (M, N)
        Tendon Jacobian [m].

    Returns
    -------
    H : ndarray, shape (N(N+1)/2, M)
        [m^2]; for N = 2 the rows are k11, k12, k22.
    """
    Jj = _jacobian(Jj)
    rows, cols = upper_triangle_indices(Jj.shape[1])
    return (Jj[:, rows] * Jj[:, cols]).T + 0.0  # (4.13); "+ 0.0" turns -0.0 into 0.0


def stiffness_vector(K_j) -> np.ndarray:
    """The independent entries ``s_j`` of a joint stiffness matrix, in the order of ``H``.

    Parameters
    ----------
    K_j : array_like, shape (..., N, N)
        Joint stiffness [Nm/rad].

    Returns
    -------
    s_j : ndarray, shape (..., N(N+1)/2)
        Upper-triangular entries, row by row (k11, k12, k22 for N = 2), so
        that ``stiffness_vector(joint_stiffness_matrix(z, Jj)) == stiffness_map(Jj) @ z``.
    """
    K_j = np.asarray(K_j, dtype=np.float64)
    if K_j.ndim < 2 or K_j.shape[-1] != K_j.shape[-2]:
        raise ValueError(f"K_j must be (..., N, N), got shape {K_j.shape}")
    rows, cols = upper_triangle_indices(K_j.shape[-1])
    return K_j[..., rows, cols]


def extended_jacobian_T(Jj, c) -> np.ndarray:
    """Extended Jacobian ``J_a^T = [-Jj^T; H diag(c)]``  (4.14).

    With the affine tendon stiffness ``z = c f + d`` (4.8),
    ``[tau_j; s_j - H d] = J_a^T f``. The upper block is ``-Jj^T`` as in the
    thesis's code (``cp.JaT = [-cp.Jj'; cp.HC]``), consistent with (4.2).

    Parameters
    ----------
    Jj : array_like, shape (M, N)
        Tendon Jacobian [m].
    c : array_like, shape (M,)
        Stiffness slopes ``dz/df`` [1/m] (the SAT rate ``a2``).

    Returns
    -------
    JaT : ndarray, shape (N(N+3)/2, M)
        Rows 0..N-1 in [m], the remaining N(N+1)/2 rows in [m^2/m = m].
    """
    Jj = _jacobian(Jj)
    c = np.asarray(c, dtype=np.float64)
    if c.shape != (Jj.shape[0],):
        raise ValueError(f"c must have shape ({Jj.shape[0]},), got {c.shape}")
    return np.vstack([-Jj.T, stiffness_map(Jj) * c]) + 0.0  # (4.14), without -0.0
