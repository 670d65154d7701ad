"""Design-time stability checks: refuse gains that make a loop unstable before a run starts.

Two linear loops of the layered controller are checked at the control period
``T``, in discrete time, exactly as the compiled step realises them: the
continuous plant sampled with a zero-order hold (the motor torques are held
over each period), the controller's Tustin filters, no extra delay (the
simulator applies the torque computed at ``t_k`` over ``[t_k, t_k+1)``).

**Motor loop** (4.4.2), for each motor i: ``J_i s^2 + D_i s`` from torque to
angle under the PD with filter ``C_m(s) = (Kp + Kd s) wc/(s + wc)`` with the
thesis's gains (:func:`~tendonarm.control.design.design_controller`). The
tension compensation ``r_m f_hat`` is taken as exact, the assumption under
which the gains place the triple pole ``-mTC`` (the pre-filter ``G_F G_m^-1``
relies on it too). Three poles per motor.

**Joint loop** (4.4.3): the nominal arm ``Mn ddq + b dq + K_env q = tau``
(Mn the controller's nominal inertia, b the joint friction) driven through
the tension loop's designed response ``G_F`` (4.16: the tensions follow
their command through the 4th-order ``fCcut`` low-pass), under the diagonal
joint PD with filter (``qTC``) and, with ``env_compensation`` on, the
positive feedback of the estimated environment torque ``Ke_hat q + De_hat
V(s) q`` (``V`` the pseudo-derivative at ``velocity_cut``). It is checked in
free motion and in contact, for every ``(Ke, De)`` of the environment's
schedule. A joint-level contact adds ``Ke``, ``De`` on its joint; a wall adds
``Ke Jn Jn^T`` (``Jn = J^T n``, the end-point Jacobian at the reference's
targets that lie inside the wall) and likewise for ``De``.

:func:`check_scenario` raises a one-line
:class:`~tendonarm.errors.ParameterError` that names the field, the pole
and the largest stable value of that field (found by bisection).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from tendonarm.control.design import ControllerDesign, design_controller, triple_pole_gains
from tendonarm.control.filters import pd_with_filter
from tendonarm.control.spec import ControllerSpec, controller_spec
from tendonarm.errors import ParameterError
from tendonarm.model.arm import end_point, end_point_jacobian
from tendonarm.model.params import SystemParams, as_array

__all__ = [
    "LoopCheck",
    "check_scenario",
    "contact_geometry",
    "joint_loop_poles",
    "motor_loop_poles",
    "stability_report",
]

# a pole on or outside the unit circle by more than round-off counts as unstable
_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class LoopCheck:
    """Closed-loop poles of one linear loop at the control period.

    Attributes
    ----------
    loop : str
        ``"motor k"``, ``"joint loop in free motion"`` or ``"joint loop in
        contact (Ke = ..., De = ...)"``.
    poles : ndarray of complex, shape (n,)
        Discrete closed-loop poles (z-plane).
    """

    loop: str
    poles: np.ndarray

    @property
    def spectral_radius(self) -> float:
        """Largest pole magnitude ``max |z|`` [-]."""
        return float(np.max(np.abs(self.poles))) if self.poles.size else 0.0

    @property
    def stable(self) -> bool:
        """Whether every pole lies strictly inside the unit circle."""
        return self.spectral_radius < 1.0 - _TOL

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {"loop": self.loop, "spectral_radius": self.spectral_radius, "stable": self.stable}


# -- building blocks --------------------------------------------------------------------
def _ss(ba: tuple[np.ndarray, np.ndarray]):
    """Controllable canonical state space of a proper discrete filter in powers of z^-1.

    With ``b``, ``a`` padded to equal length n + 1 the coefficients in ``z^-1``
    are those in descending powers of z, so this is ``scipy.signal.tf2ss``
    (without importing scipy.signal, which costs most of a second).
    """
    b, a = (np.asarray(v, dtype=np.float64) for v in ba)
    n = max(a.size, b.size) - 1
    b = np.concatenate([b, np.zeros(n + 1 - b.size)]) / a[0]
    a = np.concatenate([a, np.zeros(n + 1 - a.size)]) / a[0]
    D = np.array([[b[0]]])
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), D
    A = np.zeros((n, n))
    A[0, :] = -a[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (b[1:] - b[0] * a[1:])[None, :]
    return A, B, C, D


def _zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold sampling of ``dx/dt = A x + B u`` at period T (Van Loan)."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = B
    E = expm(big * T)
    return E[:n, :n], E[:n, n:]


def _block_diag_ss(systems):
    """Parallel, unconnected SISO state spaces as one diagonal MIMO system."""
    import scipy.linalg as sl

    A = sl.block_diag(*[s[0] for s in systems]) if systems else np.zeros((0, 0))
    B = sl.block_diag(*[s[1] for s in systems])
    C = sl.block_diag(*[s[2] for s in systems])
    D = sl.block_diag(*[s[3] for s in systems])
    n = sum(s[0].shape[0] for s in systems)
    return A.reshape(n, n), B.reshape(n, len(systems)), C.reshape(len(systems), n), D


def motor_loop_poles(
    params: SystemParams,
    design: ControllerDesign | None = None,
    motor: int = 0,
    *,
    mTC: float | None = None,
) -> np.ndarray:
    """Discrete closed-loop poles of motor ``motor``'s angle loop (4.4.2).

    Parameters
    ----------
    params : SystemParams
    design : ControllerDesign, optional
        Default ``design_controller(params)`` (the thesis's motor gains).
    motor : int
        Index of the motor, 0 .. M-1.
    mTC : float, optional
        Override the motor loop's triple pole [rad/s] (the gains of
        :func:`~tendonarm.control.design.triple_pole_gains`, thesis's form).

    Returns
    -------
    poles : ndarray of complex, shape (3,)
        Two of the ZOH-sampled ``1/(J s^2 + D s)`` and one of the filter.
    """
    T = params.controller.T
    J = as_array(params.motor.inertia)[motor]
    D = as_array(params.motor.damping)[motor]
    if mTC is None:
        d = design_controller(params) if design is None else design
        Kp, Kd, wc = d.motor_Kp[motor], d.motor_Kd[motor], d.motor_cut[motor]
    else:
        exact = False if design is None else design.exact_motor_kd
        Kp, Kd, wc = (float(v[0]) for v in triple_pole_gains([J], [D], float(mTC), exact=exact))
    Ad, Bd = _zoh(np.array([[0.0, 1.0], [0.0, -D / J]]), np.array([[0.0], [1.0 / J]]), T)
    Cp = np.array([[1.0, 0.0]])
    Ac, Bc, Cc, Dc = _ss(pd_with_filter(Kp, Kd, wc, T))
    # u = C_m(z) (0 - theta): the error and derivative filters share C_m's pole
    A_cl = np.block([[Ad - Bd @ Dc @ Cp, Bd @ Cc], [-Bc @ Cp, Ac]])
    return np.linalg.eigvals(A_cl)


def contact_geometry(params: SystemParams) -> list[np.ndarray]:
    """Joint-space shape ``G`` (N, N) of the environment in contact: ``K_env = Ke G``.

    A joint-level contact on joint j gives ``G = e_j e_j^T``. A wall gives
    ``G = Jn Jn^T`` with ``Jn = J(q)^T n`` at each of the reference's target
    configurations whose end point lies inside the wall (an empty list if
    none does: the arm is not meant to touch it). The damping is ``De G``,
    the controller's estimate ``Ke_hat G`` and ``De_hat G``.
    """
    N = params.n_joints
    env = params.environment
    if env.kind == "none":
        return []
    if env.kind == "joint":
        G = np.zeros((N, N))
        G[env.joint, env.joint] = 1.0
        return [G]
    ref = params.reference
    q0 = as_array(params.arm.q0) + (as_array(ref.offset) if ref.offset else 0.0)
    amp = as_array(ref.amplitude) if ref.amplitude else np.zeros(N)
    levels = {"hold": (0.0,), "step": (0.0, 1.0), "square": (0.0, 1.0), "sine": (-1.0, 0.0, 1.0)}
    n = as_array(env.wall_normal)
    w = as_array(env.wall_point)
    out = []
    for s in levels[ref.kind]:
        q = q0 + s * amp
        if float(-(end_point(params.arm, q) - w) @ n) > 0.0:  # inside the wall
            Jn = end_point_jacobian(params.arm, q).T @ n
            out.append(np.outer(Jn, Jn))
    return out


def joint_loop_poles(
    params: SystemParams,
    design: ControllerDesign | None = None,
    *,
    contact: np.ndarray | None = None,
    Ke: float = 0.0,
    De: float = 0.0,
    compensation: bool | None = None,
    Ke_hat: float | None = None,
    De_hat: float | None = None,
    qTC: float | None = None,
    spec: ControllerSpec | None = None,
) -> np.ndarray:
    """Discrete closed-loop poles of the joint loop (4.4.3) about a configuration.

    The controller's filters are the running controller's
    (:class:`~tendonarm.control.spec.ControllerSpec`): the joint PD's P and D
    parts (roles ``qpd_p``, ``qpd_d``), their mixing ``pd_mix``, the velocity
    estimate (``vel``), and the tension loop's designed response ``G_F``
    (:meth:`~tendonarm.control.spec.ControllerSpec.tension_response`).

    Parameters
    ----------
    params : SystemParams
    design : ControllerDesign, optional
        Default ``design_controller(params)``.
    contact : ndarray, shape (N, N), optional
        Contact geometry ``G`` (:func:`contact_geometry`); default none (free motion).
    Ke, De : float
        Environment stiffness and damping in contact (Nm/rad and Nm s/rad at
        a joint, N/m and N s/m at a wall): ``K_env = Ke G``, ``B_env = De G``.
    compensation : bool, optional
        Include the feedback of the estimated environment torque
        ``Ke_hat G q + De_hat G V q``; default: in contact and
        ``controller.env_compensation != "off"``.
    Ke_hat, De_hat : float, optional
        Override the controller's estimate (same units as Ke, De).
    qTC : float, optional
        Override the joint loop's triple pole [rad/s]: the gains of
        :func:`~tendonarm.control.design.triple_pole_gains` on ``diag(Mn)``.
    spec : ControllerSpec, optional
        Default ``controller_spec(params, design)``.

    Returns
    -------
    poles : ndarray of complex, shape (9N,)
        Arm (2N), G_F (4N), the PD's P and D filters (2N), velocity filter (N).
    """
    cp = params.controller
    spec = controller_spec(params, design) if spec is None else spec
    d = spec.design
    _, p_parts, d_parts = spec.joint_pd(qTC)
    T = cp.T
    N = params.n_joints
    G = np.zeros((N, N)) if contact is None else np.asarray(contact, dtype=np.float64)
    K = Ke * G
    B = np.diag(as_array(params.arm.friction)) + De * G
    if compensation is None:
        compensation = contact is not None and cp.env_compensation != "off"
    kh = cp.Ke_hat if Ke_hat is None else float(Ke_hat)
    dh = cp.De_hat if De_hat is None else float(De_hat)
    KeH = kh * G if compensation else np.zeros((N, N))
    DeH = dh * G if compensation else np.zeros((N, N))
    Minv = np.linalg.inv(d.Mn)
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Minv @ K, -Minv @ B]])
    Bc = np.vstack([np.zeros((N, N)), Minv])
    Ad, Bd = _zoh(A, Bc, T)
    Cq = np.hstack([np.eye(N), np.zeros((N, N))])
    Af, Bf, Cf, Df = _block_diag_ss([_ss(spec.tension_response())] * N)  # G_F (4.16)
    # the joint PD as the step runs it: C_P diagonal, C_D mixed by Mn diag(Mn)^-1
    Ap, Bp, Cp, Dp = _block_diag_ss([_ss(ba) for ba in p_parts])
    Ad_, Bd_, Cd_, Dd_ = _block_diag_ss([_ss(ba) for ba in d_parts])
    mix = spec.arrays.pd_mix
    Av, Bv, Cv, Dv = _block_diag_ss([_ss(ba) for ba in spec.role("vel").filters])
    # w: torque command = C_P (0 - q) + mix C_D (0 - q) + KeH q + DeH V q;  u = G_F w
    W = {
        "a": (-Dp - mix @ Dd_ + KeH + DeH @ Dv) @ Cq,
        "p": Cp,
        "d": mix @ Cd_,
        "v": DeH @ Cv,
    }
    sizes = {
        "a": Ad.shape[0],
        "f": Af.shape[0],
        "p": Ap.shape[0],
        "d": Ad_.shape[0],
        "v": Av.shape[0],
    }
    off = {}
    o = 0
    for k, n_k in sizes.items():
        off[k] = slice(o, o + n_k)
        o += n_k
    A_cl = np.zeros((o, o))
    # x_a+ = Ad x_a + Bd (Cf x_f + Df w);  x_f+ = Af x_f + Bf w
    A_cl[off["a"], off["a"]] = Ad
    A_cl[off["a"], off["f"]] = Bd @ Cf
    A_cl[off["f"], off["f"]] = Af
    for k, Wk in W.items():
        A_cl[off["a"], off[k]] += Bd @ Df @ Wk
        A_cl[off["f"], off[k]] += Bf @ Wk
    # controller filters, driven by -q (PD) and q (velocity)
    A_cl[off["p"], off["a"]] = -Bp @ Cq
    A_cl[off["p"], off["p"]] = Ap
    A_cl[off["d"], off["a"]] = -Bd_ @ Cq
    A_cl[off["d"], off["d"]] = Ad_
    A_cl[off["v"], off["a"]] = Bv @ Cq
    A_cl[off["v"], off["v"]] = Av
    return np.linalg.eigvals(A_cl)


def stability_report(
    params: SystemParams, design: ControllerDesign | None = None
) -> list[LoopCheck]:
    """Every checked loop of ``params``: M motor loops, the joint loop free and in contact."""
    d = design_controller(params) if design is None else design
    spec = controller_spec(params, d)
    out = [
        LoopCheck(f"motor {i + 1}", motor_loop_poles(params, d, i))
        for i in range(params.n_tendons)
    ]
    out.append(LoopCheck("joint loop in free motion", joint_loop_poles(params, spec=spec)))
    for Ke, De in _env_cases(params):
        for G in contact_geometry(params):
            out.append(
                LoopCheck(
                    f"joint loop in contact (Ke = {Ke:g}, De = {De:g})",
                    joint_loop_poles(params, contact=G, Ke=Ke, De=De, spec=spec),
                )
            )
    return out


def _env_cases(params: SystemParams) -> list[tuple[float, float]]:
    rows = params.environment.schedule()
    return sorted({(float(r[1]), float(r[2])) for r in rows if r[1] > 0.0 or r[2] > 0.0})


# -- refusing a scenario ----------------------------------------------------------------
def _largest_stable(radius: Callable[[float], float], bad: float, lo: float) -> float | None:
    """Largest value in (lo, bad) with radius < 1, by a downward scan then bisection."""
    good = None
    x = bad
    for _ in range(60):
        x *= 0.8
        if x <= lo:
            break
        if radius(x) < 1.0 - _TOL:
            good = x
            break
    if good is None:
        return None
    hi = bad
    for _ in range(40):
        mid = 0.5 * (good + hi)
        if radius(mid) < 1.0 - _TOL:
            good = mid
        else:
            hi = mid
        if hi - good < 1e-4 * hi:
            break
    return good


def _round_down(x: float) -> str:
    """``x`` rounded down to 3 significant figures (a bound the user can type)."""
    if x <= 0 or not math.isfinite(x):
        return f"{x:g}"
    e = math.floor(math.log10(x)) - 2
    return f"{math.floor(x / 10**e) * 10**e:.{max(0, -e)}f}"


def _radius(poles: np.ndarray) -> float:
    return float(np.max(np.abs(poles)))


def check_scenario(params: SystemParams) -> None:
    """Refuse ``params`` if a design-time check fails (one-line ParameterError).

    Checks, in order: the tension limit the motors can hold
    (``r_m f_max <= torque_limit``); each motor loop; the joint loop in free
    motion; the joint loop in contact without, then with, the environment
    compensation.

    Raises
    ------
    ParameterError
        Naming the field (``controller.mTC``, ``controller.qTC``,
        ``controller.Ke_hat``, ``environment.Ke`` ...), the pole and the fix.
    """
    cp = params.controller
    T = cp.T
    r = as_array(params.motor.radius)
    if cp.f_max is not None and cp.f_max * float(r.max()) > params.motor.torque_limit * (
        1 + 1e-12
    ):
        raise ParameterError(
            f"controller.f_max = {cp.f_max:g} N needs r_m f_max = {cp.f_max * r.max():.3g} Nm, "
            f"more than motor.torque_limit = {params.motor.torque_limit:g} Nm; keep f_max <= "
            f"{params.motor.torque_limit / r.max():.4g} N"
        )
    d = design_controller(params)
    spec = controller_spec(params, d)
    for i in range(params.n_tendons):
        rad = _radius(motor_loop_poles(params, d, i))
        if rad >= 1.0 - _TOL:

            def motor_radius(m, i=i):
                return _safe(lambda: motor_loop_poles(params, d, i, mTC=m))

            J = as_array(params.motor.inertia)[i]
            D = as_array(params.motor.damping)[i]
            best = _largest_stable(motor_radius, cp.mTC, D / J / 3.0)
            raise ParameterError(
                f"controller.mTC = {cp.mTC:g} rad/s makes the motor loop of motor {i + 1} "
                f"unstable at T = {T:g} s (pole |z| = {rad:.4f}); "
                + (
                    f"keep mTC below {_round_down(best)} rad/s"
                    if best
                    else "no mTC is stable at this T; shorten controller.T"
                )
            )
    rad = _radius(joint_loop_poles(params, spec=spec))
    if rad >= 1.0 - _TOL:
        best = _largest_stable(
            lambda v: _safe(lambda: joint_loop_poles(params, spec=spec, qTC=v)), cp.qTC, 0.0
        )
        raise ParameterError(
            f"controller.qTC = {cp.qTC:g} rad/s makes the joint loop unstable in free motion "
            f"at T = {T:g} s with G_F at fCcut = {cp.fCcut:g} rad/s (pole |z| = {rad:.4f}); "
            + (f"keep qTC below {_round_down(best)} rad/s" if best else "lower qTC")
        )
    unit = {"joint": "Nm/rad", "wall": "N/m"}.get(params.environment.kind, "")
    for Ke, De in _env_cases(params):
        for G in contact_geometry(params):
            env = dict(contact=G, Ke=Ke, De=De)
            rad = _radius(joint_loop_poles(params, spec=spec, compensation=False, **env))
            if rad >= 1.0 - _TOL:
                best = _largest_stable(
                    lambda v, env=env: _safe(
                        lambda: joint_loop_poles(
                            params, spec=spec, compensation=False, qTC=v, **env
                        )
                    ),
                    cp.qTC,
                    0.0,
                )
                raise ParameterError(
                    f"controller.qTC = {cp.qTC:g} rad/s makes the joint loop unstable in contact "
                    f"with environment.Ke = {Ke:g} {unit}, De = {De:g} at T = {T:g} s "
                    f"(pole |z| = {rad:.4f}); "
                    + (
                        f"keep qTC below {_round_down(best)} rad/s"
                        if best
                        else "lower qTC or soften the environment"
                    )
                )
            if cp.env_compensation == "off":
                continue
            rad = _radius(joint_loop_poles(params, spec=spec, **env))
            if rad < 1.0 - _TOL:
                continue
            # blame De_hat if the loop is stable without it, else Ke_hat
            no_d = _radius(joint_loop_poles(params, spec=spec, De_hat=0.0, **env))
            name = "De_hat" if no_d < 1.0 - _TOL and cp.De_hat > 0 else "Ke_hat"
            value = getattr(cp, name)

            def comp_radius(v, env=env, name=name):
                return _radius(joint_loop_poles(params, spec=spec, **env, **{name: v}))

            best = _largest_stable(comp_radius, value, 0.0)
            raise ParameterError(
                f"controller.{name} = {value:g} makes the joint loop unstable in contact with "
                f"environment.Ke = {Ke:g} {unit}, De = {De:g} under env_compensation = "
                f"{cp.env_compensation!r} at T = {T:g} s (pole |z| = {rad:.4f}); "
                + (
                    f"keep {name} below {_round_down(best)}"
                    if best
                    else f'lower {name} or set env_compensation = "off"'
                )
            )


def _safe(fn: Callable[[], np.ndarray]) -> float:
    """Spectral radius of ``fn()``, inf where the gains cannot be formed (a pole too slow)."""
    try:
        return _radius(fn())
    except ValueError:  # ParameterError included: e.g. 3 p - b/J <= 0
        return math.inf
