"""``tendonarm.rig.run``: the controller on a rig, one period per deadline, safe stops included.

One thread, ros2_control's order: at each absolute deadline (``t0 + k T``,
:class:`~tendonarm.rig.timing.Ticker`) the controller steps on the newest
state, the command is clamped and sent, and the transport waits (until
shortly before the next deadline) for the rig's answering state, which the
next period uses. A period without a new state holds the last command (it is
counted, never replayed); a loop that wakes after the next deadline skips the
periods it missed. The garbage collector is off inside the loop, and every
buffer is allocated before it.

Any way out of the loop but the end is a safe stop
(:mod:`tendonarm.rig.safety`): zero torque with the stop flag, the log
closed so that it loads, one line, a distinct exit code.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field

import numpy as np

from tendonarm.control.controller import Controller, Measurement
from tendonarm.rig import protocol as pr
from tendonarm.rig.safety import (
    EXIT_FAULT,
    EXIT_INTERRUPT,
    EXIT_RIG_STOP,
    SafeStop,
    SuccessRate,
    Watchdog,
    clamp_command,
)
from tendonarm.rig.timing import (
    TIMING_CHANNELS,
    HostTime,
    Ticker,
    request_realtime,
    timing_summary,
)
from tendonarm.rig.transport import Command, RigState, Transport

__all__ = ["RigRun", "run"]

#: plant channels a rig's state fills: (log channel, state field); the true-value channels
#: of simulate's log hold the same readings, the others (dq, h, Ke ...) are NaN
_FROM_STATE = (("q_meas", "q"), ("q", "q"), ("theta_m_meas", "theta_m"), ("theta_m", "theta_m"),
               ("tau_ext_meas", "tau_ext"), ("tau_ext", "tau_ext"), ("f", "f"))  # fmt: skip


@dataclass(frozen=True, eq=False)
class RigRun:
    """What :func:`run` did.

    Attributes
    ----------
    exit_code : int
        0, or the safe stop's code (:data:`~tendonarm.rig.safety.EXIT_CODES`).
    message : str
        One line: the end of the run or what stopped it, when, the last success rate.
    periods : int
        Periods logged.
    summary : dict
        :func:`~tendonarm.rig.timing.timing_summary`, the link's counters and what the
        machine took from the loop (:class:`~tendonarm.rig.timing.HostTime`).
    plog : ndarray, shape (periods, n_plant_channels)
        Plant channels as simulate logs them, from the rig's states.
    clog : ndarray, shape (periods, n_controller_channels + 5)
        The controller's channels, then :data:`~tendonarm.rig.timing.TIMING_CHANNELS`.
    rig : ArmInfo
        What the rig stated at the handshake.
    realtime : list of str
        What the OS granted (empty without ``realtime``).
    """

    exit_code: int
    message: str
    periods: int
    summary: dict
    plog: np.ndarray
    clog: np.ndarray
    rig: pr.ArmInfo
    realtime: list = field(default_factory=list)


class _Loop:
    """The buffers and counters of one run (made before the first period)."""

    def __init__(self, params, transport, watchdog, lockstep):
        from tendonarm.sim.simulator import plant_channels

        self.p, self.tr, self.wd, self.lockstep = params, transport, watchdog, lockstep
        self.ctrl = Controller(params)
        N, M = params.n_joints, params.n_tendons
        warm = Controller(params)  # the first step's compile or cache load, before the rig
        q0 = np.asarray(params.arm.q0, dtype=float)
        warm.step(Measurement(0.0, q0, np.zeros(M), np.zeros(N), np.zeros(M), 0.0))
        N, M, n = params.n_joints, params.n_tendons, params.n_steps
        self.state = RigState.zeros(N, M)
        self.cmd = Command(np.zeros(M))
        self.tau_limit = float(params.motor.torque_limit)
        p_ch = [c for c, _ in plant_channels(params)]
        self.nc = len(self.ctrl.spec.channels)
        self.plog = np.full((n, len(p_ch)), np.nan)
        self.clog = np.zeros((n, self.nc + len(TIMING_CHANNELS)))
        self.hold = np.full(n, np.nan)  # the rig's own share of each round trip [s]
        size = {"q": N, "tau_ext": N, "theta_m": M, "f": M}
        self.cols = [
            (np.array([p_ch.index(f"{c}_{i + 1}") for i in range(size[s])]), s)
            for c, s in _FROM_STATE
        ]
        self.col_tau = np.array([p_ch.index(f"tau_m_{i + 1}") for i in range(M)])
        self.col_fn = [p_ch.index("F_n"), p_ch.index("F_n_meas")]
        self.rate = SuccessRate(100)
        self.n_clamped = 0
        self.clamp_excess = 0.0
        self.k = 0
        self.rows = 0

    def log_state(self, k: int) -> None:
        """Period ``k``'s plant row from the newest state (the one period ``k`` steps on)."""
        s, row = self.state, self.plog[k]
        for cols, name in self.cols:
            row[cols] = getattr(s, name)
        row[self.col_fn] = s.F_n

    def log_command(self, k: int) -> None:
        """Period ``k``'s command and controller row; row ``k`` is then complete."""
        self.plog[k, self.col_tau] = self.cmd.tau_m
        self.clog[k, : self.nc] = self.ctrl.log_row
        self.rows = k + 1

    def control(self, k: int, fresh: bool) -> None:
        """The period's command from the newest state (or the last one held)."""
        s = self.state
        if s.status & pr.RIG_SAFE_STOP:
            raise SafeStop("the rig reported a safe stop (its state's status)", EXIT_RIG_STOP)
        if not fresh:
            self.cmd.status = pr.CTRL_RUNNING | pr.CTRL_HELD
            return
        m = Measurement(k * self.p.controller.T, s.q, s.theta_m, s.tau_ext, s.f, s.F_n)
        u = self.ctrl.step(m)
        n, excess = clamp_command(u, self.tau_limit, self.cmd.tau_m)
        self.cmd.status = pr.CTRL_RUNNING | (pr.CTRL_CLAMPED if n else 0)
        if n:
            self.n_clamped += 1
            self.clamp_excess = max(self.clamp_excess, excess)


