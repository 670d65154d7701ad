"""What explains the TU/e foam: each contact law's fit per run, the branches, the joint fit.

Usage (from the repository root)::

    python scripts/materials_foam.py [--real ../shared/real] [--out foam-report] [--quick]

For the six foam runs of ``tue-1dof-haptic`` it takes the contact samples that
``tendonarm identify LOG --force-filter 40`` fits (its segmentation, the angle
through the sensor's 40 Hz low-pass) and fits, on the same samples:
Kelvin-Voigt and Hunt-Crossley (today's models), the standard linear solid
(``sls``), Hunt-Crossley with a Lankarani-Nikravesh unloading law (``hcu``) and
the Zener solid with a Hunt-Crossley spring read through the sensor's inertia
(``zhc``), each in-sample and on held-out segments (the two folds of
``--model auto``: fitted on half the segments, only the other half's surface
angles fitted; the fit % of all held-out predictions), and a non-parametric
bound: one cubic B-spline in the penetration for the loading branch and one for
the unloading branch (10 knots each) plus a damping
term, on the surface angles of the ``hcu`` fit, i.e. the best that any
rate-independent two-branch law with shared branches can do on these
segments. Then the joint fit of all six runs (``hcu`` and ``zhc``; ``sls`` too
unless ``--quick``), its leave-one-run-out spread and the consistency test, and a
stiffness that needs no surface angle: the slope dF/dq of each press's first
loading in a common force window (:func:`loading_slopes`).

Writes ``OUT/foam.md`` (the tables), ``OUT/foam.json`` and ``OUT/foam.png``
(per run: the torque against the penetration, loading red, unloading blue, and
the hcu and zhc laws' predictions over it) and ``OUT/foam_time.png`` (each run in
time: measured, zhc, and the residuals of hcu and zhc). The data are read in place.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tendonarm.ident import identify_contact
from tendonarm.ident.contact_models import cross_validate, fit_hunt_crossley, fit_kelvin_voigt
from tendonarm.ident.materials import fit_material
from tendonarm.ident.materials.bound import two_branch_bound
from tendonarm.ident.materials.data import contact_data_of
from tendonarm.ident.materials.joint import fit_runs
from tendonarm.ident.pipeline.selection import held_out_rms
from tendonarm.io.logs import read_log

RUNS = "abcdef"

#: The laws compared, in the order of ``--model auto``.
LAWS = ("kv", "hc", "sls", "hcu", "zhc")

#: The force window of :func:`loading_slopes` [Nm].
SLOPE_WINDOW = (0.03, 0.08)


def held_out_fit(data, model: str) -> float:
    """Fit % of the held-out predictions (``auto``'s two folds), from their RMS error."""
    rms = (cross_validate(data, model, hinge=True) if model in ("kv", "hc")
           else held_out_rms(data, model))  # fmt: skip
    d = data.y - data.y.mean()
    return 100.0 * (1.0 - rms * np.sqrt(data.y.size) / np.sqrt(d @ d))


def loading_slopes(data, window=SLOPE_WINDOW) -> np.ndarray:
    """Slope dF/dq [Nm/rad] of each segment's first loading, for F inside ``window``.

    A straight line through the samples before the segment's peak force whose
    angle rises and whose torque lies in the window: a tangent stiffness at a
    common force, which no surface angle enters (NaN with fewer than 20 samples).
    """
    out = []
    for i in range(data.n_seg):
        m = data.sid == i
        y, q, dq = data.y[m], data.q[m], data.dq[m]
        sel = (np.arange(y.size) <= np.argmax(y)) & (y > window[0]) & (y < window[1]) & (dq > 0)
        if sel.sum() < 20:
            out.append(np.nan)
            continue
        out.append(np.polyfit(q[sel], y[sel], 1)[0])
    return np.array(out)


def per_run(real: Path) -> tuple[list, list]:
    """Every law on every run: rows of fit %, and the contact data with the hcu fit."""
    rows, kept = [], []
    for r in RUNS:
        log = read_log(
            real / "tue-1dof-haptic" / f"m2_{r}_foam.csv", "t_s", "theta_s_rad", "F_e_Nm"
        )
        res = identify_contact(log.t, log.q, log.tau, model="kv", force_filter=40.0)
        data = contact_data_of(res)
        kv = fit_kelvin_voigt(data)
        fits = {"kv": kv, "hc": fit_hunt_crossley(data, kv=kv)}
        fits.update({m: fit_material(data, m) for m in LAWS[2:]})
        held = {m: held_out_fit(data, m) for m in LAWS}
        bound = two_branch_bound(data, fits["hcu"].q_c_segments)
        slopes = loading_slopes(data)
        rows.append(
            {
                "run": r,
                "segments": data.n_seg,
                **{m: f.fit_percent for m, f in fits.items()},
                "held_out": held,
                "two_branch_bound": bound,
                "loading_slopes": [float(v) for v in slopes],
                **{f"{m}_fit": fits[m].to_dict() for m in LAWS[2:]},
            }
        )
        kept.append((r, data, fits))
        print(
            f"{r}: "
            + "  ".join(f"{m} {fits[m].fit_percent:.1f}/{held[m]:.1f}" for m in LAWS)
            + f"  two-branch bound {bound:.1f} % (in-sample/held out)",
            file=sys.stderr,
        )
    return rows, kept


def figure(kept: list, path: Path) -> None:
    """Torque against penetration per run, loading and unloading apart, hcu and zhc over it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 8), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    for ax, (r, data, fits) in zip(axes, kept, strict=True):
        f, z = fits["hcu"], fits["zhc"]
        pen = data.q - np.asarray(z.q_c_segments)[data.sid]
        load = data.dq > 0
        ax.plot(pen[load], data.y[load], ".", ms=1, color="tab:red", label="measured, loading")
        ax.plot(
            pen[~load], data.y[~load], ".", ms=1, color="tab:blue", label="measured, unloading"
        )
        # both laws' predictions at the same samples, over zhc's penetration of them
        ax.plot(pen, f.yhat, ".", ms=0.5, color="0.5", label="hcu law")
        ax.plot(pen, z.yhat, ".", ms=0.6, color="k", label="zhc law")
        ax.set_title(f"m2_{r}_foam: hcu {f.fit_percent:.1f} %, zhc {z.fit_percent:.1f} %")
        ax.set_xlabel("penetration q - q_c,i [rad] (zhc's surfaces)")
        ax.set_ylabel("torque [Nm]")
    axes[0].legend(markerscale=8, fontsize=8)
    fig.suptitle(
        "TU/e foam: loading (red) and unloading (blue), Hunt-Crossley with Lankarani-Nikravesh "
        "unloading (grey), Zener with a Hunt-Crossley spring and the sensor's inertia (black)"
    )
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=60)


def time_figure(kept: list, path: Path) -> None:
    """Each run's contact samples in time: measured, zhc, the residuals of hcu and zhc."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 14), layout="constrained")
    axes = fig.subplots(len(kept), 1)
    for ax, (r, data, fits) in zip(axes, kept, strict=True):
        t = data.t - data.t[0]
        ax.plot(t, data.y, ".", ms=1, color="tab:red", label="measured")
        ax.plot(t, fits["zhc"].yhat, ".", ms=0.6, color="k", label="zhc")
        ax.plot(t, data.y - fits["hcu"].yhat - 0.1, ".", ms=0.6, color="0.5",
                label="residual hcu - 0.1")  # fmt: skip
        ax.plot(t, data.y - fits["zhc"].yhat - 0.1, ".", ms=0.6, color="tab:green",
                label="residual zhc - 0.1")  # fmt: skip
        ax.set_ylabel(f"m2_{r}_foam [Nm]")
    axes[0].legend(markerscale=8, fontsize=8, ncol=4)
    axes[-1].set_xlabel("time from the first contact sample [s] (contact samples only)")
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=60)


