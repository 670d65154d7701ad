"""The top-level `tendonarm --help`: every command with a one-line help that is true."""

import subprocess
import sys

from click.testing import CliRunner

from tendonarm.cli import _COMMANDS, cli

# words of each one-line help that the command's own --help must bear out
CLAIMS = {
    "presets": ["presets"],
    "simulate": ["preset or a TOML scenario", "log.parquet", "figures"],
    "design": ["gains", "filters", "log layout"],
    "sweep": ["grid of parameters and seeds", "dask", 'pip install "tendonarm[sweep]"'],
    "identify": ["Kelvin-Voigt", "Hunt-Crossley", "CSV file", "output folder"],
    "reproduce": ["thesis's experiments", "report.html"],
    "bench": ["baselines", "speed-up"],
}


def _help(*args: str) -> str:
    result = CliRunner().invoke(cli, [*args, "--help"], terminal_width=1000)
    assert result.exit_code == 0, result.output
    return " ".join(result.output.split())


def test_each_command_has_a_one_line_help_its_own_help_bears_out():
    proc = subprocess.run(  # the real command line once, as a user types it
        [sys.executable, "-m", "tendonarm", "--help"], capture_output=True, text=True, check=True
    )
    top = " ".join(proc.stdout.split())
    assert "Identify Ke and De from a CSV log" not in top
    assert set(CLAIMS) <= set(_COMMANDS)
    for name, claims in CLAIMS.items():
        line = _COMMANDS[name][2]
        assert f"{name} {line}" in top, name
        assert len(line) <= 80 and line.endswith("."), name
        own = _help(name)
        for claim in claims:
            assert claim in own, (name, claim)
