"""Contact segmentation, Hunt-Crossley fits and verdicts on seeded synthetic logs with known truth.

Acceptance of issue 12: k and n within 2 %, lambda within 5 %, q_c within 1e-3 rad
off-line; the on-line estimators within 5 % by the end of a 20 s log; an ill-posed
case ends in a verdict, not in a precise-looking fit.
"""

from __future__ import annotations

import numpy as np
import pytest

from tendonarm.errors import TendonarmError
from tendonarm.ident.contact_models.fitting import ContactData
from tendonarm.ident.contact_models.kelvin_voigt import fit_kelvin_voigt
from tendonarm.ident.diagnostics.verdict import VerdictCode
from tendonarm.ident.offline.context import motion_bandwidth, smooth_derivative
from tendonarm.ident.options import OptionError
from tendonarm.ident.pipeline.identify import identify_contact, sensor_filtered
from tendonarm.ident.recursive.hunt_crossley_online import hunt_crossley_online
from tendonarm.ident.segmentation.segments import segment_contacts
from tendonarm.ident.synthetic import synthetic_contact_log, synthetic_hunt_crossley_log

K, N, LAM, QC, OFFSET, NOISE = 60.0, 1.5, 8.0, 0.1, 0.05, 0.002


def _log(contact, seed):
    return synthetic_hunt_crossley_log(
        K, N, LAM, q_c=QC, contact=contact, torque_offset=OFFSET, noise_std=NOISE, rng=seed
    )


def _rel(a, b):
    return abs(a / b - 1.0)


@pytest.mark.parametrize("seed", [1, 3])
def test_segmentation_finds_the_contacts_and_the_sensor_offset(seed):
    t, q, tau = _log("intermittent", seed)
    seg = segment_contacts(t, q, tau)
    assert not seg.continuous and seg.n_segments >= 15
    assert abs(seg.torque_offset - OFFSET) < 3 * NOISE
    assert abs(seg.noise_std / NOISE - 1) < 0.3  # the free set keeps the contacts' faint ends
    inside = seg.mask
    assert np.all(q[inside] > QC - 1e-3)  # no free motion taken for contact
    strong = K * np.maximum(q - QC, 0.0) ** N > 2 * seg.threshold_on
    assert np.mean(inside[strong]) > 0.99  # every clear contact found
    assert seg.fraction < np.mean(q > QC)


def test_a_contact_begins_where_the_torque_last_left_the_no_contact_band():
    t, q, tau = _log("intermittent", 1)
    seg = segment_contacts(t, q, tau)
    x = tau - seg.torque_offset
    # the fitted segments are the contacts with up to 20 ms (20 samples) of free motion
    # either side (less where the log ends or the next contact is near)
    pads = [(c - a, b - d) for (a, b), (c, d) in zip(seg.segments, seg.contacts, strict=True)]
    assert all(0 <= p <= 20 for pair in pads for p in pair) and (20, 20) in pads
    for a, b in seg.contacts:
        if a == 0:  # the log begins in contact
            continue
        assert x[a] > seg.threshold_off and x[a - 1] <= seg.threshold_off
        assert x[a:b].max() > seg.threshold_on  # confirmed above the on-threshold
        first_on = a + int(np.argmax(x[a:b] > seg.threshold_on))
        assert first_on > a  # the loading ramp below the on-threshold is in the contact
    # the onsets sit at the surface: the angle where each contact begins is near q_c
    onset_q = np.array([q[a] for a, _ in seg.contacts[1:]])
    assert np.all(onset_q > QC) and np.median(onset_q - QC) < 0.01


def test_a_known_surface_keeps_the_impact_sample_that_reads_below_it():
    # arm1x2 entering its obstacle at 0.42 rad/s: the first sample in contact carries the
    # torque's jump De dq, but its reading was 0.4 encoder step below q_c, so the contact
    # began one sample late (De 3.740 [3.713, 3.767] for the true 3.848; with it 3.859
    # [3.772, 3.945]). The angle cannot tell within a step of q_c; the torque can.
    step, T = 2 * np.pi / 40000, 1e-3
    q_c = (1273 + 0.4) * step
    n = 600
    q = np.full(n, q_c - 0.03)
    q[200:400] = q_c + 0.05 * step + 0.4 * T * np.arange(-100, 100)  # in at 0.4 rad/s at 300
    q[400:] = q[399]
    q = np.r_[q, q[::-1]]  # and out again the same way
    tau = np.where(q > q_c, 8.0 * (q - q_c) + 2.5 * np.gradient(q, T), 0.0)
    tau += np.random.default_rng(0).normal(0.0, 0.02, q.size)
    read = np.round(q / step) * step
    assert read[300] < q_c < q[300] and tau[300] > 0.9  # in contact, read outside
    seg = segment_contacts(np.arange(q.size) * T, read, tau, contact_angle=q_c)
    assert seg.segments == ((300, 900),)  # from the impact sample; left at 899 likewise
    # a slow entry within a step of q_c, its torque in the noise, stays outside
    slow = np.r_[np.full(300, q_c - 0.03), np.linspace(q_c - 0.5 * step, q_c + 0.03, 900)]
    tau = np.where(slow > q_c, 8.0 * (slow - q_c), 0.0) + np.random.default_rng(1).normal(
        0.0, 0.02, slow.size
    )
    read = np.round(slow / step) * step
    seg = segment_contacts(np.arange(slow.size) * T, read, tau, contact_angle=q_c)
    assert seg.segments[0][0] == int(np.argmax(read > q_c))


