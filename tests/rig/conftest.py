"""The ``emulator`` fixture: real emulator processes on 127.0.0.1, killed after each test."""

from __future__ import annotations

import pytest
from _rig import EmulatorProcess

from tendonarm.rig.timing import machine_lock


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile (or load) the Controller's and the Plant's kernels once, in this process.

    They go into the on-disk kernel cache, so the emulator and ``rig run``
    subprocesses load them instead of compiling: on a cold cache a compile takes
    longer than the emulator waits for its controller (60 s) or the controller
    for the rig's answer (5 s), and the tests would measure the compiler.
    """
    import numpy as np

    import tendonarm
    from tendonarm.control.controller import Controller
    from tendonarm.sim.steppable import Plant

    for name in ("arm1x2", "arm2x6"):
        params = tendonarm.make(name)
        plant, ctrl = Plant(params), Controller(params)
        ctrl.step(plant.measure())
        plant.step(np.zeros(params.n_tendons))


@pytest.fixture
def emulator():
    """Start emulators; each is killed at the end of the test if still running.

    The test holds the machine's rig lock (``tendonarm.rig.timing.machine_lock``)
    throughout: another pytest run's rig tests (or a rig bench) wait for it rather than
    share the CPUs at real-time priority.
    """
    started: list[EmulatorProcess] = []

    def start(*args: str) -> EmulatorProcess:
        e = EmulatorProcess(*args)
        started.append(e)
        return e

    with machine_lock():
        yield start
        for e in started:
            e.kill()
