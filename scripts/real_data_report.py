"""Report of `tendonarm identify` over the real logs of ../shared/real: a table, figures.

Usage (from the repository root, with the package installed)::

    python scripts/real_data_report.py [--real ../shared/real] [--out real-report]

For every run of every family it runs the same identification as
``tendonarm identify LOG --model auto --offset`` (contact segmentation on,
Kelvin-Voigt against Hunt-Crossley on held-out segments and BIC; for the
TU/e lever also ``--force-filter 40``, its force sensor's low-pass) and writes
into OUT:

- ``report.md``: one row per run: chosen model, parameters, fit, contact
  segments and fraction, verdict;
- ``<family>.png``: per run, the torque against the penetration with both
  models' curves over it, and the torque in time with the contact segments
  shaded. On the foam (``haptic-foam``) the hysteretic laws of
  :mod:`tendonarm.ident.materials` are fitted to the same contact samples
  (:func:`~tendonarm.ident.materials.fit_material`: the standard linear solid
  ``sls``, Hunt-Crossley with Lankarani-Nikravesh unloading ``hcu`` and the Zener
  solid with a Hunt-Crossley spring read through the sensor's inertia ``zhc``) and
  their predicted loading (solid) and unloading (dashed) branches are drawn
  over the measured loops, their fit in the legend; ``report.md`` lists those
  fits too.

The data are read where they are and never copied (their licences are in
each family's README/PROVENANCE). A run the command refuses (the lever's
free-motion run has no contact) is listed with its error.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from tendonarm.errors import TendonarmError
from tendonarm.ident.pipeline.identify import identify_contact
from tendonarm.io.logs import read_log

_HAPTIC = ("t_s", "theta_s_rad", "F_e_Nm")  # the slave lever's angle and contact torque
# families whose hysteretic laws are fitted and drawn: law -> colour of its branches
_HYSTERETIC = {"haptic-foam": {"hcu": "tab:red", "sls": "tab:green", "zhc": "tab:purple"}}
# the lever's force path ends in a 40 Hz low-pass (its README, from singledof_base.mdl)
_LEVER_FILTER = {"force_filter": 40.0}

# family -> (folder, file patterns, (time, angle, torque) columns, read options,
#            identification options)
FAMILIES = {
    "haptic-foam": ("tue-1dof-haptic", ("m2_?_foam.csv",), _HAPTIC, {}, _LEVER_FILTER),
    "haptic-spring": ("tue-1dof-haptic", ("m2_?_spring.csv",), _HAPTIC, {}, _LEVER_FILTER),
    "haptic-rigid-and-free": (
        "tue-1dof-haptic", ("m2_?_rigid.csv", "m2_?_free_motion.csv"),
        _HAPTIC, {}, _LEVER_FILTER,
    ),
    "friction-damper": (
        "brfd-friction-damper", ("brfd_*.csv",), ("time_s", "position_m", "force_N"), {}, {},
    ),  # linear: m and N
    "prosthetic-ankle": (
        "desr-prosthetic-ankle", ("desr_*.csv",), ("time_s", "angle_rad", "torque_Nm"), {}, {},
    ),
    "sea-torsion-spring": (
        "sea-torsion-spring", ("kt-*.csv",), ("time", "displacement", "torque_out"),
        {"degrees": True, "resample": True}, {},
    ),
}  # fmt: skip


# the parameters a table row gives, by model (Hunt-Crossley's otherwise)
_KEYS = {"kv": ("Ke", "De"), "sls": ("k", "k_m", "tau_r"), "hcu": ("k", "n", "lambda", "rho", "m"),
         "zhc": ("k", "n", "k_m", "tau_r", "J_s")}  # fmt: skip


def _params(d: dict) -> str:
    keys = _KEYS.get(d["model"], ("k", "n", "lambda"))
    return ", ".join(f"{k} {d[k]:.4g}" for k in keys if d.get(k) is not None)


def _hysteretic(res, law: str, colour: str) -> tuple[tuple, str]:
    """A hysteretic law fitted to the samples ``res`` fitted: its branches, its table row."""
    from tendonarm.ident.materials import fit_material
    from tendonarm.ident.materials.data import contact_data_of

    data = contact_data_of(res)
    fit = fit_material(data, law)
    label = f"{law} (fit {fit.fit_percent:.1f} %)"
    values = ", ".join(f"{k} {v:.3g}" for k, v in fit.params.items())
    undetermined = "; ".join(u.split(" (")[0] for u in fit.undetermined) or "-"
    row = f"{law} | {values} | {fit.fit_percent:.1f} | {data.n_seg} | - | undetermined: "
    row += undetermined
    return (label, fit.yhat, data.dq > 0, colour), row


def run_family(real: Path, name: str, out: Path) -> list[str]:
    """Identify every run of a family, draw its figure; return its table rows."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from tendonarm.ident.diagnostics.contact_plot import plot_contact

    folder, patterns, cols, options, ident_options = FAMILIES[name]
    paths = sorted(p for pattern in patterns for p in (real / folder).glob(pattern))
    rows = []
    results = []
    laws = _HYSTERETIC.get(name, {})
    for path in paths:
        try:
            log = read_log(path, *cols, **options)
            res = identify_contact(
                log.t, log.q, log.tau, model="auto", offset=True, **ident_options
            )
        except TendonarmError as exc:
            rows.append(f"| {name} | {path.name} | - | - | - | - | - | error: {exc} |")
            continue
        d = res.to_dict()
        rows.append(
            f"| {name} | {path.name} | {d['model']} | {_params(d)} | {d['fit_percent']:.1f} | "
            f"{len(d['segments'])} | {100 * d['contact_fraction']:.0f} % | {d['verdict']} |"
        )
        branches = []
        for law, colour in laws.items():
            branch, row = _hysteretic(res, law, colour)
            branches.append(branch)
            rows.append(f"| {name} | {path.name} | {row} |")
        results.append((path.stem, res, branches))
    if results:
        n = len(results)
        ncol = 2 if n > 1 and not laws else 1  # a run a row where its branches are drawn
        nrow = math.ceil(n / ncol)
        wide, high, left = (16, 4.6, 1.3) if laws else (11, 3.6, 1.0)
        fig = Figure(figsize=(wide * ncol, high * nrow), layout="constrained")
        grid = fig.subplots(nrow, 2 * ncol, squeeze=False,
                            gridspec_kw={"width_ratios": [left, 1.6] * ncol})  # fmt: skip
        for i, (stem, res, branches) in enumerate(results):
            r, c = divmod(i, ncol)
            units = ("m", "N") if name == "friction-damper" else ("rad", "Nm")
            plot_contact(res, (grid[r, 2 * c], grid[r, 2 * c + 1]), title=stem, units=units,
                         branches=branches)  # fmt: skip
        for j in range(n, nrow * ncol):
            r, c = divmod(j, ncol)
            grid[r, 2 * c].set_visible(False)
            grid[r, 2 * c + 1].set_visible(False)
        title = f"{name} ({folder}): tendonarm identify --model auto --offset"
        if laws:
            title += "; sls, hcu and zhc (ident.materials): loading solid, unloading dashed"
        fig.suptitle(title)
        FigureCanvasAgg(fig)
        fig.savefig(out / f"{name}.png", dpi=80 if laws else 70)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real", type=Path, default=Path("..") / "shared" / "real")
    parser.add_argument("--out", type=Path, default=Path("real-report"))
    parser.add_argument("--family", action="append", choices=sorted(FAMILIES),
                        help="only these families (repeatable)")  # fmt: skip
    args = parser.parse_args(argv)
    if not args.real.is_dir():
        print(f"error: {args.real} is not a folder of real logs (give --real)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [
        "# tendonarm identify over the real logs",
        "",
        f"Data: `{args.real}` (read in place). Command per run: `tendonarm identify LOG "
        "--model auto --offset` with the family's columns (and `--force-filter 40` on the TU/e "
        "lever).",
        "",
        "On the foam each run has three more rows: the hysteretic laws `sls`, `hcu` and `zhc` "
        "fitted "
        "to the same contact samples (`ident.materials.fit_material`); their last column lists "
        "what the data do not determine.",
        "",
        "| family | run | model | parameters | fit [%] | segments | in contact | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in args.family or list(FAMILIES):
        lines += run_family(args.real, name, args.out)
        print(f"{name}: done", file=sys.stderr)
    (args.out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out / 'report.md'} and {len(args.family or FAMILIES)} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