@pytest.mark.parametrize("seed", [2, 4])
def test_a_preloaded_spring_left_for_a_moment_is_segmented(seed):
    """A pre-loaded spring that the joint leaves at the bottom of each stroke, 4 % of the time.

    The lowest tenth of the torques is mostly the loaded spring (it follows the angle),
    so free motion is found in a narrower set; Ke and De come back from the contacts.
    """
    from tendonarm.ident.segmentation.segments import _free_motion

    rng = np.random.default_rng(seed)
    Ke, De, T = 3.7, 0.02, 5e-4
    t = np.arange(0.0, 10.0, T)
    f = rng.uniform(1.5, 2.5, 3)
    q = sum(0.03 * np.sin(2 * np.pi * fi * t + rng.uniform(0, 6.3)) for fi in f)
    dq = np.gradient(q, T)
    q_s = float(np.quantile(q, 0.04))  # where the joint leaves the spring
    q_c = q_s - 0.15 / Ke  # 0.15 Nm of pre-load
    engaged = q > q_s
    tau = 0.02 + np.where(engaged, Ke * (q - q_c) + De * dq, 0.0)
    tau += 2e-3 * rng.standard_normal(t.size)
    share, _, _ = _free_motion(q, tau)
    assert share is not None and share < 0.10
    res = identify_contact(t, q, tau, model="kv")
    seg = res.segmentation
    assert not seg.continuous and abs(seg.torque_offset - 0.02) < 6e-3
    assert 0.9 < seg.fraction < 0.99
    p = res.parameters()
    print(seed, share, p, res.fit_percent, seg.n_segments)
    assert _rel(p["Ke"], Ke) < 0.02 and abs(p["De"] - De) < 5e-3 and res.verdict.good


@pytest.mark.parametrize("seed", [1, 3])
def test_kelvin_voigt_with_its_hinge_recovers_an_intermittent_linear_contact(seed):
    """A linear spring touched intermittently (Hunt-Crossley with n = 1, lambda = 0).

    The contact law is zero below the surface; fitted as a straight line through
    every contact sample the onsets pull Ke down and q_c below the surface. With
    the hinge, Ke and q_c come back, and the same at half and twice the threshold.
    """
    Ke = 40.0
    t, q, tau = synthetic_hunt_crossley_log(
        Ke, 1.0, 0.0, q_c=QC, torque_offset=OFFSET, noise_std=NOISE, rng=seed
    )
    res = identify_contact(t, q, tau, model="kv")
    p = res.parameters()
    print(seed, p, res.q_c, res.fit_percent)
    assert _rel(p["Ke"], Ke) < 0.01 and p["De"] < 0.01 and abs(res.q_c - QC) < 1e-3
    assert res.verdict.good, res.verdict
    on = res.segmentation.threshold_on
    for scale in (0.5, 2.0):
        other = identify_contact(t, q, tau, model="kv", contact_threshold=scale * on)
        assert _rel(other.parameters()["Ke"], p["Ke"]) < 0.01
    # segments that begin 40 ms before the surface (free motion, torque zero there):
    # the hinge puts q_c at the surface; a straight line through them would not
    seg = res.segmentation
    x = tau - seg.torque_offset
    idx = np.concatenate([np.arange(max(a - 40, 0), b) for a, b in seg.segments])
    sid = np.concatenate([np.full(b - max(a - 40, 0), i) for i, (a, b) in enumerate(seg.segments)])
    dq = np.gradient(q, t[1] - t[0])
    data = ContactData(t[idx], q[idx], dq[idx], x[idx], sid.astype(np.int64), seg.n_segments)
    fit = fit_kelvin_voigt(data)
    below = data.q < np.asarray(fit.q_c_segments)[data.sid]
    assert below.mean() > 0.03 and np.all(fit.yhat[below] == 0.0)
    assert _rel(fit.params["Ke"], Ke) < 0.01 and abs(fit.q_c - QC) < 1e-3
    G = np.c_[data.q, data.dq, np.eye(data.n_seg)[data.sid]]
    straight = np.linalg.lstsq(G, data.y, rcond=None)[0]
    assert _rel(straight[0], Ke) > 0.02  # what the hinge is for (measured 2.8 %, seed 1)


