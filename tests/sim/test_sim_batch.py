"""simulate_batch: the same numbers as simulate(), in parallel, with failures marked."""

import json

import numpy as np
import pytest
from matplotlib.figure import Figure

import tendonarm
from tendonarm.errors import NumericalError, ParameterError
from tendonarm.sim import simulate
from tendonarm.sim.batch import STATISTICS, simulate_batch


def sweep(n=3, duration=1.2):
    base = tendonarm.make("arm1x2")
    return [
        base.with_changes(
            **{"environment.Ke": 3.0 + 0.7 * i, "environment.De": 3.9 - 0.4 * i}
        ).replace(seed=10 + i, duration=duration)
        for i in range(n)
    ]


@pytest.fixture(scope="module")
def runs():
    return sweep()


@pytest.fixture(scope="module")
def reference(runs):
    return [simulate(p) for p in runs]


@pytest.fixture(scope="module")
def batch(runs):
    return simulate_batch(runs, n_jobs=2)


def test_statistics_equal_those_of_simulate_logs(batch, reference):
    n_ch = len(batch.channels)
    for r, res in enumerate(reference):
        assert res.channels[:n_ch] == batch.channels
        data = res.data[:, :n_ch]
        # min, max and final value are the very same samples; sums differ only by rounding order
        np.testing.assert_array_equal(batch.stats[r, :, 2], data.min(0))
        np.testing.assert_array_equal(batch.stats[r, :, 3], data.max(0))
        np.testing.assert_array_equal(batch.stats[r, :, 4], data[-1])
        np.testing.assert_allclose(batch.stats[r, :, 0], data.mean(0), rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(
            batch.stats[r, :, 1], np.sqrt((data**2).mean(0)), rtol=1e-11, atol=1e-13
        )
        err = res["q_1"] - res["q_ref_1"]
        np.testing.assert_allclose(batch.tracking_rms[r, 0], np.sqrt(np.mean(err**2)), rtol=1e-11)
        assert batch.n_infeasible[r] == res.meta["n_infeasible"]
        assert batch.n_logged[r] == res.n_steps
    # the sweep really differs between runs: the true stiffness is logged
    np.testing.assert_array_equal(batch.stat("Ke", "final"), [3.0, 3.7, 4.4])
    assert not batch.failed.any() and batch.errors == ("", "", "")


def test_final_state_is_one_step_past_the_last_logged_state(runs, batch):
    # integrate the last period of run 0 again from its logged state with simulate's own loop
    p = runs[0]
    res = simulate(p.replace(duration=p.duration + p.controller.T))
    names = batch.meta["state_names"]
    last = np.array([res[n][-1] for n in names])
    np.testing.assert_array_equal(batch.final_state[0], last)


def test_kept_logs_are_bit_identical_to_simulate(runs, reference):
    out = simulate_batch(runs[:2], n_jobs=2, keep_logs=True)
    for res, ref in zip(out.logs, reference[:2], strict=True):
        assert res.channels == ref.channels and res.units == ref.units
        np.testing.assert_array_equal(res.data, ref.data)
        np.testing.assert_array_equal(res.time, ref.time)


def test_kept_logs_carry_the_judged_online_estimate_of_simulate():
    issue = {"environment.Ke": 8.0, "environment.De": 2.5, "reference.kind": "sine",
             "reference.amplitude": (0.4,), "reference.period": 4.0,
             "controller.env_compensation": "online"}  # fmt: skip
    runs = [p.with_changes(**issue).replace(duration=2.0) for p in sweep(2)]  # in contact
    out = simulate_batch(runs, n_jobs=2, keep_logs=True)
    for r, p in enumerate(runs):
        ref = simulate(p).meta["online_estimate"]
        assert ref is not None and ref["Ke"] > 0 and ref["Ke_std"] > 0
        assert out.logs[r].meta["online_estimate"] == ref
        assert out.meta["online_estimate"][r] == ref
    json.dumps(out.to_dict()["meta"]["online_estimate"])
    # without on-line estimation None, and without logs not given (nothing to judge from)
    assert simulate_batch(sweep(1, 0.3), keep_logs=True).meta["online_estimate"] == [None]
    assert "online_estimate" not in simulate_batch(runs[:1], n_jobs=1).meta


def test_one_thread_and_two_threads_agree_and_controllers_are_shared(runs, batch):
    one = simulate_batch(runs, n_jobs=1)
    np.testing.assert_array_equal(one.stats, batch.stats)
    np.testing.assert_array_equal(one.final_state, batch.final_state)
    # three environments, one controller: built once (plus its check against the second run)
    assert one.meta["controllers_built"] == 2


def test_a_controller_that_differs_is_not_shared():
    a, b = sweep(2, duration=0.3)
    b = b.with_changes(**{"controller.qrefcut": 8.0})
    out = simulate_batch([a, b], n_jobs=1)
    ref = simulate(b)
    np.testing.assert_array_equal(out.stats[1, :, 4], ref.data[-1, : len(out.channels)])
    assert out.meta["controllers_built"] == 2  # one each, nothing shared to check


def test_a_diverging_run_is_marked_or_raises():
    good = sweep(1, duration=0.6)[0]
    # springs ten times stiffer than the controller believes: the exponential overflows
    bad = good.with_changes(**{"plant_spring.a2": (2000.0, 2000.0)}).replace(substeps=1)
    out = simulate_batch([good, bad], n_jobs=2)
    assert out.failed.tolist() == [False, True]
    assert "diverged" in out.errors[1] and "t = " in out.errors[1]
    assert 0 < out.n_logged[1] < bad.n_steps and out.n_logged[0] == good.n_steps
    # the statistics of the failed run cover the periods it logged, as simulate's log would
    with pytest.raises(NumericalError):
        simulate(bad)
    with pytest.raises(NumericalError, match="run 1"):
        simulate_batch([good, bad], n_jobs=1, on_error="raise")


def test_duration_override_and_accessors(runs):
    out = simulate_batch(runs[:2], duration=0.25)
    assert out.n_logged.tolist() == [250, 250]
    assert all(p.duration == 0.25 for p in out.params)
    assert out.stat("q_1", "max").shape == (2,) and out.unit("q_1") == "rad"
    assert set(STATISTICS) == {"mean", "rms", "min", "max", "final"}
    d = out.to_dict()
    json.dumps(d)
    assert d["n_runs"] == 2 and d["stats"]["q_1"]["final"] == out.stat("q_1").tolist()
    fig = out.plot(channel="q_1", kind="max", x=[3.0, 3.7], xlabel="Ke [Nm/rad]")
    assert isinstance(fig, Figure)
    assert fig.axes[0].get_ylabel() == "q_1 [rad]"


def test_bad_input_is_a_parameter_error(runs):
    with pytest.raises(ParameterError):
        simulate_batch([])
    with pytest.raises(ParameterError):
        simulate_batch(runs[:1], n_jobs=0)
    with pytest.raises(ParameterError):
        simulate_batch([runs[0], tendonarm.make("arm2x6")])
    with pytest.raises(ParameterError):
        simulate_batch(runs[:1], on_error="ignore")
    with pytest.raises(ParameterError):
        simulate_batch(runs[:1], duration=-1.0)
    out = simulate_batch(runs[:1], duration=0.01)
    with pytest.raises(ParameterError):
        out.stat("nope")
    with pytest.raises(ParameterError):
        out.stat("q_1", "median")


def test_accumulate_folds_each_channel_in_row_order_to_the_bit():
    """The running statistics of a chunk equal a plain row-by-row fold of the same rows,
    bit for bit (sums in row order; a NaN in the sums, not in the minimum or maximum)."""
    from tendonarm.sim.batch import Summary, accumulate
    from tendonarm.sim.kernel import loop_chunk

    gen = np.random.default_rng(3)
    plog, clog = gen.normal(size=(40, 5)), gen.normal(size=(40, 4)) * 1e3
    plog[7, 2], clog[11, 1] = np.nan, np.inf
    acc = np.empty((5, 9))
    acc[0:2], acc[2], acc[3] = 0.0, np.inf, -np.inf
    S = Summary(acc=acc, iq=np.array([1]), iqref=np.array([3]), track=np.zeros(1),
                out=np.zeros(4, dtype=np.int64))  # fmt: skip
    io = loop_chunk(np.zeros((1, 2)), np.zeros((40, 5)), np.zeros((40, 1)), plog, clog,
                    np.zeros(3, dtype=np.int64), 0)  # fmt: skip
    accumulate(io, 25, S)
    accumulate(io, 40, S)  # a second chunk adds to the first
    rows = np.vstack([np.hstack([plog, clog])[:25], np.hstack([plog, clog])])
    want = np.empty((5, 9))
    for c in range(9):
        s = q = 0.0
        lo, hi = np.inf, -np.inf
        for v in rows[:, c]:
            s, q = s + v, q + v * v
            lo, hi = (v if v < lo else lo), (v if v > hi else hi)
        want[:4, c] = s, q, lo, hi
    want[4] = rows[-1]
    t = 0.0
    for v in rows[:, 1] - rows[:, 5 + 3]:
        t += v * v
    np.testing.assert_array_equal(acc, want)
    assert S.track[0] == t