def _periods(lp: _Loop, ticker: Ticker | None) -> None:
    """The loop itself: every period until the duration, or a safe stop.

    Between the deadline and the command only the controller's step runs;
    the period's log row is written after the exchange (the plant's part
    from the state the period steps on, logged when it came)."""
    n, T_ns = lp.p.n_steps, round(lp.p.controller.T * 1e9)
    clock = time.monotonic_ns
    timeout = lp.wd.timeout_ns
    fresh = True
    prev = clock()
    k = 0
    lp.log_state(0)
    while k < n:
        late = 0.0
        if ticker is not None:
            due = ticker.deadline(k)
            start = ticker.wait(due)
            behind = (start - due) // T_ns
            if behind >= 1:  # woke after the next deadline: skip the missed periods
                for j in range(k, min(n, k + int(behind))):
                    lp.log_state(j)
                    lp.log_command(j)
                    lp.clog[j, lp.nc :] = (np.nan, 0.0, np.nan, 1.0, 0.0)
                    lp.rate.add(False)
                k += int(behind)
                if k >= n:
                    break
                lp.log_state(k)
                late = 1.0
        else:
            start = clock()
        lp.control(k, fresh)
        sent = clock()
        end = start + timeout if ticker is None else ticker.deadline(k + 1) - ticker.spin_ns
        got = lp.tr.exchange(lp.cmd, lp.state, end)
        now = clock()
        lp.log_command(k)
        if k + 1 < n:
            lp.log_state(k + 1)
        if sent - start > T_ns // 2 and ticker is not None:
            late = 1.0
        rtt = lp.state.rtt_ns * 1e-9 if got and lp.state.rtt_ns else np.nan
        lp.hold[k] = lp.state.hold_ns * 1e-9 if got and lp.state.rtt_ns else np.nan
        lp.clog[k, lp.nc :] = ((start - prev) * 1e-9, (sent - start) * 1e-9, rtt, late, fresh)
        lp.rate.add(fresh)
        prev = start
        lp.k = k
        if got:
            lp.wd.feed(now)
        else:
            lp.wd.miss()
        lp.wd.check(now)
        fresh = got
        k += 1
    lp.k = n