@pytest.mark.parametrize("contact", ["intermittent", "held"])
@pytest.mark.parametrize("seed", [1, 3])
def test_hunt_crossley_offline_recovers_the_truth(contact, seed):
    t, q, tau = _log(contact, seed)
    res = identify_contact(t, q, tau, model="hc")
    p = res.fit.params
    print(contact, seed, p, res.q_c, res.torque_offset, res.fit_percent)
    assert _rel(p["k"], K) < 0.02 and _rel(p["n"], N) < 0.02 and _rel(p["lambda"], LAM) < 0.05
    assert abs(res.q_c - QC) < 1e-3
    assert abs(res.torque_offset - OFFSET) < 3 * NOISE
    assert res.segmentation.continuous == (contact == "held")
    assert res.verdict.good, res.verdict
    # the standard deviations cover the errors (within 4 sigma) and are not absurd
    for name, truth in (("k", K), ("n", N), ("lambda", LAM)):
        s = res.fit.stds[name]
        assert 0 < s < 0.05 * truth and abs(p[name] - truth) < 4 * s + 1e-3 * truth
    assert -1 <= res.fit.correlation["k/n"] <= 1
    d = res.to_dict()
    for key in ("model", "k", "n", "lambda", "q_c", "torque_offset", "segments",
                "contact_fraction", "fit_percent", "verdict"):  # fmt: skip
        assert key in d, key
    assert d["model"] == "hc" and "Ke" not in d


@pytest.mark.parametrize("method", ["single-stage", "two-stage"])
@pytest.mark.parametrize("contact", ["intermittent", "held"])
def test_hunt_crossley_online_within_5_percent_after_20_s(method, contact):
    t, q, tau = _log(contact, 1)
    dq, _ = smooth_derivative(q, t[1] - t[0], motion_bandwidth(q, t[1] - t[0]))
    on = hunt_crossley_online(t, q, dq, tau - OFFSET, QC, method=method, force_floor=10 * NOISE)
    print(method, contact, on.k, on.n, on.lam)
    assert t[-1] > 19.9
    assert _rel(on.k, K) < 0.05 and _rel(on.n, N) < 0.05 and _rel(on.lam, LAM) < 0.05


def test_online_through_identify_contact():
    t, q, tau = _log("intermittent", 1)
    res = identify_contact(t, q, tau, model="hc", method="rls", online="two-stage")
    d = res.to_dict()
    assert d["online"]["method"] == "two-stage"
    assert _rel(d["k"], K) < 0.05 and _rel(d["lambda"], LAM) < 0.05


def test_auto_picks_hunt_crossley_for_it_and_kelvin_voigt_for_a_kelvin_voigt_log():
    t, q, tau = _log("intermittent", 3)
    res = identify_contact(t, q, tau, model="auto")
    assert res.model == "hc" and res.selection["reason"].startswith("hc:")
    cv = res.selection["held_out_rms"]
    assert cv["hc"] < cv["kv"]
    t, q, tau = synthetic_contact_log(30.0, 3.8, q_c=0.02, duration=5.0, rng=21)
    res = identify_contact(t, q, tau, model="auto", offset=True)
    assert res.model == "kv" and res.selection["reason"].startswith("kv:")
    assert abs(res.parameters()["Ke"] / 30.0 - 1) < 0.01


def test_hunt_crossley_without_variation_of_penetration_ends_in_a_verdict():
    """A joint held pressed with 0.5 mrad of motion: k and n cannot be told apart."""
    t, q, tau = synthetic_contact_log(30.0, 0.5, duration=5.0, amplitude=5e-4, depth=0.05, rng=2)
    res = identify_contact(t, q, tau, model="hc", contact="all")
    assert res.verdict.code is VerdictCode.ILL_POSED, res.verdict
    assert res.verdict.text.startswith("poor: ill-posed")
    assert res.verdict.warning and "penetration" in res.verdict.warning
    assert res.to_dict()["verdict"].startswith("poor")


def test_kelvin_voigt_bounds_are_noted_and_binding_when_they_cost():
    rng = np.random.default_rng(0)
    n = 4000
    t = 1e-3 * np.arange(n)
    q = 0.05 + 0.01 * np.sin(2 * np.pi * 2 * t)
    dq = 0.01 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * t)
    data = ContactData(t, q, dq, 3.0 * q - 0.5 * dq + 1e-3 * rng.standard_normal(n),
                       np.zeros(n, np.int64), 1)  # fmt: skip
    fit = fit_kelvin_voigt(data)
    assert fit.params["De"] == 0.0 and fit.bounds_active == ["De"]
    assert fit.binding and "De >= 0" in fit.binding[0]
    assert any("held at its bound" in note for note in fit.notes)


