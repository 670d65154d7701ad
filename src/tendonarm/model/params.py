"""Parameters of a tendon arm, its environment, sensors and controller.

Every parameter set is a frozen dataclass in SI units with angles in radians.
Vectors are stored as tuples of floats (hashable, printable, TOML-friendly);
the ``*_array`` helpers and :func:`as_array` return numpy views for the maths.
Each class validates itself on construction and raises
:class:`~tendonarm.errors.ParameterError` with a one-line message naming the
field and the fix.

Symbols follow the thesis (Appendix B): ``N`` joints, ``M`` tendons/motors,
``Jj`` the (M, N) tendon Jacobian, ``l = r_m theta_m + Jj q`` the spring
elongations.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import MISSING, dataclass, field, fields, is_dataclass, replace
from typing import Any, Literal

import numpy as np

from tendonarm.errors import ParameterError

__all__ = [
    "ArmParams",
    "ControllerParams",
    "EnvironmentParams",
    "ForceParams",
    "HysteresisParams",
    "MotorParams",
    "ReferenceParams",
    "SensorParams",
    "SpringParams",
    "SystemParams",
    "apply_changes",
    "as_array",
    "field_default",
]


def as_array(values: Any) -> np.ndarray:
    """Return ``values`` (tuple, nested tuple or scalar) as a float64 array."""
    return np.asarray(values, dtype=np.float64)


def _vec(
    obj: Any,
    name: str,
    n: int | None = None,
    *,
    min_value: float | None = None,
    strict: bool = False,
    ref: str | None = None,
) -> tuple[float, ...]:
    """Normalise a field to a tuple of finite floats and check its length and sign."""
    value = getattr(obj, name)
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise ParameterError(
            f"{type(obj).__name__}.{name} must be a list of numbers, got {value!r}"
        ) from None
    if arr.ndim != 1:
        raise ParameterError(
            f"{type(obj).__name__}.{name} must be a flat list, got shape {arr.shape}"
        )
    if n is not None and arr.size != n:
        if ref is not None:  # name the field that fixed the count, so either can be corrected
            raise ParameterError(
                f"{type(obj).__name__}.{name} has {arr.size} entries but "
                f"{type(obj).__name__}.{ref} has {n}; give both the same length"
            )
        raise ParameterError(
            f"{type(obj).__name__}.{name} has {arr.size} entries but {n} are needed"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{type(obj).__name__}.{name} contains NaN or inf: {value!r}")
    if min_value is not None:
        bad = arr <= min_value if strict else arr < min_value
        if np.any(bad):
            rel = ">" if strict else ">="
            raise ParameterError(
                f"{type(obj).__name__}.{name} must be {rel} {min_value} "
                f"(got {arr.tolist()}); check the sign and units (SI)"
            )
    out = tuple(float(x) for x in arr)
    object.__setattr__(obj, name, out)
    return out


def _scalar(obj: Any, name: str, *, min_value: float | None = None, strict: bool = False) -> float:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ParameterError(f"{type(obj).__name__}.{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{type(obj).__name__}.{name} must be finite, got {value!r}")
    if min_value is not None and (v <= min_value if strict else v < min_value):
        rel = ">" if strict else ">="
        raise ParameterError(f"{type(obj).__name__}.{name} must be {rel} {min_value}, got {v}")
    object.__setattr__(obj, name, v)
    return v


def _choice(obj: Any, name: str, options: tuple[str, ...]) -> str:
    value = getattr(obj, name)
    if value not in options:
        raise ParameterError(
            f"{type(obj).__name__}.{name} must be one of {', '.join(options)}; got {value!r}"
        )
    return value


def _flag(obj: Any, name: str) -> bool:
    value = getattr(obj, name)
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(f"{type(obj).__name__}.{name} must be true or false, got {value!r}")
    object.__setattr__(obj, name, bool(value))
    return bool(value)


@dataclass(frozen=True)
class ArmParams:
    """A planar serial arm of N revolute joints (Appendix A, errata fixed).

    Parameters
    ----------
    mass : tuple of float, shape (N,)
        Link masses ``m_i`` [kg].
    length : tuple of float, shape (N,)
        Link lengths ``L_i`` (joint to next joint) [m].
    com : tuple of float, shape (N,)
        Distance from joint i to the centre of mass of link i, ``l_gi`` [m].
    inertia : tuple of float, shape (N,)
        Moment of inertia of link i about its centre of mass, ``I_i`` [kg m^2].
        The thesis uses ``I = m (L^2 + w^2) / 12`` with ``w = 2 R``
        (:meth:`from_seed_links`).
    friction : tuple of float, shape (N,)
        Joint viscous friction ``b_i`` [Nm s/rad] (``cp.la``).
    q0 : tuple of float, shape (N,)
        Initial joint angles [rad].
    gravity : bool
        Whether gravity acts in the plane of the arm (``sp.gswi``; the thesis's
        arm moves in a horizontal plane, so False).
    g : float
        Gravitational acceleration [m/s^2].
    """

    mass: tuple[float, ...]
    length: tuple[float, ...]
    com: tuple[float, ...]
    inertia: tuple[float, ...]
    friction: tuple[float, ...]
    q0: tuple[float, ...]
    gravity: bool = False
    g: float = 9.81

    def __post_init__(self) -> None:
        m = _vec(self, "mass", min_value=0.0, strict=True)
        n = len(m)
        _vec(self, "length", n, min_value=0.0, strict=True, ref="mass")
        _vec(self, "com", n, min_value=0.0, ref="mass")
        _vec(self, "inertia", n, min_value=0.0, ref="mass")
        _vec(self, "friction", n, min_value=0.0, ref="mass")
        _vec(self, "q0", n, ref="mass")
        _flag(self, "gravity")
        _scalar(self, "g", min_value=0.0)

    @property
    def n_joints(self) -> int:
        """Number of joints N."""
        return len(self.mass)

    @classmethod
    def from_seed_links(cls, mass, length, com, friction, pulley_radius, q0, **kw) -> ArmParams:
        """Links as the thesis describes them: ``I = m (L^2 + (2R)^2) / 12`` (``cp.Ja``).

        Parameters
        ----------
        mass, length, com, friction, pulley_radius, q0 : sequence of float, (N,)
            Link masses [kg], lengths [m], centre-of-mass distances [m], joint
            viscous frictions [Nm s/rad], joint pulley radii R [m] (the link
            width is 2R) and initial joint angles [rad].
        **kw
            Other :class:`ArmParams` fields.

        Returns
        -------
        ArmParams
        """
        m, L, R = (np.asarray(v, dtype=float) for v in (mass, length, pulley_radius))
        inertia = m * (L**2 + (2.0 * R) ** 2) / 12.0
        return cls(
            mass=tuple(m),
            length=tuple(L),
            com=tuple(com),
            inertia=tuple(inertia),
            friction=tuple(friction),
            q0=tuple(q0),
            **kw,
        )


@dataclass(frozen=True)
class MotorParams:
    """M motors, one per tendon: ``J_m ddtheta + D_m dtheta = tau_m - r_m f``.

    Parameters
    ----------
    inertia : tuple of float, shape (M,)
        Rotor plus pulley inertia ``J_m`` [kg m^2] (``cp.Jp``).
    damping : tuple of float, shape (M,)
        Viscous friction ``D_m`` [Nm s/rad] (``cp.Dp``).
    radius : tuple of float, shape (M,)
        Pulley radius ``r_m`` [m] (``cp.rp``).
    torque_limit : float
        Saturation of the motor torque ``|tau_m| <= torque_limit`` [Nm]
        (``sp.trqlimit``).
    """

    inertia: tuple[float, ...]
    damping: tuple[float, ...]
    radius: tuple[float, ...]
    torque_limit: float = 3.0

    def __post_init__(self) -> None:
        n = len(_vec(self, "inertia", min_value=0.0, strict=True))
        _vec(self, "damping", n, min_value=0.0, ref="inertia")
        _vec(self, "radius", n, min_value=0.0, strict=True, ref="inertia")
        _scalar(self, "torque_limit", min_value=0.0, strict=True)

    @property
    def n_motors(self) -> int:
        """Number of motors M."""
        return len(self.inertia)


@dataclass(frozen=True)
class SpringParams:
    """Exponential SAT spring ``f_a(l) = a1 exp(a2 l) + a3`` (2.3, 4.6), one per tendon.

    The thesis's code takes ``a3 = -a1`` so that an unstretched spring carries
    no force; a slack tendon (``l < 0``) carries none either.

    Parameters
    ----------
    a1 : tuple of float, shape (M,)
        Scale [N].
    a2 : tuple of float, shape (M,)
        Exponential rate [1/m]; also the stiffness slope ``c = dz/df``.
    a3 : tuple of float, shape (M,), optional
        Offset [N]; default ``-a1``.
    """

    a1: tuple[float, ...]
    a2: tuple[float, ...]
    a3: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        n = len(_vec(self, "a1", min_value=0.0, strict=True))
        _vec(self, "a2", n, min_value=0.0, strict=True, ref="a1")
        if self.a3 is None:
            object.__setattr__(self, "a3", tuple(-a for a in self.a1))
        _vec(self, "a3", n, ref="a1")

    @property
    def n_springs(self) -> int:
        """Number of springs M."""
        return len(self.a1)


@dataclass(frozen=True)
class HysteresisParams:
    """Rate-independent hysteresis of the plant's SAT springs (design.md section 2).

    The plant force is ``f_r = max(0, f_b(l) + h)``: the backbone ``f_b`` of
    the plant's own exponential constants plus a hysteretic force ``h`` that
    follows a rate-independent, Bouc-Wen-like first-order law

    ``dh/dt = rate * |dl/dt| * (sign(dl/dt) * h_max(l) - h)``,
    ``h_max(l) = width * tanh(ratio * f_b(l) / width)``,

    so that stretching runs above the backbone and shrinking below it, the
    loop closes at slack (``h_max(0) = 0``) and widens with force up to
    ``width``.

    Parameters
    ----------
    width : tuple of float, shape (M,)
        Saturation of the hysteretic force [N]. The thesis's plant spring
        ``mp.SAT`` has a third row (about 5 N) that it keeps when it switches
        the approximation constants; we read it as this width.
    ratio : float
        Small-force slope of ``h_max`` with respect to the backbone force [-].
    rate : float
        Inverse elongation over which a reversal settles [1/m] (the thesis's
        ``mp.lfa = 600`` when ``sp.satswi == 2``).
    enabled : bool
        False gives a hysteresis-free plant spring.
    """

    width: tuple[float, ...]
    ratio: float = 0.08
    rate: float = 600.0
    enabled: bool = True

    def __post_init__(self) -> None:
        _vec(self, "width", min_value=0.0)
        _scalar(self, "ratio", min_value=0.0)
        _scalar(self, "rate", min_value=0.0, strict=True)
        _flag(self, "enabled")


@dataclass(frozen=True)
class EnvironmentParams:
    """A Kelvin-Voigt environment: stiffness ``Ke`` and damping ``De``.

    Parameters
    ----------
    kind : {"none", "joint", "wall"}
        ``"joint"``: contact at joint level on joint ``joint``,
        ``tau_env = -(Ke (q - q_c) + De dq)`` while ``side * (q - q_c) > 0``
        and zero otherwise (Ke [Nm/rad], De [Nm s/rad]).
        ``"wall"``: a plane through ``wall_point`` with unit normal
        ``wall_normal`` (pointing out of the wall); penetration ``d`` of the
        end point gives ``F = -(Ke d + De dd) n`` [N], Ke [N/m], De [N s/m],
        mapped to the joints by the arm Jacobian (4.4).
        ``"object"``: the same contact on a movable body (the thesis's
        ``mp.object = 1/(Me s + De)``): the surface moves with the body,
        of mass ``object_mass`` with viscous damping ``object_damping`` to
        ground; the thesis's 1e6 values make it practically fixed.
    Ke, De : float
        Stiffness and damping at ``t = 0``.
    q_c : float
        Contact angle of the joint-level contact [rad].
    joint : int
        Index of the joint that touches (joint-level contact).
    side : {+1, -1}
        Direction of ``q`` in which the environment is met.
    wall_point, wall_normal : tuple of float, shape (2,)
        Wall geometry [m] (``mp.xye0`` = (0.2, -0.4) in the thesis).
    changes : tuple of (time, Ke, De)
        Parameter steps: from ``time`` [s] on, the environment has the new
        ``Ke`` and ``De``. Sorted by time.
    object_mass, object_damping : float
        Mass [kg] of the movable object and its viscous damping to ground
        [N s/m] (``mp.Me``, ``mp.De``), read by ``kind = "object"`` only.
    """

    kind: Literal["none", "joint", "wall", "object"] = "none"
    Ke: float = 0.0
    De: float = 0.0
    q_c: float = 0.0
    joint: int = 0
    side: int = 1
    wall_point: tuple[float, ...] = (0.2, -0.4)
    wall_normal: tuple[float, ...] = (0.0, 1.0)
    changes: tuple[tuple[float, float, float], ...] = ()
    object_mass: float = 1e6
    object_damping: float = 1e6

    def __post_init__(self) -> None:
        _choice(self, "kind", ("none", "joint", "wall", "object"))
        _scalar(self, "object_mass", min_value=0.0, strict=True)
        _scalar(self, "object_damping", min_value=0.0)
        _scalar(self, "Ke", min_value=0.0)
        _scalar(self, "De", min_value=0.0)
        _scalar(self, "q_c")
        if isinstance(self.joint, bool) or not isinstance(self.joint, int) or self.joint < 0:
            raise ParameterError(
                f"EnvironmentParams.joint must be a joint index >= 0, got {self.joint!r}"
            )
        if self.side not in (1, -1):
            raise ParameterError(f"EnvironmentParams.side must be +1 or -1, got {self.side!r}")
        _vec(self, "wall_point", 2)
        normal = np.asarray(_vec(self, "wall_normal", 2))
        norm = float(np.linalg.norm(normal))
        if norm == 0.0:
            raise ParameterError("EnvironmentParams.wall_normal must not be the zero vector")
        object.__setattr__(self, "wall_normal", tuple(float(x) for x in normal / norm))
        changes = []
        for item in self.changes:
            row = tuple(float(x) for x in item)
            if len(row) != 3 or not all(math.isfinite(x) for x in row):
                raise ParameterError(
                    f"EnvironmentParams.changes entries must be [time, Ke, De], got {item!r}"
                )
            if row[0] < 0 or row[1] < 0 or row[2] < 0:
                raise ParameterError(
                    f"EnvironmentParams.changes entry {item!r} must be non-negative"
                )
            changes.append(row)
        if any(b[0] < a[0] for a, b in itertools.pairwise(changes)):
            raise ParameterError("EnvironmentParams.changes must be sorted by time")
        object.__setattr__(self, "changes", tuple(changes))

    def schedule(self) -> np.ndarray:
        """The piecewise-constant parameter table.

        Returns
        -------
        ndarray, shape (K, 3)
            Rows of time [s], Ke, De from which they hold; the first row at t = 0.
        """
        rows = [(0.0, self.Ke, self.De), *self.changes]
        return np.asarray(rows, dtype=np.float64)

    def parameters_at(self, t: float) -> tuple[float, float]:
        """``(Ke, De)`` in force at a given time.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        (float, float)
            Ke and De, in the units of the environment's kind.
        """
        table = self.schedule()
        i = int(np.searchsorted(table[:, 0], t, side="right")) - 1
        return float(table[max(i, 0), 1]), float(table[max(i, 0), 2])


@dataclass(frozen=True)
class SensorParams:
    """Encoders and the force sensor.

    Parameters
    ----------
    joint_encoder_step : float
        Quantisation step of the joint encoders [rad] (0: ideal).
    motor_encoder_step : float
        Quantisation step of the motor encoders [rad] (0: ideal).
    force_noise_std : float
        Standard deviation of the force sensor's white noise [N].
    force_lever : float
        Lever arm from the joint to the force sensor [m]: the logged
        external torque is ``tau_ext = F * force_lever`` [Nm]; the force
        sensor of a task-space contact reads ``F_n`` plus the same noise in N.
    joint_encoder_noise : float
        Standard deviation of white noise on the joint encoders before their
        quantisation [rad] (the thesis's ``sp.noise``, seeded by ``sp.qnoise``),
        seeded by ``seed``.
    motor_encoder_noise : float
        Standard deviation of white noise on the motor encoders before their
        quantisation [rad] (the thesis's ``sp.noise``, seeded by ``sp.mnoise``),
        seeded by ``seed`` from a generator of its own.

    Notes
    -----
    The thesis switches its noise on with ``sp.noise = 1`` and gives each
    sensor its own seed, but its listing does not state the magnitudes (they
    sit in the Simulink blocks). :data:`THESIS_NOISE` is the set this package
    uses for ``sp.noise = 1``, each value derived from the sensor it stands for.
    """

    joint_encoder_step: float = 2.0 * math.pi / 40000.0
    motor_encoder_step: float = 2.0 * math.pi / 65536.0
    force_noise_std: float = 0.0
    force_lever: float = 0.2455
    joint_encoder_noise: float = 0.0
    motor_encoder_noise: float = 0.0

    def __post_init__(self) -> None:
        _scalar(self, "joint_encoder_step", min_value=0.0)
        _scalar(self, "motor_encoder_step", min_value=0.0)
        _scalar(self, "force_noise_std", min_value=0.0)
        _scalar(self, "force_lever", min_value=0.0, strict=True)
        _scalar(self, "joint_encoder_noise", min_value=0.0)
        _scalar(self, "motor_encoder_noise", min_value=0.0)


@dataclass(frozen=True)
class ControllerParams:
    """The layered tendon controller (chapter 4, Appendix B), period ``T``.

    Cut-off frequencies are in rad/s and named as in the thesis (``cp.*``).

    Parameters
    ----------
    T : float
        Control period [s] (``sp.samptime``).
    spring : SpringParams
        The controller's SAT approximation (``cp.SATap``).
    f_min, f_max : float or None
        Tension limits [N]; ``f_max`` defaults to ``torque_limit / r_m``
        (``cp.fmax``), ``f_min`` to ``sp.flimargin = 0``.
    nominal_q : tuple of float or None
        Configuration at which the nominal inertia ``Mn`` is evaluated; the
        thesis's ``cp.Mn`` takes ``cos q2 = 1/sqrt(2)``, i.e. ``q2 = pi/4``.
    dob : bool
        Disturbance observer on the spring-approximation error.
    tension_feedback : {"rfob", "ideal"}
        Tension from the reaction-force observer (4.15) or an ideal sensor.
    env_compensation : {"off", "fixed", "online"}
        Feedback of the estimated environment torque (chapter 5.6, 6).
    Ke_hat, De_hat : float
        Environment estimate used by ``"fixed"`` (and as the start of
        ``"online"``).
    q_c_hat : float or None
        The contact angle the controller assumes [rad]; None: the
        environment's own ``q_c`` (the controller knows where the obstacle
        is; identification of q_c from a log is ``tendonarm identify --offset``).
    feedforward : bool
        Feed-forward of the arm dynamics (4.17).
    stiffness_ref : tuple of float or None
        Commanded joint stiffness ``s_j^d`` (N(N+1)/2,) [Nm/rad]; default
        ``cp.medisj`` (all tensions at ``f_max / 2``).
    velocity_cut : float
        Cut-off of the pseudo-derivative that gives ``dq`` for the damping
        compensation [rad/s] (design.md section 8: 20 rad/s avoids a noise bias).
    estimator_Tf : float
        Forgetting time constant of the on-line RLS [s]; ``beta = exp(-T/Tf)``
        (5.6); the thesis's beta = 0.9999 is Tf = 10 s.
    estimator_P0 : float
        Initial covariance ``P0 = estimator_P0 * I`` of the on-line estimate of
        (Ke, De) [(Nm/rad)^2, (Nm s/rad)^2]. The thesis's 1e-3 belongs to its
        discrete parameters (a0, b0); on (Ke, De) directly it is so confident a
        prior that the estimate hardly moves in 10 s, so the default is 1.
    estimator_start, estimator_stop : float
        The on-line estimate adapts from ``estimator_start`` and is frozen from
        ``estimator_stop`` on [s] (6.2.5: 0.5 s and 10 s); 0 means never frozen.
    estimator_svf_cut : float
        Bandwidth of the state-variable filter of the on-line regression [rad/s].
    estimator_conditional : bool
        Conditional updating against wind-up (6.12).
    estimator_detect_changes : bool
        Detect an abrupt change of the environment from the estimator's
        prediction error (the change test of :mod:`tendonarm.ident.recursive.changes`, its
        default settings) and restart the estimate on each: the covariance
        back to ``estimator_P0``, the state-variable filters from the current
        sample. The alarms are logged as ``rls_updating = 2``. Needs
        ``env_compensation = "online"``.
    mTC, qTC : float
        Triple-pole placements of the motor (4.4.2) and joint (4.4.3) loops [rad/s].
    RFOBcut, fCcut, qrefcut, srefcut : float
        Cut-offs of G_L in the reaction-force observer (4.15), of G_F (4.16), and of
        the joint-angle and stiffness reference pre-filters [rad/s].
    WRFOBcut, Sfilcut, ftaucut, frefcut : float
        The interaction layer's filters [rad/s] (:mod:`tendonarm.control.force`):
        the workspace reaction-force observer's 3rd-order low-pass, the force
        sensor's 2nd-order low-pass, the 2nd-order low-pass of the force the
        force loop uses, and the 4th-order pre-filter of the force reference.
    force_estimate : {"sensor", "observer"}
        What the force loop and a task-space on-line estimate use as the
        contact force: the force sensor or the workspace reaction-force
        observer (the thesis's ``sp.fsensor``).
    model_error : float
        Relative model mismatch (the thesis's ``sp.wm``): the controller's link
        masses and inertias, joint frictions and motor inertias and
        viscosities are each scaled by ``1 - model_error * randn`` with one
        seeded normal draw per group (``SystemParams.seed``); 0: exact model.
    """

    spring: SpringParams
    T: float = 0.001
    f_min: float | None = None
    f_max: float | None = None
    nominal_q: tuple[float, ...] | None = None
    mTC: float = 400.0
    fCcut: float = 150.0
    RFOBcut: float = 100.0
    qTC: float = 10.0
    WRFOBcut: float = 200.0
    Sfilcut: float = 500.0
    frefcut: float = 100.0
    qrefcut: float = 5.0
    srefcut: float = 20.0
    velocity_cut: float = 20.0
    dob: bool = True
    tension_feedback: Literal["rfob", "ideal"] = "rfob"
    env_compensation: Literal["off", "fixed", "online"] = "off"
    Ke_hat: float = 0.0
    De_hat: float = 0.0
    q_c_hat: float | None = None
    feedforward: bool = True
    stiffness_ref: tuple[float, ...] | None = None
    estimator_Tf: float = 10.0
    estimator_P0: float = 1.0
    estimator_start: float = 0.5
    estimator_stop: float = 0.0
    estimator_svf_cut: float = 20.0
    estimator_conditional: bool = True
    estimator_detect_changes: bool = False
    ftaucut: float = 50.0
    force_estimate: Literal["sensor", "observer"] = "sensor"
    model_error: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.spring, SpringParams):
            raise ParameterError("ControllerParams.spring must be a SpringParams")
        _scalar(self, "T", min_value=0.0, strict=True)
        for name in (
            "mTC",
            "fCcut",
            "RFOBcut",
            "qTC",
            "WRFOBcut",
            "Sfilcut",
            "frefcut",
            "qrefcut",
            "srefcut",
            "velocity_cut",
            "ftaucut",
        ):
            _scalar(self, name, min_value=0.0, strict=True)
            if getattr(self, name) * self.T >= math.pi:
                raise ParameterError(
                    f"ControllerParams.{name} = {getattr(self, name)} rad/s is above the "
                    f"Nyquist frequency {math.pi / self.T:.0f} rad/s of T = {self.T} s"
                )
        if self.f_min is not None:
            _scalar(self, "f_min", min_value=0.0)
        if self.f_max is not None:
            _scalar(self, "f_max", min_value=0.0, strict=True)
        if self.f_min is not None and self.f_max is not None and self.f_min >= self.f_max:
            raise ParameterError(
                f"ControllerParams.f_min ({self.f_min} N) must be below f_max ({self.f_max} N)"
            )
        if self.nominal_q is not None:
            _vec(self, "nominal_q")
        _flag(self, "dob")
        _flag(self, "feedforward")
        _choice(self, "tension_feedback", ("rfob", "ideal"))
        _choice(self, "env_compensation", ("off", "fixed", "online"))
        _scalar(self, "Ke_hat", min_value=0.0)
        _scalar(self, "De_hat", min_value=0.0)
        if self.q_c_hat is not None:
            _scalar(self, "q_c_hat")
        if self.stiffness_ref is not None:
            _vec(self, "stiffness_ref")
        _scalar(self, "estimator_Tf", min_value=0.0, strict=True)
        _scalar(self, "estimator_P0", min_value=0.0, strict=True)
        _scalar(self, "estimator_start", min_value=0.0)
        _scalar(self, "estimator_stop", min_value=0.0)
        _scalar(self, "estimator_svf_cut", min_value=0.0, strict=True)
        _flag(self, "estimator_conditional")
        _flag(self, "estimator_detect_changes")
        _choice(self, "force_estimate", ("sensor", "observer"))
        _scalar(self, "model_error", min_value=0.0)
        if self.model_error >= 0.5:
            raise ParameterError(
                f"ControllerParams.model_error = {self.model_error} must be below 0.5 "
                "(a relative error; the thesis's sp.wm uses 0.05)"
            )


@dataclass(frozen=True)
class ReferenceParams:
    """Joint-angle and stiffness references of a run.

    The joint reference is ``q0 + offset + amplitude * shape(t)`` where
    ``shape`` is a step at ``start`` (``"step"``), a sine of ``period``
    (``"sine"``), a square wave of ``period`` (``"square"``) or zero
    (``"hold"``); the controller's 4th-order pre-filter smooths it. The
    stiffness reference is ``s_j^d (1 + stiffness_amplitude sin(2 pi t /
    stiffness_period))``.

    Parameters
    ----------
    kind : {"hold", "step", "sine", "square"}
    amplitude, offset : tuple of float, shape (N,)
        [rad]; an empty tuple means zeros.
    start : float
        [s]
    period : float
        [s]
    stiffness_amplitude : float
        Relative amplitude of the stiffness swing [-].
    stiffness_period : float
        [s]
    excitation_std : float
        Standard deviation of white noise added to the joint torque command
        [Nm] (identification experiments, 6.2.3); 0 for none.
    excitation_generator : {"lfg", "lcg", "lcg_lowbits", "numpy"}
        Source of the excitation: the Lagged Fibonacci generator, a C
        ``rand()`` LCG, its misused low bits, or numpy.
    excitation_start, excitation_stop : float
        Window of the excitation [s]; ``excitation_stop = 0`` means the end.
    """

    kind: Literal["hold", "step", "sine", "square"] = "hold"
    amplitude: tuple[float, ...] = ()
    offset: tuple[float, ...] = ()
    start: float = 0.5
    period: float = 4.0
    stiffness_amplitude: float = 0.0
    stiffness_period: float = 2.0
    excitation_std: float = 0.0
    excitation_generator: Literal["lfg", "lcg", "lcg_lowbits", "numpy"] = "lfg"
    excitation_start: float = 0.0
    excitation_stop: float = 0.0

    def __post_init__(self) -> None:
        _choice(self, "kind", ("hold", "step", "sine", "square"))
        _scalar(self, "excitation_std", min_value=0.0)
        _choice(self, "excitation_generator", ("lfg", "lcg", "lcg_lowbits", "numpy"))
        _scalar(self, "excitation_start", min_value=0.0)
        _scalar(self, "excitation_stop", min_value=0.0)
        _vec(self, "amplitude")
        _vec(self, "offset")
        _scalar(self, "start", min_value=0.0)
        _scalar(self, "period", min_value=0.0, strict=True)
        _scalar(self, "stiffness_amplitude", min_value=0.0)
        if self.stiffness_amplitude >= 1.0:
            raise ParameterError(
                "ReferenceParams.stiffness_amplitude must be below 1 (relative swing)"
            )
        _scalar(self, "stiffness_period", min_value=0.0, strict=True)


@dataclass(frozen=True)
class ForceParams:
    """The force task of a run: approach, detect the contact, press with ``reference``.

    From ``start`` the end-point reference leaves the start position for the
    press point, placed ``F_ref_f / Ke_hat`` beyond the surface (``F_ref_f``
    the force reference through its pre-filter ``frefcut``), and the model's
    force along that reference is fed forward: pressing begins at ``start``
    whether or not a contact is detected. The contact detection (``threshold``,
    ``release``) decides only when the force integral runs and, with
    ``approach = "guarded"``, when the approach's creep ends
    (:mod:`tendonarm.control.force`).

    Parameters
    ----------
    reference : float
        Contact force to press with [N] (the thesis's ``sp.Fref``); 0: no force task.
    start : float
        Time from which the arm approaches and presses [s].
    threshold : float
        Contact detection [N] (``sp.Fthr``): the contact counts as made once the
        filtered force estimate exceeds it, and the force integral runs only
        while it does; it must be below ``reference``, which otherwise would
        never be detected.
    release : float or None
        The force below which the contact counts as lost [N] (hysteresis);
        default ``threshold / 2``. Losing it resets the integral to 0.
    integral_gain : float
        Gain of the integral on the force error [1/s] (``cp.FKi``): while in
        contact, ``F_I = integral_gain * integral of (F_ref_f - F)`` [N] (limited
        to +-``reference``) is added to the force fed forward along the
        surface normal (parallel force/position control); the position
        reference itself does not move.
    qmargin : float
        Margin of the elbow from its singular, stretched configuration [rad]
        (``sp.qmargin``): a target that needs ``|q_2| < qmargin`` is held at it.
    approach : {"direct", "guarded"}
        ``"direct"`` (the thesis's): the reference goes through its
        pre-filter straight to its depth beyond the surface and meets the
        surface at the pre-filter's speed. ``"guarded"``: within
        ``approach_standoff`` of the surface, and beyond it until the contact is
        detected, the reference's penetration grows by at most
        ``approach_speed``; once in contact it follows its target through a
        first-order lag of time constant ``De_hat / Ke_hat``, so that the
        model's force ``Ke_hat d + De_hat dd`` of the reference rises no faster
        than the force reference asks.
    approach_speed : float
        The guarded approach's speed into the surface [m/s].
    approach_standoff : float
        Distance from the surface [m] from which the guarded approach slows down.
    press_point : tuple of float, shape (2,), or None
        The surface point to press at [m]; default
        :func:`~tendonarm.control.force.default_press_point` (as near to the
        surface's ``wall_point`` as the reach and the press depth allow).
    """

    reference: float = 0.0
    start: float = 0.5
    threshold: float = 1.0
    release: float | None = None
    integral_gain: float = 0.0
    qmargin: float = 0.08
    approach: str = "direct"
    approach_speed: float = 0.02
    approach_standoff: float = 0.01
    press_point: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _scalar(self, "reference", min_value=0.0)
        _scalar(self, "start", min_value=0.0)
        _scalar(self, "threshold", min_value=0.0, strict=True)
        if self.release is not None:
            _scalar(self, "release", min_value=0.0)
        _scalar(self, "integral_gain", min_value=0.0)
        _scalar(self, "qmargin", min_value=0.0)
        _choice(self, "approach", ("direct", "guarded"))
        _scalar(self, "approach_speed", min_value=0.0, strict=True)
        _scalar(self, "approach_standoff", min_value=0.0)
        if self.press_point is not None:
            _vec(self, "press_point", 2)
        if self.qmargin >= 1.0:
            raise ParameterError(f"ForceParams.qmargin = {self.qmargin} rad must be below 1 rad")
        if self.release_level >= self.threshold:
            raise ParameterError(
                f"ForceParams.release ({self.release_level} N) must be below threshold "
                f"({self.threshold} N): that is the hysteresis of the contact detection"
            )
        if self.enabled and self.reference <= self.threshold:
            raise ParameterError(
                f"ForceParams.threshold ({self.threshold} N) must be below reference "
                f"({self.reference} N): pressing with less than the threshold is never "
                "detected as contact; lower force.threshold"
            )

    @property
    def enabled(self) -> bool:
        """Whether the run has a force task (``reference > 0``)."""
        return self.reference > 0.0

    @property
    def release_level(self) -> float:
        """The release force of the contact detection [N]."""
        return 0.5 * self.threshold if self.release is None else float(self.release)


@dataclass(frozen=True)
class SystemParams:
    """Everything a simulation needs: plant, environment, sensors, controller, run.

    Parameters
    ----------
    name : str
    arm : ArmParams
    Jj : tuple of tuple of float, shape (M, N)
        Tendon Jacobian [m] (``cp.Jj``): ``l = r_m theta_m + Jj q``.
    motor : MotorParams
    plant_spring : SpringParams
        The real springs' backbone (``mp.SAT`` rows 1 and 2).
    hysteresis : HysteresisParams
    environment : EnvironmentParams
    sensors : SensorParams
    controller : ControllerParams
    reference : ReferenceParams
    force : ForceParams
        The force task (off unless ``force.reference > 0``).
    duration : float
        Length of a run [s]; a whole number of control periods.
    substeps : int
        RK4 steps of the plant inside each control period. With 1 (a 1 ms
        step), against 16, the closed-loop logs of both presets (ideal
        sensors) differ by at most 1.2e-4 rad in q, 0.009 N in f and 0.02 Nm in
        the contact torque; the work balance closes to 2e-5 of the work flux
        (5e-6 with 2). The plant alone converges at 4th order. Raise it for
        stiff environments: RK4 needs the fastest mode's ``|lambda| T / substeps``
        below about 2.8.
    seed : int
        Seed of the sensor noise.
    plant_error : float
        The thesis's ``sp.wm`` on the plant (``mp.ma = cp.ma (1 - 0.05 randn
        sp.wm)``, and the same for Ja, la, D, J): the plant's link masses,
        link inertias, joint frictions, motor inertias and motor viscosities
        are each scaled by ``1 - plant_error * randn``, one normal draw per
        group seeded by ``seed``, while the controller keeps the nominal
        values; 0.05 is ``sp.wm = 1``, 0 the exact plant. (``controller.model_error``
        perturbs the controller's copy instead.)

    See Also
    --------
    tendonarm.make : A preset with changes.
    tendonarm.load_system : A scenario from a TOML file.
    tendonarm.simulate : Run it.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: chapter 4 (the tendon arm's model and controller) and
       appendix B (its parameters).
    """

    name: str
    arm: ArmParams
    Jj: tuple[tuple[float, ...], ...]
    motor: MotorParams
    plant_spring: SpringParams
    hysteresis: HysteresisParams
    controller: ControllerParams
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    force: ForceParams = field(default_factory=ForceParams)
    duration: float = 5.0
    substeps: int = 1
    seed: int = 0
    plant_error: float = 0.0

    def __post_init__(self) -> None:
        N, M = self.arm.n_joints, self.motor.n_motors
        try:
            Jj = np.asarray(self.Jj, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError("SystemParams.Jj must be an M x N table of numbers") from None
        if Jj.ndim == 1 and N == 1:
            Jj = Jj[:, None]
        if Jj.shape != (M, N):
            raise ParameterError(
                f"SystemParams.Jj has shape {Jj.shape} but must be (M, N) = ({M}, {N}): "
                "one row per tendon, one column per joint"
            )
        if not np.all(np.isfinite(Jj)):
            raise ParameterError("SystemParams.Jj contains NaN or inf")
        object.__setattr__(self, "Jj", tuple(tuple(float(x) for x in row) for row in Jj))
        for label, count in (
            ("plant_spring", self.plant_spring.n_springs),
            ("controller.spring", self.controller.spring.n_springs),
            ("hysteresis.width", len(self.hysteresis.width)),
        ):
            if count != M:
                raise ParameterError(
                    f"SystemParams.{label} has {count} springs but there are {M} tendons"
                )
        if np.linalg.matrix_rank(Jj) < N:
            raise ParameterError("SystemParams.Jj must have rank N: every joint needs tendons")
        if self.environment.kind == "joint" and self.environment.joint >= N:
            raise ParameterError(
                f"EnvironmentParams.joint = {self.environment.joint} but the arm has {N} "
                f"joint(s); give a joint index from 0 to {N - 1}"
            )
        if self.environment.kind == "wall" and N < 2:
            raise ParameterError("a wall environment needs a planar arm of at least 2 joints")
        for name in ("amplitude", "offset"):
            v = getattr(self.reference, name)
            if v and len(v) != N:
                raise ParameterError(
                    f"ReferenceParams.{name} has {len(v)} entries but the arm has {N} joints"
                )
        if self.controller.nominal_q is not None and len(self.controller.nominal_q) != N:
            raise ParameterError(f"ControllerParams.nominal_q must have {N} entries")
        n_s = N * (N + 1) // 2
        if self.controller.stiffness_ref is not None and len(self.controller.stiffness_ref) != n_s:
            raise ParameterError(
                f"ControllerParams.stiffness_ref must have N(N+1)/2 = {N * (N + 1) // 2} entries"
            )
        _check_interaction(self)
        _scalar(self, "duration", min_value=0.0, strict=True)
        n_steps = self.duration / self.controller.T
        if abs(n_steps - round(n_steps)) > 1e-6:
            raise ParameterError(
                f"duration {self.duration} s is not a whole number of control periods "
                f"T = {self.controller.T} s; "
                f"use e.g. {max(1, round(n_steps)) * self.controller.T:g} s"
            )
        sub = self.substeps
        if isinstance(sub, bool) or not isinstance(sub, int) or sub < 1:
            raise ParameterError(f"SystemParams.substeps must be an integer >= 1, got {sub!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"SystemParams.seed must be an integer >= 0, got {self.seed!r}")
        _scalar(self, "plant_error", min_value=0.0)
        if self.plant_error >= 0.5:
            raise ParameterError(
                f"SystemParams.plant_error = {self.plant_error} must be below 0.5 "
                "(0.05 is the thesis's sp.wm = 1)"
            )

    # -- derived quantities ---------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of joints N."""
        return self.arm.n_joints

    @property
    def n_tendons(self) -> int:
        """Number of tendons (and motors) M."""
        return self.motor.n_motors

    @property
    def Jj_array(self) -> np.ndarray:
        """Tendon Jacobian as an array, shape (M, N) [m]."""
        return as_array(self.Jj)

    @property
    def n_steps(self) -> int:
        """Control periods in a run."""
        return round(self.duration / self.controller.T)

    @property
    def f_max(self) -> float:
        """Upper tension limit [N]: ``torque_limit / r_m`` unless set (``cp.fmax``)."""
        if self.controller.f_max is not None:
            return self.controller.f_max
        return self.motor.torque_limit / max(self.motor.radius)

    @property
    def f_min(self) -> float:
        """Lower tension limit [N] (``cp.fmin = sp.flimargin``)."""
        return 0.0 if self.controller.f_min is None else self.controller.f_min

    @property
    def theta_m0(self) -> np.ndarray:
        """Initial motor angles ``-r_m^-1 Jj q0`` that leave every spring at l = 0 [rad]."""
        return -(self.Jj_array @ as_array(self.arm.q0)) / as_array(self.motor.radius)

    def replace(self, **changes: Any) -> SystemParams:
        """A copy with top-level fields replaced; a dict value changes that section's fields.

        Goes through :func:`apply_changes` (its rule for ``a3``).

        Parameters
        ----------
        **changes
            Field names and values; a dict value changes fields of that section.

        Returns
        -------
        SystemParams
            Validated.
        """
        return apply_changes(self, changes)

    def with_changes(self, **dotted: Any) -> SystemParams:
        """A copy with nested fields replaced, e.g. ``with_changes(**{"environment.Ke": 4.0})``.

        The dotted keys become nested changes for :func:`apply_changes`.

        Parameters
        ----------
        **dotted
            Dotted field names (``"controller.spring.a1"``) and values.

        Returns
        -------
        SystemParams
            Validated.
        """
        nested: dict[str, Any] = {}
        for key, value in dotted.items():
            *heads, last = key.split(".")
            level = nested
            for head in heads:
                level = level.setdefault(head, {})
                if not isinstance(level, dict):
                    raise ParameterError(f"{key!r}: {head!r} is given both whole and by field")
            level[last] = value
        return apply_changes(self, nested)

    def to_dict(self) -> dict[str, Any]:
        """Every field, as a nested dict.

        Returns
        -------
        dict
            JSON- and TOML-ready (lists, floats, strings).
        """
        return _to_dict(self)


def field_default(cls: type, name: str) -> Any:
    """The default of field ``name`` of the parameter dataclass ``cls`` (as declared there).

    Parameters
    ----------
    cls : type
        A parameter dataclass (``ControllerParams`` ...).
    name : str
        One of its fields, with a default.

    Returns
    -------
    object
        The field's default value.
    """
    for f in fields(cls):
        if f.name == name:
            if f.default is not MISSING:
                return f.default
            if f.default_factory is not MISSING:
                return f.default_factory()
            break
    raise KeyError(f"{cls.__name__}.{name} has no default")


def _check_interaction(p: SystemParams) -> None:
    """Refuse a force task or an on-line estimate the scenario cannot carry out."""
    env = p.environment
    cp = p.controller
    if cp.env_compensation == "online" and env.kind == "none":
        raise ParameterError(
            'controller.env_compensation = "online" has no contact to estimate: the '
            'environment kind is "none"; give an environment or use "off"'
        )
    task_space = env.kind in ("wall", "object")
    if cp.force_estimate == "observer" and not task_space:
        raise ParameterError(
            'controller.force_estimate = "observer" estimates a task-space contact force; '
            f'the environment kind is "{env.kind}": use a "wall" or "object"'
        )
    # a filter that would act on nothing is refused, not ignored: changed from its default
    idle = []
    if not task_space:
        idle += [("WRFOBcut", "the workspace observer needs a wall or object")]
    if not task_space or cp.force_estimate == "observer":
        idle += [("Sfilcut", "it filters the task-space force sensor the loop reads")]
    if not p.force.enabled:
        idle += [
            ("frefcut", "it pre-filters force.reference"),
            ("ftaucut", "it filters the force the force task reads"),
        ]
    for name, why in idle:
        if getattr(cp, name) != field_default(ControllerParams, name):
            raise ParameterError(
                f"controller.{name} has no effect in this scenario ({why}); remove the key"
            )
    if cp.estimator_detect_changes and cp.env_compensation != "online":
        raise ParameterError(
            "controller.estimator_detect_changes has no effect with env_compensation = "
            f'"{cp.env_compensation}" (no on-line estimate to restart): remove the key'
        )
    if cp.q_c_hat is not None and env.kind != "joint":
        raise ParameterError(
            f'controller.q_c_hat is the contact angle of a "joint" environment; the '
            f'environment kind is "{env.kind}": remove the key'
        )
    if cp.q_c_hat is not None and cp.env_compensation == "off":
        raise ParameterError(
            'controller.q_c_hat has no effect with env_compensation = "off" (nothing '
            "compensates or estimates the contact): remove the key"
        )
    if env.kind == "object":
        # RK4 is stable for |lambda| dt below about 2.8: the object's own modes
        dt = cp.T / p.substeps
        rate = max(env.object_damping / env.object_mass, math.sqrt(env.Ke / env.object_mass))
        if rate * dt > 2.5:
            raise ParameterError(
                f"the object's dynamics are too fast for the integrator: object_damping / "
                f"object_mass = {env.object_damping / env.object_mass:.3g} 1/s and "
                f"sqrt(Ke / object_mass) = {math.sqrt(env.Ke / env.object_mass):.3g} rad/s at "
                f"a step of {dt:g} s; raise substeps to {math.ceil(rate * cp.T / 2.5)} or the "
                "object's mass"
            )
    f = p.force
    if not f.enabled:
        return
    if not task_space or p.arm.n_joints != 2:
        raise ParameterError(
            "force.reference needs a planar two-joint arm and a task-space contact "
            f'(environment kind "wall" or "object"), got {p.arm.n_joints} joint(s) and '
            f'"{env.kind}"'
        )
    if p.reference.kind != "hold" or p.reference.amplitude or p.reference.offset:
        raise ParameterError(
            "force.reference sets the joint reference itself (approach, then press): set "
            'reference.kind = "hold" without amplitude or offset'
        )
    if cp.env_compensation == "fixed" and cp.Ke_hat <= 0.0:
        raise ParameterError(
            "force.reference places the position reference Fref/Ke_hat beyond the surface: "
            "give controller.Ke_hat > 0 [N/m]"
        )
    if cp.env_compensation == "off" and cp.Ke_hat <= 0.0:
        raise ParameterError(
            "force.reference needs a stiffness estimate for its position reference Fref/Ke_hat: "
            "give controller.Ke_hat > 0 [N/m]"
        )
    if cp.env_compensation == "online" and cp.Ke_hat <= 0.0:
        raise ParameterError(
            'controller.env_compensation = "online" starts from controller.Ke_hat: give a '
            "start value > 0 [N/m]"
        )
    if f.approach == "direct":
        for name, default in (("approach_speed", 0.02), ("approach_standoff", 0.01)):
            if getattr(f, name) != default:
                raise ParameterError(
                    f'force.{name} has no effect with force.approach = "direct"; set '
                    'force.approach = "guarded" or remove the key'
                )
    if f.start >= p.duration:
        raise ParameterError(
            f"force.start = {f.start} s is not before the end of the run ({p.duration} s)"
        )


def apply_changes(obj: Any, changes: dict[str, Any], *, on_error=None, _prefix: str = "") -> Any:
    """A copy of the parameter dataclass ``obj`` with ``changes`` applied, nested by dicts.

    The one way parameters are overridden (:meth:`SystemParams.replace`,
    :meth:`SystemParams.with_changes`, the TOML scenarios of
    :mod:`tendonarm.config`). A dict value for a field that holds a parameter
    dataclass changes that object's fields; any other value replaces the field.
    One rule couples fields: a spring's ``a3`` follows a new ``a1`` (``a3 =
    -a1``, no force at zero stretch) when it was ``-a1`` before and is not
    given itself.

    Parameters
    ----------
    obj : dataclass instance
    changes : dict
        Field name to new value, or to a dict of changes of that field.
    on_error : callable, optional
        ``on_error(exc, cls, prefix) -> Exception``: raised instead of the
        :class:`~tendonarm.errors.ParameterError` ``exc`` that building class
        ``cls`` at dotted ``prefix`` gave (the TOML loader names the key).

    Returns
    -------
    A new instance of ``type(obj)``, validated.
    """
    top: dict[str, Any] = {}
    for name, value in changes.items():
        current = getattr(obj, name, None)
        if isinstance(value, dict) and is_dataclass(current):
            top[name] = apply_changes(
                current, value, on_error=on_error, _prefix=f"{_prefix}{name}."
            )
        else:
            top[name] = value
    if (
        isinstance(obj, SpringParams)
        and "a1" in top
        and "a3" not in top
        and obj.a3 == tuple(-a for a in obj.a1)
    ):
        top["a3"] = None  # follows the new a1 (SpringParams' default)
    try:
        return replace(obj, **top)
    except ParameterError as exc:
        if on_error is None:
            raise
        raise on_error(exc, type(obj), _prefix) from None


def _to_dict(obj: Any) -> Any:
    if hasattr(obj, "__dataclass_fields__"):
        return {f.name: _to_dict(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple | list):
        return [_to_dict(x) for x in obj]
    return obj
