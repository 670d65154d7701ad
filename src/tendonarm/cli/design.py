"""``tendonarm design``: print the running controller's specification and the thesis's filters."""

from __future__ import annotations

import json

import click


@click.command("design")
@click.argument("source", metavar="[PRESET_OR_TOML]", default="arm2x6", required=False)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print JSON: the design quantities, 'controller' (the running filters, layouts and "
    "channels) and 'thesis' (the thesis's set-up filters).",
)
@click.option(
    "--exact-motor-kd",
    is_flag=True,
    help="Motor Kd of the exact triple-pole placement (3 mTC^2 J/mcut - D) instead of the "
    "thesis's.",
)
def design(source: str, as_json: bool, exact_motor_kd: bool) -> None:
    """Print Mn, H, J_a^T, pinv, Hd, medisj, gains and the filters of a preset or TOML file.

    First the design quantities, then the running controller's filter roles
    (with their cut-offs, orders and origin in the thesis), its memory and
    log layout, and last, labelled as such, every filter of the thesis's
    set-up code with what runs it. For the default preset arm2x6 the design
    quantities and the thesis's filters are the thesis's Appendix B set-up
    (compare with tests/data/reference/seed_setup.json).
    """
    from tendonarm.config import load_system
    from tendonarm.control.design import design_controller
    from tendonarm.control.spec import controller_spec
    from tendonarm.control.thesis import thesis_filters

    params = load_system(source)  # ParameterError (one line, exit 2) for a bad name or file
    spec = controller_spec(params, design_controller(params, exact_motor_kd=exact_motor_kd))
    thesis = thesis_filters(params, spec.design)
    if as_json:
        out = {**spec.design.to_dict(), "controller": spec.to_dict(), "thesis": thesis.to_dict()}
        click.echo(json.dumps(out, indent=2, allow_nan=False))
    else:
        lines = [spec.design.to_table(), "", *spec.to_table(), "", *thesis.to_table()]
        click.echo("\n".join(lines))