def test_contact_options_are_checked():
    t, q, tau = _log("intermittent", 1)
    with pytest.raises(TendonarmError, match="above the largest"):
        segment_contacts(t, q, tau, threshold=100.0)
    with pytest.raises(TendonarmError, match="positive torque"):
        segment_contacts(t, q, tau, threshold=-1.0)
    with pytest.raises(TendonarmError, match="contact must be"):
        segment_contacts(t, q, tau, mode="sometimes")
    whole = segment_contacts(t, q, tau, mode="all")
    assert whole.n_segments == 1 and whole.fraction == 1.0 and whole.torque_offset == 0.0
    with pytest.raises(OptionError, match="detect_changes needs a recursive method") as err:
        identify_contact(t, q, tau, method="ls", detect_changes=True)
    assert err.value.render(lambda name, value: f"<{name}|{value}>") == (
        "<detect_changes|None> needs a recursive method (<method|rls> or svf-rls), not 'ls'"
    )


def test_compiled_kernels_equal_their_python_source():
    """The hysteresis and the two-stage kernel compiled and as plain Python (NUMBA_DISABLE_JIT)."""
    from tendonarm.ident.recursive.hunt_crossley_online import _two_stage_kernel
    from tendonarm.ident.segmentation.segments import _hysteresis

    x = np.sin(np.linspace(0, 20, 3000)) + 0.1 * np.random.default_rng(1).standard_normal(3000)
    a = np.empty(x.size, np.bool_)
    b = np.empty(x.size, np.bool_)
    _hysteresis(x, 0.5, 0.1, a)
    getattr(_hysteresis, "py_func", _hysteresis)(x, 0.5, 0.1, b)
    np.testing.assert_array_equal(a, b)
    assert 0 < a.mean() < 1
    _, q, tau = _log("held", 2)
    delta = q[:3000] - QC
    dq = np.gradient(q[:3000], 1e-3)
    F = np.maximum(tau[:3000] - OFFSET, 1e-3)
    outs = [np.empty((3000, 3)), np.empty((3000, 3))]
    args = (delta, dq, F, 1.0, 1.5, 50.0, 0.0, 1e6, 1e6)
    assert _two_stage_kernel(*args, outs[0])[0] == 0
    assert getattr(_two_stage_kernel, "py_func", _two_stage_kernel)(*args, outs[1])[0] == 0
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-9, atol=1e-12)


def test_a_force_sensor_filter_is_modelled_not_fitted_as_damping():
    """Kelvin-Voigt behind a first-order 40 Hz force filter: the lag biases De.

    The filter delays the torque by 1 / (2 pi 40 Hz) = 4 ms, which a fit reads as
    negative damping of Ke * 4 ms; with ``force_filter=40`` the angle gets the same
    lag and Ke, De come back within 1 %.
    """
    Ke, De, T = 3.6, 0.02, 5e-4
    t = np.arange(0.0, 5.0, T)
    q = 0.05 * np.sin(2 * np.pi * 1.3 * t) + 0.02 * np.sin(2 * np.pi * 3.1 * t + 1.0)
    dq = np.gradient(q, T)
    rng = np.random.default_rng(5)
    tau = sensor_filtered(Ke * q + De * dq, T, 40.0) + 1e-4 * rng.standard_normal(t.size)
    plain = identify_contact(t, q, tau, model="kv", contact="all")
    lagged = identify_contact(t, q, tau, model="kv", contact="all", force_filter=40.0)
    p = lagged.parameters()
    assert _rel(p["Ke"], Ke) < 0.01 and _rel(p["De"], De) < 0.01, p
    assert lagged.fit_percent > 99.0
    # without it De is pulled down by about Ke / (2 pi 40) = 0.0143 (to its bound here)
    assert plain.parameters()["De"] < De - 0.01
    # the filter's low-frequency lag is 1 / (2 pi fc), as named in its docstring
    w = 2 * np.pi * 0.5
    y = sensor_filtered(np.sin(w * t), T, 40.0)
    lag = -np.angle(np.sum(y * np.exp(-1j * w * t)) / np.sum(np.sin(w * t) * np.exp(-1j * w * t)))
    assert abs(lag / w - 1 / (2 * np.pi * 40.0)) < 2e-5
    with pytest.raises(OptionError, match="force_filter must be a cut-off in Hz") as err:
        identify_contact(t, q, tau, force_filter=1500.0)
    assert err.value.render(lambda name, value: "--force-filter").startswith("--force-filter must")
