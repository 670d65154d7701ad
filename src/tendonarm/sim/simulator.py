"""``simulate``: a tendon arm under its layered controller, at a fixed step."""

from __future__ import annotations

import time as _time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm._interrupt import raise_if_interrupted
from tendonarm._jit import is_compiled
from tendonarm.control.stack import (
    controller_buffers,
    controller_channels,
    controller_init,
    memory_size,
)
from tendonarm.errors import NumericalError, ParameterError
from tendonarm.model.params import SystemParams, as_array
from tendonarm.model.routing import stiffness_map
from tendonarm.model.sensors import SensorNoiseStream, sensor_noise
from tendonarm.model.spring import ExponentialSpring
from tendonarm.sim.controller_cache import shared_controllers
from tendonarm.sim.kernel import (
    PLANT_CHANNELS,
    STATUS_UNBOUND,
    loop_chunk,
    plant_buffers,
    run_loop,
)
from tendonarm.sim.plant import plant_arrays
from tendonarm.sim.result import SimulationResult

#: What a closed loop without the controller step's address raises (it runs nothing).
UNBOUND_MESSAGE = (
    "the closed loop was given controller buffers without the step's address "
    "(controller_buffers(..., bind=False)); build the run with prepare_run(p) (bind_step=True)"
)

__all__ = [
    "RunSetup",
    "divergence_error",
    "excitation_signal",
    "initial_state",
    "plant_channels",
    "prepare_run",
    "simulate",
    "state_names",
]

#: Units of the environment's (Ke, De) by environment kind: joint-level or in force.
ENV_UNITS = {
    "joint": ("Nm/rad", "Nm s/rad"),
    "wall": ("N/m", "N s/m"),
    "object": ("N/m", "N s/m"),
    "none": ("-", "-"),
}


def plant_channels(p: SystemParams) -> list[tuple[str, str]]:
    """Names and units of the plant's logged channels, in column order."""
    N, M = p.n_joints, p.n_tendons
    sizes = {"N": N, "M": M}
    ke_unit, de_unit = ENV_UNITS[p.environment.kind]
    out = []
    for name, key, unit in PLANT_CHANNELS:
        if key == "1":
            unit = {"Ke": ke_unit, "De": de_unit}.get(name, unit)
            out.append((name, unit))
        else:
            out.extend((f"{name}_{i + 1}", unit) for i in range(sizes[key]))
    return out


def state_names(p: SystemParams) -> list[str]:
    """Names of the entries of the plant state vector.

    Parameters
    ----------
    p : SystemParams
        The system (its numbers of joints and tendons).

    Returns
    -------
    list of str
        ``q_j``, ``dq_j``, ``theta_m_i``, ``dtheta_m_i``, ``h_i``, then ``work``.

    See Also
    --------
    tendonarm.sim.initial_state : The state at rest.
    tendonarm.simulate : Takes ``x0`` in this order.
    """
    N, M = p.n_joints, p.n_tendons
    return (
        [f"q_{j + 1}" for j in range(N)]
        + [f"dq_{j + 1}" for j in range(N)]
        + [f"theta_m_{i + 1}" for i in range(M)]
        + [f"dtheta_m_{i + 1}" for i in range(M)]
        + [f"h_{i + 1}" for i in range(M)]
        + (["object_s", "object_v"] if p.environment.kind == "object" else [])
        + ["work"]
    )


