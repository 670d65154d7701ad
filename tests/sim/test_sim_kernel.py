"""The closed loop's bundles: declared once, allocated as declared, equal however chunked."""

from __future__ import annotations

import numpy as np
import pytest

import tendonarm
from tendonarm._jit import is_compiled
from tendonarm.control.stack import CONTROLLER_BUFFERS, ControllerBuffers, controller_buffers
from tendonarm.sim import simulate
from tendonarm.sim.kernel import (
    CHUNK_FIELDS,
    N_VECTORS,
    PLANT_BUFFERS,
    STATUS_UNBOUND,
    LoopChunk,
    PlantBuffers,
    loop_chunk,
    plant_buffers,
    run_loop,
)
from tendonarm.sim.plant import WS_ROWS
from tendonarm.sim.simulator import prepare_run


def test_bundles_have_the_declared_fields_and_shapes():
    p = tendonarm.make("arm2x6")
    run = prepare_run(p)
    N, M, n = p.n_joints, p.n_tendons, run.x.size
    assert PlantBuffers._fields == tuple(name for name, _, _ in PLANT_BUFFERS)
    assert LoopChunk._fields == tuple(name for name, _, _ in CHUNK_FIELDS)
    assert ControllerBuffers._fields == tuple(name for name, _, _ in CONTROLLER_BUFFERS)
    B = plant_buffers(p, run.x)
    assert B.x is run.x  # the state is used, not copied
    shapes = {"V": (N_VECTORS, max(n, M, N)), "Mq": (N, N), "Jw": (2, N), "W": (WS_ROWS, N)}
    assert {k: getattr(B, k).shape for k in shapes} == shapes
    assert (B.n_sub, B.dt) == (p.substeps, p.controller.T / p.substeps)
    Z = controller_buffers(run.C, run.z, run.cs)
    assert Z.z is run.z and Z.cs is run.cs and not Z.cw.any()


@pytest.mark.parametrize("name", ["arm1x2", "arm2x6"])
def test_a_run_in_uneven_chunks_equals_one_in_whole_seconds(name):
    """The buffers live across chunks (the old loop allocated fresh scratch per chunk)."""
    p = tendonarm.make(name, duration=0.3)
    whole = simulate(p).data
    assert np.array_equal(simulate(p, chunk_seconds=0.037).data, whole)


def test_the_loop_refuses_controller_buffers_without_the_steps_address():
    """``run_loop`` calls the step through ``Z.step``; unbound buffers run nothing."""
    p = tendonarm.make("arm1x2", duration=0.01)
    run = prepare_run(p)
    assert run.Z.step != 0 and (run.Z.step > 0) == is_compiled()
    x = run.x.copy()
    n, N = 5, p.n_joints
    clog = np.full((n, len(run.c_ch)), 7.0)
    status = np.zeros(3, dtype=np.int64)
    io = loop_chunk(
        run.tau_ol, run.noise[:n], np.zeros((n, N)), np.zeros((n, len(run.p_ch))), clog,
        status, 0,
    )  # fmt: skip
    unbound = controller_buffers(run.C, run.z, run.cs, bind=False)
    run_loop(run.P, run.C, run.B, unbound, io, 0, n)
    assert list(status) == [STATUS_UNBOUND, -1, -1]
    assert np.array_equal(run.x, x) and (clog == 7.0).all()
    run_loop(run.P, run.C, run.B, run.Z, io, 0, n)
    assert list(status) == [-1, -1, 0] and not (clog == 7.0).any()


def test_simulate_and_the_batch_refuse_a_set_up_without_the_steps_address(monkeypatch):
    from tendonarm.sim import batch, simulator

    real = simulator.prepare_run

    def unbound(p, **kw):
        return real(p, **{**kw, "bind_step": False})

    p = tendonarm.make("arm1x2").replace(duration=0.01)
    monkeypatch.setattr(simulator, "prepare_run", unbound)
    monkeypatch.setattr(batch, "prepare_run", unbound)
    with pytest.raises(RuntimeError, match="without the step's address"):
        simulator.simulate(p)
    with pytest.raises(RuntimeError, match="without the step's address"):
        batch.simulate_batch([p], n_jobs=1, on_error="raise")
