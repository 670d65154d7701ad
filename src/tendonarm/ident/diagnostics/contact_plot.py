"""Figures of a contact identification: torque against penetration, contact segments in time."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_contact"]

_NAMES = {"kv": "Kelvin-Voigt", "hc": "Hunt-Crossley", "sls": "standard linear solid",
          "hcu": "Hunt-Crossley with unloading", "zhc": "Zener, Hunt-Crossley spring"}  # fmt: skip


#: The laws drawn as their prediction (no single curve): ``ident.materials``'.
_HYSTERETIC = ("sls", "hcu", "zhc")


def _curve(fit, d):
    """The model's quasi-static force (rate 0) at its own penetration d, its offset too [Nm]."""
    p = fit.params
    d = np.maximum(d, 0.0)
    if fit.model == "kv":
        return p["Ke"] * d
    return p.get("torque_offset", 0.0) + p["k"] * d ** p["n"]


def _fitted_offset(fit) -> float:
    """The torque offset a fit carries beyond the segmentation's (a continuous Hunt-Crossley)."""
    return 0.0 if fit is None else fit.params.get("torque_offset", 0.0)


def _label(fit) -> str:
    p = fit.params
    if fit.model == "kv":
        vals = f"Ke {p['Ke']:.3g}, De {p['De']:.3g}"
    elif fit.model in _HYSTERETIC:
        vals = ", ".join(f"{k} {v:.3g}" for k, v in p.items())
    else:
        vals = f"k {p['k']:.3g}, n {p['n']:.3g}, lambda {p['lambda']:.3g}"
    return f"{_NAMES[fit.model]} ({vals}; fit {fit.fit_percent:.1f} %)"


