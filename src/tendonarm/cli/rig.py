"""``tendonarm rig run``, ``tendonarm rig emulate`` and ``tendonarm rig header``."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import click

from tendonarm._interrupt import EXIT_INTERRUPTED, exit_interrupted
from tendonarm.errors import ParameterError

__all__ = ["rig"]


def _sigterm_interrupts() -> None:
    """SIGTERM ends the loop as Ctrl-C does: in a safe stop."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _exit(code: int) -> None:
    """Exit with ``code``; an interrupt's 130 through :func:`exit_interrupted`, so it stays 130."""
    if code == EXIT_INTERRUPTED:
        exit_interrupted(code)
    sys.exit(code)


def _prob(name: str, value: float) -> float:
    if not 0.0 <= value <= 1.0:
        raise ParameterError(f"--{name} must be a probability in [0, 1], got {value}")
    return value


@click.group("rig")
def rig() -> None:
    """Run the controller on a rig over protocol v1, or emulate a rig (docs/rig.md)."""


@rig.command("header")
@click.argument("source", metavar="PRESET_OR_TOML", required=False)
def header(source: str | None) -> None:
    """Print protocol v1 as a C header (with the arm of PRESET_OR_TOML if given)."""
    from tendonarm.rig.cheader import c_header

    params = None
    if source is not None:
        from tendonarm.config import load_system

        params = load_system(source)
    click.echo(c_header(params), nl=False)


