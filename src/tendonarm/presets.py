"""A registry of named parameter sets, in the manner of Gymnasium's ``make``.

>>> import tendonarm
>>> p = tendonarm.make("arm2x6")
>>> p.n_joints, p.n_tendons
(2, 6)

``register`` adds a user's own preset under a new name (a name already taken
is refused unless ``replace=True``); ``list_presets`` shows them all.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tendonarm.errors import ParameterError
from tendonarm.model.params import (
    ArmParams,
    ControllerParams,
    EnvironmentParams,
    HysteresisParams,
    MotorParams,
    ReferenceParams,
    SensorParams,
    SpringParams,
    SystemParams,
)

__all__ = ["PresetSpec", "list_presets", "make", "register"]


@dataclass(frozen=True)
class PresetSpec:
    """A registered preset: its name, one-line summary and factory."""

    name: str
    summary: str
    factory: Callable[[], SystemParams]


_REGISTRY: dict[str, PresetSpec] = {}


def register(
    name: str,
    factory: Callable[[], SystemParams],
    summary: str = "",
    *,
    replace: bool = False,
) -> None:
    """Register ``factory`` under ``name``; a name already taken is refused unless ``replace``.

    Parameters
    ----------
    name : str
        The name :func:`make` and scenario files (``preset = "..."``) use.
    factory : callable
        Takes no argument and returns the preset's :class:`SystemParams`.
    summary : str, optional
        One line for ``tendonarm presets``; default: the first line of the
        factory's docstring.
    replace : bool
        Replace the preset registered under ``name`` (a built-in one too);
        without it, registering a taken name raises.

    Raises
    ------
    ParameterError
        ``name`` is already registered and ``replace`` is False (the message
        names the factory that holds it).
    """
    if name in _REGISTRY and not replace:
        held = _REGISTRY[name].factory
        raise ParameterError(
            f"preset {name!r} is already registered (by {held.__module__}.{held.__qualname__}); "
            "choose another name, or pass replace=True to replace it"
        )
    _REGISTRY[name] = PresetSpec(
        name, summary or (factory.__doc__ or "").strip().splitlines()[0], factory
    )


def list_presets() -> list[PresetSpec]:
    """All registered presets, sorted by name.

    Returns
    -------
    list of PresetSpec
        Name, one-line summary and factory of each.

    See Also
    --------
    tendonarm.make : Build a preset, with the keys that differ.
    tendonarm.register : Add a preset.
    """
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def make(name: str, **changes: Any) -> SystemParams:
    """Build the preset ``name``, optionally with dotted-field changes.

    Parameters
    ----------
    name : str
        A registered preset (see :func:`list_presets`).
    **changes
        Passed to :meth:`SystemParams.with_changes`, e.g.
        ``make("arm1x2", **{"environment.Ke": 10.0})``.

    Returns
    -------
    SystemParams
        The preset's parameters with the changes applied (validated).

    Raises
    ------
    ParameterError
        For an unknown preset name (the message lists the known ones) or a bad change.

    See Also
    --------
    tendonarm.list_presets : The registered presets.
    tendonarm.load_system : A scenario from a TOML file.
    tendonarm.simulate : Run a scenario.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: appendix B (the 2x6 arm's MATLAB set-up, whose constants
       the presets keep).
    """
    try:
        spec = _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise ParameterError(f"unknown preset {name!r}; known presets: {known}") from None
    params = spec.factory()
    return params.with_changes(**changes) if changes else params


# -- the thesis's numbers (Appendix B) -----------------------------------------------------
_SEED_LINK_MASS = (0.375, 0.260)  # cp.ma [kg]
_SEED_LINK_COM = (0.1185, 0.100)  # cp.Ga [m]
_SEED_LINK_LENGTH = (0.2455, 0.200)  # cp.La [m]
_SEED_JOINT_FRICTION = (0.0051, 0.004)  # cp.la [Nm s/rad]
_SEED_PULLEY_RADIUS = (0.017, 0.015)  # cp.Ra [m]
_SEED_MOTOR_RADIUS = (0.055,) * 6  # cp.rp [m]
_SEED_MOTOR_DAMPING = (0.00448, 0.00350, 0.00403, 0.00374, 0.00498, 0.00351)  # cp.Dp
_SEED_MOTOR_INERTIA = (0.00581, 0.00453, 0.00505, 0.00363, 0.00463, 0.00398)  # cp.Jp
_SEED_SAT_CONTROLLER = ((5.0, 5.2, 5.5, 5.7, 5.7, 5.1), (187, 192, 182, 179, 186, 185))  # cp.SATap
_SEED_SAT_PLANT = (
    (5.0, 5.2, 5.5, 5.6, 5.7, 5.1),
    (185, 190, 180, 177, 184, 183),
    (5.0, 5.1, 4.8, 5.1, 5.0, 4.9),
)  # mp.SAT (three rows)
_SEED_TORQUE_LIMIT = 3.0  # sp.trqlimit [Nm]
_SEED_T = 0.001  # sp.samptime [s]
_SEED_HYSTERESIS_RATE = 600.0  # mp.lfa [1/m] with sp.satswi == 2


def arm2x6() -> SystemParams:
    """Thesis Appendix B: two links, six tendons and motors, wall at (0.2, -0.4) m.

    Every number is the thesis's (``cp.*``, ``mp.*``, ``sp.*``): link masses,
    lengths, centres of mass and friction, pulley radii R = (0.017, 0.015) m,
    motor radius 0.055 m, inertias and viscosities, the controller's SAT
    constants ``cp.SATap`` and the plant's ``mp.SAT`` (whose third row sets
    the hysteresis width), torque limit 3 Nm, T = 1 ms, initial joint angles
    ``sp.preq`` = (-90, 10) deg, and the object at ``mp.xye0`` = (0.2, -0.4)
    m, here a wall x >= 0.2 m with the "old" parameters of Table 5.3
    (Ke = 1000 N/m, De = 10 N s/m). The joint reference is the thesis's
    ``mp.qref``: joint 1 moves by 1 rad, switching every ``sp.pitch`` = 4 s.
    """
    R1, R2 = _SEED_PULLEY_RADIUS
    arm = ArmParams.from_seed_links(
        mass=_SEED_LINK_MASS,
        length=_SEED_LINK_LENGTH,
        com=_SEED_LINK_COM,
        friction=_SEED_JOINT_FRICTION,
        pulley_radius=_SEED_PULLEY_RADIUS,
        q0=(math.radians(-90.0), math.radians(10.0)),
    )
    Jj = ((R1, 0.0), (-R1, 0.0), (R1, R2), (-R1, -R2), (R1, -R2), (-R1, R2))  # cp.Jj
    return SystemParams(
        name="arm2x6",
        arm=arm,
        Jj=Jj,
        motor=MotorParams(
            _SEED_MOTOR_INERTIA, _SEED_MOTOR_DAMPING, _SEED_MOTOR_RADIUS, _SEED_TORQUE_LIMIT
        ),
        plant_spring=SpringParams(_SEED_SAT_PLANT[0], _SEED_SAT_PLANT[1]),
        hysteresis=HysteresisParams(width=_SEED_SAT_PLANT[2], rate=_SEED_HYSTERESIS_RATE),
        controller=ControllerParams(
            spring=SpringParams(*_SEED_SAT_CONTROLLER),
            T=_SEED_T,
            nominal_q=(0.0, math.pi / 4.0),  # cp.Mn uses cos(q2) = 1/sqrt(2)
        ),
        environment=EnvironmentParams(
            kind="wall", Ke=1000.0, De=10.0, wall_point=(0.2, -0.4), wall_normal=(-1.0, 0.0)
        ),
        sensors=SensorParams(force_lever=_SEED_LINK_LENGTH[0] + _SEED_LINK_LENGTH[1]),
        reference=ReferenceParams(kind="square", amplitude=(1.0, 0.0), start=0.5, period=8.0),
        duration=8.0,
    )


def arm1x2() -> SystemParams:
    """The one-joint, two-tendon rig of chapters 4.2, 5 and 6 (Table 5.4), pressing an obstacle.

    Table 5.4 does not fit Appendix B as printed (a "mass joint" of 1.3,
    motor "masses" 0.0078/0.0080, r_M = 0.0675 m, J_j = [0.0245, 0], a
    linear spring Z = 20 and PD gains 70.1/4.90 that no triple-pole placement
    of the thesis's inertias gives). We build a consistent rig instead, each
    choice stated:

    - The arm is the thesis's two-link arm with joint 2 locked (chapter 4.2:
      "the second joint ... was kept fixed") at q2 = pi/4, the angle at which
      the thesis evaluates its nominal inertia ``cp.Mn``. The two links become
      one rigid body: mass 0.635 kg, centre of mass 0.2015 m from the joint,
      inertia about the joint 0.035369 kg m^2 = ``cp.Mn(1,1)``; joint
      friction ``cp.la(1)`` = 0.0051 Nm s/rad.
    - Tendons 1 and 2 of Appendix B: pulley radius R1 = 0.017 m (Table 5.4's
      0.0245 is not a radius in the thesis's routing), J_j = [R1, -R1].
    - Motors 1 and 2 of Appendix B (inertia 0.00581/0.00453 kg m^2,
      viscosity 0.00448/0.00350 Nm s/rad, radius 0.055 m, limit 3 Nm):
      Table 5.4's motor entries do not match the thesis's code.
    - SAT springs 1 and 2, controller ``cp.SATap`` and plant ``mp.SAT``.
    - Environment: a joint-level Kelvin-Voigt obstacle at q_c = 0.2 rad with
      the off-line result of Table 5.2, Ke = 3.7819 Nm/rad,
      De = 3.8482 Nm s/rad. The joint reference steps by 0.4 rad at 0.5 s,
      0.2 rad into the obstacle: with exact compensation that takes
      Ke 0.2 = 0.76 Nm, within the R1 f_max = 0.93 Nm the tendons can give.
    - Sensors: joint encoder 40 000 counts/rev, force sensor at the end of
      link 1 (lever 0.2455 m) with 0.02 N white noise.
    """
    m1, m2 = _SEED_LINK_MASS
    L1, L2 = _SEED_LINK_LENGTH
    lg1, lg2 = _SEED_LINK_COM
    R1 = _SEED_PULLEY_RADIUS[0]
    q2 = math.pi / 4.0
    I1 = m1 * (L1**2 + (2 * R1) ** 2) / 12.0
    I2 = m2 * (L2**2 + (2 * _SEED_PULLEY_RADIUS[1]) ** 2) / 12.0
    m = m1 + m2
    cx = (m1 * lg1 + m2 * (L1 + lg2 * math.cos(q2))) / m
    cy = m2 * lg2 * math.sin(q2) / m
    lg = math.hypot(cx, cy)
    inertia_joint = (
        I1 + I2 + m1 * lg1**2 + m2 * (L1**2 + lg2**2) + 2 * m2 * L1 * lg2 * math.cos(q2)
    )
    arm = ArmParams(
        mass=(m,),
        length=(math.hypot(L1 + L2 * math.cos(q2), L2 * math.sin(q2)),),
        com=(lg,),
        inertia=(inertia_joint - m * lg**2,),
        friction=(_SEED_JOINT_FRICTION[0],),
        q0=(0.0,),
    )
    return SystemParams(
        name="arm1x2",
        arm=arm,
        Jj=((R1,), (-R1,)),
        motor=MotorParams(
            _SEED_MOTOR_INERTIA[:2],
            _SEED_MOTOR_DAMPING[:2],
            _SEED_MOTOR_RADIUS[:2],
            _SEED_TORQUE_LIMIT,
        ),
        plant_spring=SpringParams(_SEED_SAT_PLANT[0][:2], _SEED_SAT_PLANT[1][:2]),
        hysteresis=HysteresisParams(width=_SEED_SAT_PLANT[2][:2], rate=_SEED_HYSTERESIS_RATE),
        controller=ControllerParams(
            spring=SpringParams(_SEED_SAT_CONTROLLER[0][:2], _SEED_SAT_CONTROLLER[1][:2]),
            T=_SEED_T,
        ),
        environment=EnvironmentParams(kind="joint", Ke=3.7819, De=3.8482, q_c=0.2),
        sensors=SensorParams(force_noise_std=0.02, force_lever=L1),
        reference=ReferenceParams(kind="step", amplitude=(0.4,), start=0.5),
        duration=5.0,
    )


register("arm2x6", arm2x6)
register("arm1x2", arm1x2)
