"""The real logs of ../shared/real (skipped where absent): verdicts and the issue-12 acceptance.

Measured on these runs (recorded in the report of issue 12):
foam --model auto fits, foam --model kv Ke spread, spring --model kv fit and De,
the rigid stop and the friction damper poor with a warning, the SEA springs and
the prosthetic ankle as before.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tendonarm.ident.diagnostics.verdict import VerdictCode
from tendonarm.ident.pipeline.identify import identify_contact
from tendonarm.io.logs import read_log

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"
HAPTIC = REAL / "tue-1dof-haptic"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason="../shared/real is not available")

VARIANTS = "abcdef"


def _haptic(name, **kw):
    log = read_log(HAPTIC / f"m2_{name}.csv", "t_s", "theta_s_rad", "F_e_Nm")
    return identify_contact(log.t, log.q, log.tau, offset=True, **kw)


@pytest.fixture(scope="module")
def foam_auto():
    return {v: _haptic(f"{v}_foam", model="auto") for v in VARIANTS}


@pytest.fixture(scope="module")
def foam_kv():
    return {v: _haptic(f"{v}_foam", model="kv") for v in VARIANTS}


def test_foam_is_segmented_and_fitted_inside_contact(foam_auto):
    fits = {v: r.fit_percent for v, r in foam_auto.items()}
    print("foam --model auto fits:", {v: round(f, 1) for v, f in fits.items()},
          {v: r.model for v, r in foam_auto.items()})  # fmt: skip
    for r in foam_auto.values():
        assert not r.segmentation.continuous and r.segmentation.n_segments >= 4
        assert 0.3 < r.segmentation.fraction < 0.8
    # measured: 81.8, 84.6, 83.9, 83.5, 88.4, 89.4 with zhc's offset refitted (before it
    # 81.8, 84.6, 83.9, 83.5, 88.3, 76.0 with the segments' 20 ms guards and zhc;
    # before the guards 80.7, 83.7, 84.3, 81.8, 87.3, 88.9; the issue asks >= 80 on 5 of 6);
    # before the onsets and the Kelvin-Voigt hinge 81.0, 81.3, 81.1, 80.7, 79.9, 75.0
    assert sum(f >= 80.0 for f in fits.values()) >= 5
    # today's whole-log ls --offset: 43-76 %. Run f was 78.2 with Hunt-Crossley at n = 3,
    # its bound: since issue 21 auto keeps only determined models, so Kelvin-Voigt, 73.0 %;
    # unfiltered and guarded, zhc was 52.9 % better on f but its tau_r was not determined
    # (0.01087 +- 0.00359, 33 %); with the sensor offset refitted beside J_s (the free
    # motion's median reads J_s times the acceleration too) tau_r is 0.01366 +- 0.0035
    # (26 %) and auto keeps zhc, 89.4 %; with --force-filter 40 it did already (90.3 %)
    assert min(fits.values()) > 80.0
    assert foam_auto["e"].model == "zhc" and fits["e"] > 86.0 and foam_auto["e"].verdict.good
    assert foam_auto["f"].model == "zhc" and fits["f"] > 88.0 and foam_auto["f"].verdict.good
    reason = foam_auto["f"].selection["reason"]
    assert "hc +12.3 % held out but undetermined (n: at its bound)" in reason
    assert "zhc +53.2 % held out, determined: kept over kv" in reason


def test_foam_kelvin_voigt_stiffness_is_consistent_across_runs(foam_kv):
    Ke = np.array([r.parameters()["Ke"] for r in foam_kv.values()])
    print("foam --model kv Ke:", np.round(Ke, 3))
    # measured 5.08, 5.61, 5.16, 4.66, 4.24, 3.03 (1.85x); today: 0.77-4.98 (6.5x)
    assert Ke.max() / Ke.min() < 2.5
    assert all(r.parameters()["De"] >= 0 for r in foam_kv.values())
    for r in foam_kv.values():  # the verdict follows the fit (no rival much better)
        assert r.verdict.good == (r.fit_percent >= 80.0), r.verdict


def test_foam_stiffness_does_not_hang_on_the_contact_threshold(foam_kv):
    """Half and twice the default threshold: Ke within 8 % (measured: 6.3 % at most, run f)."""
    for v in "adf":
        r = foam_kv[v]
        for scale in (0.5, 2.0):
            other = _haptic(f"{v}_foam", model="kv",
                            contact_threshold=scale * r.segmentation.threshold_on)  # fmt: skip
            assert abs(other.parameters()["Ke"] / r.parameters()["Ke"] - 1) < 0.08, (v, scale)


def test_spring_kelvin_voigt_is_good_with_nonnegative_damping():
    fits = {}
    for v in VARIANTS:
        r = _haptic(f"{v}_spring", model="kv")
        fits[v] = r.fit_percent
        p = r.parameters()
        assert r.verdict.good, (v, r.verdict)
        assert p["De"] >= 0 and 3.3 < p["Ke"] < 4.1
        # run e leaves the pre-loaded spring at the bottom of its strokes (the data's
        # README: "run e briefly unloads"): found as brief free motion; the others are
        # loaded throughout
        assert r.segmentation.continuous == (v != "e"), v
    print("spring --model kv fits:", {v: round(f, 1) for v, f in fits.items()})
    # measured 93.2, 94.8, 89.8, 92.4, 84.0, 90.9 (the issue asks >= 85 on each: run e
    # reaches it with the lever's force filter modelled, next test; it was 83.2 as one
    # continuous contact)
    assert all(fits[v] >= 85.0 for v in "abcdf") and fits["e"] > 83.5


def test_spring_with_the_lever_force_filter():
    """The lever's 40 Hz force low-pass modelled: De >= 0 without the bound, fits up.

    Measured 93.27, 94.88, 89.83, 94.39, 86.02, 92.90 % (without the filter 93.24,
    94.82, 89.82, 92.42, 83.98, 90.93 %, De held at its bound 0 on five runs).
    """
    fits, De = {}, {}
    for v in VARIANTS:
        r = _haptic(f"{v}_spring", model="kv", force_filter=40.0)
        fits[v], De[v] = r.fit_percent, r.parameters()["De"]
        assert r.verdict.good, (v, r.verdict)
        plain = _haptic(f"{v}_spring", model="kv")
        assert r.fit_percent > plain.fit_percent - 0.05  # the lag modelled never hurts
    print("spring --model kv --force-filter 40:", {v: round(f, 2) for v, f in fits.items()})
    assert all(f >= 85.0 for f in fits.values())
    # the lag no longer drives the damping negative: positive on a-d, f, unbounded
    assert all(De[v] > 1e-3 for v in "abcdf") and De["e"] >= 0


def test_a_continuous_spring_without_its_contact_angle_is_told_to_give_offset():
    log = read_log(HAPTIC / "m2_a_spring.csv", "t_s", "theta_s_rad", "F_e_Nm")
    r = identify_contact(log.t, log.q, log.tau, model="kv")  # q_c = 0 assumed
    assert r.verdict.code is VerdictCode.Q_C_MISSING, r.verdict
    assert r.verdict.text.startswith("poor: q_c = 0 does not fit")
    assert "offset=True" in r.verdict.warning and "fit 93.2 %" in r.verdict.text


def test_free_motion_ends_in_no_contact_found():
    for model in ("kv", "auto"):
        r = _haptic("a_free_motion", model=model)
        assert r.verdict.code is VerdictCode.NO_CONTACT, (model, r.verdict)
        assert r.verdict.text.startswith("poor: no contact found: ")
        assert r.verdict.warning
        d = r.to_dict()
        assert d["segments"] == [] and d["contact_fraction"] == 0.0
        assert "contact     none found" in r.summary()


@pytest.mark.parametrize("name", ["a_rigid", "b_rigid"])
def test_the_rigid_stop_is_poor(name):
    for model in ("kv", "auto"):
        r = _haptic(name, model=model)
        assert r.verdict.text.startswith("poor: ") and r.verdict.warning, (model, r.verdict)


def test_the_friction_damper_is_poor():
    for path in sorted((REAL / "brfd-friction-damper").glob("brfd_*.csv")):
        log = read_log(path, "time_s", "position_m", "force_N")
        r = identify_contact(log.t, log.q, log.tau, offset=True)
        assert r.verdict.text.startswith("poor: "), (path.name, r.verdict)


def test_cli_prints_one_warning_line_for_a_poor_verdict_and_exits_0():
    res = subprocess.run(
        [sys.executable, "-m", "tendonarm", "identify", str(HAPTIC / "m2_a_rigid.csv"),
         "--time", "t_s", "--angle", "theta_s_rad", "--torque", "F_e_Nm", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: "), res.stderr
    assert '"verdict": "poor: ' in res.stdout


SEA = [("kt-1-1-1-1-27022023-160414.csv", 59.8), ("kt-1-4-13-2-27022023-171453.csv", 2610.3)]


@pytest.mark.parametrize(("name", "published"), SEA)
def test_sea_springs_as_before(name, published):
    log = read_log(REAL / "sea-torsion-spring" / name, "time", "displacement", "torque_out",
                   degrees=True, resample=True)  # fmt: skip
    r = identify_contact(log.t, log.q, log.tau, offset=True)
    assert r.segmentation.continuous and r.base is not None
    assert abs(r.parameters()["Ke"] / published - 1) < 0.03
    assert r.verdict.good


def test_sea_spring_2_mean_near_the_published_2155():
    """The published 2155.4 Nm/rad is the mean of spring 2's runs (1-5 Nm)."""
    Ke = []
    runs = [
        p
        for p in sorted((REAL / "sea-torsion-spring").glob("kt-*.csv"))
        if p.stem.split("-")[4] == "2"
    ]  # kt-<amp>-<no>-<id>-<spring>-<date>-<time>
    assert len(runs) == 5
    for path in runs:
        log = read_log(path, "time", "displacement", "torque_out", degrees=True, resample=True)
        Ke.append(identify_contact(log.t, log.q, log.tau, offset=True).parameters()["Ke"])
    print("spring 2 Ke:", np.round(Ke, 1), "mean", np.mean(Ke))
    assert abs(np.mean(Ke) / 2155.4 - 1) < 0.1


def test_prosthetic_ankle_stiffness_rises_with_the_setting():
    Ke = []
    for mm in ("00", "10", "20", "25", "30", "33", "35", "40", "45"):
        log = read_log(REAL / "desr-prosthetic-ankle" / f"desr_dualcam_{mm}mm.csv",
                       "time_s", "angle_rad", "torque_Nm")  # fmt: skip
        r = identify_contact(log.t, log.q, log.tau, offset=True)
        assert r.segmentation.continuous
        Ke.append(r.parameters()["Ke"])
    print("ankle Ke:", np.round(Ke, 1))
    assert np.all(np.diff(Ke) > 0)
