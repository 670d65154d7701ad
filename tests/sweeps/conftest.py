"""A dask cluster as its users start one: ``dask scheduler`` and ``dask worker`` processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

DASK = str(Path(sys.executable).with_name("dask"))


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM the process group we started, then SIGKILL what is left after 10 s."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


@pytest.fixture(scope="session")
def dask_scheduler(tmp_path_factory) -> str:
    """Address of a ``dask scheduler`` on 127.0.0.1 (ephemeral port) with two ``dask worker``
    processes of one thread each; both stopped at the end of the session."""
    folder = tmp_path_factory.mktemp("dask")
    info = folder / "scheduler.json"
    logs = [open(folder / name, "wb") for name in ("scheduler.log", "workers.log")]
    common = {"cwd": folder, "start_new_session": True, "stdout": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(info)], stderr=logs[0], **common,
    )  # fmt: skip
    workers = None
    try:
        deadline = time.monotonic() + 60
        while not info.is_file() and time.monotonic() < deadline:
            assert scheduler.poll() is None, (folder / "scheduler.log").read_text()[-2000:]
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:"), address
        workers = subprocess.Popen(
            [DASK, "worker", "--scheduler-file", str(info), "--nworkers", "2", "--nthreads",
             "1", "--host", "127.0.0.1", "--no-dashboard"], stderr=logs[1], **common,
        )  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s", set_as_default=False) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        if workers is not None:
            _stop(workers)
        _stop(scheduler)
        for fh in logs:
            fh.close()