def initial_state(
    p: SystemParams, *, pretension: bool = True, C=None, z=None, cs=None
) -> np.ndarray:
    """Plant state at rest at ``q0``.

    With ``pretension`` the motors start where the controller's initial
    tension allocation puts the springs (so the run does not begin with a
    tensioning transient); without it every spring starts at l = 0
    (``theta_m0 = -r_m^-1 J_j q0``, the thesis's ``mp.pretheta``). ``C``, ``z``
    and ``cs`` (controller arrays, filter state, memory) are initialised in
    place when given.

    Parameters
    ----------
    p : SystemParams
        The system.
    pretension : bool
        Start the motors where the initial allocation puts the springs.
    C, z, cs : optional
        Controller arrays, filter state and memory, initialised in place.

    Returns
    -------
    ndarray, shape (2 N + 3 M + 1,)
        The state, ordered as :func:`state_names`.

    See Also
    --------
    tendonarm.sim.state_names : The names of its entries.
    tendonarm.simulate : Starts from it by default.
    """
    N, M = p.n_joints, p.n_tendons
    C = shared_controllers.get(p) if C is None else C
    z = np.zeros((C.fb.shape[0], C.fb.shape[1] - 1)) if z is None else z
    cs = np.zeros(memory_size(N, M)) if cs is None else cs
    q0 = as_array(p.arm.q0)
    l0 = np.zeros(M)
    controller_init(C, q0, z, cs, l0)
    x = np.zeros(len(state_names(p)))
    x[:N] = q0
    x[2 * N : 2 * N + M] = p.theta_m0
    if pretension:
        x[2 * N : 2 * N + M] = (l0 - p.Jj_array @ q0) / as_array(p.motor.radius)
    return x


def excitation_signal(p: SystemParams, rng=None) -> np.ndarray:
    """Joint-torque excitation of ``p.reference``: white noise in its window, (n_steps, N) [Nm]."""
    from tendonarm.ident.signals.excitation import white_noise

    ref = p.reference
    n, N = p.n_steps, p.n_joints
    out = np.zeros((n, N))
    if ref.excitation_std <= 0.0:
        return out
    t = np.arange(n) * p.controller.T
    window = t >= ref.excitation_start
    if ref.excitation_stop > 0.0:
        window &= t < ref.excitation_stop
    seed = p.seed if rng is None else rng
    for j in range(N):
        # C generators take the seed as srand's argument: give each joint its own
        r = seed + j if isinstance(seed, int) else seed
        w = white_noise(n, "gaussian", ref.excitation_generator, std=ref.excitation_std, rng=r)
        out[:, j] = np.where(window, w, 0.0)
    return out