def plot_contact(
    result: Any,
    ax: Any = None,
    *,
    title: str | None = None,
    units: tuple[str, str] = ("rad", "Nm"),
    branches: Any = (),
):
    """Torque against penetration with the models' curves; the torque in time, contacts shaded.

    Parameters
    ----------
    result : ContactIdentification
    ax : sequence of two matplotlib Axes, optional
        (penetration panel, time panel); default: a new Figure.
    title : str, optional
    units : (str, str)
        Units of the angle and the torque columns (a linear log: "m", "N").
    branches : sequence of (str, ndarray, ndarray, str), optional
        Predictions of further laws drawn over the measured loops, each ``(label, yhat,
        loading, colour)``: ``yhat`` (M,) the predicted torque at the in-contact samples
        (``seg.index()``) less the segmentation's offset [Nm], ``loading`` (M,) True where
        the penetration grows; the loading branch solid, the unloading branch dashed, at
        the samples' own penetration (a hysteretic law has no single curve).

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
    u_q, u_tau = units
    what = "force" if u_tau == "N" else "torque"
    seg = result.segmentation
    off = result.torque_offset
    idx = seg.index()
    q = result.q[idx]
    y = result.tau[idx] - off
    base = result.base if result.fit is None else None
    # the reported model first: (label, curve of its own penetration, its mean contact angle)
    models = []
    if base is not None:
        qc_b = base.q_c if base.q_c is not None else 0.0
        text = f"Kelvin-Voigt (Ke {base.Ke:.3g}, De {base.De:.3g}; fit {base.fit_percent:.1f} %)"
        models.append((text, lambda d, b=base: b.Ke * d, qc_b))  # today's: both ways
    hysteretic = None  # a law with branches is drawn as its prediction, not one curve
    for f in (result.fit, result.alternative):
        if f is not None and f.model in _HYSTERETIC:
            hysteretic = f
        elif f is not None:
            models.append((_label(f), lambda d, f=f: _curve(f, d), f.q_c))
    if result.fit is not None and len(result.fit.q_c_segments) == seg.n_segments:
        qc = np.asarray(result.fit.q_c_segments)[seg.segment_ids()]
    else:
        qc = np.full(q.size, models[0][2] if models else 0.0)
    if not np.all(np.isfinite(qc)):  # no stiffness, no contact angle: from the lowest angle
        qc = np.full(q.size, float(np.min(q)))
    ref_qc = float(np.mean(qc))
    d = q - qc
    step = max(1, d.size // 6000)
    a1.plot(d[::step], y[::step], ".", ms=1.5, color="0.6", label="measured (in contact)")
    if hysteretic is not None and hysteretic.yhat.size == d.size:
        a1.plot(d[::step], hysteretic.yhat[::step], ".", ms=1.0, color="C3",
                label=f"{hysteretic.model}: loading and unloading "
                f"(fit {hysteretic.fit_percent:.1f} %)")  # fmt: skip
    dd = np.linspace(min(0.0, float(np.min(d))), max(float(np.max(d)), 1e-12), 200)
    fitted = _fitted_offset(result.fit)  # in ``off``: the curves carry their own
    for i, (label, curve, qc_m) in enumerate(models):
        shift = ref_qc - qc_m if np.isfinite(qc_m) else 0.0  # over the first model's axis
        a1.plot(dd, curve(dd + shift) - fitted, color=f"C{i}", lw=1.6, label=label)
    _draw_branches(a1, d, seg, branches, seg.torque_offset - off)
    lo, hi = np.quantile(y, [0.002, 0.998])  # the data's range: a curve may run off
    pad = 0.15 * (hi - lo) + 1e-12
    a1.set_ylim(min(0.0, lo) - pad, hi + pad)
    a1.axhline(0.0, color="k", lw=0.5)
    a1.axvline(0.0, color="k", lw=0.5)
    first = models[0][0].split(" (")[0] if models else ""
    if hysteretic is not None and hysteretic is result.fit:
        first = _NAMES[hysteretic.model]
    a1.set_xlabel(f"penetration q - q_c [{u_q}]" + (f" (q_c of {first})" if first else ""))
    a1.set_ylabel(f"{what} - sensor offset [{u_tau}]")
    a1.legend(loc="upper left", fontsize="x-small")
    a1.grid(True, alpha=0.3)
    a2.plot(result.t, result.tau - off, color="0.35", lw=0.6, label="measured")
    if base is not None:
        a2.plot(base.t, base.yhat - off, color="C0", lw=0.8, label="Kelvin-Voigt")
    elif result.fit is not None:
        pred = np.full(result.t.size, np.nan)
        pred[idx] = result.fit.yhat - _fitted_offset(result.fit)
        a2.plot(result.t, pred, color="C0", lw=0.8, label=f"{_NAMES[result.fit.model]} in contact")
    for k, (s0, s1) in enumerate([] if result.no_contact else seg.times(result.t)):
        a2.axvspan(s0, s1, color="C2", alpha=0.15, lw=0, label="contact" if k == 0 else None)
    a2.set_xlabel("time [s]")
    a2.set_ylabel(f"{what} - sensor offset [{u_tau}]")
    a2.legend(loc="upper right", fontsize="x-small")
    a2.grid(True, alpha=0.3)
    head = f"{title}: " if title else ""
    where = (
        "no contact found"
        if result.no_contact
        else f"{seg.n_segments} contact segment(s), {100 * seg.fraction:.0f} % of the time"
    )
    a2.set_title(
        f"{head}{where}\nverdict: {result.verdict.text[:90]}",
        fontsize="small",
    )
    return fig


def _draw_branches(ax, d, seg, branches, shift) -> None:
    """Each law's loading (solid) and unloading (dashed) branch, broken between contacts."""
    sid = seg.segment_ids()
    cut = np.r_[sid[1:] != sid[:-1], False]  # break the line after each segment's end
    for label, yhat, loading, colour in branches:
        yhat = np.asarray(yhat, float) + shift
        for part, style, name in ((loading, "-", "loading"), (~loading, "--", "unloading")):
            yy = np.where(part & ~cut, yhat, np.nan)
            ax.plot(d, yy, style, color=colour, lw=0.8, label=f"{label}, {name}")
