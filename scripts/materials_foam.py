"""What explains the TU/e foam: each contact law's fit per run, the branches, the joint fit.

Usage (from the repository root)::

    python scripts/materials_foam.py [--real ../shared/real] [--out foam-report] [--quick]

For the six foam runs of ``tue-1dof-haptic`` it takes the contact samples that
``tendonarm identify LOG --force-filter 40`` fits (its segmentation, the angle
through the sensor's 40 Hz low-pass) and fits, on the same samples:
Kelvin-Voigt and Hunt-Crossley (today's models), the standard linear solid
(``sls``) and Hunt-Crossley with a Lankarani-Nikravesh unloading law (``hcu``),
and a non-parametric bound: one cubic B-spline in the penetration for the
loading branch and one for the unloading branch (10 knots each) plus a damping
term, on the surface angles of the ``hcu`` fit, i.e. the best that any
rate-independent two-branch law with shared branches can do on these
segments. Then the joint fit of all six runs (``hcu``; ``sls`` too unless
``--quick``), its leave-one-run-out spread and the consistency test.

Writes ``OUT/foam.md`` (the tables), ``OUT/foam.json`` and ``OUT/foam.png``
(per run: the torque against the penetration, loading red, unloading blue, and
the hcu law's prediction over it in black). The data are read in place.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tendonarm.ident import identify_contact
from tendonarm.ident.contact_models import fit_hunt_crossley, fit_kelvin_voigt
from tendonarm.ident.materials import fit_material
from tendonarm.ident.materials.data import contact_data_of
from tendonarm.ident.materials.joint import fit_runs
from tendonarm.ident.numerics import nrmse_fit
from tendonarm.io.logs import read_log

RUNS = "abcdef"


def two_branch_bound(data, q_c_segments) -> float:
    """Fit % of the best loading/unloading spline pair (module docstring)."""
    from scipy.interpolate import BSpline

    pen = data.q - np.asarray(q_c_segments)[data.sid]
    lo, hi = float(pen.min()), float(pen.max())
    knots = np.r_[[lo] * 3, np.linspace(lo, hi, 10), [hi] * 3]
    B = BSpline.design_matrix(np.clip(pen, lo, hi), knots, 3).toarray()
    load = (data.dq > 0)[:, None]
    A = np.c_[B * load, B * ~load, data.dq]
    theta = np.linalg.lstsq(A, data.y, rcond=None)[0]
    return nrmse_fit(data.y, A @ theta)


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
        hc = fit_hunt_crossley(data, kv=kv)
        sls = fit_material(data, "sls")
        hcu = fit_material(data, "hcu")
        bound = two_branch_bound(data, hcu.q_c_segments)
        rows.append(
            {
                "run": r,
                "segments": data.n_seg,
                "kv": kv.fit_percent,
                "hc": hc.fit_percent,
                "sls": sls.fit_percent,
                "hcu": hcu.fit_percent,
                "two_branch_bound": bound,
                "sls_fit": sls.to_dict(),
                "hcu_fit": hcu.to_dict(),
            }
        )
        kept.append((r, data, hcu))
        print(
            f"{r}: kv {kv.fit_percent:.1f}  hc {hc.fit_percent:.1f}  sls {sls.fit_percent:.1f}"
            f"  hcu {hcu.fit_percent:.1f}  two-branch bound {bound:.1f} %",
            file=sys.stderr,
        )
    return rows, kept


def figure(kept: list, path: Path) -> None:
    """Torque against penetration per run, loading and unloading apart, the hcu law over it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 8), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    for ax, (r, data, f) in zip(axes, kept, strict=True):
        pen = data.q - np.asarray(f.q_c_segments)[data.sid]
        load = data.dq > 0
        ax.plot(pen[load], data.y[load], ".", ms=1, color="tab:red", label="measured, loading")
        ax.plot(
            pen[~load], data.y[~load], ".", ms=1, color="tab:blue", label="measured, unloading"
        )
        ax.plot(pen, f.yhat, ".", ms=0.6, color="k", label="hcu law")
        ax.set_title(f"m2_{r}_foam: hcu fit {f.fit_percent:.1f} %")
        ax.set_xlabel("penetration q - q_c,i [rad]")
        ax.set_ylabel("torque [Nm]")
    axes[0].legend(markerscale=8, fontsize=8)
    fig.suptitle(
        "TU/e foam: loading (red) and unloading (blue) branches, Hunt-Crossley loading "
        "with Lankarani-Nikravesh unloading (black)"
    )
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=60)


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
    lines = [
        "# TU/e foam: which contact law explains it",
        "",
        "| run | segments | kv | hc | sls | hcu | two-branch bound |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['segments']} | {r['kv']:.1f} | {r['hc']:.1f} | "
            f"{r['sls']:.1f} | {r['hcu']:.1f} | {r['two_branch_bound']:.1f} |"
        )
    lines.append("")
    out = {"runs": rows, "joint": {}}
    for model in ("hcu",) if args.quick else ("hcu", "sls"):
        j = fit_runs([d for _, d, _ in kept], model, names=[f"m2_{r}_foam" for r, _, _ in kept])
        lines += _joint_lines(j)
        out["joint"][model] = j.to_dict()
        print(f"joint {model}: {j.consistency['verdict']}", file=sys.stderr)
    (args.out / "foam.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (args.out / "foam.json").write_text(json.dumps(out, indent=1, default=float), encoding="utf-8")
    print(f"wrote {args.out}/foam.md, foam.json, foam.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
