"""``tendonarm design``: print the controller's derived quantities."""

from __future__ import annotations

import json

import click


@click.command("design")
@click.argument("source", metavar="[PRESET_OR_TOML]", default="arm2x6", required=False)
@click.option("--json", "as_json", is_flag=True, help="Print the design as JSON (to_dict).")
@click.option(
    "--exact-motor-kd",
    is_flag=True,
    help="Motor Kd of the exact triple-pole placement (3 mTC^2 J/mcut - D), not the thesis's.",
)
def design(source: str, as_json: bool, exact_motor_kd: bool) -> None:
    """Print Mn, H, J_a^T, pinv, Hd, medisj, gains and Tustin filters of a preset or TOML file.

    For the default preset arm2x6 the numbers are the thesis's Appendix B set-up
    (compare with tests/data/reference/seed_setup.json).
    """
    from tendonarm.config import load_system
    from tendonarm.control.design import design_controller

    params = load_system(source)  # ParameterError (one line, exit 2) for a bad name or file
    result = design_controller(params, exact_motor_kd=exact_motor_kd)
    if as_json:
        click.echo(json.dumps(result.to_dict(), indent=2, allow_nan=False))
    else:
        click.echo(result.to_table())