def simulate(
    params: SystemParams,
    *,
    duration: float | None = None,
    open_loop_torque: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    excitation: np.ndarray | None = None,
    rng=None,
    progress: bool = False,
    chunk_seconds: float = 1.0,
    sink=None,
) -> SimulationResult:
    """Simulate ``params`` for ``duration`` seconds under the layered controller.

    Parameters
    ----------
    params : SystemParams
    duration : float, optional
        [s]; default ``params.duration``. A whole number of control periods.
    open_loop_torque : ndarray, shape (M,) or (n_steps, M), optional
        Apply these motor torques [Nm] instead of the controller.
    x0 : ndarray, optional
        Initial plant state (see :func:`state_names`); default: at rest at
        q0 with the controller's pretension (:func:`initial_state`).
    excitation : ndarray, shape (n_steps, N), optional
        Added to the joint torque command [Nm] (identification experiments);
        default: the white noise ``p.reference.excitation_*`` describes
        (:func:`excitation_signal`).
    rng : int or numpy.random.Generator, optional
        Seed of the sensor noise and of the excitation; default ``params.seed``.
    progress : bool
        Show a progress bar (tqdm) on stderr.
    chunk_seconds : float
        The compiled loop runs in chunks of this length between progress updates.
    sink : object, optional
        Streams the log instead of keeping it (:class:`tendonarm.sim.stream.LogSink`):
        the loop then writes into one chunk-long buffer, ``sink(k0, plog, clog)``
        receives every chunk (plant and controller rows from period ``k0``) and
        ``sink.finish(meta)`` gives the return value, so memory does not grow
        with the duration.

    Returns
    -------
    SimulationResult
        With ``sink``: what ``sink.finish`` returns (the streamed run's envelope).

    Raises
    ------
    NumericalError
        The state became non-finite (an unstable loop); the message names the
        time and the first non-finite state.

    See Also
    --------
    tendonarm.simulate_batch, tendonarm.SimulationResult, tendonarm.Controller
    """
    p = params if duration is None else params.replace(duration=float(duration))
    # a streamed run draws its noise chunk by chunk (the same numbers) and has no zero
    # excitation of its whole duration, so that its memory does not grow with the duration;
    # with ``rng`` given the excitation's seed is drawn after the noise, so it draws up front
    stream = sink is not None and rng is None
    run = prepare_run(
        p, open_loop_torque=open_loop_torque, x0=x0, excitation=excitation, rng=rng, stream=stream
    )
    n_steps = p.n_steps
    tau_ol = run.tau_ol
    chunk = max(1, round(chunk_seconds / p.controller.T))
    rows = n_steps if sink is None else min(chunk, n_steps)
    plog = np.zeros((rows, len(run.p_ch)))
    clog = np.zeros((rows, len(run.c_ch)))
    status = np.empty(3, dtype=np.int64)
    bar = _progress_bar(p) if progress else None
    started = _time.perf_counter()
    n_infeasible = 0
    try:
        for k0 in range(0, n_steps, chunk):
            k1 = min(n_steps, k0 + chunk)
            o = k0 if sink is None else 0  # where this chunk goes in the log buffers
            io = loop_chunk(
                tau_ol[k0:k1] if tau_ol.shape[0] > 1 else tau_ol,
                *run.inputs(k0, k1),
                plog[o : o + k1 - k0],
                clog[o : o + k1 - k0],
                status,
                run.open_loop,
            )
            run_loop(run.P, run.C, run.B, run.Z, io, k0, k1 - k0)
            if status[0] == STATUS_UNBOUND:  # a set-up bug, not the user's: never a quiet run
                raise RuntimeError(UNBOUND_MESSAGE)
            n_infeasible += int(status[2])
            if status[0] >= 0:
                raise divergence_error(p, k0 + int(status[0]), int(status[1]))
            if sink is not None:
                sink(k0, plog[: k1 - k0], clog[: k1 - k0])
            raise_if_interrupted()
            if bar is not None:
                bar.update(round((k1 - k0) * p.controller.T, 6))
    finally:
        if bar is not None:
            bar.close()
    wall = _time.perf_counter() - started
    open_loop = run.open_loop
    meta = {"n_infeasible": n_infeasible, "wall_time_s": wall, "open_loop": bool(open_loop)}
    if sink is not None:
        result = sink.finish(meta)  # with the notes of the whole run
    else:
        from tendonarm.control.force_report import run_notes
        from tendonarm.sim.online_estimate import OnlineJudge

        result = build_result(p, plog, clog, run.p_ch, run.c_ch, meta)
        result.meta["notes"] = run_notes(result) if not open_loop else []
        result.meta["online_estimate"] = None if open_loop else OnlineJudge(p).add(result).result()
    for note in result.meta["notes"]:
        if not note[0].isdigit():  # the estimator's and the force task's, not the count
            warnings.warn(note, RuntimeWarning, stacklevel=2)
    return result


def _progress_bar(p: SystemParams):
    from tqdm.auto import tqdm

    return tqdm(total=round(p.duration, 6), unit="sim s", desc=f"simulate {p.name}", leave=False)


