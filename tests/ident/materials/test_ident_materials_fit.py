"""Recovery of the hysteretic laws on seeded synthetic lever logs, with the lever's noise.

The full figure (100 seeds per law) is ``scripts/materials_synthetic.py``; here the
first ten seeds of the same logs, against the same acceptance: parameters within
5 % of the truth, and 95 % sandwich intervals that cover it (at least 8 of 10,
the binomial slack of a 90 % coverage), where the white-residual ± does not.
"""

from __future__ import annotations

import pytest

from tendonarm.ident.materials import fit_material, stiffness_at
from tendonarm.ident.materials.data import contact_data
from tendonarm.ident.materials.synthetic import synthetic_material_log

TRUTH = {
    "sls": {"k": 3.0, "k_m": 4.0, "tau_r": 0.1},
    "hcu": {"k": 20.0, "n": 1.5, "lambda": 0.5, "rho": 0.4, "m": 2.0},
}
SEEDS = range(10)


def _fits(model):
    out = []
    for seed in SEEDS:
        t, q, tau, _ = synthetic_material_log(model, TRUTH[model], rng=seed)
        out.append(fit_material(contact_data(t, q, tau)[0], model))
    return out


def _covered(fits, name, v, stds="stds"):
    return sum(abs(f.params[name] - v) <= 1.96 * getattr(f, stds)[name] for f in fits)


@pytest.mark.slow
def test_standard_linear_solid_is_recovered_with_covering_intervals():
    fits = _fits("sls")
    for name, v in TRUTH["sls"].items():
        within = sum(abs(f.params[name] / v - 1) <= 0.05 for f in fits)
        assert within >= (9 if name != "tau_r" else 7), (name, within)
        covered = sum(f.intervals[name][0] <= v <= f.intervals[name][1] for f in fits)
        assert covered >= 8, (name, covered)
        # the white-residual interval is too narrow for the lever's coloured noise
        assert _covered(fits, name, v, "stds_white") < covered
    assert all(f.fit_percent > 90 and not f.undetermined for f in fits)


@pytest.mark.slow
def test_hunt_crossley_with_unloading_covers_the_truth_and_its_stiffness():
    fits = _fits("hcu")
    for name, v in TRUTH["hcu"].items():
        covered = sum(f.intervals[name][0] <= v <= f.intervals[name][1] for f in fits)
        assert covered >= 8, (name, covered)
    # k and n trade off; the secant stiffness at 0.03 rad is what the data determine
    k_true = stiffness_at("hcu", TRUTH["hcu"], 0.03)
    est = [f.stiffness(0.03) for f in fits]
    assert sum(abs(k - k_true) <= 1.96 * s for k, s in est) >= 8
    assert sum(abs(k / k_true - 1) <= 0.05 for k, _ in est) >= 6


@pytest.mark.slow
def test_zener_with_a_hunt_crossley_spring_and_the_sensors_inertia_is_recovered():
    truth = {"k": 8.0, "n": 1.4, "k_m": 2.0, "tau_r": 0.1, "J_s": 4e-4}
    fits = []
    for seed in range(5):
        t, q, tau, _ = synthetic_material_log("zhc", truth, rng=seed)
        # the rate smoothed at 200 Hz: at contact_data's 50 Hz the acceleration's peaks are
        # cut, and J_s comes out 8 % high, tau_r 9 % low (measured on 6 seeds; 100 Hz: 5 %)
        fits.append(fit_material(contact_data(t, q, tau, rate_cutoff=200.0)[0], "zhc"))
    for name, v in truth.items():
        covered = sum(f.intervals[name][0] <= v <= f.intervals[name][1] for f in fits)
        assert covered >= 4, (name, covered)
    # within a tolerance only where the log determines it: tau_r's sandwich sd is 10 %
    # (median of 100 seeds, scripts/materials_synthetic.py: within 5 % in 47), so it is held
    # to its interval above; n, k_m and J_s have sds of 2.5, 2.9 and 4.7 %
    for name, tol in (("n", 0.05), ("k_m", 0.05), ("J_s", 0.1)):
        within = sum(abs(f.params[name] / truth[name] - 1) <= tol for f in fits)
        assert within >= 4, (name, within)
    # its sd is 5 % (100 seeds: within 5 % in 75, covered in 98): covered, and within 10 %
    k_true = stiffness_at("zhc", truth, 0.03)
    est = [f.stiffness(0.03) for f in fits]
    assert sum(abs(k - k_true) <= 1.96 * s for k, s in est) >= 4
    assert sum(abs(k / k_true - 1) <= 0.1 for k, _ in est) >= 4
    assert all(f.fit_percent > 90 and not f.undetermined for f in fits)


def test_the_guards_take_away_the_bias_of_edges_chosen_by_the_noise():
    # Without free motion on either side of a contact, its edges are where the noise
    # lifted the torque above the lower threshold: Hunt-Crossley's n came out high in
    # every seed (+1.1 % on average over seeds 0-9 against the guarded fit; the 100-seed
    # median error +1.4 % bare, +0.2 % guarded: scripts/materials_synthetic.py).
    n_true = TRUTH["hcu"]["n"]
    guarded, bare = [], []
    for seed in range(6):
        t, q, tau, _ = synthetic_material_log("hcu", TRUTH["hcu"], rng=seed)
        for out, guard in ((guarded, None), (bare, 0.0)):
            f = fit_material(contact_data(t, q, tau, guard=guard)[0], "hcu")
            out.append(f.params["n"] / n_true - 1.0)
    shift = [b - g for b, g in zip(bare, guarded, strict=True)]
    assert min(shift) > 0 and sum(shift) / len(shift) > 0.005, shift


def test_the_sandwich_blocks_are_eight_correlation_times_with_ten_contact_angles():
    from tendonarm.ident.materials.intervals import BLOCK_CORRELATION_TIMES, correlation_time

    t, q, tau, _ = synthetic_material_log("hcu", TRUTH["hcu"], rng=3)
    data = contact_data(t, q, tau)[0]
    f = fit_material(data, "hcu")
    # 5 material parameters and 10 contact angles: the blocks are not cut to give four
    # per contact angle (they were 5.3 correlation times, and covered 87-92 of 100 seeds)
    tau_c = correlation_time(data.y - f.yhat, data.sid)
    assert f.block >= BLOCK_CORRELATION_TIMES * tau_c
    assert data.y.size // f.block >= 4 * 5 + 10
