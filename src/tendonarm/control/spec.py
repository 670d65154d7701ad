"""The running controller's specification: one object, built once from ``SystemParams``.

:func:`controller_spec` turns a :class:`~tendonarm.model.params.SystemParams`
into a frozen :class:`ControllerSpec` that holds everything the compiled step
(:mod:`tendonarm.control.stack`) runs on, and everything else reads from it:

- the **filter roles**, each with its coefficients (Tustin at T), its
  continuous form, its cut-off and order, and its origin in the thesis;
- the **layout** of the controller's memory vector ``cs``, of its scratch
  rows, and of its log row (the channels with their units);
- :attr:`ControllerSpec.arrays`, the :data:`ControllerArrays` tuple the
  kernels take: the parameters, the filter bank, and one integer field per
  declared role (``i_<role>``, its first bank row), memory slot
  (``m_<slot>``) and log channel (``o_<channel>``, its first column).

The stability checks (:mod:`tendonarm.control.checks`), the python-control
model (:mod:`tendonarm.analysis.linear`) and ``tendonarm design`` take their
filters and gains from here. What the thesis's own set-up code computes (for
the comparison with Octave) is :class:`~tendonarm.control.thesis.ThesisFilters`,
a separate object: most of its filters are not what runs.

Adding to the controller touches one place, :data:`LAYERS`: a filter role
(with a builder that returns its coefficients), a log channel or a memory
slot is one entry of its layer, a new layer is one more :class:`Layer`; the
kernel then reads ``C.i_<role>``, ``C.m_<slot>`` and writes
``log[C.o_<channel> + k]``. The layouts are compiled into the kernels (as if
this module held an ``@jit``), so the kernel cache follows this file.

Example: the force-reference pre-filter ``fref`` (the thesis's ``cp.freffil``,
4th order at ``frefcut``) for each tendon, and a log channel of its output,
are two entries of the tension layer::

    RoleDecl(
        name="fref", size="M", sections=4, order=4, cut="frefcut",
        what="tension reference pre-filter", origin="the thesis's cp.freffil",
        thesis=("fref",), build=_chain("M", "frefcut"),
    ),
    ...
    channels=(..., ("f_ref_filtered", "M", "N")),

after which ``C.i_fref`` is its first bank row and ``C.o_f_ref_filtered``
its first log column; the step runs it with
``bank_chain(C, z, C.i_fref + 4 * i, 4, f, O_FREF)``, its sections' order a
constant (``O_FREF = ROLE_ORDERS["fref"]`` in ``control.stack``), and
``controller_init`` settles it; ``tendonarm design`` lists it, and the
thesis's ``fref`` is then shown as run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from tendonarm import _layout
from tendonarm.control.design import (
    ControllerDesign,
    design_controller,
    format_vector,
    pd_with_filter_s,
)
from tendonarm.control.filters import (
    FilterBank,
    filtered_derivative,
    lowpass,
    lowpass_s,
    lowpass_sections,
    pd_with_filter,
    pseudo_derivative,
    tustin,
)
from tendonarm.control.force import controller_model, default_press_point
from tendonarm.errors import ParameterError
from tendonarm.ident.recursive.changes import ChangeDetector
from tendonarm.model.arm import end_point_kernel
from tendonarm.model.environment import ENV_KIND_CODES, ENV_WALL
from tendonarm.model.params import SystemParams, as_array

__all__ = [
    "CHANNEL_DESCRIPTIONS",
    "CONTROLLER_CHANNELS",
    "LAYERS",
    "MEMORY",
    "ROLE_ORDERS",
    "SCRATCH",
    "ControllerArrays",
    "ControllerSpec",
    "FilterRole",
    "Layer",
    "controller_arrays",
    "controller_channels",
    "controller_spec",
    "joint_pd_parts",
    "memory_size",
    "motor_loop_s",
    "motor_prefilter",
]

REF_HOLD, REF_STEP, REF_SINE, REF_SQUARE = 0, 1, 2, 3
REF_CODES = {"hold": REF_HOLD, "step": REF_STEP, "sine": REF_SINE, "square": REF_SQUARE}
ENV_COMP_OFF, ENV_COMP_FIXED, ENV_COMP_ONLINE = 0, 1, 2
ENV_COMP_CODES = {"off": ENV_COMP_OFF, "fixed": ENV_COMP_FIXED, "online": ENV_COMP_ONLINE}
#: The in-loop change test (controller.estimator_detect_changes): the settings of
#: tendonarm.ident.recursive.changes, measured there at 1 kHz.
_DETECTOR = ChangeDetector()


# -- the filters' designs, shared with the checks and the linear model -----------------------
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


def _motor_prefilter_s(J, D, Kp, Kd, wc, fCcut):
    """``G_F G_m^-1`` in continuous time, (num, den) in s."""
    num_m, den_m = motor_loop_s(J, D, Kp, Kd, wc)
    gf_num, gf_den = lowpass_s(fCcut, 4)
    return np.polymul(gf_num, den_m), np.polymul(gf_den, num_m)


def motor_prefilter(J, D, Kp, Kd, wc, fCcut, T):
    """Tustin of ``G_F G_m^-1`` (4.4.1); G_F = (fCcut/(s + fCcut))^4 makes it proper."""
    num_m, den_m = motor_loop_s(J, D, Kp, Kd, wc)
    gf_num = fCcut**4
    gf_den = np.poly(np.full(4, -fCcut))
    return tustin(gf_num * den_m, np.polymul(gf_den, num_m), T)


def joint_pd_parts(Kp, Kd, wc, T: float):
    """The joint PD with filter as its P and D parts, one pair per joint (4.4.3).

    ``C_P = Kp wc/(s + wc)`` and ``C_D = Kd wc s/(s + wc)``, Tustin at T: the
    step applies ``C_P`` joint by joint and mixes ``C_D`` by ``Mn diag(Mn)^-1``
    (see :mod:`tendonarm.control.stack`), and the joint loop's stability check
    models exactly these filters.

    Returns
    -------
    p_parts, d_parts : list of (b, a), one per joint
    """
    Kp, Kd, wc = (np.atleast_1d(v) for v in (Kp, Kd, wc))
    p_parts = [tustin([Kp[j] * wc[j]], [1.0, wc[j]], T) for j in range(Kp.size)]
    d_parts = [tustin([Kd[j] * wc[j], 0.0], [1.0, wc[j]], T) for j in range(Kp.size)]
    return p_parts, d_parts


def _rfob_motor(c, i):
    """G_L (J s^2 + D s) of motor i, = J s^2 G_L + D s G_L (both proper)."""
    s2 = filtered_derivative(c.cp.RFOBcut, 2, c.T, 2)
    s1 = filtered_derivative(c.cp.RFOBcut, 2, c.T, 1)
    return (c.Jm[i] * s2[0] + c.Dm[i] * s1[0], s2[1])


# -- the declarations: every role, slot and channel, layer by layer --------------------------
@dataclass(frozen=True)
class RoleDecl:
    """A filter role as declared: its structure and how its coefficients are built.

    ``build(ctx)`` returns ``(discrete, continuous)``: ``count * sections``
    discrete filters (b, a) in bank order and ``count`` continuous forms
    (num, den), one per instance (a chain's product).
    """

    name: str
    size: str  # "N", "M", "S" or "1": how many instances
    sections: int  # filters per instance (> 1: a cascade of first-order sections)
    order: int  # order of one instance
    cut: str  # ControllerParams field of its cut-off or designed pole
    what: str
    origin: str  # its role in the thesis
    thesis: tuple[str, ...]  # the thesis filters (ThesisFilters roles) it realises
    build: Callable[[Any], tuple[list, list]]


@dataclass(frozen=True)
class Layer:
    """One layer of the controller: its filter roles, log channels and memory slots.

    ``channels`` are ``(name, size, unit)`` and ``memory`` ``(name, size)``,
    sizes as in :mod:`tendonarm._layout`. Log columns and memory follow the
    order of :data:`LAYERS`.
    """

    name: str
    what: str
    roles: tuple[RoleDecl, ...] = ()
    channels: tuple[tuple[str, str, str], ...] = ()
    memory: tuple[tuple[str, str], ...] = ()


def _each(size, one):
    """A builder of ``size`` instances of ``one(ctx, k) -> ((b, a), (num, den))``."""

    def build(c):
        items = [one(c, k) for k in range(_layout.group_size(size, c.sizes))]
        return [ba for ba, _ in items], [s for _, s in items]

    return build


def _chain(size, field):
    """A builder of ``size`` 4th-order low-passes at ``cp.<field>``, each as 4 sections."""

    def build(c):
        n = _layout.group_size(size, c.sizes)
        cut = getattr(c.cp, field)
        # as one 4th-order filter at 5 rad/s and 1 kHz, float64 leaves a DC error of 5e-7
        return lowpass_sections(cut, 4, c.T) * n, [lowpass_s(cut, 4)] * n

    return build


def _joint_pd_instance(part):
    def one(c, j):
        d = c.d
        ba = joint_pd_parts(d.joint_Kp, d.joint_Kd, d.joint_cut, c.T)[part][j]
        Kp, Kd = (d.joint_Kp[j], 0.0) if part == 0 else (0.0, d.joint_Kd[j])
        return ba, pd_with_filter_s(Kp, Kd, d.joint_cut[j])

    return one


def _lowpass_instance(field, order):
    def one(c, _):
        cut = getattr(c.cp, field)
        return lowpass(cut, order, c.T), lowpass_s(cut, order)

    return one


def _velocity_instance(c, _):
    wv = c.cp.velocity_cut
    return pseudo_derivative(wv, c.T), (np.array([wv, 0.0]), np.array([1.0, wv]))


def _rfob_motor_instance(c, i):
    w = c.cp.RFOBcut
    return _rfob_motor(c, i), (w**2 * np.array([c.Jm[i], c.Dm[i], 0.0]), lowpass_s(w, 2)[1])


def _prefilter_instance(c, i):
    d = c.d
    gains = (c.Jm[i], c.Dm[i], d.motor_Kp[i], d.motor_Kd[i], d.motor_cut[i], c.cp.fCcut)
    return motor_prefilter(*gains, c.T), _motor_prefilter_s(*gains)


def _motor_pd_instance(c, i):
    d = c.d
    gains = (d.motor_Kp[i], d.motor_Kd[i], d.motor_cut[i])
    return pd_with_filter(*gains, c.T), pd_with_filter_s(*gains)


def _svf_instance(k):
    def one(c, _):
        wf = c.cp.estimator_svf_cut
        num, den = lowpass_s(wf, 2)
        if k:
            return filtered_derivative(wf, 2, c.T, 1), (np.array([num[0], 0.0]), den)
        return lowpass(wf, 2, c.T), (num, den)

    return one


_JOINT = Layer(
    name="joint",
    what="joint angle control (4.4.3): reference pre-filter, PD with filter, feed-forward "
    "(4.17), environment compensation",
    roles=(
        RoleDecl(
            name="qref", size="N", sections=4, order=4, cut="qrefcut",
            what="joint reference pre-filter q^d",
            origin="the thesis's cp.qreffil (4.4.3), run as 4 first-order sections",
            thesis=("qref",), build=_chain("N", "qrefcut"),
        ),
        RoleDecl(
            name="qpd_p", size="N", sections=1, order=1, cut="qTC",
            what="joint PD, proportional part Kp wc/(s + wc)",
            origin="P part of the thesis's joint PD with filter (qKp, qcut)",
            thesis=("joint_pd",), build=_each("N", _joint_pd_instance(0)),
        ),
        RoleDecl(
            name="qpd_d", size="N", sections=1, order=1, cut="qTC",
            what="joint PD, derivative part Kd wc s/(s + wc), mixed by Mn diag(Mn)^-1",
            origin="D part of the thesis's joint PD with filter (qKd, qcut)",
            thesis=("joint_pd",), build=_each("N", _joint_pd_instance(1)),
        ),
        RoleDecl(
            name="vel", size="N", sections=1, order=1, cut="velocity_cut",
            what="joint velocity estimate s wv/(s + wv)",
            origin="not in the thesis: for the damping term of the environment compensation",
            thesis=("velocity",), build=_each("N", _velocity_instance),
        ),
    ),
    channels=(
        ("q_ref", "N", "rad"),
        ("tau_j_ref", "N", "Nm"),
        ("tau_env_hat", "N", "Nm"),
        ("dq_hat", "N", "rad/s"),
    ),
    memory=(("q_ref_prev", "N"), ("dq_ref_prev", "N")),
)  # fmt: skip

_STIFFNESS = Layer(
    name="stiffness",
    what="joint stiffness reference (4.3.5)",
    roles=(
        RoleDecl(
            name="sref", size="S", sections=4, order=4, cut="srefcut",
            what="stiffness reference pre-filter s_j^d",
            origin="the thesis's cp.sreffil (4.3.5), run as 4 first-order sections",
            thesis=("sref",), build=_chain("S", "srefcut"),
        ),
    ),
    channels=(("s_ref", "S", "Nm/rad"),),
)  # fmt: skip

_ALLOCATION = Layer(
    name="allocation",
    what="tension allocation f^d = pinv(J_a^T) [tau_j^d; s_j^d - H d] in [f_min, f_max] (4.14)",
    channels=(("f_ref", "M", "N"),),
)

_TENSION = Layer(
    name="tension",
    what="equivalent tension control (4.4.1) and motor angle control (4.4.2)",
    roles=(
        RoleDecl(
            name="rfob_tau", size="M", sections=1, order=2, cut="RFOBcut",
            what="reaction-force observer, G_L tau_m",
            origin="G_L of the thesis's RFOB (4.15), cp.RFOB_fil",
            thesis=("rfob",), build=_each("M", _lowpass_instance("RFOBcut", 2)),
        ),
        RoleDecl(
            name="rfob_th", size="M", sections=1, order=2, cut="RFOBcut",
            what="reaction-force observer, G_L (J_m s^2 + D_m s) theta_m",
            origin="G_L of the thesis's RFOB (4.15) on the motor's inertia and friction",
            thesis=("rfob",), build=_each("M", _rfob_motor_instance),
        ),
        RoleDecl(
            name="dob", size="M", sections=1, order=2, cut="RFOBcut",
            what="disturbance observer G_L f_a(l), the RFOB's G_L so that the phases match",
            origin="the DOB of (4.16); the thesis's DOBcut filter is not run",
            thesis=("rfob",), build=_each("M", _lowpass_instance("RFOBcut", 2)),
        ),
        RoleDecl(
            name="pref", size="M", sections=1, order=5, cut="fCcut",
            what="tension pre-filter G_F G_m^-1 of the exact motor loop G_m (with its zero)",
            origin="G_F / G_m of Figure 4.5; the thesis's gm_inverse takes G_m = "
            "(mTC/(s + mTC))^3",
            thesis=("gf",), build=_each("M", _prefilter_instance),
        ),
        RoleDecl(
            name="mpd", size="M", sections=1, order=1, cut="mTC",
            what="motor PD with filter on the angle error",
            origin="the thesis's motor PD with filter (cp.Kp, cp.Kd, cp.mcut, 4.4.2)",
            thesis=("motor_pd",), build=_each("M", _motor_pd_instance),
        ),
    ),
    channels=(
        ("f_hat", "M", "N"),
        ("f_dis_hat", "M", "N"),
        ("l_ref", "M", "m"),
        ("theta_m_ref", "M", "rad"),
        ("z_ref", "M", "N/m"),
    ),
    memory=(("tau_m_prev", "M"),),
)  # fmt: skip

_ESTIMATOR = Layer(
    name="estimator",
    what="on-line environment estimate (chapter 6): SVF regression tau_f = Ke (q - q_c)_f + "
    "De (s q)_f, RLS with forgetting (the step of ident.recursive)",
    roles=(
        RoleDecl(
            name="svf_q", size="1", sections=1, order=2, cut="estimator_svf_cut",
            what="state-variable filter F = wf^2/(s + wf)^2 on q - q_c",
            origin="not in the thesis (its discrete inverted model is ill-conditioned at 1 kHz)",
            thesis=(), build=_each("1", _svf_instance(0)),
        ),
        RoleDecl(
            name="svf_dq", size="1", sections=1, order=2, cut="estimator_svf_cut",
            what="state-variable filter s F on q - q_c", origin="not in the thesis",
            thesis=(), build=_each("1", _svf_instance(1)),
        ),
        RoleDecl(
            name="svf_tau", size="1", sections=1, order=2, cut="estimator_svf_cut",
            what="state-variable filter F on the measured tau_ext", origin="not in the thesis",
            thesis=(), build=_each("1", _svf_instance(0)),
        ),
    ),
    channels=(
        ("Ke_hat", "1", "Nm/rad"),
        ("De_hat", "1", "Nm s/rad"),
        ("P_Ke", "1", "(Nm/rad)^2"),
        ("P_De", "1", "(Nm s/rad)^2"),
        ("rls_updating", "1", "-"),  # 1 updated, 0 not, 2 a change detected (and updated)
    ),
    # alpha = (Ke, De), P (2 x 2, row-major), time in contact, update counts, the change
    # test's state (m, s2, n, hold) and its alarms
    memory=(("alpha", "2"), ("P", "4"), ("contact_time", "1"), ("updates", "1"),
            ("skipped", "1"), ("chg", "4"), ("changes", "1")),
)  # fmt: skip

_FLAGS = Layer(name="flags", what="status of the step", channels=(("infeasible", "1", "-"),))


def _wrfob_instance(k):
    """s^k G_W, G_W = (w/(s + w))^3: the workspace observer's filters (tendonarm.control.force)."""

    def one(c, _):
        w = c.cp.WRFOBcut
        num, den = lowpass_s(w, 3)
        cont = (np.concatenate((num, np.zeros(k))), den)
        if k:
            return filtered_derivative(w, 3, c.T, k), cont
        return lowpass(w, 3, c.T), cont

    return one


_INTERACTION = Layer(
    name="interaction",
    what="the interaction layer (tendonarm.control.force): workspace reaction-force observer "
    "(4.18), force reference, contact detection, force integral",
    roles=(
        RoleDecl(
            name="fref", size="1", sections=4, order=4, cut="frefcut",
            what="force reference pre-filter F_ref",
            origin="the thesis's cp.freffil, run as 4 first-order sections",
            thesis=("fref",), build=_chain("1", "frefcut"),
        ),
        RoleDecl(
            name="sfil", size="1", sections=1, order=2, cut="Sfilcut",
            what="low-pass of the force sensor's F_n",
            origin="the thesis's cp.Sfil (its place is ours: the sensor the force loop reads)",
            thesis=("sfil",), build=_each("1", _lowpass_instance("Sfilcut", 2)),
        ),
        RoleDecl(
            name="ftau", size="1", sections=1, order=2, cut="ftaucut",
            what="low-pass of the force the force loop detects and integrates",
            origin="the thesis's cp.fraufil (ftaucut)",
            thesis=(), build=_each("1", _lowpass_instance("ftaucut", 2)),
        ),
        RoleDecl(
            name="wrfob_dd", size="N", sections=1, order=3, cut="WRFOBcut",
            what="workspace observer, s^2 G_W q (the filtered acceleration of 4.18)",
            origin="the thesis's cp.WRFOB_fil on the joint angles",
            thesis=("wrfob",), build=_each("N", _wrfob_instance(2)),
        ),
        RoleDecl(
            name="wrfob_d", size="N", sections=1, order=3, cut="WRFOBcut",
            what="workspace observer, s G_W q (the filtered velocity of 4.18)",
            origin="the thesis's cp.WRFOB_fil on the joint angles",
            thesis=("wrfob",), build=_each("N", _wrfob_instance(1)),
        ),
        RoleDecl(
            name="wrfob_f", size="N", sections=1, order=3, cut="WRFOBcut",
            what="workspace observer, G_W J_j^T f (the tendons' torque in 4.18)",
            origin="the thesis's cp.WRFOB_fil on the tension estimates",
            thesis=("wrfob",), build=_each("N", _wrfob_instance(0)),
        ),
    ),
    channels=(
        ("F_ref", "1", "N"),
        ("F_n_hat", "1", "N"),
        ("F_n_used", "1", "N"),
        ("penetration", "1", "m"),  # see CHANNEL_DESCRIPTIONS
        ("contact", "1", "-"),
        ("d_ref", "1", "m"),
        ("infeasible_excess", "1", "N"),
    ),
    # contact detected, the force integral [N], the observer's tensions of the last period
    memory=(("force_contact", "1"), ("force_int", "1"), ("f_obs", "M")),
)  # fmt: skip

#: What a channel holds, where its name and unit do not say it (written into log.json).
CHANNEL_DESCRIPTIONS = {
    "penetration": (
        "measured penetration of the end point along the surface normal: d = -(p(q_meas) - w) . n "
        "from the joint encoder readings (with their noise) through the arm's forward kinematics, "
        "the surface point w and outward normal n as the controller knows them (the regressor "
        "of the task-space RLS); negative outside the surface, 0 without a task-space contact. "
        "A movable object's surface is taken where it started: d is the true penetration plus "
        "the object's displacement object_s"
    ),
    "F_n_hat": "normal contact force of the workspace reaction-force observer (4.18)",
    "F_n_used": "normal contact force the force loop reads (the filtered sensor or F_n_hat)",
}

#: The controller, layer by layer: its filter roles, log channels and memory slots.
LAYERS: tuple[Layer, ...] = (
    _JOINT, _STIFFNESS, _ALLOCATION, _TENSION, _ESTIMATOR, _FLAGS, _INTERACTION,
)  # fmt: skip

#: (name, size, unit) of the controller's log groups, in column order.
CONTROLLER_CHANNELS = tuple(ch for layer in LAYERS for ch in layer.channels)
#: (name, size) of the slots of the step's memory vector ``cs``.
MEMORY = tuple(m for layer in LAYERS for m in layer.memory)
ROLES: tuple[RoleDecl, ...] = tuple(r for layer in LAYERS for r in layer.roles)
#: The order of each role's filters (of one section of a chain), as declared: the compiled
#: step runs every row of a role at this constant order (control.stack.bank_step);
#: :func:`controller_spec` checks that each designed filter has it.
ROLE_ORDERS: dict[str, int] = {r.name: r.order // r.sections for r in ROLES}

#: (name, rows) of the step's scratch array (see stack.new_scratch); each row is
#: max(N + S, M, 2) wide: vectors, the link angles' sines and cosines (the RNEA's 5 rows
#: and J(q) are buffers of their own, N wide, so that the arm's kernels see C-contiguous
#: arrays and are compiled once for the plant and the controller)
SCRATCH = (
    ("q_ref", 1), ("dq_ref", 1), ("ddq_ref", 1), ("dq_hat", 1), ("y", 1), ("tau_env", 1),
    ("u_d", 1), ("f_ref", 1), ("tau_ff", 1), ("sin", 1), ("cos", 1),
    ("obs_ddq", 1), ("obs_dq", 1), ("obs_tau", 1),
)  # fmt: skip
SCRATCH_ROWS = _layout.offsets(SCRATCH, {})
SCRATCH_ROWS_TOTAL = _layout.total(SCRATCH, {})


@dataclass(frozen=True)
class Term:
    """A parameter of the compiled step: its field of ``ControllerArrays`` and where it comes from.

    ``field`` is the dotted ``SystemParams`` field it is read from (read as
    it is, through ``conv`` if given), or the fields it is derived from, in
    which case ``get(ctx)`` computes it; ``thesis`` is the thesis's name of
    the quantity (Appendix B's ``cp.*``, ``mp.*``, ``sp.*`` or the symbol of
    its equation), "" where the thesis has none.
    """

    kernel: str
    field: str
    unit: str
    thesis: str
    what: str
    get: Callable[[Any], Any] | None = None
    conv: Callable[[Any], Any] | None = None

    def value(self, ctx) -> Any:
        """The value for the controller of ``ctx`` (:func:`controller_spec`'s build context)."""
        if self.get is not None:
            return self.get(ctx)
        v: Any = ctx.p
        for part in self.field.split("."):
            v = getattr(v, part)
        return v if self.conv is None else self.conv(v)


def _ref_vector(name):
    def get(c):
        v = getattr(c.p.reference, name)
        return as_array(v) if v else np.zeros(c.p.n_joints)

    return get


def _s_base(c):
    ref = c.cp.stiffness_ref
    return np.ascontiguousarray(
        as_array(ref) if ref is not None else np.asarray(c.d.medisj, float)
    )


def _wall(c):
    return np.array([*c.p.environment.wall_point, *c.p.environment.wall_normal])


def _start_xy(c):
    return np.ascontiguousarray(end_point_kernel(as_array(c.p.arm.q0), as_array(c.p.arm.length)))


def _press(c):
    force = c.p.force
    if not force.enabled:
        return np.zeros(2)
    if force.press_point is not None:
        return as_array(force.press_point)
    # the reference's penetration at the compensated stiffness
    depth = force.reference / c.cp.Ke_hat if c.cp.Ke_hat > 0.0 else 0.0
    try:
        return default_press_point(_wall(c), as_array(c.p.arm.length), force.qmargin, depth)
    except ValueError as exc:
        raise ParameterError(f"force.reference: {exc}") from None


def _approach_speed(c):
    force = c.p.force
    return float(force.approach_speed) if force.approach == "guarded" else 0.0


def _spring(name):
    return lambda c: as_array(getattr(c.cp.spring, name))


_TASK_SPACE = ("wall", "object")

#: Every parameter of the compiled step, in the order of ControllerArrays: the one
#: translation of the thesis's names and the parameter fields into the kernel's.
TERMS: tuple[Term, ...] = (
    Term("N", "arm.n_joints", "-", "N", "joints", lambda c: c.p.n_joints),
    Term("M", "n_tendons", "-", "M", "tendons", lambda c: c.p.n_tendons),
    Term("S", "arm.n_joints", "-", "", "stiffness entries N(N + 1)/2",
         lambda c: c.p.n_joints * (c.p.n_joints + 1) // 2),
    Term("T", "controller.T", "s", "sp.samptime", "control period"),
    # references
    Term("ref_kind", "reference.kind", "-", "", "joint reference shape (REF_CODES)",
         lambda c: REF_CODES[c.p.reference.kind]),
    Term("q_base", "arm.q0, reference.offset", "rad", "", "joint reference at rest",
         lambda c: as_array(c.p.arm.q0) + _ref_vector("offset")(c)),
    Term("q_amp", "reference.amplitude", "rad", "", "joint reference amplitude",
         _ref_vector("amplitude")),
    Term("ref_start", "reference.start", "s", "", "start of the joint reference"),
    Term("ref_period", "reference.period", "s", "", "period of the joint reference"),
    Term("s_base", "controller.stiffness_ref", "Nm/rad", "cp.medisj",
         "commanded joint stiffness s_j^d (4.3.5)", _s_base),
    Term("s_amp", "reference.stiffness_amplitude", "-", "", "relative stiffness swing"),
    Term("s_period", "reference.stiffness_period", "s", "", "period of the stiffness swing"),
    # allocation (4.14): pinv(J_a^T) (M, N + S), an orthonormal basis of its null space
    Term("pinvJaT", "Jj, controller.nominal_q", "-", "",
         "allocation pinv(J_a^T) (4.14)", lambda c: np.ascontiguousarray(c.d.pinvJaT)),
    Term("null", "Jj, controller.nominal_q", "-", "", "null space of J_a^T (orthonormal)",
         lambda c: _null_space(np.asarray(c.d.JaT))),
    Term("Hd", "Jj, controller.spring", "Nm/rad", "cp.Hd", "the allocation's H d (4.14)",
         lambda c: np.ascontiguousarray(np.asarray(c.d.Hd, float))),
    Term("f_min", "controller.f_min", "N", "cp.fmin", "lowest tension command",
         lambda c: float(c.d.fmin)),
    Term("f_max", "controller.f_max", "N", "cp.fmax", "highest tension command",
         lambda c: float(c.d.fmax)),
    # the controller's spring model (4.6, 4.8), routing and motors
    Term("a1", "controller.spring.a1", "N", "cp.SATap", "spring model f_a (4.6)", _spring("a1")),
    Term("a2", "controller.spring.a2", "1/m", "cp.SATap", "spring model f_a (4.6)", _spring("a2")),
    Term("a3", "controller.spring.a3", "N", "cp.SATap", "spring model f_a (4.6)", _spring("a3")),
    Term("c", "controller.spring.a2", "1/m", "", "spring stiffness z = c f + d (4.8)",
         lambda c: _spring("a2")(c).copy()),
    Term("d", "controller.spring.a2, a3", "N/m", "", "spring stiffness z = c f + d (4.8)",
         lambda c: -_spring("a2")(c) * _spring("a3")(c)),
    Term("Jj", "Jj", "m", "cp.Jj", "joint routing matrix J_j",
         lambda c: np.ascontiguousarray(c.p.Jj_array)),
    Term("r", "motor.radius", "m", "cp.rp", "pulley radii r_m", conv=as_array),
    Term("tau_limit", "motor.torque_limit", "Nm", "sp.trqlimit", "motor torque limit",
         conv=float),
    # nominal arm of the feed-forward (4.17); pd_mix = Mn diag(Mn)^-1 decouples the D parts
    Term("mass", "arm.mass", "kg", "cp.ma", "link masses (the controller's model)",
         conv=as_array),
    Term("length", "arm.length", "m", "cp.La", "link lengths", conv=as_array),
    Term("com", "arm.com", "m", "cp.Ga", "centres of mass along the links", conv=as_array),
    Term("inertia", "arm.inertia", "kg m^2", "", "link inertias", conv=as_array),
    Term("friction", "arm.friction", "Nm s/rad", "cp.la", "joint viscous friction",
         conv=as_array),
    Term("g", "arm.g, arm.gravity", "m/s^2", "", "gravity (0 without)",
         lambda c: c.p.arm.g if c.p.arm.gravity else 0.0),
    Term("feedforward", "controller.feedforward", "-", "", "feed-forward of the arm (4.17)",
         conv=int),
    Term("pd_mix", "arm (nominal)", "-", "cp.Mn", "Mn diag(Mn)^-1 on the joint PD's D parts",
         lambda c: np.ascontiguousarray(np.asarray(c.d.Mn) / np.diag(c.d.Mn)[None, :])),
    # switches and the environment model the controller compensates
    Term("dob", "controller.dob", "-", "", "disturbance observer on (4.16)", conv=int),
    Term("ideal_tension", "controller.tension_feedback", "-", "", "1: ideal tension sensor",
         lambda c: int(c.cp.tension_feedback == "ideal")),
    Term("env_mode", "controller.env_compensation", "-", "", "ENV_COMP_CODES",
         lambda c: ENV_COMP_CODES[c.cp.env_compensation]),
    Term("Ke_hat", "controller.Ke_hat", "env", "", "the compensated (start) stiffness"),
    Term("De_hat", "controller.De_hat", "env", "", "the compensated (start) damping"),
    Term("q_c_hat", "controller.q_c_hat", "rad", "q_c", "the contact angle assumed",
         lambda c: c.p.environment.q_c if c.cp.q_c_hat is None else c.cp.q_c_hat),
    Term("env_kind", "environment.kind", "-", "", "ENV_KIND_CODES (an object as a wall)",
         lambda c: ENV_WALL if c.p.environment.kind == "object"
         else ENV_KIND_CODES[c.p.environment.kind]),
    Term("env_joint", "environment.joint", "-", "", "the joint of a joint-level contact"),
    Term("env_side", "environment.side", "-", "", "side of a joint-level contact (+1, -1)",
         conv=float),
    Term("wall", "environment.wall_point, wall_normal", "m, -", "mp.xye0",
         "surface point and outward normal", _wall),
    # on-line estimator (6.1, 6.2)
    Term("est_beta", "controller.estimator_Tf, T", "-", "beta",
         "forgetting factor exp(-T/Tf) (5.6)",
         lambda c: math.exp(-c.cp.T / c.cp.estimator_Tf)),
    Term("est_P0", "controller.estimator_P0", "env^2", "P_0", "initial covariance (5.4)"),
    Term("est_start", "controller.estimator_start", "s", "", "the estimate adapts from"),
    Term("est_stop", "controller.estimator_stop", "s", "", "the estimate freezes at (0 never)"),
    Term("est_settle", "controller.estimator_svf_cut", "s", "",
         "contact time before updating: 6 / wf", lambda c: 6.0 / c.cp.estimator_svf_cut),
    Term("est_conditional", "controller.estimator_conditional", "-", "",
         "conditional updating (6.12)", conv=int),
    # its change test (ident.changes): on, settings (h, a_s, a_l, learn), reset covariance
    Term("est_detect", "controller.estimator_detect_changes", "-", "", "change test on",
         conv=int),
    Term("est_det", "controller.T", "-", "", "change test settings (h, a_s, a_l, learn)",
         lambda c: _DETECTOR.settings(c.cp.T)),
    Term("est_P_reset", "controller.estimator_P0", "env^2", "",
         "covariance after a detected change", lambda c: _DETECTOR.reset * c.cp.estimator_P0),
    # the interaction layer (tendonarm.control.force)
    Term("task_space", "environment.kind", "-", "", "1: a wall or an object",
         lambda c: int(c.p.environment.kind in _TASK_SPACE)),
    Term("force_on", "force.reference", "-", "", "1: the force task runs",
         lambda c: int(c.p.force.enabled)),
    Term("force_obs", "controller.force_estimate", "-", "sp.fsensor",
         "1: the force loop reads the observer", lambda c: int(c.cp.force_estimate == "observer")),
    Term("F_ref", "force.reference", "N", "sp.Fref", "contact force to press with", conv=float),
    Term("F_start", "force.start", "s", "", "start of the force task", conv=float),
    Term("F_thr", "force.threshold", "N", "sp.Fthr", "contact detection threshold", conv=float),
    Term("F_rel", "force.release", "N", "", "contact release level (default threshold / 2)",
         lambda c: float(c.p.force.release_level)),
    Term("F_Ki", "force.integral_gain", "1/s", "cp.FKi", "gain of the force integral",
         conv=float),
    Term("qmargin", "force.qmargin", "rad", "sp.qmargin", "elbow margin of the press target",
         conv=float),
    Term("elbow", "arm.q0", "-", "", "elbow branch of the inverse kinematics (+1, -1)",
         lambda c: 1.0 if c.p.n_joints < 2 or c.p.arm.q0[1] >= 0.0 else -1.0),
    Term("press", "force.press_point, environment, force.qmargin, force.reference, "
         "controller.Ke_hat", "m", "", "the press point on the surface "
         "(default_press_point unless force.press_point)", _press),
    Term("start_xy", "arm.q0", "m", "", "the end point at rest", _start_xy),
    # its guarded approach (speed 0: the thesis's direct approach)
    Term("approach_speed", "force.approach_speed, force.approach", "m/s", "",
         "guarded approach speed into the surface (0: direct approach)", _approach_speed),
    Term("approach_standoff", "force.approach_standoff", "m", "",
         "distance from the surface where the guarded approach slows down", conv=float),
)  # fmt: skip

#: The filter bank's fields of ControllerArrays (coefficients and each filter's own order).
_BANK = ("fb", "fa", "forder")
_FIELDS = (
    tuple(t.kernel for t in TERMS)
    + _BANK
    + tuple(f"i_{r.name}" for r in ROLES)
    + tuple(f"m_{name}" for name, _ in MEMORY)
    + tuple(f"o_{name}" for name, _, _ in CONTROLLER_CHANNELS)
)

#: The controller's parameters as a named tuple for the compiled step: the numbers,
#: then ``i_<role>`` (first bank row of each role), ``m_<slot>`` (first index of each
#: memory slot) and ``o_<channel>`` (first log column of each channel group).
ControllerArrays = _layout.arrays_type(
    "ControllerArrays",
    _FIELDS,
    __name__,
    "The controller's parameters as arrays for the compiled step (see ControllerSpec).",
)


def memory_size(N: int, M: int) -> int:
    """Length of the controller's memory vector ``cs``."""
    return _layout.total(MEMORY, _layout.sizes_of(N, M))


def controller_channels(N: int, M: int) -> list[tuple[str, str]]:
    """Names and units of the controller's logged channels, in column order."""
    return _layout.expand(CONTROLLER_CHANNELS, _layout.sizes_of(N, M))


# -- the built specification -------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FilterRole:
    """One role of the running controller's filter bank, with its numbers.

    Attributes
    ----------
    name : str
        The role (``C.i_<name>`` is its first bank row).
    layer : str
    count : int
        Instances (one per joint, tendon, stiffness entry or one).
    sections : int
        Bank rows per instance (4: a cascade of first-order sections).
    order : int
        Order of one instance.
    cut_field : str
        The ``ControllerParams`` field of its cut-off or designed pole.
    cut : float
        Its value [rad/s].
    what, origin : str
        What it does in the step, and its role in the thesis.
    thesis : tuple of str
        The thesis filters (:class:`~tendonarm.control.thesis.ThesisFilters`
        roles) this role realises.
    first : int
        First bank row.
    filters : tuple of (b, a)
        ``count * sections`` discrete filters (powers of ``z^-1``), in bank order.
    continuous : tuple of (num, den)
        One continuous form per instance (descending powers of s).
    """

    name: str
    layer: str
    count: int
    sections: int
    order: int
    cut_field: str
    cut: float
    what: str
    origin: str
    thesis: tuple[str, ...]
    first: int
    filters: tuple
    continuous: tuple

    def instance(self, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """The filters of instance ``k`` (its sections in series)."""
        return list(self.filters[k * self.sections : (k + 1) * self.sections])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description with every instance's coefficients."""
        return {
            "layer": self.layer,
            "count": self.count,
            "sections": self.sections,
            "order": self.order,
            "cut_field": self.cut_field,
            "cut": self.cut,
            "what": self.what,
            "origin": self.origin,
            "thesis": list(self.thesis),
            "first_row": self.first,
            "filters": [{"num": _lst(b), "den": _lst(a)} for b, a in self.filters],
            "continuous": [{"num": _lst(n), "den": _lst(d)} for n, d in self.continuous],
        }


class _Ctx(NamedTuple):
    p: SystemParams
    cp: Any
    d: ControllerDesign
    T: float
    sizes: dict
    Jm: np.ndarray
    Dm: np.ndarray


@dataclass(frozen=True, eq=False)
class ControllerSpec:
    """The running controller of a system: filters, layouts, channels and the kernel's arrays.

    Built by :func:`controller_spec`; arrays must not be modified.

    Attributes
    ----------
    params : SystemParams
    design : ControllerDesign
        Gains, nominal inertia, allocation matrices.
    roles : tuple of FilterRole
        In bank order.
    bank : FilterBank
        Every role's filters, one bank (rows named ``<role>_<k>``).
    channels : tuple of (str, str)
        Names and units of the log columns.
    memory : dict of str to slice
        Slots of the memory vector ``cs``.
    arrays : ControllerArrays
        What the compiled step takes.
    """

    params: SystemParams
    design: ControllerDesign
    roles: tuple[FilterRole, ...]
    bank: FilterBank
    channels: tuple[tuple[str, str], ...]
    memory: dict[str, slice]
    arrays: Any

    @property
    def n_joints(self) -> int:
        """N."""
        return self.params.n_joints

    @property
    def n_tendons(self) -> int:
        """M."""
        return self.params.n_tendons

    @property
    def memory_size(self) -> int:
        """Length of ``cs``."""
        return memory_size(self.n_joints, self.n_tendons)

    def role(self, name: str) -> FilterRole:
        """The role ``name``."""
        for r in self.roles:
            if r.name == name:
                return r
        raise KeyError(f"no filter role {name!r}; roles: {', '.join(r.name for r in self.roles)}")

    def channel_index(self, name: str) -> int:
        """Column of the log channel ``name`` (e.g. ``"f_hat_3"``)."""
        for k, (c, _) in enumerate(self.channels):
            if c == name:
                return k
        raise KeyError(f"no controller channel {name!r}")

    def tension_response(self) -> tuple[np.ndarray, np.ndarray]:
        """``G_F`` (4.16) at T: the designed response of the tensions to their command.

        Not a filter of the step: what the pre-filter ``pref`` makes the tension
        loop follow, the model of the joint loop's stability check.
        """
        return lowpass(self.params.controller.fCcut, 4, self.params.controller.T)

    def joint_pd(self, qTC: float | None = None):
        """Gains ``(Kp, Kd, wc)`` of the joint PD (each (N,)) and its parts (joint_pd_parts).

        ``qTC`` overrides the designed triple pole (the stability checks' bisection).
        """
        d = self.design
        Kp, Kd, wc = d.joint_Kp, d.joint_Kd, d.joint_cut
        if qTC is not None:
            from tendonarm.control.design import triple_pole_gains

            Kp, Kd, wc = triple_pole_gains(
                np.diag(d.Mn), as_array(self.params.arm.friction), float(qTC), exact=True
            )
        if qTC is None:
            p_parts = self.role("qpd_p").filters
            d_parts = self.role("qpd_d").filters
        else:
            p_parts, d_parts = joint_pd_parts(Kp, Kd, wc, self.params.controller.T)
        return (Kp, Kd, wc), list(p_parts), list(d_parts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the roles with their coefficients, the layouts and the channels."""
        N, M = self.n_joints, self.n_tendons
        sizes = _layout.sizes_of(N, M)
        return {
            "layers": [
                {
                    "name": layer.name,
                    "what": layer.what,
                    "roles": [r.name for r in layer.roles],
                    "channels": [c[0] for c in layer.channels],
                    "memory": [m[0] for m in layer.memory],
                }
                for layer in LAYERS
            ],
            "roles": {r.name: r.to_dict() for r in self.roles},
            "memory": {k: [s.start, s.stop] for k, s in self.memory.items()},
            "log_offsets": _layout.offsets(CONTROLLER_CHANNELS, sizes),
            "channels": [{"name": c, "unit": u} for c, u in self.channels],
        }

    def to_table(self) -> list[str]:
        """Lines describing the running filters and the layouts (part of ``tendonarm design``)."""
        T = self.params.controller.T
        out = [
            f"running controller filters (Tustin at T = {T:g} s, one bank of {len(self.bank)}, "
            "each at its own order):",
            f"  {'role':<9} {'count':>6} {'order':>5}  {'cut-off [rad/s]':<24} what (thesis)",
        ]
        for r in self.roles:
            n = f"{r.count}" + (f"x{r.sections}" if r.sections > 1 else "")
            out.append(
                f"  {r.name:<9} {n:>6} {r.order:>5}  {f'{r.cut_field} = {r.cut:g}':<24} "
                f"{r.what} ({r.origin})"
            )
        out += ["", "running filter coefficients, b and a in powers of z^-1 (distinct ones):"]
        width = max(len(r.name) for r in self.roles) + 3
        for r in self.roles:
            seen: list[tuple[np.ndarray, np.ndarray]] = []
            for k in range(r.count):
                for s, (b, a) in enumerate(r.instance(k)):
                    if any(np.array_equal(b, b2) and np.array_equal(a, a2) for b2, a2 in seen):
                        continue
                    seen.append((b, a))
                    label = f"{r.name}_{k + 1}" + (f".{s + 1}" if r.sections > 1 else "")
                    out.append(f"  {label:<{width}}  b = {format_vector(b)}")
                    out.append(f"  {'':<{width}}  a = {format_vector(a)}")
        sizes = _layout.sizes_of(self.n_joints, self.n_tendons)
        offs = _layout.offsets(CONTROLLER_CHANNELS, sizes)
        out += [
            "",
            "controller log row, first column of each group (in log.csv after the plant's): "
            + ", ".join(f"{n} {offs[n]}" for n, _, _ in CONTROLLER_CHANNELS),
            "memory cs: " + ", ".join(f"{k} [{s.start}:{s.stop}]" for k, s in self.memory.items()),
            "layers: " + "; ".join(f"{layer.name}: {layer.what}" for layer in LAYERS),
        ]
        return out


def _lst(x) -> list:
    return np.asarray(x, dtype=np.float64).tolist()


def _null_space(A: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > rtol * sv[0]))
    return np.ascontiguousarray(vt[rank:].T)


def _build_roles(ctx: _Ctx):
    filters: list[tuple[np.ndarray, np.ndarray]] = []
    names: list[str] = []
    roles = []
    for layer in LAYERS:
        for decl in layer.roles:
            disc, cont = decl.build(ctx)
            count = _layout.group_size(decl.size, ctx.sizes)
            assert len(disc) == count * decl.sections and len(cont) == count, decl.name
            orders = {max(np.size(a), np.size(b)) - 1 for b, a in disc}
            if orders != {ROLE_ORDERS[decl.name]}:
                raise ValueError(
                    f"filter role {decl.name!r} is declared of order {ROLE_ORDERS[decl.name]} "
                    f"per filter but its design gave {sorted(orders)}: fix its declaration"
                )
            roles.append(
                FilterRole(
                    name=decl.name,
                    layer=layer.name,
                    count=count,
                    sections=decl.sections,
                    order=decl.order,
                    cut_field=decl.cut,
                    cut=float(getattr(ctx.cp, decl.cut)),
                    what=decl.what,
                    origin=decl.origin,
                    thesis=decl.thesis,
                    first=len(filters),
                    filters=tuple(disc),
                    continuous=tuple(cont),
                )
            )
            filters.extend(disc)
            names.extend(f"{decl.name}_{k + 1}" for k in range(len(disc)))
    return tuple(roles), FilterBank(filters, names)


def controller_spec(
    params: SystemParams, design: ControllerDesign | None = None
) -> ControllerSpec:
    """The running controller of ``params``: filters, layouts, channels, kernel arrays.

    Parameters
    ----------
    params : SystemParams
    design : ControllerDesign, optional
        Default ``design_controller(params)`` (the thesis's motor gains).

    Returns
    -------
    ControllerSpec
    """
    params = controller_model(params)  # the controller's own model: off by model_error
    d = design_controller(params) if design is None else design
    N, M = params.n_joints, params.n_tendons
    sizes = _layout.sizes_of(N, M)
    ctx = _Ctx(
        params,
        params.controller,
        d,
        params.controller.T,
        sizes,
        as_array(params.motor.inertia),
        as_array(params.motor.damping),
    )
    roles, bank = _build_roles(ctx)
    values = {t.kernel: t.value(ctx) for t in TERMS}
    values.update(fb=bank.b, fa=bank.a, forder=bank.orders)
    values.update({f"i_{r.name}": r.first for r in roles})
    mem = _layout.offsets(MEMORY, sizes)
    values.update({f"m_{k}": v for k, v in mem.items()})
    values.update({f"o_{k}": v for k, v in _layout.offsets(CONTROLLER_CHANNELS, sizes).items()})
    memory = {
        name: slice(mem[name], mem[name] + _layout.group_size(size, sizes))
        for name, size in MEMORY
    }
    return ControllerSpec(
        params=params,
        design=d,
        roles=roles,
        bank=bank,
        channels=tuple(controller_channels(N, M)),
        memory=memory,
        arrays=ControllerArrays(**values),
    )


def controller_arrays(p: SystemParams, design: ControllerDesign | None = None):
    """``controller_spec(p, design).arrays``: the controller packed for the compiled step."""
    return controller_spec(p, design).arrays