@dataclass(frozen=True, eq=False)
class RunSetup:
    """What one closed-loop run starts from (:func:`prepare_run`): arrays, state, inputs.

    ``C``, ``P``: the controller's and plant's arrays; ``x`` (2N + 3M + 1,),
    ``z``, ``cs``: the plant state, the controller's filter states and memory
    (updated by the run); ``noise`` (n_steps, 2N + 1 + M) (see ``sensor_noise``),
    or a :class:`~tendonarm.model.sensors.SensorNoiseStream` that draws it chunk
    by chunk; ``excitation`` (n_steps, N) [Nm], or None for none;
    ``open_loop`` (0/1) and ``tau_ol`` (1 or n_steps, M) [Nm]; ``p_ch``,
    ``c_ch``: the plant's and controller's log channels (name, unit); ``B``,
    ``Z``: the kernels' bundles of the plant's and the controller's buffers,
    holding ``x`` and ``z``, ``cs`` (:func:`~tendonarm.sim.kernel.plant_buffers`,
    :func:`~tendonarm.control.stack.controller_buffers`).
    """

    params: SystemParams
    C: Any
    P: Any
    x: np.ndarray
    z: np.ndarray
    cs: np.ndarray
    noise: np.ndarray | SensorNoiseStream
    excitation: np.ndarray | None
    open_loop: int
    tau_ol: np.ndarray
    p_ch: list
    c_ch: list
    B: Any = None
    Z: Any = None

    def inputs(self, k0: int, k1: int) -> tuple[np.ndarray, np.ndarray]:
        """The noise and excitation rows of periods ``k0 .. k1 - 1``, as the loop takes them.

        Parameters
        ----------
        k0, k1 : int
            First and one-past-last control period; a stream is read in order.

        Returns
        -------
        noise : ndarray, shape (k1 - k0, 2N + 1 + M)
        excitation : ndarray, shape (k1 - k0, N) [Nm]
        """
        if isinstance(self.noise, SensorNoiseStream):
            noise = self.noise.draw(k1 - k0)
        else:
            noise = self.noise[k0:k1]
        if self.excitation is None:
            return noise, np.zeros((k1 - k0, self.params.n_joints))
        return noise, self.excitation[k0:k1]


def prepare_run(
    p: SystemParams,
    *,
    C=None,
    open_loop_torque=None,
    x0=None,
    excitation=None,
    rng=None,
    stream: bool = False,
    channels: tuple[list, list] | None = None,
    bind_step: bool = True,
) -> RunSetup:
    """The set-up :func:`simulate` and :func:`~tendonarm.sim.batch.simulate_batch` share.

    ``C`` reuses controller arrays already built for ``p``'s controller; the
    other arguments are :func:`simulate`'s. The sensor noise and the
    excitation are drawn from ``rng`` (default ``p.seed``) exactly as every
    run draws them. With ``stream`` (only with ``rng`` None) the noise is a
    :class:`~tendonarm.model.sensors.SensorNoiseStream` and a run without
    excitation gets ``excitation = None``: nothing of the run's length is
    allocated (:meth:`RunSetup.inputs` gives the same rows). ``channels``
    reuses ``(plant_channels(p), controller_channels(N, M))`` already built
    (a batch's runs share them). ``bind_step`` False leaves the controller step
    unbound (``controller_buffers(..., bind=False)``): a set-up that only compiles.
    """
    if stream and rng is not None:
        raise ValueError("prepare_run: stream=True draws from p.seed; rng must be None")
    N, M = p.n_joints, p.n_tendons
    n_steps = p.n_steps
    C = shared_controllers.get(p) if C is None else C
    z = np.zeros((C.fb.shape[0], C.fb.shape[1] - 1))
    cs = np.zeros(memory_size(N, M))
    x = initial_state(p, C=C, z=z, cs=cs)
    if x0 is not None:
        x0 = np.asarray(x0, dtype=np.float64)
        if x0.shape != x.shape:
            raise ParameterError(f"x0 must have shape {x.shape} (see state_names), got {x0.shape}")
        x = x0.copy()
    open_loop, tau_ol = 0, np.zeros((1, M))
    if open_loop_torque is not None:
        open_loop = 1
        tau_ol = np.atleast_2d(np.asarray(open_loop_torque, dtype=np.float64))
        if tau_ol.shape[1] != M or tau_ol.shape[0] not in (1, n_steps):
            raise ParameterError(
                f"open_loop_torque must have shape (M,) or (n_steps, M) = ({n_steps}, {M})"
            )
    gen = np.random.default_rng(p.seed if rng is None else rng)
    if stream:
        noise = SensorNoiseStream(p.sensors, N, rng=gen, seed=p.seed, M=M)
    else:
        noise = sensor_noise(p.sensors, n_steps, N, rng=gen, seed=p.seed, M=M)
    if excitation is not None:
        exc = np.asarray(excitation, dtype=np.float64)
        if exc.shape not in ((n_steps, N), (n_steps,)):
            raise ParameterError(f"excitation must have shape (n_steps, N) = ({n_steps}, {N})")
        # the loop hands the step writable C-contiguous rows (tendonarm._jit.call_at)
        exc = np.require(exc.reshape(n_steps, N), requirements=("C", "A", "W"))
    elif stream and p.reference.excitation_std <= 0.0:
        exc = None
    else:
        # C-style generators take an int seed (srand); derive one from rng when it is given
        seed = (
            p.seed if rng is None else (rng if isinstance(rng, int) else int(gen.integers(2**31)))
        )
        exc = np.ascontiguousarray(excitation_signal(p, rng=seed))
    p_ch, c_ch = (plant_channels(p), controller_channels(N, M)) if channels is None else channels
    return RunSetup(
        p, C, plant_arrays(p), x, z, cs, noise, exc, open_loop, tau_ol, p_ch, c_ch,
        plant_buffers(p, x), controller_buffers(C, z, cs, bind=bind_step),
    )  # fmt: skip


