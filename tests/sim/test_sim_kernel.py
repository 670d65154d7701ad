"""The closed loop's bundles: declared once, allocated as declared, equal however chunked."""

from __future__ import annotations

import numpy as np
import pytest

import tendonarm
from tendonarm.control.stack import CONTROLLER_BUFFERS, ControllerBuffers, controller_buffers
from tendonarm.sim import simulate
from tendonarm.sim.kernel import (
    CHUNK_FIELDS,
    N_VECTORS,
    PLANT_BUFFERS,
    LoopChunk,
    PlantBuffers,
    plant_buffers,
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
