"""Recovery of the hysteretic laws on seeded synthetic lever logs: errors and interval coverage.

Usage (from the repository root)::

    python scripts/materials_synthetic.py [--seeds 100] [--bootstrap-seeds 20] [--json out.json]
        [--model zhc] [--duration 5]

For each law of :data:`tendonarm.ident.materials.MATERIAL_MODELS`, ``--seeds``
logs of :func:`~tendonarm.ident.materials.synthetic.synthetic_material_log`
(5 s at 2 kHz, ten presses, or ``--duration`` seconds with two presses a second;
the TU/e lever's 40 Hz-coloured force noise of 0.004 Nm, its encoder step) are
segmented and fitted; printed per parameter: the share of seeds within 5 % of the
truth, the median |error| and the median signed error (the bias), the median
relative sandwich sd (what the log determines: a parameter whose sd exceeds 2.5 %
cannot be within 5 % in most seeds), and the share whose 95 % interval covers the
truth: the sandwich, the white-residual one (today's ±), and for the first
``--bootstrap-seeds`` seeds the segment bootstrap (200 refits each, about a minute a
seed).

Measured 2026-12-20 (100 seeds; bootstrap 40 seeds; zhc again after its offset refit), in
docs/develop.md, "Synthetic truth of the hysteretic laws".
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from tendonarm.ident.materials import fit_material, stiffness_at
from tendonarm.ident.materials.data import contact_data
from tendonarm.ident.materials.synthetic import synthetic_material_log
from tendonarm.ident.pipeline.uncertainty import fit_uncertainty

#: The true parameters of the synthetic materials (foam-like: forces up to about 0.3 Nm).
TRUTH = {
    "sls": {"k": 3.0, "k_m": 4.0, "tau_r": 0.1},
    "hcu": {"k": 20.0, "n": 1.5, "lambda": 0.5, "rho": 0.4, "m": 2.0},
    "zhc": {"k": 8.0, "n": 1.4, "k_m": 2.0, "tau_r": 0.1, "J_s": 4e-4},
}

#: The rate's smoothing per law [Hz]: zhc reads the acceleration, whose peaks a low cut-off
#: smears and whose encoder quantization a high one lets in (with the offset refitted, median
#: J_s error on 12 seeds: +4.9 % at 100 Hz, +2.5 % at 200 Hz, -9.7 % at 400 Hz; 100 seeds at
#: 200 Hz: -0.1 %), so its logs are smoothed at 200 Hz, as in
#: tests/ident/materials/test_ident_materials_fit.py.
RATE_CUTOFF = {"zhc": 200.0}

#: The penetration at which the secant stiffness K_ref is compared [rad].
DELTA_REF = 0.03

#: Two-sided 95 % normal quantile.
Z = 1.959963984540054


def one_seed(model: str, seed: int, bootstrap: bool, duration: float = 5.0) -> dict:
    """Per parameter: error, sandwich sd (relative), covered (sandwich, white, bootstrap).
    ``duration`` [s]: the log's length, with two presses per second (10 in 5 s)."""
    truth = TRUTH[model]
    n_press = max(1, round(2.0 * duration))
    t, q, tau, _ = synthetic_material_log(model, truth, duration=duration, n_press=n_press,
                                          rng=seed)  # fmt: skip
    data, _ = contact_data(t, q, tau, rate_cutoff=RATE_CUTOFF.get(model, 50.0))
    f = fit_material(data, model)
    boot = None
    if bootstrap:
        boot = fit_uncertainty(f, data, method="bootstrap", T=float(t[1] - t[0]))["intervals"]
    row = {}
    for name, v in truth.items():
        lo, hi = boot[name] if boot else (np.nan, np.nan)
        row[name] = (f.params[name] / v - 1.0, f.stds[name] / v,
                     f.intervals[name][0] <= v <= f.intervals[name][1],
                     abs(f.params[name] - v) <= Z * f.stds_white[name],
                     (lo <= v <= hi) if boot else None)  # fmt: skip
    k_ref, k_sd = f.stiffness(DELTA_REF)
    k_true = stiffness_at(model, truth, DELTA_REF)
    row["K_ref"] = (k_ref / k_true - 1.0, k_sd / k_true, abs(k_ref - k_true) <= Z * k_sd, False,
                    None)  # fmt: skip
    return row


def run(model: str, seeds: int, bootstrap_seeds: int = 0, duration: float = 5.0) -> dict:
    """Fit ``seeds`` logs of ``model`` of ``duration`` [s]; the per-parameter figures."""
    rows = [one_seed(model, s, s < bootstrap_seeds, duration) for s in range(seeds)]
    out = {}
    for name in [*TRUTH[model], "K_ref"]:
        err = np.array([r[name][0] for r in rows])
        boot = [r[name][4] for r in rows if r[name][4] is not None]
        out[name] = {
            "within_5_percent": int(np.sum(np.abs(err) <= 0.05)),
            "median_abs_error_percent": float(100 * np.median(np.abs(err))),
            "median_error_percent": float(100 * np.median(err)),
            "median_sandwich_sd_percent": float(100 * np.median([r[name][1] for r in rows])),
            "covered_sandwich": int(sum(r[name][2] for r in rows)),
            "covered_white": int(sum(bool(r[name][3]) for r in rows)),
            "covered_bootstrap": int(sum(boot)) if boot else None,
            "bootstrap_seeds": len(boot),
            "seeds": seeds,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--bootstrap-seeds", type=int, default=0)
    parser.add_argument("--json", default=None)
    parser.add_argument("--model", action="append", choices=sorted(TRUTH))
    parser.add_argument("--duration", type=float, default=5.0,
                        help="log length [s], two presses per second (default 5)")  # fmt: skip
    args = parser.parse_args(argv)
    models = args.model or list(TRUTH)
    result = {m: run(m, args.seeds, args.bootstrap_seeds, args.duration) for m in models}
    print("law  param   within 5 %  median |err|  median err  sandwich sd  covered: sandwich"
          "  white  bootstrap")  # fmt: skip
    for m, per in result.items():
        for name, r in per.items():
            boot = (f"{r['covered_bootstrap']}/{r['bootstrap_seeds']}"
                    if r["bootstrap_seeds"] else "-")  # fmt: skip
            print(
                f"{m:4} {name:7} {r['within_5_percent']:4}/{r['seeds']:<5} "
                f"{r['median_abs_error_percent']:9.2f} % {r['median_error_percent']:+9.2f} % "
                f"{r['median_sandwich_sd_percent']:9.2f} % {r['covered_sandwich']:9}/{r['seeds']}"
                f" {r['covered_white']:5}/{r['seeds']}  {boot}"
            )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
