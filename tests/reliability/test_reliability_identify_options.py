"""``tendonarm identify``: impossible contact options and inputs, refused in one line with exit 2.

Each case runs the real command line in a fresh folder with ``--plot`` (and, for
the recursive ones, ``--track``) and checks that nothing was written.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import assert_refused, leftovers, run_many

from tendonarm.ident.synthetic import synthetic_hunt_crossley_log
from tendonarm.io.logs import write_log


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    t, q, tau = synthetic_hunt_crossley_log(
        60.0, 1.5, 8.0, q_c=0.1, duration=4.0, torque_offset=0.05, noise_std=0.002, rng=1
    )
    write_log(d / "tap.csv", t, q, tau)
    no_sidecar = d / "folder_without_sidecar"
    no_sidecar.mkdir()
    write_log(no_sidecar / "log.csv", t, q, tau)
    free_env = d / "folder_free_space"
    free_env.mkdir()
    (free_env / "log.json").write_text(json.dumps({
        "format": "tendonarm-log/1", "time": {"column": "time", "unit": "s", "T": 1e-3},
        "channels": {"theta": "rad", "tau_ext": "Nm"},
        "params": {"environment": {"kind": "none"}},
    }))  # fmt: skip
    write_log(free_env / "log.csv", t, q, tau)
    return d


# case -> (extra arguments, log name, words of the one-line message)
CASES = {
    "threshold above every torque": (["--contact-threshold", "50"], "tap.csv",
                                     ["--contact-threshold", "above the largest"]),
    "negative threshold": (["--contact-threshold", "-0.1"], "tap.csv", ["positive torque"]),
    "zero threshold": (["--contact-threshold", "0"], "tap.csv", ["positive torque"]),
    "nan threshold": (["--contact-threshold", "nan"], "tap.csv", ["positive torque"]),
    "threshold with --contact all": (["--contact", "all", "--contact-threshold", "0.1"],
                                     "tap.csv", ["--contact auto"]),
    "change detection off-line": (["--method", "ls", "--detect-changes"], "tap.csv",
                                  ["--detect-changes", "recursive"]),
    "change detection of hc": (["--method", "rls", "--model", "hc", "--detect-changes"],
                               "tap.csv", ["--detect-changes", "--model kv"]),
    "online without hc": (["--method", "rls", "--online", "two-stage"], "tap.csv",
                          ["--online", "--model hc"]),
    "track of auto": (["--method", "rls", "--model", "auto", "--track", "TRACK"], "tap.csv",
                      ["--track", "--model kv or hc"]),
    "folder without log.json": ([], "folder_without_sidecar", ["log.json"]),
    "folder without a contact": ([], "folder_free_space", ["'none'", "no contact"]),
    "column options on a folder": (["--angle", "q_1"], "folder_free_space",
                                   ["--angle", "simulate folder"]),
}  # fmt: skip


@pytest.fixture(scope="module")
def runs(logs, tmp_path_factory):
    jobs = {}
    for case, (extra, name, _) in CASES.items():
        cwd = tmp_path_factory.mktemp("run")
        args = [a.replace("TRACK", str(cwd / "track.csv")) for a in extra]
        jobs[case] = (("identify", str(logs / name), *args, "--plot", str(cwd / "fig")), cwd)
    return run_many(jobs)


@pytest.mark.parametrize("case", sorted(CASES))
def test_refused_in_one_line_without_output(runs, case):
    run = runs[case]
    assert_refused(run, CASES[case][2])
    assert leftovers(run.cwd) == []
