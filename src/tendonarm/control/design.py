"""The controller's derived quantities (Appendix B's set-up, chapter 4).

:func:`design_controller` turns a :class:`~tendonarm.model.params.SystemParams`
into a frozen :class:`ControllerDesign`: the nominal inertia, the stiffness
map and extended Jacobian of the allocation (4.13, 4.14), the stiffness
offsets and the PD gains of the motors (4.4.2) and joints (4.4.3). For the
thesis's preset ``arm2x6`` every number equals the thesis's own code run in
GNU Octave (``tests/data/reference/seed_setup.json``). The filters built from
these numbers are in :mod:`tendonarm.control.spec` (what runs) and
:mod:`tendonarm.control.thesis` (what the thesis's set-up code computes).

Triple-pole placement. A plant ``J s^2 + b s`` under the PD with filter
``C(s) = (Kp + Kd s) wc/(s + wc)`` has the closed-loop polynomial
``J s^3 + (b + J wc) s^2 + wc (b + Kd) s + wc Kp``; it equals
``J (s + p)^3`` for

``wc = 3 p - b/J``, ``Kd = 3 J p^2 / wc - b``, ``Kp = J p^3 / wc``.

The joint gains (``qTC``) use exactly this. The thesis's motor gains (``mTC``)
omit the ``- b`` in ``Kd`` (erratum, design.md section 5); they are
reproduced by default, and ``exact_motor_kd=True`` gives the exact placement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.errors import ParameterError
from tendonarm.model.arm import mass_matrix
from tendonarm.model.params import SystemParams, as_array
from tendonarm.model.routing import extended_jacobian_T, stiffness_map

__all__ = [
    "ControllerDesign",
    "design_controller",
    "format_vector",
    "pd_with_filter_s",
    "triple_pole_gains",
]


def triple_pole_gains(inertia, damping, pole, *, exact: bool = True):
    """PD-with-filter gains placing a triple pole at ``-pole`` for ``J s^2 + b s``.

    Parameters
    ----------
    inertia : array_like, shape (K,)
        ``J`` [kg m^2].
    damping : array_like, shape (K,)
        ``b`` [Nm s/rad].
    pole : float
        Triple pole [rad/s].
    exact : bool
        True: ``Kd = 3 J p^2 / wc - b`` (exact placement). False: the thesis's
        motor formula without ``- b``.

    Returns
    -------
    Kp : ndarray, shape (K,)
        [Nm/rad].
    Kd : ndarray, shape (K,)
        [Nm s/rad].
    wc : ndarray, shape (K,)
        Filter pole [rad/s], ``3 p - b/J``.
    """
    J = np.asarray(inertia, dtype=np.float64)
    b = np.asarray(damping, dtype=np.float64)
    wc = 3.0 * pole - b / J
    Kd = 3.0 * pole**2 * J / wc - (b if exact else 0.0)
    Kp = pole**3 * J / wc
    return Kp, Kd, wc


@dataclass(frozen=True, eq=False)
class ControllerDesign:
    """Derived quantities of the layered controller. Arrays must not be modified.

    Attributes
    ----------
    name : str
        The system's name.
    T : float
        Control period [s].
    nominal_q : ndarray, shape (N,)
        Configuration of the nominal inertia [rad].
    Mn : ndarray, shape (N, N)
        Nominal inertia ``M(nominal_q)`` [kg m^2] (``cp.Mn``).
    H : ndarray, shape (S, M)
        Stiffness map ``s_j = H z`` [m^2], S = N(N+1)/2 (4.13).
    JaT : ndarray, shape (N + S, M)
        Extended Jacobian ``[-Jj^T; H diag(c)]`` [m] (4.14).
    pinvJaT : ndarray, shape (M, N + S)
        Its Moore-Penrose pseudo-inverse (``numpy.linalg.pinv``) [1/m].
    allocation_rank : int
        Rank of ``JaT``; below N + S, torque and stiffness are not
        independently reachable.
    c, d : ndarray, shape (M,)
        Tendon stiffness law ``z = c f + d`` of the controller's spring (4.8):
        ``c = a2`` [1/m], ``d = -a2 a3`` [N/m] (= ``a1 a2`` for ``a3 = -a1``).
    Hd : ndarray, shape (S,)
        ``H d`` [Nm/rad] (``cp.Hd``).
    medisj : ndarray, shape (S,)
        Stiffness with every tension at ``fmax/2``: ``H c fmax/2 + Hd``
        [Nm/rad] (``cp.medisj``).
    stiffness_ref : ndarray, shape (S,)
        The commanded stiffness: ``controller.stiffness_ref`` or ``medisj``.
    fmax, fmin : float
        Tension limits [N].
    motor_Kp, motor_Kd, motor_cut : ndarray, shape (M,)
        Motor PD with filter [Nm/rad], [Nm s/rad], [rad/s] (``cp.Kp``,
        ``cp.Kd``, ``cp.mcut``).
    joint_Kp, joint_Kd, joint_cut : ndarray, shape (N,)
        Joint PD with filter (``cp.qKp``, ``cp.qKd``, ``cp.qcut``).
    exact_motor_kd : bool
        Whether ``motor_Kd`` is the exact triple-pole placement.

    See Also
    --------
    tendonarm.design_controller : Makes it.
    """

    name: str
    T: float
    nominal_q: np.ndarray
    Mn: np.ndarray
    H: np.ndarray
    JaT: np.ndarray
    pinvJaT: np.ndarray
    allocation_rank: int
    c: np.ndarray
    d: np.ndarray
    Hd: np.ndarray
    medisj: np.ndarray
    stiffness_ref: np.ndarray
    fmax: float
    fmin: float
    motor_Kp: np.ndarray
    motor_Kd: np.ndarray
    motor_cut: np.ndarray
    joint_Kp: np.ndarray
    joint_Kd: np.ndarray
    joint_cut: np.ndarray
    exact_motor_kd: bool

    @property
    def n_joints(self) -> int:
        """N."""
        return self.Mn.shape[0]

    @property
    def n_tendons(self) -> int:
        """M."""
        return self.H.shape[1]

    def to_dict(self) -> dict[str, Any]:
        """The design as JSON-ready lists and floats.

        Returns
        -------
        dict
            With the keys of ``tests/data/reference/seed_setup.json`` where shared.
        """

        def lst(x):
            return np.asarray(x, dtype=np.float64).tolist()

        return {
            "name": self.name,
            "T": self.T,
            "nominal_q": lst(self.nominal_q),
            "Mn": lst(self.Mn),
            "H": lst(self.H),
            "JaT": lst(self.JaT),
            "pinvJaT": lst(self.pinvJaT),
            "allocation_rank": self.allocation_rank,
            "c": lst(self.c),
            "d": lst(self.d),
            "Hd": lst(self.Hd),
            "medisj": lst(self.medisj),
            "stiffness_ref": lst(self.stiffness_ref),
            "fmax": float(self.fmax),
            "fmin": float(self.fmin),
            "motor_Kp": lst(self.motor_Kp),
            "motor_Kd": lst(self.motor_Kd),
            "motor_cut": lst(self.motor_cut),
            "joint_Kp": lst(self.joint_Kp),
            "joint_Kd": lst(self.joint_Kd),
            "joint_cut": lst(self.joint_cut),
            "exact_motor_kd": self.exact_motor_kd,
        }

    def to_table(self) -> str:
        """A readable multi-line summary (what ``tendonarm design`` prints).

        Returns
        -------
        str
        """
        N, M = self.n_joints, self.n_tendons
        S = N * (N + 1) // 2
        out = [
            f"controller design of {self.name!r}: N = {N} joints, M = {M} tendons, "
            f"T = {self.T:g} s",
            "",
            f"nominal inertia Mn [kg m^2] at q = {format_vector(self.nominal_q)} rad",
            *_fmt_mat(self.Mn),
            "",
            f"stiffness map H [m^2] ({S} x {M}, rows k_ab in upper-triangle order)",
            *_fmt_mat(self.H),
            "",
            f"extended Jacobian J_a^T [m] ({N + S} x {M}, rank {self.allocation_rank})",
            *_fmt_mat(self.JaT),
            "",
            f"pinv(J_a^T) [1/m] ({M} x {N + S})",
            *_fmt_mat(self.pinvJaT),
            "",
            f"tension limits       f_min = {self.fmin:.6g} N, f_max = {self.fmax:.6g} N",
            f"H d      [Nm/rad]    {format_vector(self.Hd)}",
            f"medisj   [Nm/rad]    {format_vector(self.medisj)}  (all tensions at f_max/2)",
            f"s_j^d    [Nm/rad]    {format_vector(self.stiffness_ref)}",
            "",
            "motor PD with filter"
            + (" (exact triple pole)" if self.exact_motor_kd else " (thesis's Kd, no - D)"),
            f"  Kp   [Nm/rad]      {format_vector(self.motor_Kp)}",
            f"  Kd   [Nm s/rad]    {format_vector(self.motor_Kd)}",
            f"  cut  [rad/s]       {format_vector(self.motor_cut)}",
            "joint PD with filter (exact triple pole)",
            f"  Kp   [Nm/rad]      {format_vector(self.joint_Kp)}",
            f"  Kd   [Nm s/rad]    {format_vector(self.joint_Kd)}",
            f"  cut  [rad/s]       {format_vector(self.joint_cut)}",
        ]
        return "\n".join(out)

    def __str__(self) -> str:
        return self.to_table()


def format_vector(x) -> str:
    """``[a, b, ...]`` with 6 significant digits (no ``-0``), as ``tendonarm design`` prints."""
    return "[" + ", ".join(f"{v + 0.0:.6g}" for v in np.atleast_1d(x)) + "]"  # no "-0"


def _fmt_mat(A) -> list[str]:
    return ["  " + " ".join(f"{v + 0.0:12.6g}" for v in row) for row in np.atleast_2d(A)]


def design_controller(params: SystemParams, *, exact_motor_kd: bool = False) -> ControllerDesign:
    """Derive the controller of ``params`` as the thesis's Appendix B does.

    Parameters
    ----------
    params : SystemParams
    exact_motor_kd : bool
        False (default): the thesis's motor gains ``mcut = 3 mTC - D/J``,
        ``Kd = 3 mTC^2 J / mcut``, ``Kp = mTC^3 J / mcut``. True: the exact
        triple-pole placement for ``J s^2 + D s``, ``Kd = 3 mTC^2 J / mcut - D``
        (the form the thesis's joint ``qKd`` has).

    Returns
    -------
    ControllerDesign

    Raises
    ------
    ParameterError
        A PD filter pole ``3 p - b/J`` is not positive (the triple pole is
        too slow for the plant's own damping).

    See Also
    --------
    tendonarm.ControllerDesign : What it returns.
    tendonarm.analysis.joint_loop : The joint loop as a linear model.
    tendonarm.simulate : Runs the design.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 4.4 (the layered controller: motor, tension, stiffness
       and joint loops) and appendix B (the set-up code whose numbers this reproduces).
    .. [2] K. Ohnishi, M. Shibata and T. Murakami, "Motion control for advanced mechatronics,"
       *IEEE/ASME Transactions on Mechatronics*, vol. 1, no. 1, pp. 56-67, 1996.
    .. [3] T. Murakami, F. Yu and K. Ohnishi, "Torque sensorless control in
       multidegree-of-freedom manipulator," *IEEE Transactions on Industrial Electronics*, vol. 40,
       no. 2, pp. 259-265, 1993.
    .. [4] G. F. Franklin, J. D. Powell and M. L. Workman, *Digital Control of Dynamic Systems*,
       3rd ed. Addison-Wesley, 1998 (Tustin discretisation of the filters).
    """
    cp = params.controller
    T = cp.T
    Jj = params.Jj_array
    q_nom = as_array(cp.nominal_q if cp.nominal_q is not None else params.arm.q0)
    Mn = mass_matrix(params.arm, q_nom)  # (4.5) at the nominal configuration (cp.Mn)

    spring = cp.spring
    a2, a3 = as_array(spring.a2), as_array(spring.a3)
    c = a2.copy()  # z = df/dl = a2 (f - a3) = c f + d  (4.8)
    d = -a2 * a3  # = a1 a2 for the thesis's a3 = -a1 (cp.Hd)
    H = stiffness_map(Jj)  # (4.13)
    JaT = extended_jacobian_T(Jj, c)  # (4.14)
    pinvJaT = np.linalg.pinv(JaT)
    rank = int(np.linalg.matrix_rank(JaT))
    Hd = H @ d
    fmax, fmin = float(params.f_max), float(params.f_min)
    medisj = H @ (c * fmax / 2.0) + Hd  # cp.medisj
    s_ref = as_array(cp.stiffness_ref) if cp.stiffness_ref is not None else medisj.copy()

    Jm, Dm = as_array(params.motor.inertia), as_array(params.motor.damping)
    mKp, mKd, mcut = triple_pole_gains(Jm, Dm, cp.mTC, exact=exact_motor_kd)  # (4.4.2)
    _check_cut("mTC", cp.mTC, mcut, "motor", Dm / Jm)
    Mn_ii = np.diag(Mn).copy()
    b_j = as_array(params.arm.friction)
    qKp, qKd, qcut = triple_pole_gains(Mn_ii, b_j, cp.qTC, exact=True)  # (4.4.3)
    _check_cut("qTC", cp.qTC, qcut, "joint", b_j / Mn_ii)

    return ControllerDesign(
        name=params.name,
        T=T,
        nominal_q=q_nom,
        Mn=Mn,
        H=H,
        JaT=JaT,
        pinvJaT=pinvJaT,
        allocation_rank=rank,
        c=c,
        d=d,
        Hd=Hd,
        medisj=medisj,
        stiffness_ref=s_ref,
        fmax=fmax,
        fmin=fmin,
        motor_Kp=mKp,
        motor_Kd=mKd,
        motor_cut=mcut,
        joint_Kp=qKp,
        joint_Kd=qKd,
        joint_cut=qcut,
        exact_motor_kd=bool(exact_motor_kd),
    )


def pd_with_filter_s(Kp: float, Kd: float, wc: float) -> tuple[np.ndarray, np.ndarray]:
    """The PD with filter ``(Kp + Kd s) wc/(s + wc)`` in continuous time, (num, den) in s."""
    return np.array([Kd * wc, Kp * wc]), np.array([1.0, wc])


def _check_cut(name: str, pole: float, cut: np.ndarray, what: str, ratio: np.ndarray) -> None:
    bad = np.flatnonzero(~(cut > 0.0))
    if bad.size:
        k = int(bad[0])
        raise ParameterError(
            f"ControllerParams.{name} = {pole:g} rad/s is too slow for {what} {k + 1}: "
            f"3 {name} must exceed b/J = {ratio[k]:.4g} rad/s so that the PD filter pole "
            "3 p - b/J is positive"
        )
