"""The curated public API: every advertised name resolves."""

import pytest

import tendonarm


def test_every_public_name_resolves():
    for name in tendonarm.__all__:
        assert getattr(tendonarm, name) is not None, name


def test_presets_are_registered_and_valid():
    names = {spec.name for spec in tendonarm.list_presets()}
    assert {"arm2x6", "arm1x2"} <= names
    for name in names:
        p = tendonarm.make(name)
        assert p.name == name
        assert p.Jj_array.shape == (p.n_tendons, p.n_joints)


def test_force_params_at_the_top_level():
    from tendonarm.model.params import ForceParams

    assert tendonarm.ForceParams is ForceParams and "ForceParams" in tendonarm.__all__
    # what a scenario's [force] table builds, and what replace() takes from Python
    p = tendonarm.make("arm2x6", **{"force.threshold": 1.5})
    assert p.force == tendonarm.ForceParams(threshold=1.5)
    assert tendonarm.make("arm2x6").replace(force=tendonarm.ForceParams(threshold=1.5)) == p


def test_one_load_verb_per_kind_and_the_old_names_warn(tmp_path):
    from tendonarm.config import load_system
    from tendonarm.io.logs import read_log
    from tendonarm.sim.logged import load

    assert tendonarm.load_scenario is load_system
    assert tendonarm.load_result is load and tendonarm.load_log is read_log
    for old, new in (("load", "load_result"), ("load_system", "load_scenario"),
                     ("read_log", "load_log")):  # fmt: skip
        assert old not in tendonarm.__all__ and new in tendonarm.__all__
        with pytest.warns(DeprecationWarning, match=f"tendonarm.{old} is deprecated; use "
                          f"tendonarm.{new}"):  # fmt: skip
            assert getattr(tendonarm, old) is getattr(tendonarm, new)
    assert tendonarm.load_scenario("arm1x2") == tendonarm.make("arm1x2")
    csv = tmp_path / "log.csv"
    csv.write_text(
        "time,theta,tau_ext\n"
        + "".join(f"{k * 1e-3},{k * 1e-4},{0.1 + k * 1e-3}\n" for k in range(50))
    )
    assert tendonarm.load_log(csv).t.size == 50


def test_register_refuses_a_taken_name_unless_replace():
    def mine():
        """A test preset: arm1x2 under another name."""
        return tendonarm.make("arm1x2").replace(name="test_register_mine")

    with pytest.raises(tendonarm.ParameterError, match="'arm1x2' is already registered"):
        tendonarm.register("arm1x2", mine)
    assert tendonarm.make("arm1x2").name == "arm1x2"  # unchanged
    tendonarm.register("test_register_mine", mine)
    with pytest.raises(tendonarm.ParameterError, match="replace=True"):
        tendonarm.register("test_register_mine", mine)

    def stiffer():
        """The same, stiffer."""
        return mine().with_changes(**{"environment.Ke": 50.0})

    tendonarm.register("test_register_mine", stiffer, replace=True)
    assert tendonarm.make("test_register_mine").environment.Ke == 50.0
