"""The ``tendonarm`` command line.

Each sub-command lives in its own module and is imported only when used, so
``tendonarm presets`` starts in a fraction of a second. Every user-facing
error (:class:`~tendonarm.errors.TendonarmError`) becomes one line on stderr
and exit code 2, never a traceback.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

import click

from tendonarm._version import __version__
from tendonarm.errors import NumericalError, TendonarmError

# name -> (module, attribute, one-line help)
_COMMANDS: dict[str, tuple[str, str, str]] = {
    "presets": ("tendonarm.cli.simulate", "presets", "List the named presets."),
    "simulate": (
        "tendonarm.cli.simulate",
        "simulate",
        "Simulate a preset or a TOML scenario; write its log and figures.",
    ),
    "design": (
        "tendonarm.cli.design",
        "design",
        "Print a scenario's controller design: gains, filters, log layout.",
    ),
    "sweep": (
        "tendonarm.cli.sweep",
        "sweep",
        "Run a scenario over a grid of parameters and seeds on dask (the sweep extra).",
    ),
    "identify": (
        "tendonarm.cli.identify",
        "identify",
        "Identify a contact model (Kelvin-Voigt or Hunt-Crossley) from a log.",
    ),
    "reproduce": (
        "tendonarm.cli.reproduce",
        "reproduce",
        "Run the thesis's experiments in simulation; write an HTML report.",
    ),
    "bench": (
        "tendonarm.cli.bench",
        "bench",
        "Measure tendonarm's speed on this machine against baselines.",
    ),
    "rig": ("tendonarm.cli.rig", "rig", "Run the controller on a rig, or emulate one."),
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name in _COMMANDS if self._available(name)]

    @staticmethod
    def _available(name: str) -> bool:
        module = _COMMANDS[name][0]
        return importlib.util.find_spec(module) is not None

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in _COMMANDS or not self._available(name):
            return None
        module, attr, _ = _COMMANDS[name]
        return getattr(importlib.import_module(module), attr)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, _COMMANDS[name][2]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="tendonarm")
def cli() -> None:
    """Simulate, control and identify tendon-driven arms with non-linear springs."""


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script: user errors exit 2 with one line."""
    from tendonarm._interrupt import exit_interrupted, unraisable_hook

    sys.unraisablehook = unraisable_hook  # a Ctrl-C Python had to drop still interrupts
    try:
        cli.main(args=argv, prog_name="tendonarm", standalone_mode=False)
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo("interrupted; no partial output was written", err=True)
        exit_interrupted()
    except click.ClickException as exc:
        exc.show()
        sys.exit(2 if exc.exit_code == 2 or isinstance(exc, click.UsageError) else exc.exit_code)
    except TendonarmError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except NumericalError as exc:
        click.echo(f"numerical error: {exc}", err=True)
        sys.exit(3)
    except OSError as exc:
        click.echo(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), err=True)
        sys.exit(2)
    sys.exit(0)
