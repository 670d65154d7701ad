"""Determinism through the command line: the same seed gives the same bytes, run after run.

(The in-process comparison of compiled and plain-Python simulations lives in
tests/sim; here the whole CLI path is covered: parameters, noise, loop, CSV text.)
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import run_many, tendonarm

import tendonarm as ta
from tendonarm.io.logs import write_log

# the step comes early so that a short run already moves, touches and releases nothing slowly
EARLY_STEP = 'preset = "{name}"\nduration = {duration}\n\n[reference]\nstart = 0.02\n'


def _scenario(tmp_path: Path, name: str, duration: float) -> Path:
    path = tmp_path / f"{name}_early.toml"
    path.write_text(EARLY_STEP.format(name=name, duration=duration))
    return path


def _csv(path: Path) -> tuple[list[str], np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("determinism")
    s1 = _scenario(tmp, "arm1x2", 0.5)
    s2 = _scenario(tmp, "arm2x6", 0.3)
    common = ("--no-figures", "--quiet", "--format", "csv")
    jobs = {
        "a": (("simulate", str(s1), "--seed", "7", "--out", str(tmp / "a"), *common), tmp),
        "b": (("simulate", str(s1), "--seed", "7", "--out", str(tmp / "b"), *common), tmp),
        "c": (("simulate", str(s1), "--seed", "8", "--out", str(tmp / "c"), *common), tmp),
        "x": (("simulate", str(s2), "--seed", "1", "--out", str(tmp / "x"), *common), tmp),
    }
    out = run_many(jobs, workers=2)
    for key, run in out.items():
        assert run.returncode == 0, (key, run.stderr)
    return tmp, out


def test_same_seed_gives_bit_identical_log_csv(runs):
    tmp, _ = runs
    a, b = (tmp / "a" / "log.csv").read_bytes(), (tmp / "b" / "log.csv").read_bytes()
    assert len(a) > 100_000 and a == b
    ja, jb = (json.loads((tmp / k / "log.json").read_text()) for k in "ab")
    assert ja["params"] == jb["params"] and ja["channels"] == jb["channels"]


def test_different_seeds_give_different_noise(runs):
    tmp, _ = runs
    header, a = _csv(tmp / "a" / "log.csv")
    _, c = _csv(tmp / "c" / "log.csv")
    assert (tmp / "a" / "log.csv").read_bytes() != (tmp / "c" / "log.csv").read_bytes()
    i = header.index("tau_ext_meas_1")
    assert not np.array_equal(a[:, i], c[:, i])
    # the noise is 0.02 N at the lever: the two measurements differ by about that much
    lever = ta.make("arm1x2").sensors.force_lever
    assert 0.5 < np.std(a[:, i] - c[:, i]) / (np.sqrt(2) * 0.02 * lever) < 1.5


@pytest.mark.parametrize(("key", "name", "duration"), [("a", "arm1x2", 0.5), ("x", "arm2x6", 0.3)])
def test_compiled_and_plain_python_cli_runs_agree(runs, tmp_path, key, name, duration):
    """The same CLI run with NUMBA_DISABLE_JIT=1: every logged value equal to 1e-9."""
    tmp, _ = runs
    seed = "7" if key == "a" else "1"
    plain = tendonarm(
        "simulate",
        str(_scenario(tmp_path, name, duration)),
        "--seed",
        seed,
        "--out",
        "p",
        "--no-figures",
        "--quiet",
        "--format",
        "csv",
        cwd=tmp_path,
        env={"NUMBA_DISABLE_JIT": "1"},
    )
    assert plain.returncode == 0, plain.stderr
    assert json.loads((tmp_path / "p" / "log.json").read_text())["meta"]["compiled"] is False
    assert json.loads((tmp / key / "log.json").read_text())["meta"]["compiled"] is True
    h1, compiled = _csv(tmp / key / "log.csv")
    h2, uncompiled = _csv(tmp_path / "p" / "log.csv")
    assert h1 == h2 and compiled.shape == uncompiled.shape
    assert np.ptp(compiled[:, h1.index("q_1")]) > 1e-3  # the run really moves
    np.testing.assert_allclose(uncompiled, compiled, rtol=1e-9, atol=1e-9)


@pytest.mark.skipif(
    importlib.util.find_spec("tendonarm.cli.identify") is None,
    reason="tendonarm identify (cli/identify.py) is not there yet",
)
def test_identify_gives_identical_results_and_track_files(tmp_path):
    rng = np.random.default_rng(5)
    t = np.arange(3000) * 1e-3
    q = 0.25 + 0.02 * np.sin(2 * np.pi * 2 * t) + 1e-3 * rng.standard_normal(t.size)
    tau = 3.7819 * (q - 0.2) + 3.8482 * np.gradient(q, 1e-3) + 1e-3 * rng.standard_normal(t.size)
    write_log(tmp_path / "log.csv", t, q, tau)
    args = ("identify", "log.csv", "--method", "svf-rls", "--json")
    jobs = {k: ((*args, "--track", f"track_{k}.csv"), tmp_path) for k in "ab"}
    out = run_many(jobs, workers=2)
    assert out["a"].returncode == 0 and out["b"].returncode == 0, out["a"].stderr
    assert out["a"].stdout == out["b"].stdout
    assert (tmp_path / "track_a.csv").read_bytes() == (tmp_path / "track_b.csv").read_bytes()
