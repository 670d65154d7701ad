"""``tendonarm identify`` in a subprocess: the hysteretic models, intervals in the JSON, and
several runs of one material (the runs, the shared fit, the spread, the consistency), with
the bad inputs of several runs refused in one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import tendonarm
from tendonarm.ident.materials.synthetic import synthetic_material_log

SLS = {"k": 3.0, "k_m": 4.0, "tau_r": 0.1}


def _write(path, t, q, tau):
    np.savetxt(path, np.c_[t, q, tau], delimiter=",", header="time,theta,tau_ext", comments="")
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    out = []
    for i in range(3):
        t, q, tau, _ = synthetic_material_log("sls", SLS, rng=20 + i, duration=3.0, n_press=6)
        out.append(_write(folder / f"trial{i + 1}.csv", t, q, tau))
    return out


def _identify(*args):
    return subprocess.run(
        [sys.executable, "-m", "tendonarm", "identify", *map(str, args)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def _refused(res, *words):
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert res.stdout == "", res.stdout  # no partial output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for w in words:
        assert w in lines[0], lines[0]


@pytest.mark.slow
def test_several_runs_json_and_summary(runs):
    res = _identify(*runs, "--model", "sls", "--json")
    assert res.returncode == 0 and res.stderr == "", res.stderr
    d = json.loads(res.stdout)
    assert [r["run"] for r in d["runs"]] == ["trial1", "trial2", "trial3"]
    assert d["logs"] == [str(p) for p in runs]
    assert d["consistency"]["verdict"] == "good: same material", d["consistency"]
    assert "Cochran" in d["consistency"]["test"] and d["consistency"]["ratio"] < 1.5
    shared = d["shared"]
    for name, v in SLS.items():
        assert shared["intervals"][name][0] <= v <= shared["intervals"][name][1]
        assert d["spread"][name]["min"] <= shared[name] <= d["spread"][name]["max"]
    assert shared["interval_method"] == "sandwich" and shared["undetermined"] == []
    # the folder of the runs is the same as naming them; the printed summary
    res = _identify(runs[0].parent, "--model", "sls")
    assert res.returncode == 0, res.stderr
    heads = ("runs        3, model sls", "run         trial2: fit", "shared      k ",
             "spread      leave one run out: k ", "consistency good: same material")  # fmt: skip
    for head in heads:
        assert head in res.stdout, (head, res.stdout)


def test_bad_runs_are_refused_in_one_line(runs, tmp_path):
    _refused(_identify(runs[0], tmp_path / "missing.csv", "--model", "sls"), "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("time,theta,tau_ext\n0,1,x\n", encoding="utf-8")
    _refused(_identify(runs[0], bad, "--model", "sls"), "bad.csv")
    _refused(_identify(*runs, "--model", "hc"), "--model kv, sls, hcu or zhc")
    _refused(_identify(*runs, "--model", "sls", "--method", "rls"), "--method ls")
    _refused(_identify(*runs, "--plot", tmp_path / "figs"), "--plot")
    folder = tmp_path / "object_run"  # a Cartesian simulate folder beside a joint CSV
    folder.mkdir()
    _write(folder / "log.csv", *np.loadtxt(runs[1], delimiter=",", skiprows=1).T)
    (folder / "log.csv").write_text(
        (folder / "log.csv").read_text().replace("time,theta,tau_ext", "time,penetration,F_n_meas")
    )
    meta = {"time": {"column": "time"},
            "channels": {"time": "s", "penetration": "m", "F_n_meas": "N"},
            "params": {"environment": {"kind": "object"}, "controller": {}}}  # fmt: skip
    (folder / "log.json").write_text(json.dumps(meta), encoding="utf-8")
    _refused(_identify(runs[0], folder, "--model", "sls"), "different kinds")
    assert not (tmp_path / "figs").exists()


def test_one_run_with_a_hysteretic_model_carries_intervals(runs):
    res = _identify(runs[0], "--model", "hcu", "--json")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["model"] == "hcu" and d["interval_method"] == "sandwich"
    assert set(d["intervals"]) == {"k", "n", "lambda", "rho", "m"}
    assert isinstance(d["undetermined"], list)
    if d["undetermined"]:  # never a good verdict over what is not determined
        assert d["verdict"].startswith("poor"), d["verdict"]
    assert d["units"]["rho"] == "-" and d["units"]["k"] == "Nm/rad^n"


def test_intervals_bootstrap_flag(runs):
    res = _identify(runs[0], "--model", "kv", "--intervals", "bootstrap", "--json")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["interval_method"] == "segment bootstrap (200 of 200 draws of 6 contacts)"
    for name in ("Ke", "De"):
        lo, hi = d["intervals"][name]
        assert lo <= d[name] <= hi and lo < hi
    _refused(_identify(*runs, "--intervals", "bootstrap"), "--intervals")


def _sticky(seed, q_c=0.2, n_press=2, duration=2.4, T=1e-3):
    """A simulated joint contact's channels (Kelvin-Voigt Ke 8, De 2.5 beyond ``q_c``, which
    pulls when it is left at 0.6 rad/s, as arm1x2's does; the arm1x2 encoder and 0.02 Nm)."""
    g = np.random.default_rng(seed)
    t = np.arange(round(duration / T)) * T
    v = np.zeros(t.size)
    for k in range(n_press):
        a = k * duration / n_press + g.uniform(0.1, 0.15)
        v[(t >= a) & (t < a + 0.2)] = 0.3
        v[(t >= a + 0.8) & (t < a + 0.9)] = -0.6
    w = np.hanning(51)
    q = q_c - 0.03 + np.cumsum(np.convolve(v, w / w.sum(), "same")) * T
    q += 0.002 * np.sin(2 * np.pi * 1.3 * t)
    tau = np.where(q > q_c, 8.0 * (q - q_c) + 2.5 * np.gradient(q, T), 0.0)
    step = 2 * np.pi / 40000
    return t, np.round(q / step) * step, tau + g.normal(0.0, 0.02, t.size)