def divergence_error(p: SystemParams, k_bad: int, i_bad: int) -> NumericalError:
    """The error of a run whose state entry ``i_bad`` became non-finite in period ``k_bad``."""
    name = state_names(p)[i_bad]
    t_bad = (k_bad + 1) * p.controller.T
    return NumericalError(
        f"the simulation diverged: state {name} became non-finite during the control "
        f"period ending at t = {t_bad:.3f} s; check the gains and parameters",
        time=t_bad,
        channel=name,
    )


def build_result(p, plog, clog, p_ch, c_ch, meta) -> SimulationResult:
    """A :class:`SimulationResult` from the loop's plant and controller logs (and ``meta``)."""
    t = np.arange(plog.shape[0]) * p.controller.T
    data, channels = with_derived_channels(p, plog, clog, p_ch, c_ch)
    return SimulationResult(
        time=t,
        data=data,
        channels=tuple(c for c, _ in channels),
        units=tuple(u for _, u in channels),
        params=p,
        meta={**meta, "compiled": is_compiled()},
    )


def with_derived_channels(p, plog, clog, p_ch, c_ch):
    """Append elongations, true spring and joint stiffness to the logged channels.

    Parameters
    ----------
    p : SystemParams
        The run.
    plog, clog : ndarray, shape (n_rows, n_plant), (n_rows, n_controller)
        The loop's plant and controller log rows.
    p_ch, c_ch : list of (str, str)
        Their channels' names and units (:func:`plant_channels`, ``controller_channels``).

    Returns
    -------
    data : ndarray, shape (n_rows, n_plant + n_controller + 2M + S)
        The logs with ``l_i`` [m], ``z_i`` [N/m] and ``s_k`` [Nm/rad] appended.
    channels : list of (str, str)
        Names and units of ``data``'s columns.
    """
    N, M = p.n_joints, p.n_tendons
    idx = {name: i for i, (name, _) in enumerate(p_ch)}
    q = plog[:, [idx[f"q_{j + 1}"] for j in range(N)]]
    th = plog[:, [idx[f"theta_m_{i + 1}"] for i in range(M)]]
    l = th * as_array(p.motor.radius) + q @ p.Jj_array.T
    z = ExponentialSpring(p.plant_spring).stiffness(l)  # the plant's backbone
    s = z @ stiffness_map(p.Jj_array).T
    extra = [(f"l_{i + 1}", "m") for i in range(M)] + [(f"z_{i + 1}", "N/m") for i in range(M)]
    extra += [(f"s_{k + 1}", "Nm/rad") for k in range(s.shape[1])]
    data = np.hstack([plog, clog, l, z, s])
    return data, [*p_ch, *c_ch, *extra]
