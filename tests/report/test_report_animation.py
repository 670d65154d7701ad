"""The report's arm animation (tendonarm.report.animation): the fragment, its size, its data,
and, in headless Chromium, that play advances the frames and moves the arm."""

from __future__ import annotations

import importlib.util
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import tendonarm
from tendonarm.experiments._common import ArmMotion, ExperimentResult
from tendonarm.report import default_meta, write_report
from tendonarm.report.animation import MAX_BYTES, animation_html

ROOT = Path(__file__).resolve().parents[2]


def _motion(n_frames: int = 200) -> ArmMotion:
    p = tendonarm.make("arm2x6")
    t = np.arange(n_frames) / 25.0
    q = np.column_stack((-1.57 + 0.6 * np.sin(t), 0.17 + 0.5 * np.sin(0.5 * t)))
    f = 27.0 + 20.0 * np.sin(np.outer(t, np.arange(1, 7)))
    return ArmMotion(
        title="a test arm",
        t=t,
        q=q,
        length=tuple(p.arm.length),
        Jj=p.Jj,
        tension=f,
        f_max=54.5,
        force=np.clip(np.sin(t), 0.0, None),
        surface=(0.2, -0.4, -1.0, 0.0),
    )


def _data(fragment: str) -> dict:
    m = re.search(r'<script type="application/json" class="motion">(.*?)</script>', fragment)
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_fragment_holds_the_frames_and_the_controls():
    m = _motion()
    frag = animation_html("anim_x", m)
    assert len(frag.encode()) <= MAX_BYTES
    assert frag.count('class="link"') == 2 and frag.count('class="tendon"') == 6
    assert frag.count('class="joint"') == 3 and 'class="force"' in frag
    assert '<button type="button">play</button>' in frag and 'type="range"' in frag
    assert 'max="199"' in frag
    d = _data(frag)
    assert len(d["t"]) == 200 and np.shape(d["q"]) == (200, 2) and np.shape(d["f"]) == (200, 6)
    np.testing.assert_allclose(d["q"], m.q, atol=5e-5)
    # every tendon runs along the links up to the last joint it spans, on the side it pulls
    Jj = np.asarray(m.Jj)
    for i, route in enumerate(d["routes"]):
        last = max(j for j in range(2) if Jj[i, j] != 0.0)
        assert {pt[0] for pt in route} == set(range(last + 1))
        assert all(math.copysign(1.0, pt[2]) == math.copysign(1.0, Jj[i, last]) for pt in route)


def test_fragment_above_the_size_limit_is_refused():
    with pytest.raises(ValueError, match="fewer frames"):
        animation_html("anim_x", _motion(6000))


class _Animated(ExperimentResult):
    id = "A1"
    title = "animated"
    thesis_ref = "nowhere"

    def to_dict(self):
        return {}

    def figures(self):
        return {}

    def tables(self):
        return {}

    def summary(self):
        return "an arm that moves"

    def animations(self):
        return {"anim_a1": _motion()}


@pytest.mark.skipif(
    shutil.which("chromium") is None and shutil.which("chromium-browser") is None,
    reason="no chromium installed (Debian package 'chromium')",
)
def test_animation_plays_in_headless_chromium(tmp_path):
    spec = importlib.util.spec_from_file_location(
        "check_report_chromium", ROOT / "scripts" / "check_report_chromium.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    page = write_report(tmp_path, [_Animated()], default_meta(quick=True, rng=0, wall_time_s={}))
    (state,) = mod.check_animations(page, mod.find_chromium())
    before, after = state["before"], state["after"]
    assert before["frame"] == 0 and before["button"] == "play"
    # a second at 25 frames per second: about 25 frames on, the arm elsewhere
    assert 20 <= after["frame"] <= 30 and after["button"] == "pause"
    assert math.hypot(after["x"] - before["x"], after["y"] - before["y"]) > 0.01
    m = _motion()
    k = after["frame"]
    L1, L2 = m.length
    q1, q2 = m.q[k]
    x = L1 * math.cos(q1) + L2 * math.cos(q1 + q2)
    assert after["x"] == pytest.approx(x, abs=1e-3)  # the frame it shows is the data's
    assert after["label"].startswith(f"t = {m.t[k]:.2f} s")
