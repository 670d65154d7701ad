"""Recovery of the hysteretic laws on seeded synthetic lever logs: errors and interval coverage.

Usage (from the repository root)::

    python scripts/materials_synthetic.py [--seeds 100] [--json out.json]

For each law of :data:`tendonarm.ident.materials.MATERIAL_MODELS`, ``--seeds``
logs of :func:`~tendonarm.ident.materials.synthetic.synthetic_material_log`
(5 s at 2 kHz, ten presses, the TU/e lever's 40 Hz-coloured force noise of
0.004 Nm, its encoder step) are segmented and fitted; printed per parameter:
the share of seeds within 5 % of the truth, the median |error|, and the share
whose 95 % interval covers the truth, for the sandwich interval and for the
white-residual one (today's ±).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from tendonarm.ident.materials import fit_material, stiffness_at
from tendonarm.ident.materials.data import contact_data
from tendonarm.ident.materials.synthetic import synthetic_material_log

#: The true parameters of the synthetic materials (foam-like: forces up to about 0.3 Nm).
TRUTH = {
    "sls": {"k": 3.0, "k_m": 4.0, "tau_r": 0.1},
    "hcu": {"k": 20.0, "n": 1.5, "lambda": 0.5, "rho": 0.4, "m": 2.0},
}

#: The penetration at which the secant stiffness K_ref is compared [rad].
DELTA_REF = 0.03


def run(model: str, seeds: int) -> dict:
    """Fit ``seeds`` logs of ``model``; the per-parameter figures."""
    truth = TRUTH[model]
    rows = []
    for seed in range(seeds):
        t, q, tau, _ = synthetic_material_log(model, truth, rng=seed)
        data, _ = contact_data(t, q, tau)
        f = fit_material(data, model)
        z = 1.959963984540054
        k_ref, k_sd = f.stiffness(DELTA_REF)
        k_true = stiffness_at(model, truth, DELTA_REF)
        rows.append(
            {
                name: (
                    f.params[name] / v - 1.0,
                    f.intervals[name][0] <= v <= f.intervals[name][1],
                    abs(f.params[name] - v) <= z * f.stds_white[name],
                )
                for name, v in truth.items()
            }
            | {"K_ref": (k_ref / k_true - 1.0, abs(k_ref - k_true) <= z * k_sd, False)}
        )
    out = {}
    for name in [*truth, "K_ref"]:
        err = np.array([r[name][0] for r in rows])
        out[name] = {
            "within_5_percent": int(np.sum(np.abs(err) <= 0.05)),
            "median_abs_error_percent": float(100 * np.median(np.abs(err))),
            "covered_sandwich": int(sum(r[name][1] for r in rows)),
            "covered_white": int(sum(bool(r[name][2]) for r in rows)),
            "seeds": seeds,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--json", default=None)
    parser.add_argument("--model", action="append", choices=sorted(TRUTH))
    args = parser.parse_args(argv)
    models = args.model or list(TRUTH)
    result = {m: run(m, args.seeds) for m in models}
    for m, per in result.items():
        for name, r in per.items():
            print(
                f"{m:4} {name:7} within 5 %: {r['within_5_percent']}/{r['seeds']}  median "
                f"|err| {r['median_abs_error_percent']:.2f} %  covered: sandwich "
                f"{r['covered_sandwich']}/{r['seeds']}, white {r['covered_white']}/{r['seeds']}"
            )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
