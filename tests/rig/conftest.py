"""The ``emulator`` fixture: real emulator processes on 127.0.0.1, killed after each test."""

from __future__ import annotations

import pytest
from _rig import EmulatorProcess


@pytest.fixture
def emulator():
    """Start emulators; each is killed at the end of the test if still running."""
    started: list[EmulatorProcess] = []

    def start(*args: str) -> EmulatorProcess:
        e = EmulatorProcess(*args)
        started.append(e)
        return e

    yield start
    for e in started:
        e.kill()
