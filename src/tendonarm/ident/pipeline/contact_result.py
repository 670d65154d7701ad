"""The identification of a contact: :class:`ContactIdentification`, immutable, with its
verdict's code, the units of its numbers, ``to_dict`` and ``summary``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.ident.contact_models.fitting import ContactModelFit
from tendonarm.ident.diagnostics.result import IdentificationResult
from tendonarm.ident.diagnostics.units import JOINT, ContactUnits
from tendonarm.ident.diagnostics.verdict import Verdict, VerdictCode
from tendonarm.ident.numerics import json_number, jsonable
from tendonarm.ident.segmentation.segments import ContactSegmentation

__all__ = ["ContactIdentification"]

_NAMES = {
    "kv": "Kelvin-Voigt", "hc": "Hunt-Crossley", "sls": "standard linear solid",
    "hcu": "Hunt-Crossley, Lankarani-Nikravesh unloading",
    "zhc": "Zener with a Hunt-Crossley spring, sensor inertia",
}  # fmt: skip


@dataclass(frozen=True, eq=False)
class ContactIdentification:
    """The identification of a contact (module docstring).

    Attributes
    ----------
    model : str
        The model reported, "kv" or "hc".
    method : str
    segmentation : ContactSegmentation
    fit : ContactModelFit or None
        The in-contact fit of ``model`` (None when today's estimator gave the
        result and its values are within the bounds).
    base : IdentificationResult or None
        Today's Kelvin-Voigt estimator on the whole log (continuous contact).
    alternative : ContactModelFit or None
        The other model on the same samples (``model="auto"``, or intermittent contact).
    selection : dict or None
        ``model="auto"``: held-out RMS errors, BIC of both, and the reason.
    online : dict or None
        Hunt-Crossley on-line estimator summary (recursive methods).
    changes : list of float or None
        Detected change times [s] (``detect_changes``).
    verdict : Verdict
    source : str
        Where the reported parameters come from: "base", "fit" or "online".
    t, q, tau, dq : ndarray, shape (N,)
        The log on its uniform grid [s, rad, Nm, rad/s] (for the figures).
    notes : tuple of str
    online_run : CausalHuntCrossley or None
        The causal on-line estimator's run (its track), for the recursive Hunt-Crossley methods.
    units : ContactUnits
        The units of the log and of the parameters
        (:data:`~tendonarm.ident.diagnostics.units.JOINT`, or
        :data:`~tendonarm.ident.diagnostics.units.TASK_SPACE` for a penetration into a
        known surface); ``to_dict()["units"]`` and the summary state them.
    uncertainty : dict
        ``intervals`` (name -> [low, high], 95 %), ``interval_method``, ``undetermined``
        (what the data do not determine) and ``stiffness`` (the determined combination
        where k or n is not, or None):
        :func:`~tendonarm.ident.pipeline.uncertainty.fit_uncertainty`.

    The result is immutable: :meth:`with_notes` and :func:`dataclasses.replace` make a
    new one.

    See Also
    --------
    identify_contact : what makes one.
    """

    model: str
    method: str
    segmentation: ContactSegmentation
    fit: ContactModelFit | None
    base: IdentificationResult | None
    alternative: ContactModelFit | None
    selection: dict | None
    online: dict | None
    changes: list | None
    verdict: Verdict
    source: str
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    dq: np.ndarray = field(repr=False)
    notes: tuple[str, ...] = ()
    online_run: Any = field(default=None, repr=False)  # CausalHuntCrossley (its track)
    units: ContactUnits = JOINT
    uncertainty: dict = field(default_factory=dict)

    # --- values ----------------------------------------------------------------------

    def parameters(self) -> dict[str, float]:
        """The model's parameters (Ke, De or k, n, lambda).

        Returns
        -------
        dict of str to float
            In the units of :attr:`units` (``units.parameters``).
        """
        if self.source == "online":
            return {"k": self.online["k"], "n": self.online["n"], "lambda": self.online["lambda"]}
        if self.source == "fit":
            return {k: v for k, v in self.fit.params.items() if k != "torque_offset"}
        return {"Ke": self.base.Ke, "De": self.base.De}

    @property
    def q_c(self) -> float | None:
        """Contact angle [rad] (None: not estimated, q measured from the contact)."""
        if self.source == "base":
            return self.base.q_c
        return self.fit.q_c if (self.fit.n_par > 2 or self.model == "hc") else None

    @property
    def torque_offset(self) -> float:
        """The force sensor's no-contact torque [Nm]."""
        if self.fit is not None and "torque_offset" in self.fit.params:
            return self.segmentation.torque_offset + self.fit.params["torque_offset"]
        return self.segmentation.torque_offset

    @property
    def no_contact(self) -> bool:
        """True when the log shows no contact at all (its verdict says so)."""
        return self.verdict.code is VerdictCode.NO_CONTACT

    @property
    def fit_percent(self) -> float:
        """In-contact NRMSE fit of the torque [%] of the reported parameters."""
        if self.source == "online" and "fit_percent" in self.online:
            return self.online["fit_percent"]
        return self.fit.fit_percent if self.fit is not None else self.base.fit_percent

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary with the keys of ``tendonarm identify --json``.

        Returns
        -------
        dict
            Parameters, segments, fit, ``verdict`` with ``verdict_code`` (and for a poor
            one ``verdict_reasons`` with ``verdict_reason_codes``), notes and ``units``.
        """
        out: dict[str, Any] = self.base.to_dict() if self.base is not None else {}
        out["method"] = self.method
        out["model"] = self.model
        for key in ("Ke", "De", "Ke_std", "De_std"):
            out.pop(key, None)
        for name, value in self.parameters().items():
            out[name] = json_number(value)
            std = None
            if self.source == "fit":
                std = getattr(self.fit, "stds_white", self.fit.stds).get(name)
            elif self.source == "base":
                std = getattr(self.base, f"{name}_std", None)
            out[f"{name}_std"] = json_number(std)
        out["q_c"] = json_number(self.q_c)
        if self.fit is not None:
            out["q_c_std"] = (
                json_number(self.fit.stds.get("q_c")) if self.q_c is not None else None
            )
            out["q_c_segments"] = [json_number(v) for v in self.fit.q_c_segments]
            out["correlation"] = {k: json_number(v) for k, v in self.fit.correlation.items()}
            out["bounds_active"] = list(self.fit.bounds_active)
        out["torque_offset"] = json_number(self.torque_offset)
        seg = self.segmentation
        out["segments"] = [] if self.no_contact else seg.times(self.t)
        out["contact_fraction"] = 0.0 if self.no_contact else seg.fraction
        out["contact"] = {
            "mode": seg.mode, "continuous": seg.continuous,
            "threshold_on": json_number(seg.threshold_on),
            "threshold_off": json_number(seg.threshold_off),
            "noise_std": json_number(seg.noise_std),
        }  # fmt: skip
        out["fit_percent"] = json_number(self.fit_percent)
        u = self.uncertainty
        if u and self.source != "online":
            out["intervals"] = {k: [json_number(a), json_number(b)]
                                for k, (a, b) in u["intervals"].items()
                                if k in out}  # fmt: skip
            out["interval_method"] = u["interval_method"]
            out["undetermined"] = list(u["undetermined"])
            out["stiffness_at"] = jsonable(u["stiffness"]) if u["stiffness"] else None
            floor = u.get("sensor_floor")
            if floor is not None:
                rms, fit = self.fit.rms, self.fit.fit_percent
                out["sensor_floor"] = {
                    **{k: json_number(v) for k, v in dataclasses.asdict(floor).items()},
                    "ratio": json_number(floor.ratio(rms)),
                    "explains": floor.explains(rms, fit),
                }
        out["verdict"] = self.verdict.text
        out["verdict_code"] = self.verdict.code.value
        if not self.verdict.good:
            out["verdict_reasons"] = list(self.verdict.reasons)
            out["verdict_reason_codes"] = [c.value for c in self.verdict.codes]
        if self.alternative is not None:
            a = self.alternative
            out["alternative"] = {"model": a.model,
                                  **{k: json_number(v) for k, v in a.params.items()},
                                  "fit_percent": json_number(a.fit_percent)}  # fmt: skip
        if self.selection is not None:
            out["selection"] = jsonable(self.selection)
        if self.online is not None:
            out["online"] = jsonable(self.online)
        if self.changes is not None:
            out["changes"] = [float(c) for c in self.changes]
        notes = list(out.get("details", {}).get("notes", [])) if self.base is not None else []
        out["notes"] = notes + list(self.notes)
        out.setdefault("details", {})["notes"] = out["notes"]  # where they were before
        out["units"] = {k: u for k, u in self.units.parameters_of(self.model).items() if k in out}
        return out

    def with_notes(self, before) -> ContactIdentification:
        """A new result with the notes ``before`` put ahead of this one's.

        Parameters
        ----------
        before : sequence of str
            Notes of the caller (how the log was read), first.

        Returns
        -------
        ContactIdentification
        """
        return dataclasses.replace(self, notes=(*before, *self.notes))

    def _uncertainty_lines(self) -> list[str]:
        u = self.uncertainty
        if not u or self.source == "online":
            return []
        lines = [f"intervals   95 %, {u['interval_method']} (the +- beside the values: white "
                 "residuals)" if self.source == "fit" else
                 f"intervals   95 %, {u['interval_method']}"]  # fmt: skip
        if self.source != "fit":
            iv = u["intervals"]
            lines[0] += ": " + ", ".join(f"{k} [{a:.4g}, {b:.4g}]" for k, (a, b) in iv.items())
        for item in u["undetermined"]:
            lines.append(f"undetermined {item}")
        st = u.get("stiffness")
        if st:
            lines.append(
                f"determined  stiffness at {st['delta']:.4g} {self.units.angle}: "
                f"{st['value']:.4g} +- {st['std']:.3g} {self.units.of('Ke')}"
            )
        return lines

    def summary(self) -> str:
        """A few human-readable lines, in the result's units.

        Returns
        -------
        str
        """
        lines = []
        if self.source == "base" and self.fit is None:
            lines = [
                ln
                for ln in self.base.summary(self.units).splitlines()
                if not ln.startswith("note")
            ]
            lines.insert(1, "model       kv (Kelvin-Voigt)")
        else:
            lines.append(f"method      {self.method}")
            lines.append(f"model       {self.model} ({_NAMES[self.model]})")
            stds = getattr(self.fit, "stds_white", self.fit.stds) if self.source == "fit" else {}
            iv = self.uncertainty.get("intervals", {}) if self.source == "fit" else {}
            for name, v in self.parameters().items():
                s = stds.get(name)
                tail = f" +- {s:.3g}" if s is not None and math.isfinite(s) else ""
                if name in iv:
                    tail += f"  [{iv[name][0]:.4g}, {iv[name][1]:.4g}]"
                lines.append(
                    f"{name:<11} {v:.6g}{tail} {self.units.of(name, self.model)}".rstrip()
                )
            if self.q_c is not None:
                s = self.fit.stds.get("q_c") if self.fit is not None else None
                tail = f" +- {s:.3g}" if s is not None and math.isfinite(s) else ""
                lines.append(f"q_c         {self.q_c:.6g}{tail} {self.units.angle}")
            lines.append(
                f"fit         {self.fit_percent:.2f} % "
                f"(in-contact {self.units.torque_word}, NRMSE)"
            )
        lines += self._uncertainty_lines()
        seg = self.segmentation
        if self.no_contact:
            lines.append("contact     none found")
        else:
            lines.append(
                f"contact     {seg.n_segments} segment(s), {100 * seg.fraction:.1f} % of the time"
                + (
                    ""
                    if seg.continuous
                    else f", sensor offset {seg.torque_offset:.4g} {self.units.torque}"
                )
            )
        if self.selection is not None:
            lines.append(f"selection   {self.selection['reason']}")
        if self.changes is not None:
            at = ", ".join(f"{c:.3f}" for c in self.changes)
            lines.append(
                f"changes     {len(self.changes)} detected" + (f" at {at} s" if at else "")
            )
        lines.append(f"verdict     {self.verdict.text}")
        notes = list(self.base.details.get("notes", [])) if self.base is not None else []
        for note in notes + list(self.notes):
            lines.append(f"note        {note}")
        return "\n".join(lines)
