"""Figures of a contact identification: torque against penetration, contact segments in time."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_contact"]

_NAMES = {"kv": "Kelvin-Voigt", "hc": "Hunt-Crossley"}


def _curve(fit, d):
    """The model's quasi-static force (rate 0) at its own penetration d [Nm]."""
    p = fit.params
    d = np.maximum(d, 0.0)
    if fit.model == "kv":
        return p["Ke"] * d
    return p["k"] * d ** p["n"]


def _label(fit) -> str:
    p = fit.params
    if fit.model == "kv":
        vals = f"Ke {p['Ke']:.3g}, De {p['De']:.3g}"
    else:
        vals = f"k {p['k']:.3g}, n {p['n']:.3g}, lambda {p['lambda']:.3g}"
    return f"{_NAMES[fit.model]} ({vals}; fit {fit.fit_percent:.1f} %)"


def plot_contact(result: Any, ax: Any = None, *, title: str | None = None):
    """Torque against penetration with the models' curves; the torque in time, contacts shaded.

    Parameters
    ----------
    result : ContactIdentification
    ax : sequence of two matplotlib Axes, optional
        (penetration panel, time panel); default: a new Figure.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(11, 4.2), layout="constrained")
        a1, a2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.6]})
    else:
        a1, a2 = ax
        fig = a1.figure
    seg = result.segmentation
    off = result.torque_offset
    fits = [f for f in (result.fit, result.alternative) if f is not None]
    ref = fits[0] if fits else None
    idx = seg.index()
    q = result.q[idx]
    y = result.tau[idx] - off
    if ref is not None and len(ref.q_c_segments) == seg.n_segments:
        qc = np.asarray(ref.q_c_segments)[seg.segment_ids()]
    else:
        qc = np.full(q.size, result.q_c if result.q_c is not None else 0.0)
    d = q - qc
    step = max(1, d.size // 6000)
    a1.plot(d[::step], y[::step], ".", ms=1.5, color="0.6", label="measured (in contact)")
    dd = np.linspace(min(0.0, float(np.min(d))), max(float(np.max(d)), 1e-12), 200)
    for i, f in enumerate(fits):
        shift = ref.q_c - f.q_c  # drawn over the first model's penetration axis
        a1.plot(dd, _curve(f, dd + shift), color=f"C{i}", lw=1.6, label=_label(f))
    if not fits and result.base is not None:
        b = result.base
        text = f"Kelvin-Voigt (Ke {b.Ke:.3g}, De {b.De:.3g}; fit {b.fit_percent:.1f} %)"
        a1.plot(dd, b.Ke * dd, color="C0", lw=1.6, label=text)
    a1.axhline(0.0, color="k", lw=0.5)
    a1.axvline(0.0, color="k", lw=0.5)
    a1.set_xlabel("penetration q - q_c [rad]" + (f" (q_c of {_NAMES[ref.model]})" if ref else ""))
    a1.set_ylabel("torque - sensor offset [Nm]")
    a1.legend(loc="upper left", fontsize="x-small")
    a1.grid(True, alpha=0.3)
    a2.plot(result.t, result.tau - off, color="0.35", lw=0.6, label="measured")
    if ref is not None:
        pred = np.full(result.t.size, np.nan)
        pred[idx] = ref.yhat
        a2.plot(result.t, pred, color="C0", lw=0.8, label=f"{_NAMES[ref.model]} in contact")
    for k, (s0, s1) in enumerate(seg.times(result.t)):
        a2.axvspan(s0, s1, color="C2", alpha=0.15, lw=0, label="contact" if k == 0 else None)
    a2.set_xlabel("time [s]")
    a2.set_ylabel("torque - sensor offset [Nm]")
    a2.legend(loc="upper right", fontsize="x-small")
    a2.grid(True, alpha=0.3)
    head = f"{title}: " if title else ""
    a2.set_title(
        f"{head}{seg.n_segments} contact segment(s), {100 * seg.fraction:.0f} % of the time\n"
        f"verdict: {result.verdict.text[:90]}",
        fontsize="small",
    )
    return fig
