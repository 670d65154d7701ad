"""``tendonarm simulate`` streaming options and the start-up notice, through the real CLI."""

from __future__ import annotations

import subprocess
import sys

import pyarrow.parquet as pq

import tendonarm
from tendonarm.sim.startup import MESSAGE, cold_kernels


def _run(*args, cwd, env=None):
    import os

    return subprocess.run(
        [sys.executable, "-m", "tendonarm", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=600,
    )


def test_simulate_parquet_csv_log_every_channels(tmp_path):
    r = _run(
        "simulate", "arm2x6", "--duration", "0.5", "--out", "p", "--log-every", "5",
        "--channels", "q,f,tau_ext", "--no-figures", "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = tendonarm.load_result(tmp_path / "p")
    f = tuple(f"f_{i}" for i in range(1, 7))
    assert res.channels == ("q_1", "q_2", *f, "tau_ext_1", "tau_ext_2")
    assert res.n_steps == 100 and pq.ParquetFile(res.path).metadata.num_rows == 100
    r = _run("simulate", "arm1x2", "--duration", "0.2", "--out", "c", "--format", "csv",
             "--no-figures", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0 and "c/log.csv" in r.stdout
    assert (tmp_path / "c" / "log.csv").read_text().startswith("time,q_1,")


def test_simulate_refuses_bad_streaming_options(tmp_path):
    for args, words in [
        (("--log-every", "0"), "--log-every"),
        (("--channels", "q,bogus"), "bogus"),
        (("--format", "csv", "--precision", "double"), "--precision"),
    ]:
        r = _run("simulate", "arm1x2", "--duration", "0.2", "--out", "o", *args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        lines = [x for x in r.stderr.splitlines() if x.strip()]
        assert len(lines) == 1 and words in lines[0], r.stderr
        assert not (tmp_path / "o").exists()


def test_cold_cache_is_announced_and_a_warm_one_is_not(tmp_path):
    """The notice reads the cache itself: an empty cache folder is cold, the user's is warm."""
    import os

    code = "from tendonarm.sim.startup import announce_compilation as a; print(a())"
    cold = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "empty")},
    )
    assert cold.stdout.strip() == "True" and MESSAGE in cold.stderr
    tendonarm.sim.simulate(tendonarm.make("arm1x2"), duration=0.01)  # fills the user's cache
    warm = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert warm.stdout.strip() == "False" and MESSAGE not in warm.stderr
    assert cold_kernels() == []  # loaded in this process


def test_same_seed_gives_a_byte_identical_parquet_log(tmp_path):
    for name in ("a", "b"):
        r = _run("simulate", "arm1x2", "--duration", "0.5", "--seed", "3", "--out", name,
                 "--no-figures", "--quiet", cwd=tmp_path)  # fmt: skip
        assert r.returncode == 0, r.stderr
    a, b = ((tmp_path / k / "log.parquet").read_bytes() for k in "ab")
    assert len(a) > 10_000 and a == b