def stiffness_figure(rows: list, joint: dict, path: Path) -> None:
    """The runs' stiffness: each joint fit's K_ref (2 sd) and the presses' loading slopes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.5), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    x = np.arange(len(rows))
    for i, (model, j) in enumerate(joint.items()):
        K = np.array([r["K_ref"] for r in j["runs"]])
        S = np.array([r["K_ref_std"] for r in j["runs"]])
        a1.errorbar(x + 0.1 * i, K, 2 * S, fmt="o", capsize=3,
                    label=f"{model}: at {j['delta_ref']:.3g} rad, {K.max() / K.min():.2f}x, "
                    f"Q {j['consistency']['Q']:.3g}")  # fmt: skip
    a1.set_title("secant stiffness at a common penetration,\nunder the shared shape", fontsize=10)
    a1.set_ylabel("K_ref [Nm/rad] (2 sd)")
    for i, r in enumerate(rows):
        v = np.array(r["loading_slopes"])
        a2.plot(np.full(v.size, i) + np.linspace(-0.2, 0.2, v.size), v, ".", color="C0")
        a2.plot([i - 0.25, i + 0.25], [np.nanmedian(v)] * 2, color="k")
    a2.set_title(f"loading slope dF/dq at {SLOPE_WINDOW[0]:g}-{SLOPE_WINDOW[1]:g} Nm, each press\n"
                 "(no surface angle enters); the median in black", fontsize=10)  # fmt: skip
    a2.set_ylabel("dF/dq [Nm/rad]")
    for ax in (a1, a2):
        ax.set_xticks(x, [f"m2_{r['run']}_foam" for r in rows])
        ax.grid(alpha=0.3)
    a1.legend(fontsize=8)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=70)


def _g(v) -> str:
    return "inf" if v is None else f"{v:.3g}"


def _joint_lines(j) -> list[str]:
    d = j.to_dict()
    lines = [
        f"### joint fit, {j.model}: delta_ref = {j.delta_ref:.4g} rad",
        "",
        "| run | fit alone [%] | K_ref alone | fit, shared shape [%] "
        "| K_ref, shared shape [Nm/rad] | undetermined alone |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in d["runs"]:
        lines.append(
            f"| {r['run']} | {r['fit_percent']:.1f} | {r['K_ref_alone']:.3g} | "
            f"{r['scaled_fit_percent']:.1f} | {r['K_ref']:.3g} +- {r['K_ref_std']:.2g} | "
            f"{'; '.join(r['undetermined']) or '-'} |"
        )
    s = d["shared"]
    lines += [
        "",
        f"shared: fit {s['fit_percent']:.1f} %, K_ref {s['K_ref']:.3g}, "
        + ", ".join(f"{k} {s[k]:.4g} [{_g(a)}, {_g(b)}]" for k, (a, b) in s["intervals"].items()),
        f"undetermined: {'; '.join(s['undetermined']) or '-'}",
        "",
        "spread (leave one run out): "
        + ", ".join(f"{k} {v['min']:.3g}..{v['max']:.3g}" for k, v in d["spread"].items()),
        f"consistency: {d['consistency']['verdict']} (ratio {d['consistency']['ratio']:.2f}, "
        f"Q {d['consistency']['Q']:.3g}, p {d['consistency']['p_value']:.2g})",
        "",
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real", type=Path, default=Path("..") / "shared" / "real")
    parser.add_argument("--out", type=Path, default=Path("foam-report"))
    parser.add_argument("--quick", action="store_true", help="joint fit of hcu only")
    args = parser.parse_args(argv)
    if not (args.real / "tue-1dof-haptic").is_dir():
        print(f"error: {args.real} has no tue-1dof-haptic folder (give --real)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    rows, kept = per_run(args.real)
    figure(kept, args.out / "foam.png")
    time_figure(kept, args.out / "foam_time.png")
    lines = [
        "# TU/e foam: which contact law explains it",
        "",
        "fit % in-sample / on held-out segments (two folds, as `--model auto`)",
        "",
        "| run | segments | " + " | ".join(LAWS) + " | two-branch bound |",
        "| --- | --- | " + " | ".join("---" for _ in LAWS) + " | --- |",
    ]
    for r in rows:
        cells = " | ".join(f"{r[m]:.1f} / {r['held_out'][m]:.1f}" for m in LAWS)
        lines.append(f"| {r['run']} | {r['segments']} | {cells} | {r['two_branch_bound']:.1f} |")
    lines += ["", "runs with a held-out fit >= 90 %: "
              + ", ".join(f"{m} {sum(r['held_out'][m] >= 90 for r in rows)}" for m in LAWS)
              + "; in-sample: " + ", ".join(f"{m} {sum(r[m] >= 90 for r in rows)}" for m in LAWS),
              "", f"### loading slope dF/dq at {SLOPE_WINDOW[0]:g}-{SLOPE_WINDOW[1]:g} Nm "
              "(each press's first loading, no surface angle) [Nm/rad]", "",
              "| run | median | presses | per press |", "| --- | --- | --- | --- |"]  # fmt: skip
    for r in rows:
        v = np.array(r["loading_slopes"])
        lines.append(f"| {r['run']} | {np.nanmedian(v):.3g} | {np.isfinite(v).sum()} | "
                     + ", ".join(f"{x:.2f}" for x in v) + " |")  # fmt: skip
    lines.append("")
    out = {"runs": rows, "joint": {}}
    for model in ("hcu", "zhc") if args.quick else ("hcu", "zhc", "sls"):
        j = fit_runs([d for _, d, _ in kept], model, names=[f"m2_{r}_foam" for r, _, _ in kept])
        lines += _joint_lines(j)
        out["joint"][model] = j.to_dict()
        print(f"joint {model}: {j.consistency['verdict']}", file=sys.stderr)
    stiffness_figure(rows, out["joint"], args.out / "foam_stiffness.png")
    (args.out / "foam.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (args.out / "foam.json").write_text(json.dumps(out, indent=1, default=float), encoding="utf-8")
    print(f"wrote {args.out}/foam.md, foam.json, foam.png, foam_time.png, foam_stiffness.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
