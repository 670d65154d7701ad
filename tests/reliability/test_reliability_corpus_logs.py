"""The bad-log corpus (tests/data/bad/logs, made by tests/data/bad/make_bad_logs.py).

Each case runs ``python -m tendonarm identify FILE`` twice in a fresh folder, once
with ``--method ls --plot DIR`` and once with ``--method svf-rls --track OUT.csv
--plot DIR``: both must exit with code 2, print exactly one line on stderr that
names the column (or line) and what to do, print no traceback, and create neither
the track file nor the figure folder. A log in degrees must be accepted with a
warning. A generated 10^6-row log is identified with bounded memory.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import BAD, assert_refused, leftovers, run_many, tendonarm

LOGS = BAD / "logs"

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("tendonarm.cli.identify") is None,
    reason="tendonarm identify (cli/identify.py) is not there yet",
)

# file -> words the one-line message must contain (case-insensitive; a tuple: any of them)
EXPECTED: dict[str, list[str]] = {
    "constant_angle.csv": ["'theta'", "constant", "excitation"],
    "constant_torque.csv": ["'tau_ext'", "constant", "excitation"],
    "duplicated_column.csv": ["'theta'", "2 times", "rename"],
    "empty.csv": ["empty", "header row"],
    "empty_field.csv": ["line 202", "'tau_ext'", "empty"],
    "header_only.csv": ["header", "no data rows"],
    "inf_in_torque.csv": ["line 79", "'tau_ext'", "not finite"],
    "irregular_sampling.csv": ["irregular", "--resample"],
    "missing_time_column.csv": ["'time'", "not found", "--time"],
    "missing_torque_column.csv": ["'tau_ext'", "not found", "'force'", "--torque"],
    "nan_in_angle.csv": ["line 122", "'theta'", "not finite"],
    "nan_in_time.csv": ["line 12", "'time'", "not finite"],
    "not_a_csv_binary.csv": ["not a text CSV", "export"],
    "not_a_csv_prose.csv": [("not found", "does not look like a CSV"), ("--time", "comma")],
    "only_comments.csv": ["no header row"],
    "ragged_rows.csv": ["line 62", "2 fields", "header has 3"],
    "semicolon_decimal_comma.csv": ["line 2", "'time'", "not a number"],
    "text_in_number.csv": ["line 44", "'theta'", "'0.25rad'", "not a number"],
    "time_backwards.csv": ["line 153", "decreases", "sort"],
    "time_repeats.csv": ["line 101", "repeats", "remove"],
    "too_few_samples.csv": ["20 samples", "at least"],
    "utf16_export.csv": [("not a", "UTF-16"), ("export", "save")],
}
WARN_ONLY = {"degrees_not_radians.csv": ["warning", "'theta'", "--degrees"]}


def test_corpus_is_complete():
    on_disk = sorted(p.name for p in LOGS.glob("*.csv"))
    assert on_disk == sorted({**EXPECTED, **WARN_ONLY})
    assert len(on_disk) >= 20


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory):
    jobs = {}
    for name in {**EXPECTED, **WARN_ONLY}:
        for method in ("ls", "svf-rls"):
            cwd = tmp_path_factory.mktemp(f"{Path(name).stem}-{method}")
            args = ["identify", str(LOGS / name), "--method", method, "--plot", str(cwd / "fig")]
            if method == "svf-rls":
                args += ["--track", str(cwd / "track.csv")]
            jobs[(name, method)] = (tuple(args), cwd)
    return run_many(jobs)


@pytest.mark.parametrize("method", ["ls", "svf-rls"])
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_log_refused_in_one_line_without_output(cli_runs, name, method):
    run = cli_runs[(name, method)]
    assert_refused(run, EXPECTED[name])
    assert leftovers(run.cwd) == []  # neither fig/ nor track.csv nor a .part file


@pytest.mark.parametrize("method", ["ls", "svf-rls"])
def test_log_in_degrees_warns_and_still_identifies(cli_runs, method):
    name = "degrees_not_radians.csv"
    run = cli_runs[(name, method)]
    where = f"stdout: {run.stdout!r}\nstderr: {run.stderr!r}"
    assert run.returncode == 0 and "Traceback" not in run.stderr, where
    lines = run.stderr_lines
    assert len(lines) == 1, where
    missing = [k for k in WARN_ONLY[name] if k.lower() not in lines[0].lower()]
    assert not missing, f"warning lacks {missing}: {where}"
    assert "fig" in leftovers(run.cwd)


def test_degrees_flag_gives_the_radian_result(tmp_path):
    log = str(LOGS / "degrees_not_radians.csv")
    deg = tendonarm("identify", log, "--degrees", "--offset", "--json", cwd=tmp_path)
    assert deg.returncode == 0 and deg.stderr_lines == [], deg.stderr
    # the same log written in radians (the corpus generator's good log)
    from tendonarm.io.logs import read_log

    d = read_log(LOGS / "degrees_not_radians.csv", degrees=True)
    rad = tmp_path / "rad.csv"
    np.savetxt(
        rad,
        np.column_stack([d.t, d.q, d.tau]),
        delimiter=",",
        fmt="%.12g",
        header="time,theta,tau_ext",
        comments="",
    )
    ref = tendonarm("identify", str(rad), "--offset", "--json", cwd=tmp_path)
    a, b = json.loads(deg.stdout), json.loads(ref.stdout)
    np.testing.assert_allclose([a["Ke"], a["De"]], [b["Ke"], b["De"]], rtol=1e-6)
    # noise-free log of make_bad_logs.py: the truth Ke = 3.7819, De = 3.8482, q_c = 0.2
    np.testing.assert_allclose([a["Ke"], a["De"], a["q_c"]], [3.7819, 3.8482, 0.2], rtol=0.01)


# -- a very large log ------------------------------------------------------------------------
N_BIG = 1_000_000
ARRAY_BYTES = N_BIG * 3 * 8  # time, angle, torque as float64


# Runs Python code (argv[2]) or the tendonarm CLI (argv[2:] after "-m") and writes the
# process's peak resident memory, VmHWM of /proc/self/status, to argv[1] at exit. VmHWM
# belongs to the process's own address space: unlike getrusage's ru_maxrss it does not
# inherit the high-water mark of the (large) pytest process it was forked from.
_PEAK = """
import atexit, runpy, sys
out = sys.argv.pop(1)
def _peak():
    with open("/proc/self/status") as fh:
        kb = next(line.split()[1] for line in fh if line.startswith("VmHWM"))
    with open(out, "w") as fh:
        fh.write(kb)
