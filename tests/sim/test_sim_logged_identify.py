"""A Parquet folder that simulate wrote is an identification log (the route of identify DIR)."""

from __future__ import annotations

import pytest

import tendonarm
from tendonarm.errors import LogFormatError
from tendonarm.ident.offline import identify
from tendonarm.sim.logged import read_log_folder
from tendonarm.sim.stream import simulate_to


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    # the README's my_arm scenario: a sine on the obstacle with torque excitation
    p = tendonarm.make("arm1x2").with_changes(
        **{
            "arm.q0": (0.2,),
            "environment.Ke": 6.0,
            "environment.De": 2.5,
            "environment.q_c": 0.2,
            "reference.kind": "sine",
            "reference.offset": (0.25,),
            "reference.amplitude": (0.15,),
            "reference.period": 2.0,
            "reference.start": 1.0,
            "reference.excitation_std": 0.05,
            "reference.excitation_start": 1.0,
        }
    )
    out = tmp_path_factory.mktemp("logged") / "run"
    simulate_to(p.replace(duration=10.0), out, figures=False)  # float32 Parquet, the default
    return out


def test_identify_reads_the_parquet_folder(folder):
    log = read_log_folder(folder)
    assert log.columns == ("time", "q_meas_1", "tau_ext_meas_1") and log.n_samples == 10_000
    res = tendonarm.load_result(folder)
    assert res.sidecar()["params"]["environment"]["Ke"] == 6.0
    fit = identify(log.t, log.q, log.tau, "ls", offset=True)
    assert fit.Ke == pytest.approx(6.0, rel=0.05) and fit.De == pytest.approx(2.5, rel=0.15)


def test_a_missing_channel_is_named(folder):
    with pytest.raises(LogFormatError, match="'theta'"):
        read_log_folder(folder, angle="theta")