def run(
    params,
    transport: Transport,
    duration: float | None = None,
    *,
    timeout_s: float | None = None,
    max_misses: int = 20,
    realtime: bool = False,
    handshake_timeout_s: float = 5.0,
    say=None,
) -> RigRun:
    """Run the controller of ``params`` on the rig behind ``transport`` for ``duration`` s.

    Parameters
    ----------
    params : SystemParams
    transport : Transport
        Not yet opened; :func:`run` makes the handshake and closes it.
    duration : float, optional
        [s]; default ``params.duration``.
    timeout_s : float, optional
        Watchdog receive timeout [s]; default 20 ms, or 5 s against a rig in
        lockstep (which keeps no clock).
    max_misses : int
        Watchdog: periods in a row without a new state.
    realtime : bool
        Ask the OS for SCHED_FIFO, a CPU, locked memory and a 0 us CPU wake-up latency
        (refusals are lines).
    handshake_timeout_s : float
        How long to wait for the rig at the start [s].
    say : callable, optional
        Receives one line once the rig has welcomed the controller.

    Returns
    -------
    RigRun
        Also after a safe stop (then ``exit_code`` is not 0).

    Raises
    ------
    HandshakeError
        The rig refused or disagrees (nothing moved).
    """
    p = params if duration is None else params.replace(duration=float(duration))
    lp = _Loop(p, transport, Watchdog(0.02, max_misses), lockstep=False)
    arm = pr.arm_info(p)
    granted = request_realtime() if realtime else []
    for line in granted if say is not None else ():
        say(line)
    code, reason = 0, None
    gc.collect()  # everything allocated so far stays; nothing is collected inside the loop
    gc.disable()
    try:
        rig = transport.open(arm, lp.state, handshake_timeout_s)
    except BaseException:
        gc.enable()
        raise
    lockstep = bool(rig.flags & pr.FLAG_LOCKSTEP)
    timeout_s = timeout_s if timeout_s is not None else (5.0 if lockstep else 0.02)
    lp.wd.timeout_ns = int(timeout_s * 1e9)
    if say is not None:
        mode = "lockstep" if lockstep else "real time"
        say(f"rig run: welcomed by the rig ({mode}); running {p.duration:g} s")
    ticker = None if lockstep else Ticker(round(p.controller.T * 1e9))
    lp.wd.feed(time.monotonic_ns())
    started = time.perf_counter()
    host = HostTime().start()
    try:
        _periods(lp, ticker)
    except SafeStop as stop:
        code, reason = stop.code, stop.reason
    except KeyboardInterrupt:
        code, reason = EXIT_INTERRUPT, "interrupted (Ctrl-C or SIGTERM)"
    except Exception as exc:  # any fault in the loop ends in a safe stop
        code, reason = EXIT_FAULT, f"{type(exc).__name__} in the loop: {exc}"
    finally:
        gc.enable()
        lp.cmd.tau_m[:] = 0.0
        lp.cmd.stop = True
        transport.close(lp.cmd)
    wall = time.perf_counter() - started
    return _result(lp, rig, code, reason, granted, lockstep, wall, host.stop())


def _result(lp: _Loop, rig, code, reason, granted, lockstep, wall, host) -> RigRun:
    rows = max(lp.rows, 1)
    T = lp.p.controller.T
    summary = timing_summary(lp.clog[:rows, lp.nc :], T, lp.rate.min)
    net = (lp.clog[:rows, lp.nc + 2] - lp.hold[:rows]) * 1e6
    net = net[np.isfinite(net)]
    # the round trip without the rig's own time (the emulator's plant step): the link's
    summary["rtt_link_p50_us"] = float(np.median(net)) if net.size else float("nan")
    st = lp.tr.stats
    summary.update(
        packets_sent=st.sent, states_received=st.received, lost=st.lost,
        corrupt=st.corrupt, duplicated=st.duplicated, out_of_order=st.out_of_order,
        clamped_commands=lp.n_clamped, clamp_max_excess_Nm=lp.clamp_excess,
        n_infeasible=lp.ctrl.n_infeasible,
        lockstep=lockstep, wall_time_s=wall, last_success_rate_percent=100 * lp.rate.last,
        **host,
    )  # fmt: skip
    t = lp.k * T
    if code == 0:
        msg = (
            f"rig run: {rows} periods ({rows * T:g} s) done; success rate "
            f"{summary['success_rate_percent']:.1f} % (min over 100: "
            f"{summary['success_rate_min100_percent']:.0f} %)"
        )
    else:
        since = (time.monotonic_ns() - lp.wd.last_ns) * 1e-6
        msg = (
            f"safe stop: {reason} at t = {t:.3f} s (period {lp.k}, {since:.1f} ms after the "
            f"last valid state); last success rate {100 * lp.rate.last:.0f} %; zero torque and "
            "the stop flag sent"
        )
    summary["message"] = msg
    return RigRun(code, msg, rows, summary, lp.plog[:rows], lp.clog[:rows], rig, granted)