atexit.register(_peak)
if sys.argv[1] == "-m":
    sys.argv = ["tendonarm", *sys.argv[2:]]
    runpy.run_module("tendonarm", run_name="__main__", alter_sys=True)
else:
    exec(sys.argv[1])
"""


def _peak_mb(args: list[str], cwd: Path) -> tuple[float, subprocess.CompletedProcess]:
    """Peak resident memory [MB] of ``python -c CODE`` or ``python -m tendonarm ARGS``."""
    report = cwd / f"peak-{len(list(cwd.glob('peak-*')))}.txt"
    done = subprocess.run(
        [sys.executable, "-c", _PEAK, str(report), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )
    peak = int(report.read_text()) / 1024.0
    report.unlink()
    return peak, done


@pytest.fixture(scope="module")
def big_log(tmp_path_factory):
    """A 10^6-row contact log (~32 MB), generated, never committed."""
    import pandas as pd

    rng = np.random.default_rng(11)
    T = 1e-3
    t = np.arange(N_BIG) * T
    u = rng.standard_normal(N_BIG)
    # angle excited by low-passed noise around the contact; tau = Ke (q - q_c) + De dq
    from scipy.signal import lfilter

    q = 0.25 + 0.5 * lfilter([0.02], [1.0, -0.98], u)
    tau = 3.7819 * (q - 0.2) + 3.8482 * np.gradient(q, T)
    path = tmp_path_factory.mktemp("big") / "big.csv"
    pd.DataFrame({"time": t, "theta": q, "tau_ext": tau}).to_csv(
        path, index=False, float_format="%.10g"
    )
    return path


@pytest.mark.slow
def test_large_log_is_read_streaming_within_4x_its_arrays(big_log, tmp_path):
    base, _ = _peak_mb(["from tendonarm.io.logs import read_log"], tmp_path)
    code = (
        "from tendonarm.io.logs import read_log; "
        f"d = read_log({str(big_log)!r}); assert d.n_samples == {N_BIG}"
    )
    peak, done = _peak_mb([code], tmp_path)
    assert done.returncode == 0, done.stderr
    assert (peak - base) * 2**20 < 4 * ARRAY_BYTES, f"read_log used {peak - base:.0f} MB"


@pytest.mark.slow
def test_large_log_identify_cli_within_4x_its_arrays(big_log, tmp_path):
    small = LOGS / "degrees_not_radians.csv"
    cmd = ["-m", "identify"]
    base, _ = _peak_mb([*cmd, str(small), "--degrees", "--json"], tmp_path)
    peak, done = _peak_mb([*cmd, str(big_log), "--method", "ls", "--json"], tmp_path)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["n_samples"] == N_BIG and np.isfinite(out["Ke"]) and np.isfinite(out["De"])
    print(f"\nidentify: peak {peak:.0f} MB, small-log baseline {base:.0f} MB")
    assert (peak - base) * 2**20 < 4 * ARRAY_BYTES, f"identify used {peak - base:.0f} MB more"
