"""The README's Python example of identification runs and says what it prints."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _example(name: str) -> str:
    text = README.read_text(encoding="utf-8")
    match = re.search(rf"<!-- example: {name} -->\n```python\n(.*?)```", text, re.S)
    assert match, f"README.md has no '<!-- example: {name} -->' python block"
    return match.group(1)


def test_the_identification_example_runs_and_recovers_the_contact():
    code = _example("identify")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md:identify", "exec"), {})
    lines = out.getvalue().splitlines()
    # the numbers the README's comment states, from the seeded log (truth k = 60, n = 1.5)
    k, n = (float(v) for v in re.match(r"k = ([\d.]+) Nm/rad\^n, n = ([\d.]+)", lines[0]).groups())
    assert abs(k - 60.0) < 0.05 * 60.0 and abs(n - 1.5) < 0.05 * 1.5, lines[0]
    assert lines[0] == "k = 60.2 Nm/rad^n, n = 1.50", "the README's comment is stale"
    assert lines[1].startswith("good "), lines[1]
