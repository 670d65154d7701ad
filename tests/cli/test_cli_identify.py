"""``tendonarm identify``: outputs, one-line errors with exit code 2, and the real logs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tendonarm.cli import cli
from tendonarm.errors import LogFormatError, TendonarmError
from tendonarm.ident.synthetic import synthetic_contact_log
from tendonarm.io.logs import write_log

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "real"
HAPTIC = REAL / "tue-1dof-haptic"
SEA = REAL / "sea-torsion-spring"


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    t, q, tau = synthetic_contact_log(30.0, 3.8, q_c=0.02, duration=5.0, rng=21)
    path = tmp_path_factory.mktemp("logs") / "contact.csv"
    write_log(path, t, q, tau)
    return path


def _run(args):
    return CliRunner().invoke(cli, ["identify", *map(str, args)], catch_exceptions=True)


def test_json_output(good_log):
    res = _run([good_log, "--method", "ls", "--offset", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    for key in ("method", "Ke", "De", "Ke_std", "De_std", "fit_percent", "n_samples"):
        assert key in d
    assert set(d["whiteness"]) >= {"statistic", "bound", "passed"}
    assert d["method"] == "ls" and d["n_samples"] == 5000
    assert abs(d["Ke"] / 30.0 - 1) < 0.01 and abs(d["De"] / 3.8 - 1) < 0.01
    assert abs(d["q_c"] - 0.02) < 1e-3


@pytest.mark.parametrize("method", ["oe", "svf-rls", "rls"])
def test_every_method_prints_a_summary(good_log, method):
    res = _run([good_log, "--method", method, "--offset"])
    assert res.exit_code == 0, res.output
    assert "Ke" in res.output and "De" in res.output and method in res.output
    assert "Bartlett" in res.output


def test_track_csv_for_recursive_methods(good_log, tmp_path):
    out = tmp_path / "sub" / "track.csv"
    res = _run(
        [good_log, "--method", "svf-rls", "--offset", "--forgetting-time", "2", "--track", out]
    )
    assert res.exit_code == 0, res.output
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "Ke", "De", "P_0", "P_1", "P_2"]  # with the offset parameter
    data = np.array(rows[1:], dtype=float)
    assert data.shape[0] > 4500
    assert np.all(np.diff(data[:, 0]) > 0)
    assert abs(data[-1, 1] / 30.0 - 1) < 0.01 and abs(data[-1, 2] / 3.8 - 1) < 0.01
    assert np.all(data[:, 3:] > 0)
    assert not list(out.parent.glob(".*part"))  # no temporary left behind


def test_windup_option_reaches_the_estimator(good_log):
    res = _run([good_log, "--method", "svf-rls", "--windup", "conditional", "--offset",
                "--forgetting-time", "1", "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["details"]["windup"] == "conditional" and d["details"]["skipped_updates"] > 0
    assert d["details"]["beta"] == pytest.approx(np.exp(-1e-3))
    res = _run([good_log, "--method", "ls", "--windup", "none"])
    assert isinstance(res.exception, TendonarmError)


def test_track_needs_a_recursive_method(good_log, tmp_path):
    out = tmp_path / "t.csv"
    res = _run([good_log, "--method", "ls", "--track", out])
    assert isinstance(res.exception, TendonarmError)
    assert "--track needs a recursive method" in str(res.exception)
    assert not out.exists()
    res = _run([good_log, "--method", "oe", "--forgetting-time", "1"])
    assert isinstance(res.exception, TendonarmError)


def test_plot_writes_pngs(good_log, tmp_path):
    d = tmp_path / "figs"
    res = _run([good_log, "--method", "svf-rls", "--plot", d])
    assert res.exit_code == 0, res.output
    pngs = sorted(p.name for p in d.glob("*.png"))
    assert pngs == [
        "contact_contact.png",
        "contact_svf-rls_fit.png",
        "contact_svf-rls_residuals.png",
    ]
    for p in d.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_runner_sees_a_log_format_error(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("time,theta,tau\n0,1,2\n")
    res = _run([p])
    assert isinstance(res.exception, LogFormatError)
    assert "'tau_ext'" in str(res.exception) and "'tau'" in str(res.exception)


def _bad_logs(tmp: Path) -> dict[str, tuple[Path, str]]:
    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=0.5, rng=22)
    header = "time,theta,tau_ext"
    good = [f"{a},{b},{c}" for a, b, c in zip(t.tolist(), q.tolist(), tau.tolist(), strict=True)]

    def write(name, lines, head=header):
        p = tmp / f"{name}.csv"
        p.write_text("\n".join([head, *lines]) + "\n")
        return p

    nan = good.copy()
    nan[10] = nan[10].split(",")[0] + ",nan," + nan[10].split(",")[2]
    back = good.copy()
    back[20], back[21] = back[21], back[20]
    rep = good.copy()
    rep[31] = rep[30].split(",")[0] + "," + rep[31].split(",", 1)[1]
    ragged = good.copy()
    ragged[5] = ragged[5] + ",7"
    const = [f"{a},0.1,{c}" for a, c in zip(t.tolist(), tau.tolist(), strict=True)]
    binary = tmp / "bin.csv"
    binary.write_bytes(b"\x00\x01\x02PK\x03\x04" * 100)
    return {
        "missing column": (write("miss", good, "time,angle,tau_ext"), "not found"),
        "NaN": (write("nan", nan), "not finite"),
        "non-monotonic time": (write("back", back), "time decreases"),
        "repeated time": (write("rep", rep), "repeats"),
        "too few samples": (write("few", good[:20]), "only 20 samples"),
        "no excitation": (write("const", const), "no excitation"),
        "ragged rows": (write("ragged", ragged), "fields but the header has"),
        "not a CSV": (binary, "not a text CSV"),
    }


def test_bad_logs_exit_2_with_one_line_and_no_output(tmp_path):
    """Each through ``python -m tendonarm``: exit code 2, one stderr line, no traceback."""
    for what, (path, pattern) in _bad_logs(tmp_path).items():
        track = tmp_path / f"{path.stem}_track.csv"
        res = subprocess.run(
            [sys.executable, "-m", "tendonarm", "identify", str(path), "--method", "svf-rls",
             "--track", str(track), "--json"],
            capture_output=True,
            text=True,
            timeout=60,
        )  # fmt: skip
        err = res.stderr.strip().splitlines()
        assert res.returncode == 2, (what, res.stderr)
        assert len(err) == 1 and err[0].startswith("error: "), (what, res.stderr)
        assert pattern in err[0], (what, err[0])
        assert "Traceback" not in res.stderr and res.stdout == ""
        assert not track.exists(), what
    assert not list(tmp_path.glob(".*part"))


def test_usage_errors_exit_2(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "tendonarm", "identify", str(tmp_path / "none.csv")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "does not exist" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


# --------------------------------------------------------------------------- real data


@pytest.mark.skipif(not HAPTIC.is_dir(), reason="../shared/real is not available")
@pytest.mark.parametrize("method", ["ls", "oe", "svf-rls"])
def test_real_haptic_spring(method):
    """TU/e lever pressing a physical spring (2 kHz); the helper's LS fit gives 3.61."""
    res = _run(
        [HAPTIC / "m2_a_spring.csv", "--time", "t_s", "--angle", "theta_s_rad",
         "--torque", "F_e_Nm", "--offset", "--method", method, "--json"]
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    print(
        f"m2_a_spring {method}: Ke = {d['Ke']:.4f}, De = {d['De']:.4g}, fit {d['fit_percent']:.1f}"
    )
    assert 3.4 <= d["Ke"] <= 4.0
    assert abs(d["De"]) < 0.05  # a spring: no damping to speak of
    assert d["fit_percent"] > 85.0
    assert -0.14 < d["q_c"] < -0.10


SEA_RUNS = [
    # file, published per-run stiffness in StiffnessResults.csv [Nm/rad]
    ("kt-1-1-1-1-27022023-160414.csv", 59.8),
    ("kt-2-1-4-1-27022023-162251.csv", 56.5),
    ("kt-1-4-13-2-27022023-171453.csv", 2610.3),
]


@pytest.mark.skipif(not SEA.is_dir(), reason="../shared/real is not available")
@pytest.mark.parametrize(("name", "published"), SEA_RUNS)
def test_real_sea_torsion_spring_with_resampling(name, published):
    """Irregular (~110 Hz) quasi-static logs, displacement in degrees: resample, convert."""
    args = [SEA / name, "--angle", "displacement", "--torque", "torque_out", "--degrees",
            "--offset", "--method", "ls", "--json"]  # fmt: skip
    res = _run(args[:-4] + args[-3:])  # without --resample it is rejected
    assert isinstance(res.exception, LogFormatError) and "irregular" in str(res.exception)
    res = _run([*args, "--resample"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    print(f"{name}: Ke = {d['Ke']:.2f} Nm/rad, published {published}")
    assert abs(d["Ke"] / published - 1) < 0.03
    assert any("interpolated" in n for n in d["details"]["notes"])


# --------------------------------------------------------------------------- contact models


@pytest.fixture(scope="module")
def tap_log(tmp_path_factory):
    from tendonarm.ident.synthetic import synthetic_hunt_crossley_log

    t, q, tau = synthetic_hunt_crossley_log(60.0, 1.5, 8.0, q_c=0.1, torque_offset=0.05,
                                            noise_std=0.002, rng=1)  # fmt: skip
    path = tmp_path_factory.mktemp("logs") / "tap.csv"
    write_log(path, t, q, tau)
    return path


def test_hunt_crossley_json_keys_and_a_good_verdict(tap_log):
    res = subprocess.run(
        [sys.executable, "-m", "tendonarm", "identify", str(tap_log), "--model", "hc", "--json"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0 and res.stderr == "", res.stderr
    d = json.loads(res.stdout)
    for key in ("model", "k", "n", "lambda", "q_c", "torque_offset", "segments",
                "contact_fraction", "fit_percent", "verdict", "correlation"):  # fmt: skip
        assert key in d, key
    assert d["model"] == "hc" and d["verdict"] == "good" and "Ke" not in d
    assert abs(d["k"] / 60 - 1) < 0.02 and abs(d["n"] / 1.5 - 1) < 0.02
    assert abs(d["q_c"] - 0.1) < 1e-3 and abs(d["torque_offset"] - 0.05) < 0.006
    assert len(d["segments"]) >= 15 and all(a < b for a, b in d["segments"])
    assert 0.3 < d["contact_fraction"] < 0.7


def test_model_auto_says_why(tap_log):
    res = _run([tap_log, "--model", "auto"])
    assert res.exit_code == 0, res.output
    assert "model       hc" in res.output
    # every model compared held out; hc kept over kv, the hysteretic laws no better by 5 %
    assert "selection   hc: held-out RMS error kv " in res.output
    assert "hc" in res.output.split("selection")[1] and "sls" in res.output
    assert "verdict     good" in res.output


def test_kelvin_voigt_in_contact_segments_and_contact_all(tap_log):
    res = _run([tap_log, "--model", "kv", "--json"])
    d = json.loads(res.output.splitlines()[0])
    assert d["model"] == "kv" and d["Ke"] > 0 and d["De"] >= 0 and len(d["segments"]) >= 15
    print(d["verdict"])
    res = _run([tap_log, "--model", "kv", "--contact", "all", "--offset", "--json"])
    d_all = json.loads(res.output.splitlines()[0])
    assert d_all["segments"] == [[0.0, pytest.approx(19.999)]] and d_all["contact_fraction"] == 1


def test_detect_changes_reports_the_change_times(tmp_path):
    t, q, tau = synthetic_contact_log(3.8, 3.85, duration=20.0, changes=((10.0, 9.2, 3.85),),
                                      rng=1)  # fmt: skip
    path = tmp_path / "step.csv"
    write_log(path, t, q, tau)
    res = _run([path, "--method", "svf-rls", "--forgetting-time", "1", "--detect-changes",
                "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    d = json.loads(res.output.splitlines()[0])
    assert len(d["changes"]) == 1 and 10.0 < d["changes"][0] < 10.1
    assert abs(d["Ke"] / 9.2 - 1) < 0.01


def test_a_simulate_folder_is_read_by_its_log_json(tmp_path):
    out = tmp_path / "sim"
    sim = subprocess.run(
        [sys.executable, "-m", "tendonarm", "simulate", "arm1x2", "--duration", "2.5",
         "--out", str(out), "--no-figures", "--quiet"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    res = _run([out, "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output.splitlines()[0])
    assert d["columns"] == ["time", "q_meas_1", "tau_ext_meas_1"]
    env = json.loads((out / "log.json").read_text())["params"]["environment"]
    # the arm reaches the obstacle after about 1.2 s and stays: one contact segment
    assert len(d["segments"]) == 1 and 1.0 < d["segments"][0][0] < 1.5
    assert abs(d["q_c"] - env["q_c"]) < 0.03
    assert d["verdict"].startswith(("good", "poor: "))
    # intervals that cover the truth: the impact sample, read 0.4 encoder step below q_c,
    # is in the contact (without it De 3.740 [3.713, 3.767] for the true 3.848)
    for name in ("Ke", "De"):
        assert d["intervals"][name][0] <= env[name] <= d["intervals"][name][1], (name, d)


def test_a_simulated_sticky_contact_is_segmented_by_its_known_surface_angle(
    tmp_path, issue21_toml
):
    # issue #21's arm1x2 run: Ke 8, De 2.5 at q_c 0.2 rad, a 0.4 rad / 4 s sine. Left
    # quickly, the contact pulls (De dq < -Ke delta), so the lowest torques are in
    # contact and a segmentation by the torque read the log as one continuous contact
    # (Kelvin-Voigt fit 2 %, Ke 0.30). From log.json's q_c: every contact, Ke and De
    # inside intervals that cover the truth, and the run's own on-line estimate noted.
    toml = issue21_toml(tmp_path / "issue.toml", 12.0)
    out = tmp_path / "run"
    sim = subprocess.run(
        [sys.executable, "-m", "tendonarm", "simulate", str(toml), "--out", str(out),
         "--no-figures", "--quiet"], capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    res = _run([out, "--model", "auto", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output.splitlines()[0])
    assert d["model"] == "kv" and d["verdict"] == "good" and d["undetermined"] == []
    assert len(d["segments"]) == 3 and 0.25 < d["contact_fraction"] < 0.35
    assert d["intervals"]["Ke"][0] <= 8.0 <= d["intervals"]["Ke"][1]
    assert d["intervals"]["De"][0] <= 2.5 <= d["intervals"]["De"][1]
    assert abs(d["Ke"] / 8.0 - 1) < 0.02 and abs(d["De"] / 2.5 - 1) < 0.02
    assert any("known surface angle 0.2 rad" in n for n in d["notes"])
    assert any(n.startswith("the run's on-line estimate: Ke ") for n in d["notes"])
