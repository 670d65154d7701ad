"""Overriding parameters: one function, one rule, whichever path a change comes by."""

from __future__ import annotations

import pytest

import tendonarm
from tendonarm.config import system_from_dict
from tendonarm.errors import ParameterError
from tendonarm.model.params import SpringParams, apply_changes


def _three_ways(base_name: str, section: str, fields: dict):
    """The same change by with_changes, by replace with a dict, and by a TOML scenario."""
    base = tendonarm.make(base_name)
    dotted = base.with_changes(**{f"{section}.{k}": v for k, v in fields.items()})
    nested = base.replace(**{section.split(".")[0]: _nest(section.split(".")[1:], fields)})
    toml = system_from_dict({"preset": base_name, **_nest(section.split("."), fields)})
    return dotted, nested, toml


def _nest(path, fields):
    out = dict(fields)
    for head in reversed(path):
        out = {head: out}
    return out


@pytest.mark.parametrize("section", ["plant_spring", "controller.spring"])
def test_a3_follows_a1_by_every_path(section):
    for p in _three_ways("arm1x2", section, {"a1": (6.0, 6.5)}):
        spring = p.plant_spring if section == "plant_spring" else p.controller.spring
        assert spring.a3 == (-6.0, -6.5)
    for p in _three_ways("arm1x2", section, {"a1": (6.0, 6.5), "a3": (-5.0, -5.0)}):
        spring = p.plant_spring if section == "plant_spring" else p.controller.spring
        assert spring.a3 == (-5.0, -5.0)


def test_an_a3_of_its_own_stays_when_a1_changes():
    base = tendonarm.make("arm1x2", **{"plant_spring.a3": (-4.0, -4.5)})
    for p in (
        base.with_changes(**{"plant_spring.a1": (6.0, 6.5)}),
        base.replace(plant_spring={"a1": (6.0, 6.5)}),
        apply_changes(base, {"plant_spring": {"a1": (6.0, 6.5)}}),
    ):
        assert p.plant_spring.a3 == (-4.0, -4.5)
    # a3 close to, but not exactly, -a1 was set on its own: it stays too
    s = SpringParams(a1=(5.0,), a2=(187.0,), a3=(-5.0 + 1e-12,))
    assert apply_changes(s, {"a1": (6.0,)}).a3 == (-5.0 + 1e-12,)


def test_a_whole_section_replaces_and_errors_name_the_key():
    base = tendonarm.make("arm1x2")
    spring = SpringParams(a1=(1.0, 2.0), a2=(100.0, 100.0), a3=(-0.5, -0.5))
    assert base.replace(plant_spring=spring).plant_spring is spring
    with pytest.raises(ParameterError, match=r"'controller.spring.a2' must be a list"):
        system_from_dict({"preset": "arm1x2", "controller": {"spring": {"a2": 3}}})
    with pytest.raises(ParameterError, match=r"^controller\.spring\.a2 has 2 .*\.a1 has 3"):
        system_from_dict({"preset": "arm1x2", "controller": {"spring": {"a1": [1.0, 2, 3]}}})
    with pytest.raises(ParameterError, match=r"SpringParams\.a2 has 2 .* SpringParams\.a1 has 3"):
        base.with_changes(**{"controller.spring.a1": (1.0, 2.0, 3.0)})
