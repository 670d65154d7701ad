"""Lockstep over protocol v1 with a real emulator process equals ``simulate`` (to 1e-9)."""

from __future__ import annotations

import numpy as np
import pytest
from _rig import ROOT

from tendonarm.config import load_system
from tendonarm.rig import UdpTransport, run
from tendonarm.sim import simulate

#: the plant channels the rig's states carry (the rest is not measured on a rig)
_MEASURED = ("q_meas", "theta_m_meas", "tau_ext_meas", "F_n_meas", "tau_m", "f")


def _compare(p, res) -> float:
    """Largest relative difference over the measured and every controller channel."""
    ref = simulate(p)
    n_p = res.plog.shape[1]
    nc = res.clog.shape[1] - 5
    worst = 0.0
    for i, name in enumerate(ref.channels[:n_p]):
        if name.rpartition("_")[0] in _MEASURED or name in _MEASURED:
            a, b = res.plog[:, i], ref.data[:, i]
            worst = max(worst, np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))
    c_ref = ref.data[:, n_p : n_p + nc]
    scale = np.maximum(1.0, np.abs(c_ref).max(axis=0))
    worst = max(worst, float(np.max(np.abs(res.clog[:, :nc] - c_ref) / scale)))
    return worst, ref


_ONLINE = 'preset = "arm1x2"\nduration = 10.0\n[controller]\nenv_compensation = "online"\n'


@pytest.mark.parametrize(
    "text",
    [_ONLINE, open(f"{ROOT}/examples/press_object.toml", encoding="utf-8").read()],
    ids=["arm1x2-online-10s", "arm2x6-press-object"],
)
def test_lockstep_equals_simulate(emulator, tmp_path, text):
    toml = tmp_path / "s.toml"
    toml.write_text(text)
    p = load_system(str(toml))
    emu = emulator(str(toml), "--lockstep")
    res = run(p, UdpTransport(emu.address))
    code, err = emu.finish()
    assert res.exit_code == 0, res.message
    assert res.periods == p.n_steps
    assert code == 0 and "stop flag" in err.splitlines()[-1]
    worst, ref = _compare(p, res)
    print(f"lockstep {p.name}: largest relative difference {worst:.3g}")
    assert worst <= 1e-9
    if p.controller.env_compensation == "online":  # the on-line estimate ran
        assert ref["rls_updating"].sum() > 100
    else:  # the arm pressed the object
        assert abs(np.mean(ref.window(6.0, 8.0)["F_n"]) - 2.0) < 0.05
    assert res.summary["lost"] == 0 and res.summary["corrupt"] == 0
    assert res.summary["host_steal_ms"] >= 0.0 and res.summary["run_delay_ms"] >= 0.0
    if p.controller.env_compensation == "online":
        _identify_matches_simulate(res, p, tmp_path)


def _identify_matches_simulate(res, p, tmp_path):
    """The rig run's folder loads and ``tendonarm identify`` gives simulate's numbers on it."""
    import json

    from click.testing import CliRunner

    import tendonarm
    from tendonarm.cli import cli
    from tendonarm.rig.record import save_run
    from tendonarm.sim.stream import simulate_to

    save_run(res, p, tmp_path / "rig", precision="double", figures=False)
    simulate_to(p, tmp_path / "sim", precision="double", figures=False)
    logged = tendonarm.load_result(tmp_path / "rig")
    assert logged["rig_fresh"].sum() == p.n_steps
    out = []
    for d in ("rig", "sim"):
        r = CliRunner().invoke(cli, ["identify", str(tmp_path / d), "--json"])
        assert r.exit_code == 0, r.output
        out.append(json.loads(r.stdout))
    assert out[0]["Ke"] == out[1]["Ke"] and out[0]["De"] == out[1]["De"]
