"""Streaming logs: simulate_to writes what simulate computes, and load() gives it back."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

import tendonarm
from tendonarm.errors import LogFormatError, ParameterError
from tendonarm.sim import simulate
from tendonarm.sim.envelope import Envelope
from tendonarm.sim.logged import LoggedResult
from tendonarm.sim.result import SimulationResult
from tendonarm.sim.stream import simulate_to


@pytest.fixture(scope="module")
def base():
    return tendonarm.make("arm1x2").replace(duration=1.5)


@pytest.fixture(scope="module")
def memory(base):
    return simulate(base)


def test_streamed_double_precision_log_equals_simulate_bit_for_bit(tmp_path, base, memory):
    # chunks of 8192 periods: 1.5 s is one chunk; 20 s makes three (noise drawn per chunk)
    res = simulate_to(base, tmp_path / "run", precision="double", figures=False)
    assert isinstance(res, SimulationResult) and isinstance(res, LoggedResult)
    assert res.channels == memory.channels and res.units == memory.units
    np.testing.assert_array_equal(res.time, memory.time)
    np.testing.assert_array_equal(res.data, memory.data)
    assert res.params == base and res.meta["n_infeasible"] == memory.meta["n_infeasible"]


def test_a_run_of_several_chunks_draws_the_same_noise_as_one_in_memory(tmp_path):
    p = tendonarm.make("arm1x2").replace(duration=17.0)  # three chunks of 8192 periods
    res = simulate_to(p, tmp_path / "run", precision="double", figures=False)
    mem = simulate(p)
    np.testing.assert_array_equal(res["tau_ext_meas_1"], mem["tau_ext_meas_1"])
    np.testing.assert_array_equal(res.data, mem.data)
    assert pq.ParquetFile(res.path).metadata.num_row_groups == 3


def test_single_precision_is_float32_of_the_values(tmp_path, base, memory):
    res = simulate_to(base, tmp_path / "run", figures=False)
    np.testing.assert_array_equal(res.data, memory.data.astype(np.float32).astype(float))
    schema = pq.read_schema(res.path)
    assert str(schema.field("q_1").type) == "float" and str(schema.field("time").type) == "double"
    meta = json.loads(schema.metadata[b"tendonarm"])
    assert meta["units"]["f_1"] == "N" and meta["scenario"]["name"] == "arm1x2"
    assert schema.field("q_1").metadata[b"unit"] == b"rad"


def test_csv_format_keeps_the_csv_text_of_save(tmp_path, base, memory):
    res = simulate_to(base, tmp_path / "run", fmt="csv", figures=False)
    memory.save(tmp_path / "saved", figures=False)
    assert (tmp_path / "run" / "log.csv").read_bytes() == (
        tmp_path / "saved" / "log.csv"
    ).read_bytes()
    assert res.format == "csv"
    np.testing.assert_allclose(res["q"], memory["q"], rtol=1e-14)


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_load_gives_window_pandas_and_plot(tmp_path, base, memory, fmt):
    simulate_to(base, tmp_path / "run", fmt=fmt, figures=False)
    res = tendonarm.load_result(tmp_path / "run")
    w = res.window(0.5, 0.7)
    ref = memory.window(0.5, 0.7)
    assert w.n_steps == ref.n_steps == 200
    np.testing.assert_allclose(w.data, ref.data, rtol=1e-6, atol=1e-9)
    df = res.to_pandas()
    assert df.shape == (memory.n_steps, len(memory.channels)) and df.index.name == "time"
    assert df.attrs["units"]["q_1"] == "rad"
    fig = res.plot()
    assert len(fig.axes) == 4
    assert SimulationResult.load(tmp_path / "run").n_steps == memory.n_steps


def test_log_every_and_channel_groups(tmp_path, base, memory):
    res = simulate_to(
        base, tmp_path / "run", log_every=10, channels=["q", "f", "tau_ext"], figures=False
    )
    assert res.channels == ("q_1", "f_1", "f_2", "tau_ext_1")
    np.testing.assert_allclose(res.time, memory.time[::10])
    np.testing.assert_allclose(res["f"], memory["f"][::10], rtol=1e-6)
    with pytest.raises(ParameterError, match="no channel group 'nope'"):
        simulate_to(base, tmp_path / "bad", channels=["nope"], figures=False)
    assert not (tmp_path / "bad").exists()


def test_a_diverging_run_leaves_no_folder(tmp_path):
    p = tendonarm.make("arm1x2").with_changes(**{"plant_spring.a2": (2000.0, 2000.0)})
    with pytest.raises(tendonarm.NumericalError):
        simulate_to(p.replace(substeps=1, duration=2.0), tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


def test_load_refuses_a_folder_without_a_log(tmp_path):
    with pytest.raises(LogFormatError, match=r"no log\.parquet or log\.csv"):
        tendonarm.load_result(tmp_path)


def test_envelope_keeps_every_extreme_in_order():
    rng = np.random.default_rng(0)
    n = 100_003
    t = np.arange(n) * 1e-3
    x = np.cumsum(rng.standard_normal((n, 2)), axis=0)
    env = Envelope(n, 2, points=2000)
    for k in range(0, n, 7777):  # blocks that do not line up with the buckets
        env.add(t[k : k + 7777], x[k : k + 7777])
    te, xe = env.result()
    assert te.size <= 2002 and np.all(np.diff(te) >= 0)
    b = env.bucket
    for c in range(2):
        assert xe[:, c].max() == x[:, c].max() and xe[:, c].min() == x[:, c].min()
        # each bucket's min and max, in the order they occur
        blk = x[: (n // b) * b, c].reshape(-1, b)
        lo_first = blk.argmin(1) <= blk.argmax(1)
        first = np.where(lo_first, blk.min(1), blk.max(1))
        np.testing.assert_array_equal(xe[0 : 2 * blk.shape[0] : 2, c], first)
    short = Envelope(10, 1)
    short.add(t[:10], x[:10, :1])
    np.testing.assert_array_equal(short.result()[1], x[:10, :1])


def test_a_figure_from_the_envelope_looks_like_the_one_from_the_full_log():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from tendonarm.plotting import plot_tensions, plot_tracking

    p = tendonarm.make("arm1x2").with_changes(
        **{"reference.excitation_std": 0.05, "reference.kind": "sine", "reference.period": 2.0}
    )
    full = simulate(p, duration=60.0)
    env = Envelope(full.n_steps, len(full.channels))
    env.add(full.time, full.data)
    t, d = env.result()
    small = SimulationResult(t, d, full.channels, full.units, full.params, full.meta)
    assert small.n_steps <= 2000 < full.n_steps

    def pixels(fig):
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].astype(int)

    a, b = pixels(plot_tracking(full)), pixels(plot_tracking(small))
    differ = np.abs(a - b).max(axis=2) > 64
    assert differ.mean() < 0.005  # the same picture, up to anti-aliasing
    # dashed lines over a dense band differ in their dash phase; the extremes do not
    fa, fb = plot_tensions(full), plot_tensions(small)
    assert [x.get_ylim() for x in fa.axes] == [x.get_ylim() for x in fb.axes]


def test_the_notes_read_the_loop_buffers_as_a_result_reads_its_data():
    """The sink hands RunNotes views of the loop's buffers, not a copy of each chunk."""
    from tendonarm.control.stack import controller_channels
    from tendonarm.sim.result import SimulationResult
    from tendonarm.sim.simulator import plant_channels
    from tendonarm.sim.stream import _channel_groups, _ChunkView

    p = tendonarm.make("arm2x6")
    p_ch, c_ch = plant_channels(p), controller_channels(p.n_joints, p.n_tendons)
    rng = np.random.default_rng(0)
    plog, clog = rng.standard_normal((300, len(p_ch))), rng.standard_normal((300, len(c_ch)))
    t = np.arange(300) * p.controller.T
    names = tuple(c for c, _ in (*p_ch, *c_ch))
    units = tuple(u for _, u in (*p_ch, *c_ch))
    res = SimulationResult(t, np.hstack([plog, clog]), names, units, p)
    view = _ChunkView(t, plog, clog, _channel_groups(p_ch, c_ch))
    for name in ("infeasible_excess", "rls_updating", "F_n", "tau_ext", "contact", "q", "Ke"):
        np.testing.assert_array_equal(view[name], res[name], err_msg=name)
