"""Messages that name parameters: spelled as Python names them, or as a caller's flags."""

from __future__ import annotations

import pytest

from tendonarm.errors import TendonarmError
from tendonarm.ident.diagnostics.verdict import VerdictCode, judge
from tendonarm.ident.options import OptionError, python_spelling, render
from tendonarm.ident.pipeline import check_options


def _flags(name, value):
    flag = "--" + name.replace("_", "-")
    return flag if value in (None, "True") else f"{flag} {value}"


def test_a_template_is_spelled_by_its_caller():
    template = "{offset=True} or {model=kv}, not {detect_changes} with {svf_cut=0.5}"
    assert render(template) == 'offset=True or model="kv", not detect_changes with svf_cut=0.5'
    assert (
        render(template, _flags)
        == "--offset or --model kv, not --detect-changes with --svf-cut 0.5"
    )
    assert python_spelling("windup", "none") == 'windup="none"'


@pytest.mark.parametrize(
    ("options", "python", "cli"),
    [
        ({"method": "ls", "Tf": 1.0}, "Tf applies to the recursive", "--Tf applies"),
        ({"method": "rls", "svf_cut": 10.0}, 'svf_cut does not apply to method="rls"',
         "--svf-cut does not apply to --method rls"),
        ({"model": "kv", "online": "two-stage"}, 'online applies to model="hc"',
         "--online applies to --model hc"),
        ({"contact": "all", "contact_threshold": 0.1},
         'contact_threshold applies to contact="auto", not contact="all"',
         "--contact-threshold applies to --contact auto, not --contact all"),
    ],
)  # fmt: skip
def test_check_options_names_the_parameters(options, python, cli):
    with pytest.raises(OptionError) as err:
        check_options(**options)
    assert isinstance(err.value, TendonarmError)
    assert python in str(err.value)
    assert cli in err.value.render(_flags)


def test_a_poor_verdict_has_codes_and_advice_in_either_spelling():
    v = judge("hc", 50.0, ill_posed="k and n are not separable", other=("kv", 90.0, 0.1), rms=1.0)
    assert v.code is VerdictCode.ILL_POSED and not v.good
    assert v.codes == (VerdictCode.ILL_POSED, VerdictCode.LOW_FIT, VerdictCode.OTHER_MODEL_BETTER)
    assert len(v.reasons) == 3 and v.text == f"poor: {v.reasons[0]}"
    assert 'fit model="kv"' in v.warning and "fit --model kv" in v.warning_in(_flags)
    good = judge("kv", 95.0)
    assert good.good and good.code is VerdictCode.GOOD and good.warning is None
    with pytest.raises(AttributeError):
        good.code = VerdictCode.LOW_FIT  # frozen


def test_a_log_too_short_for_the_svf_names_svf_cut_as_each_caller_spells_it(tmp_path):
    """60 samples at 1 kHz never let the state-variable filter settle: a log error that names
    ``svf_cut`` to Python callers and ``--svf-cut`` on the command line."""
    import subprocess
    import sys

    import numpy as np

    from tendonarm.errors import LogFormatError
    from tendonarm.ident import fit_least_squares
    from tendonarm.ident.options import LogOptionError

    t = np.arange(60) * 1e-3
    q = 0.1 * np.sin(2 * np.pi * 3 * t)
    with pytest.raises(LogOptionError) as info:
        fit_least_squares(t, q, 3.0 * q, svf_cut=5.0)
    assert isinstance(info.value, LogFormatError)
    assert str(info.value).endswith("a larger svf_cut")
    log = tmp_path / "short.csv"
    log.write_text("t,q,tau\n" + "".join(f"{a},{b},{3 * b}\n" for a, b in zip(t, q, strict=True)))
    proc = subprocess.run(
        [sys.executable, "-m", "tendonarm", "identify", str(log), "--contact", "all",
         "--time", "t", "--angle", "q", "--torque", "tau", "--svf-cut", "5"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].endswith("a larger --svf-cut"), proc.stderr
