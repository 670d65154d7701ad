"""The vocabulary page is generated from the specification and names every quantity once."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import tendonarm
from tendonarm.control.spec import TERMS, controller_spec
from tendonarm.control.vocabulary import KINDS, vocabulary, vocabulary_markdown
from tendonarm.model.params import ControllerParams, ForceParams

PAGE = Path(__file__).resolve().parents[2] / "docs" / "vocabulary.md"

# fields that are no parameter of the compiled step, with the reason
NOT_IN_THE_STEP = {
    "controller.model_error": "it perturbs the model the controller is built from",
}


def test_the_page_is_up_to_date():
    """Regenerate with ``python -m tendonarm.control.vocabulary > docs/vocabulary.md``."""
    assert PAGE.read_text(encoding="utf-8") == vocabulary_markdown()


def test_every_kernel_parameter_has_one_row_in_the_arrays_order():
    C = controller_spec(tendonarm.make("arm2x6")).arrays
    params = [r.kernel.removeprefix("C.") for r in vocabulary() if r.kind == "parameter"]
    assert params == [t.kernel for t in TERMS]
    assert params == list(C._fields[: len(params)])  # the numbers come first, then the bank
    kernels = [r.kernel for r in vocabulary()]
    assert len(kernels) == len(set(kernels))
    # every index field of the arrays is named: roles, channels (memory slots are internal)
    named = {k.removeprefix("C.") for k in kernels}
    assert {f for f in C._fields if f.startswith(("i_", "o_"))} <= named
    assert {r.kind for r in vocabulary()} == set(KINDS)


def test_every_controller_and_force_field_is_in_the_vocabulary():
    text = " ".join(r.field for r in vocabulary())
    for cls, prefix in ((ControllerParams, "controller"), (ForceParams, "force")):
        for f in dataclasses.fields(cls):
            key = f"{prefix}.{f.name}"
            assert re.search(rf"{re.escape(key)}\b", text) or key in NOT_IN_THE_STEP, key


def test_rows_read_their_values_from_the_fields_they_name():
    """A direct row's value is its field's: change the field, the kernel's number follows."""
    p = tendonarm.make("arm2x6")
    q = p.with_changes(**{"force.threshold": 1.5, "controller.estimator_P0": 7.0})
    a, b = controller_spec(p).arrays, controller_spec(q).arrays
    assert (a.F_thr, b.F_thr) == (1.0, 1.5)
    assert (a.est_P0, b.est_P0) == (1.0, 7.0)
    assert b.est_P_reset / b.est_P0 == a.est_P_reset / a.est_P0  # derived from it
