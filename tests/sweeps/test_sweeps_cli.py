"""`tendonarm sweep` as users run it: against `dask scheduler` / `dask worker` processes,
interrupted by Ctrl-C, rerun after an upgrade, and installed without the sweep extra."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest
from distributed import Client

import tendonarm
from tendonarm.sweeps import METRICS, code_version

SWEEP = [sys.executable, "-m", "tendonarm", "sweep", "arm1x2"]


def test_cli_on_a_process_cluster_killed_half_way_resumes(tmp_path, dask_scheduler):
    """`--scheduler` against `dask scheduler` and `dask worker` processes: the real CLI,
    SIGKILLed after some blocks, keeps them; the same command completes the sweep."""
    args = [*SWEEP, "--grid", "environment.Ke=1,2,3,4,5,6,7,8,9,10,11,12", "--seeds", "2",
            "--duration", "8", "--scheduler", dask_scheduler, "--block-size", "2",
            "--out", "out", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(args, cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    parts = tmp_path / "out" / ".parts"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 3:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list(parts.glob("*.parquet")))
    assert kept >= 3
    again = subprocess.run(args[:-1], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert f"{24 - 2 * kept} simulated now, {2 * kept} found" in again.stdout
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert len(rows) == 24 and len({r["run_id"] for r in rows}) == 24
    assert all(r["tendonarm_version"] == tendonarm.__version__ for r in rows)


def _set_version(client: Client, version: str) -> None:
    """The version string of tendonarm in this process and in every worker, as after an
    upgrade of every machine."""
    tendonarm.__version__ = version
    client.run(exec, f"import tendonarm; tendonarm.__version__ = {version!r}")


def test_a_rerun_after_the_version_changes_recomputes_every_row(tmp_path, dask_scheduler):
    grid = {"environment.Ke": [2.0, 4.0, 6.0]}
    kw = {"duration": 0.5, "scheduler": dask_scheduler, "out": tmp_path, "figure": False}
    old = tendonarm.__version__
    with Client(dask_scheduler, set_as_default=False) as client:
        first = tendonarm.sweep("arm1x2", grid, **kw)
        again = tendonarm.sweep("arm1x2", grid, **kw)
        assert (first.attrs["ran"], again.attrs["ran"], again.attrs["reused"]) == (3, 0, 3)
        _set_version(client, old + ".post1")
        try:
            new = tendonarm.sweep("arm1x2", grid, **kw)
            mixed = None
            _set_version(client, old + ".post2")
            client.run(exec, f"import tendonarm; tendonarm.__version__ = {old + '.post1'!r}")
            with pytest.raises(tendonarm.TendonarmError, match="install the same version"):
                mixed = tendonarm.sweep("arm1x2", {"environment.Ke": [9.0]}, **kw)
        finally:
            _set_version(client, old)
    assert mixed is None
    assert (new.attrs["ran"], new.attrs["reused"]) == (3, 0)
    assert set(new["run_id"]).isdisjoint(first["run_id"])
    assert (new["tendonarm_version"] == old + ".post1").all()
    assert (new["kernel_hash"] == code_version()["kernel_hash"]).all()
    # the same physics: only the key changed
    assert list(new["rms_q_error"]) == list(first["rms_q_error"])
    on_disk = pq.read_table(tmp_path / "results.parquet").to_pandas()
    assert sorted(on_disk["tendonarm_version"].unique()) == [old, old + ".post1"]


def test_ctrl_c_leaves_results_parquet_consistent_and_the_rerun_completes(
    tmp_path, dask_scheduler
):
    """SIGINT to the real CLI process half-way: exit 130, one line, and results.parquet holds
    every finished row, each complete; the rerun (on the process cluster) does the rest."""
    args = [*SWEEP, "--grid", "environment.Ke=" + ",".join(str(k) for k in range(1, 25)),
            "--seeds", "2", "--duration", "20", "--workers", "2", "--block-size", "1",
            "--out", "out", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    parts = tmp_path / "out" / ".parts"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if parts.is_dir() and len(list(parts.glob("*.parquet"))) >= 2:
            break
        time.sleep(0.005)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    seen = len(list(parts.glob("*.parquet")))
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.decode()[-2000:]
    assert err.decode().strip().splitlines()[-1].startswith("interrupted; the finished runs")
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    rows = table.to_pylist()
    assert seen <= len(rows) < 48
    assert len({r["run_id"] for r in rows}) == len(rows)
    for row in rows:
        assert all(row[k] is not None for k in (*METRICS, "error", "run_id", "seed"))
        assert row["error"] == "" and row["diverged"] is False
        assert row["tendonarm_version"] == tendonarm.__version__
    assert not parts.exists()
    rerun = [*args[:-7], "--scheduler", dask_scheduler, "--out", "out"]
    again = subprocess.run(rerun, cwd=tmp_path, capture_output=True, text=True, timeout=180)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"48 runs ({48 - len(rows)} simulated now, {len(rows)} found in out)" in again.stdout
    assert pq.read_table(tmp_path / "out" / "results.parquet").num_rows == 48


def test_without_the_sweep_extra_the_command_says_how_to_install_it(tmp_path):
    """dask.distributed made unimportable (what `pip install .` without extras leaves)."""
    code = (
        "import sys; sys.modules['distributed'] = None\n"
        "from tendonarm.cli import main\n"
        "main(sys.argv[1:])"
    )
    for extra in ([], ["--grid", "environment.Ke=1,2", "--out", "out"]):
        proc = subprocess.run([sys.executable, "-c", code, "sweep", "arm1x2", *extra],
                              cwd=tmp_path, capture_output=True, text=True, timeout=60,
                              env={**os.environ, "PYTHONWARNINGS": "ignore"})  # fmt: skip
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr == (
            "error: tendonarm sweep needs dask.distributed, which is not installed: "
            'pip install "tendonarm[sweep]"\n'
        )
    assert not (tmp_path / "out").exists()
    saved = sys.modules["distributed"]
    sys.modules["distributed"] = None
    try:  # the Python API raises the same, as an ImportError too
        with pytest.raises(ImportError, match=r'pip install "tendonarm\[sweep\]"'):
            tendonarm.sweep("arm1x2", {"environment.Ke": [1.0]})
    finally:
        sys.modules["distributed"] = saved
