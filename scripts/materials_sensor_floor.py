"""The verdict's sensor floor on seeded synthetic logs: a correct law limited by the angle
sensor, and a wrong law.

Usage (from the repository root)::

    python scripts/materials_sensor_floor.py [--seeds 100] [--json out.json]

Two cases, each ``--seeds`` seeded logs identified as ``tendonarm identify`` does with
the known surface angle (:func:`tendonarm.ident.identify_contact`, ``contact_angle``):

- ``kv press``: arm1x2's default 5 s run written out
  (:func:`~tendonarm.ident.synthetic.synthetic_press_log`: Ke 3.78, De 3.85, the torque
  noise 0.0049 Nm, the encoder step 1.57e-4 rad), Kelvin-Voigt fitted;
- ``hc by kv``: a Hunt-Crossley contact (k 1000, n 2, lambda 1e4, the same noise and
  step; :func:`~tendonarm.ident.synthetic.synthetic_hunt_crossley_log`, 5 s), Kelvin-Voigt
  fitted.

Printed per case: the verdicts, the fit's range, the residual as a multiple of the
floor, and for the press Ke's and De's median error, the seeds within 5 % and the
seeds whose 95 % intervals cover the truth. Measured in docs/develop.md, "Session 9
(materials)".
"""

from __future__ import annotations

import argparse
import collections
import json
import sys

import numpy as np

from tendonarm.ident import identify_contact
from tendonarm.ident.synthetic import synthetic_hunt_crossley_log, synthetic_press_log

KE, DE, Q_C, NOISE = 3.78, 3.85, 0.2, 0.0049


def _case(name: str, seed: int) -> dict:
    if name == "kv press":
        t, q, tau, _ = synthetic_press_log(
            lambda d, dd: KE * d + DE * dd, Q_C, noise_std=NOISE, rng=seed
        )
    else:
        t, q, tau = synthetic_hunt_crossley_log(
            1000.0, 2.0, 1e4, Q_C, duration=5.0, noise_std=NOISE, rng=seed
        )
    r = identify_contact(t, q, tau, model="kv", contact_angle=Q_C)
    floor = r.uncertainty.get("sensor_floor")
    row = {
        "verdict": r.verdict.code.value,
        "fit": r.fit.fit_percent,
        "ratio": floor.ratio(r.fit.rms) if floor is not None else float("nan"),
    }
    for p, v in (("Ke", KE), ("De", DE)):
        lo, hi = r.uncertainty["intervals"][p]
        row[p] = (r.fit.params[p] / v - 1.0, bool(lo <= v <= hi))
    return row


def run(name: str, seeds: int) -> dict:
    """The figures of one case over ``seeds`` seeds."""
    rows = [_case(name, s) for s in range(seeds)]
    out = {
        "seeds": seeds,
        "verdicts": dict(collections.Counter(r["verdict"] for r in rows)),
        "fit_range": [min(r["fit"] for r in rows), max(r["fit"] for r in rows)],
        "ratio_range": [
            float(np.nanmin([r["ratio"] for r in rows])),
            float(np.nanmax([r["ratio"] for r in rows])),
        ],
    }
    if name == "kv press":
        for p in ("Ke", "De"):
            err = np.array([r[p][0] for r in rows])
            out[p] = {
                "median_error_percent": float(100 * np.median(err)),
                "within_5_percent": int(np.sum(np.abs(err) <= 0.05)),
                "covered": int(sum(r[p][1] for r in rows)),
            }
        out["both_covered"] = int(sum(r["Ke"][1] and r["De"][1] for r in rows))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    result = {name: run(name, args.seeds) for name in ("kv press", "hc by kv")}
    for name, r in result.items():
        print(
            f"{name}: {r['seeds']} seeds, verdicts {r['verdicts']}, fit "
            f"{r['fit_range'][0]:.1f}-{r['fit_range'][1]:.1f} %, residual "
            f"{r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f}x the floor"
        )
        for p in ("Ke", "De"):
            if p in r:
                s = r[p]
                print(
                    f"  {p}: median error {s['median_error_percent']:+.2f} %, within 5 % "
                    f"{s['within_5_percent']}/{r['seeds']}, interval covers "
                    f"{s['covered']}/{r['seeds']}"
                )
        if "both_covered" in r:
            print(f"  both covered {r['both_covered']}/{r['seeds']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
