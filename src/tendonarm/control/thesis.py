"""The filters the thesis's own set-up code computes (Appendix B), for the comparison with Octave.

:func:`thesis_filters` discretizes every filter the thesis's set-up defines
(``cp.DOB_fil``, ``cp.RFOB_fil``, ``cp.qreffil``, ..., ``motor1``) exactly as
its code does, so that ``tendonarm design`` can be checked against the
thesis's code run in GNU Octave (``tests/data/reference/seed_setup.json``).

This is **not** the running controller: several of these filters are not run
at all (``dob`` at ``DOBcut``, ``gr``, ``gm``, ``gm_inverse``, ``motor_model``;
``fref``, ``wrfob`` and ``sfil`` run in the interaction layer,
:mod:`tendonarm.control.force`), and the others run in another form (the
joint PD split into its P and D parts, the pre-filter ``G_F G_m^-1`` of the
exact motor loop instead of ``gm_inverse``). The running filters are the
roles of :class:`~tendonarm.control.spec.ControllerSpec`; each of them names
the thesis filters it realises, and :meth:`ThesisFilters.running_as` reads
that mapping from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.control.design import (
    ControllerDesign,
    design_controller,
    format_vector,
    pd_with_filter_s,
)
from tendonarm.control.filters import (
    FilterBank,
    lowpass,
    lowpass_s,
    lowpass_sections,
    motor_loop_inverse,
    motor_loop_inverse_sections,
    motor_velocity_model,
    pd_with_filter,
    pseudo_derivative,
)
from tendonarm.model.params import SystemParams, as_array

__all__ = ["LOWPASS_ROLES", "THESIS_ONLY_CUTS", "ThesisFilters", "thesis_filters"]

#: Cut-offs of Appendix B that only the thesis's set-up code uses [rad/s]: its
#: ``cp.DOB_fil`` and ``cp.Gr`` have no place in the running controller (design.md
#: section 3), so they are not parameters; ``thesis_filters`` computes them from these.
THESIS_ONLY_CUTS: dict[str, float] = {"DOBcut": 500.0, "Grcut": 300.0}

# role -> (ControllerParams field of the cut-off, or a key of THESIS_ONLY_CUTS, order):
# the thesis's cp.* low-passes
LOWPASS_ROLES: dict[str, tuple[str, int]] = {
    "dob": ("DOBcut", 2),  # cp.DOB_fil
    "rfob": ("RFOBcut", 2),  # cp.RFOB_fil, G_L of (4.15)
    "qref": ("qrefcut", 4),  # cp.qreffil
    "sref": ("srefcut", 4),  # cp.sreffil
    "fref": ("frefcut", 4),  # cp.freffil
    "gm": ("mTC", 3),  # cp.Gm, the closed motor loop
    "gr": ("Grcut", 3),  # cp.Gr
    "gf": ("fCcut", 4),  # cp.fC, G_F of (4.16)
    "wrfob": ("WRFOBcut", 3),  # cp.WRFOB_fil
    "sfil": ("Sfilcut", 2),  # cp.Sfil
}


def _family(role: str) -> str:
    """``joint_pd_2`` -> ``joint_pd``, ``motor_model_3`` -> ``motor_model``."""
    head, _, tail = role.rpartition("_")
    return head if tail.isdigit() and head else role


@dataclass(frozen=True, eq=False)
class ThesisFilters:
    """Every filter of the thesis's set-up code, discretized as it does (Tustin at T).

    For the comparison with the thesis's code in Octave; see the module
    docstring for which of them the running controller uses.

    Attributes
    ----------
    name : str
        The system's name.
    T : float
        Control period [s].
    filters : dict of str to (b, a)
        Roles: the low-passes of :data:`LOWPASS_ROLES`; ``gm_inverse``
        (G_F / G_m with G_m = (mTC/(s + mTC))^3); ``motor_model`` (the thesis's
        ``motor1``, motor 1's ``1/(J s + D)``) and ``motor_model_k``,
        ``motor_pd_k`` for motors k = 1..M; ``joint_pd_j`` for joints
        j = 1..N; ``velocity`` (the pseudo-derivative at ``velocity_cut``).
        Coefficients in powers of ``z^-1``.
    filters_s : dict of str to (num, den)
        The same filters in continuous time (descending powers of s).
    """

    name: str
    T: float
    filters: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)
    filters_s: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)
    _sections: dict[str, tuple[float, ...]] = field(repr=False, default_factory=dict)

    def running_as(self, role: str) -> list[str]:
        """The running controller's roles that realise the thesis filter ``role`` ([] if none)."""
        from tendonarm.control.spec import ROLES

        fam = _family(role)
        return [r.name for r in ROLES if fam in r.thesis]

    def filter_sections(self, role: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """The filter ``role`` as a cascade of first-order sections (for ``filter_chain``).

        Low-pass roles and ``gm_inverse`` split into first-order sections, each
        with DC gain 1 to round-off (a slow 4th-order direct form is off by
        ~5e-7 in float64, see :mod:`tendonarm.control.filters`); any other
        role is returned as its single direct form.
        """
        if role not in self.filters:
            raise KeyError(f"no filter {role!r}; roles: {', '.join(self.filters)}")
        spec = self._sections.get(role)
        if spec is None:
            return [self.filters[role]]
        if role == "gm_inverse":
            mTC, fCcut = spec
            return motor_loop_inverse_sections(mTC, fCcut, self.T)
        cut, order = spec
        return lowpass_sections(cut, int(order), self.T)

    def filter_bank(self, roles: list[str] | None = None) -> FilterBank:
        """A :class:`~tendonarm.control.filters.FilterBank` of ``roles`` (default: all)."""
        roles = list(self.filters) if roles is None else list(roles)
        missing = [r for r in roles if r not in self.filters]
        if missing:
            raise KeyError(f"no filter {missing[0]!r}; roles: {', '.join(self.filters)}")
        return FilterBank([self.filters[r] for r in roles], names=roles)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``what``, ``filters``, ``filters_s`` (keys of ``seed_setup.json``)."""

        def lst(x):
            return np.asarray(x, dtype=np.float64).tolist()

        return {
            "what": "the filters of the thesis's set-up code (Appendix B), for the comparison "
            "with Octave; 'running_as' names the running controller's roles that realise "
            "each (none: not run)",
            "filters": {k: {"num": lst(b), "den": lst(a)} for k, (b, a) in self.filters.items()},
            "filters_s": {
                k: {"num": lst(n), "den": lst(d)} for k, (n, d) in self.filters_s.items()
            },
            "running_as": {k: self.running_as(k) for k in self.filters},
        }

    def to_table(self) -> list[str]:
        """Lines of the thesis's filters, each marked with what runs it (``tendonarm design``)."""
        out = [
            "the thesis's set-up filters (Appendix B, for the comparison with Octave; "
            "not the running controller), b and a in powers of z^-1:"
        ]
        width = max(len(k) for k in self.filters)
        for role, (b, a) in self.filters.items():
            run = self.running_as(role)
            note = f"runs as {', '.join(run)}" if run else "NOT RUN"
            out.append(f"  {role:<{width}}  b = {format_vector(b)}  [{note}]")
            out.append(f"  {'':<{width}}  a = {format_vector(a)}")
        return out

    def plot(self, ax=None, roles: list[str] | None = None):
        """Magnitude responses of the discrete filters up to Nyquist; returns the Figure.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Drawn into; a new Figure otherwise.
        roles : list of str, optional
            Filters to draw (default: every low-pass and ``gm_inverse``).
        """
        from matplotlib.figure import Figure

        if ax is None:
            fig = Figure(figsize=(7, 4.5))
            ax = fig.add_subplot()
        else:
            fig = ax.figure
        roles = [*LOWPASS_ROLES, "gm_inverse"] if roles is None else roles
        w = np.logspace(-1, math.log10(0.999 * math.pi / self.T), 400)
        zi = np.exp(-1j * w * self.T)
        for role in roles:
            b, a = self.filters[role]
            h = np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi)
            ax.loglog(w, np.abs(h), label=role)
        ax.set_xlabel("frequency [rad/s]")
        ax.set_ylabel("|H(e^{jwT})| [-]")
        ax.set_title(f"the thesis's set-up filters of {self.name} (Tustin, T = {self.T:g} s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small", ncol=2)
        return fig


def thesis_filters(params: SystemParams, design: ControllerDesign | None = None) -> ThesisFilters:
    """Every filter of the thesis's set-up code for ``params`` (see :class:`ThesisFilters`).

    Parameters
    ----------
    params : SystemParams
    design : ControllerDesign, optional
        Its gains; default ``design_controller(params)``.
    """
    d = design_controller(params) if design is None else design
    cp = params.controller
    T = cp.T
    N, M = params.n_joints, params.n_tendons
    Jm, Dm = as_array(params.motor.inertia), as_array(params.motor.damping)
    cont: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    disc: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    sections: dict[str, tuple[float, ...]] = {}
    for role, (attr, order) in LOWPASS_ROLES.items():
        cut = float(THESIS_ONLY_CUTS[attr] if attr in THESIS_ONLY_CUTS else getattr(cp, attr))
        cont[role] = lowpass_s(cut, order)
        disc[role] = lowpass(cut, order, T)  # section by section: well conditioned
        sections[role] = (cut, order)
    # G_F / G_m: the proper inverse of the motor loop (4.4.1, Figure 4.5)
    num_gf, den_gf = lowpass_s(cp.fCcut, 4)
    cont["gm_inverse"] = (num_gf * np.poly([-cp.mTC] * 3) / cp.mTC**3, den_gf)
    disc["gm_inverse"] = motor_loop_inverse(cp.mTC, cp.fCcut, T)
    sections["gm_inverse"] = (float(cp.mTC), float(cp.fCcut))
    # the thesis's motor1 = c2d(tf(1, [J(1,1) D(1,1)]), T, 'tustin'): torque -> velocity
    cont["motor_model"] = (np.array([1.0]), np.array([Jm[0], Dm[0]]))
    disc["motor_model"] = motor_velocity_model(Jm[0], Dm[0], T)
    for k in range(M):
        cont[f"motor_model_{k + 1}"] = (np.array([1.0]), np.array([Jm[k], Dm[k]]))
        disc[f"motor_model_{k + 1}"] = motor_velocity_model(Jm[k], Dm[k], T)
    for k in range(M):
        cont[f"motor_pd_{k + 1}"] = pd_with_filter_s(d.motor_Kp[k], d.motor_Kd[k], d.motor_cut[k])
        disc[f"motor_pd_{k + 1}"] = pd_with_filter(d.motor_Kp[k], d.motor_Kd[k], d.motor_cut[k], T)
    for j in range(N):
        cont[f"joint_pd_{j + 1}"] = pd_with_filter_s(d.joint_Kp[j], d.joint_Kd[j], d.joint_cut[j])
        disc[f"joint_pd_{j + 1}"] = pd_with_filter(d.joint_Kp[j], d.joint_Kd[j], d.joint_cut[j], T)
    cont["velocity"] = (np.array([cp.velocity_cut, 0.0]), np.array([1.0, cp.velocity_cut]))
    disc["velocity"] = pseudo_derivative(cp.velocity_cut, T)
    return ThesisFilters(name=params.name, T=T, filters=disc, filters_s=cont, _sections=sections)
