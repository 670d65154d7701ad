"""Fixtures shared across the test folders.

``seed_setup`` is tests/data/reference/seed_setup.json: the set-up part of the
thesis's Appendix B (seed_setup.m beside it) run in GNU Octave, the reference
the design is pinned to (tests/data/reference/README.md says how it was made).
It is part of the repository, so these tests run in any clone.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
REFERENCE_DIR = Path(__file__).resolve().parent / "data" / "reference"
SEED_JSON = REFERENCE_DIR / "seed_setup.json"

# seed_setup.json key -> (design to_dict / --json key, filter sub-key) for every quantity
# both hold
SEED_SHARED_KEYS = {
    **{k: (k, None) for k in (
        "Mn", "H", "JaT", "pinvJaT", "Hd", "medisj", "fmax", "motor_Kp", "motor_Kd",
        "motor_cut", "joint_Kp", "joint_Kd", "joint_cut",
    )},
    "dob_num": ("dob", "num"), "dob_den": ("dob", "den"),
    "rfob_num": ("rfob", "num"), "rfob_den": ("rfob", "den"),
    "qref_num": ("qref", "num"), "qref_den": ("qref", "den"),
    "motor1_num": ("motor_model", "num"), "motor1_den": ("motor_model", "den"),
}  # fmt: skip


@pytest.fixture(scope="session")
def seed_setup() -> dict:
    """The thesis's set-up quantities from tests/data/reference/seed_setup.json."""
    return json.loads(SEED_JSON.read_text())


@pytest.fixture(scope="session")
def assert_matches_seed(seed_setup):
    """A check of a design dict against the thesis's Octave output on every quantity both hold.

    1e-9 relative; entries that are 0 or round-off sized in the reference (H
    zeros, Hd[1] = 0.004488 from a cancellation of ~1000-sized terms) get an
    absolute slack of 1e-12 of the vector's largest entry.
    """

    def check(got: dict) -> None:
        assert set(SEED_SHARED_KEYS) <= set(seed_setup)
        for key, (name, sub) in SEED_SHARED_KEYS.items():
            value = got[name] if sub is None else got["filters"][name][sub]
            value = np.asarray(value, dtype=float)
            ref = np.asarray(seed_setup[key], dtype=float)
            assert value.shape == ref.shape, key
            np.testing.assert_allclose(
                value, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max(), err_msg=key
            )

    return check


@pytest.fixture(scope="session")
def issue21_toml():
    """``write(path, duration) -> path``: issue #21's arm1x2 run as a simulate TOML (Ke 8,
    De 2.5 at q_c 0.2 rad, a 0.4 rad / 4 s sine, on-line estimation from (0, 0))."""

    def write(path, duration: float):
        path.write_text(
            f'preset = "arm1x2"\nname = "issue"\nduration = {duration}\n'
            "[environment]\nKe = 8.0\nDe = 2.5\n"
            '[reference]\nkind = "sine"\namplitude = [0.4]\nperiod = 4.0\n'
            '[controller]\nenv_compensation = "online"\n'
        )
        return path

    return write