@rig.command("emulate")
@click.argument("source", metavar="PRESET_OR_TOML", default="arm1x2")
@click.option("--bind", default="127.0.0.1:0", show_default=True, help="HOST:PORT to listen on.")
@click.option("--lockstep", is_flag=True, help="One period per command, no clock.")
@click.option(
    "--realtime",
    is_flag=True,
    help="Ask for SCHED_FIFO, CPU 0, locked memory and a 0 us CPU wake-up latency.",
)
@click.option("--drop", type=float, default=0.0, help="Probability a state is dropped.")
@click.option("--delay", type=float, default=0.0, metavar="MS", help="Delay of the states [ms].")
@click.option("--jitter", type=float, default=0.0, metavar="MS", help="+- jitter of it [ms].")
@click.option("--duplicate", type=float, default=0.0, help="Probability a state is sent twice.")
@click.option("--reorder", type=float, default=0.0, help="Probability a state is sent late.")
@click.option("--corrupt", type=float, default=0.0, help="Probability of a flipped bit.")
@click.option(
    "--blackout", default=None, metavar="S:N", help="From time S [s], drop N states in a row."
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the faults.")
@click.option(
    "--timeout",
    type=float,
    default=None,
    metavar="MS",
    help="Watchdog receive timeout [ms] (default 20; 5000 with --lockstep).",
)
@click.option(
    "--max-misses",
    type=int,
    default=20,
    show_default=True,
    help="Watchdog: periods in a row without a command.",
)
@click.option(
    "--spin",
    type=float,
    default=250.0,
    show_default=True,
    metavar="US",
    help="Busy-poll this long before and after a command is due [us]; 0: block only.",
)
@click.option(
    "--wait",
    type=float,
    default=60.0,
    show_default=True,
    help="How long to wait for the controller [s].",
)
def emulate(source, bind, lockstep, realtime, drop, delay, jitter, duplicate, reorder, corrupt,
            blackout, seed, timeout, max_misses, spin, wait) -> None:  # fmt: skip
    """Emulate the rig of PRESET_OR_TOML (the simulated plant) behind protocol v1."""
    from tendonarm.config import load_system
    from tendonarm.rig.emulator import Emulator, Faults
    from tendonarm.rig.transport import parse_address

    params = load_system(source)
    host, port = parse_address(bind)
    out = (0.0, 0)
    if blackout is not None:
        a, _, b = blackout.partition(":")
        try:
            out = (float(a), int(b))
        except ValueError:
            msg = f"--blackout must be S:N (e.g. 2.0:30), got {blackout!r}"
            raise ParameterError(msg) from None
    for name, v, unit in (("delay", delay, "ms"), ("jitter", jitter, "ms"), ("spin", spin, "us")):
        if not v >= 0:
            raise ParameterError(f"--{name} must be >= 0 {unit}, got {v}")
    faults = Faults(
        _prob("drop", drop),
        delay,
        jitter,
        _prob("duplicate", duplicate),
        _prob("reorder", reorder),
        _prob("corrupt", corrupt),
        out,
        seed,
    )
    timeout_s = (timeout if timeout is not None else (5000.0 if lockstep else 20.0)) * 1e-3
    emu = Emulator(
        params,
        (host, port),
        lockstep=lockstep,
        faults=faults,
        timeout_s=timeout_s,
        max_misses=max_misses,
        say=lambda line: click.echo(line, err=True),
        spin_us=spin,
    )
    _sigterm_interrupts()
    if realtime:
        from tendonarm.rig.timing import request_realtime

        for line in request_realtime(cpu=0):
            click.echo(f"rig emulate: {line}", err=True)
    mode = "lockstep" if lockstep else "real time"
    click.echo(f"rig emulate: {params.name} on {host}:{emu.port} ({mode})", err=True)
    sys.stderr.flush()
    code, _ = emu.serve(wait)
    _exit(code)


@rig.command("run")
@click.argument("source", metavar="PRESET_OR_TOML", default="arm1x2")
@click.option("--rig", "address", required=True, metavar="HOST:PORT", help="The rig's address.")
@click.option("--duration", type=float, default=None, help="[s] (default: the scenario's).")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder (default: ./tendonarm-out/NAME-rig).",
)
@click.option(
    "--realtime",
    is_flag=True,
    help="Ask for SCHED_FIFO, a CPU, locked memory and a 0 us CPU wake-up latency.",
)
@click.option(
    "--timeout",
    type=float,
    default=None,
    metavar="MS",
    help="Watchdog receive timeout [ms] (default 20; 5000 with a lockstep rig).",
)
@click.option(
    "--max-misses",
    type=int,
    default=20,
    show_default=True,
    help="Watchdog: periods in a row without a state.",
)
@click.option(
    "--spin",
    type=float,
    default=300.0,
    show_default=True,
    metavar="US",
    help="Busy-poll this long for the rig's answer before a blocking wait [us]; 0: block only.",
)
@click.option("--format", "fmt", type=click.Choice(["parquet", "csv"]), default="parquet")
@click.option(
    "--precision",
    type=click.Choice(["single", "double"]),
    default=None,
    help="Parquet: single (float32, default) or double (bit-exact).",
)
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@click.option("--quiet", is_flag=True, help="Only the last line.")
def run_cmd(source, address, duration, out, realtime, timeout, max_misses, spin, fmt, precision,
            no_figures, quiet) -> None:  # fmt: skip
    """Run the controller of PRESET_OR_TOML on the rig at HOST:PORT; write the folder
    `tendonarm simulate` writes, with the timing channels (rig_period, rig_exec, rig_rtt ...)."""
    from tendonarm.config import load_system
    from tendonarm.rig.loop import run
    from tendonarm.rig.protocol import HandshakeError
    from tendonarm.rig.record import save_run
    from tendonarm.rig.safety import EXIT_HANDSHAKE
    from tendonarm.rig.transport import UdpTransport

    params = load_system(source)
    if duration is not None:
        if not duration > 0:
            raise ParameterError(f"--duration must be > 0 s, got {duration}")
        params = params.replace(duration=duration)
    if not spin >= 0:
        raise ParameterError(f"--spin must be >= 0 us, got {spin}")
    out = out or Path("tendonarm-out") / f"{params.name}-rig"
    transport = UdpTransport(address, spin_us=spin)
    _sigterm_interrupts()
    try:
        res = run(
            params,
            transport,
            timeout_s=None if timeout is None else timeout * 1e-3,
            max_misses=max_misses,
            realtime=realtime,
            say=None if quiet else _say,
        )
    except HandshakeError as exc:
        click.echo(f"rig run: {exc}; nothing moved", err=True)
        sys.exit(EXIT_HANDSHAKE)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    save_run(res, params, out, fmt=fmt, precision=precision, figures=not no_figures)
    if not quiet:
        click.echo(_summary_text(res.summary) + f"; wrote {out}")
    click.echo(res.message, err=res.exit_code != 0)
    _exit(res.exit_code)


def _say(line: str) -> None:
    click.echo(line)
    sys.stdout.flush()


def _summary_text(s: dict) -> str:
    def us(name):
        return "/".join(f"{s[f'{name}_{q}_us']:.0f}" for q in ("p50", "p99", "max"))

    return (
        f"timing [us p50/p99/max]: period error {us('period_error')}, exec {us('exec_time')}, "
        f"rtt {us('rtt')}; deadline misses {s['deadline_miss_percent']:.2f} %; success rate "
        f"{s['success_rate_percent']:.1f} % (min over 100: {s['success_rate_min100_percent']:.0f}"
        f" %); states lost {s['lost']}, corrupt {s['corrupt']}, duplicated {s['duplicated']}, "
        f"out of order {s['out_of_order']}; commands clamped {s['clamped_commands']}; host: "
        f"the hypervisor stole {s['host_steal_ms']:.0f} ms of CPU ({s['host_steal_percent']:.1f}"
        f" %), the controller waited {s['run_delay_ms']:.1f} ms for a CPU"
    )