def test_several_simulate_folders_are_segmented_by_their_own_surface_angles(tmp_path):
    # Left quickly these contacts pull, so a segmentation by the torque reads each run as one
    # continuous contact (1 segment each; Ke 7.97 [6.79, 9.15]); from each folder's
    # log.json q_c: both presses of each run, and the shared Kelvin-Voigt pulls as one
    # run's does (clipped at zero it gave Ke 7.83 [7.16, 8.51])
    folders = []
    for i, q_c in enumerate((0.2, 0.25)):
        folder = tmp_path / f"sim{i + 1}"
        folder.mkdir()
        t, q, tau = _sticky(i + 1, q_c)
        np.savetxt(folder / "log.csv", np.c_[t, q, tau], delimiter=",", comments="",
                   header="time,q_meas_1,tau_ext_meas_1")  # fmt: skip
        params = tendonarm.make("arm1x2", environment={"Ke": 8.0, "De": 2.5, "q_c": q_c})
        meta = {"time": {"column": "time"},
                "channels": {"q_meas_1": "rad", "tau_ext_meas_1": "Nm"},
                "params": params.to_dict()}  # fmt: skip
        (folder / "log.json").write_text(json.dumps(meta), encoding="utf-8")
        folders.append(folder)
    # in this process (CliRunner): the subprocess's imports would double the test's time
    from click.testing import CliRunner

    from tendonarm.cli import cli

    res = CliRunner().invoke(cli, ["identify", *map(str, folders), "--model", "kv", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output.splitlines()[0])
    assert [len(r["q_c_segments"]) for r in d["runs"]] == [2, 2]
    for r, q_c in zip(d["runs"], (0.2, 0.25), strict=True):
        assert all(abs(v - q_c) < 0.002 for v in r["q_c_segments"]), r["q_c_segments"]
    shared = d["shared"]
    for name, v in (("Ke", 8.0), ("De", 2.5)):
        assert shared["intervals"][name][0] <= v <= shared["intervals"][name][1], shared
        assert abs(shared[name] / v - 1) < 0.01, shared
    assert d["consistency"]["verdict"] == "good: same material", d["consistency"]
