"""``Plant``: the simulated tendon arm as a steppable object, one control period per call.

The same compiled pieces the simulator's loop runs
(:func:`~tendonarm.sim.kernel.sample_plant`,
:func:`~tendonarm.sim.kernel.log_plant_row`,
:func:`~tendonarm.sim.kernel.advance_plant`), over arrays allocated once:
:meth:`Plant.measure` samples the sensors at the current instant,
:meth:`Plant.step` holds motor torques over one period. Stepped against a
:class:`~tendonarm.control.controller.Controller` of the same parameters it
gives what :func:`~tendonarm.sim.simulate` gives, noise and excitation
included; against a controller of one's own it is a test bench for it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonarm._jit import is_compiled, jit_entry, jit_hot_inline
from tendonarm._packed import ANY_VECTOR, Packed, load, packed_entry
from tendonarm.control.controller import SAMPLE_HEAD, SampledMeasurement
from tendonarm.errors import ParameterError
from tendonarm.model.params import SystemParams
from tendonarm.model.sensors import SensorNoiseStream
from tendonarm.sim.kernel import (
    F_N_M,
    Q_M,
    TAU_EXT_M,
    TAU_M,
    TH_M,
    F,
    advance_plant,
    log_plant_row,
    plant_buffers,
    plant_vectors,
    sample_plant,
)
from tendonarm.sim.plant import plant_arrays
from tendonarm.sim.simulator import divergence_error, initial_state, plant_channels, state_names

__all__ = ["Plant", "plant_measure_packed", "plant_step_packed"]

_NOISE_BLOCK = 1024  # periods of force-sensor noise drawn at once
_F64 = np.dtype(np.float64)
_new, _setattr, _empty, _ndarray = object.__new__, object.__setattr__, np.empty, np.ndarray


@jit_hot_inline
def plant_measure_kernel(P, B, t, noise_row, env):
    """:func:`sample_plant` under the held torque; ``env`` (2,) receives Ke, De."""
    Ke, De = sample_plant(P, B, t, noise_row, plant_vectors(P, B))
    env[0] = Ke
    env[1] = De
    return 0


@jit_hot_inline
def plant_step_kernel(P, B, u, env, row):
    """Saturate ``u`` into the held torque, log the period into ``row``, advance one period.

    Returns the index of the first non-finite state entry, or -1.
    """
    vec = plant_vectors(P, B)
    tau_m = vec[TAU_M]
    for i in range(P.M):
        tau_m[i] = min(max(u[i], -P.tau_limit), P.tau_limit)
    log_plant_row(P, B, vec, env[0], env[1], row)
    return advance_plant(P, B, env[0], env[1], vec)


@jit_hot_inline
def plant_sample(V, b):
    """Sample the plant's tuple ``V`` at its current period (once) and copy the sensors to ``b``.

    ``V`` is ``(P, B, noise_block, env, u, row, count, T)``: ``count`` (2,)
    int64 holds the periods stepped ``k`` and the period last sampled; the
    sample uses the noise block's row ``k % len(noise_block)`` at ``t = k T``.
    ``b`` receives :class:`~tendonarm.control.controller.SampledMeasurement`'s
    vector ``[t, F_n, N, q_m, th_m, tau_ext_m, f]``. Returns 0, or -2 when
    ``b`` has the wrong length (nothing is changed then).
    """
    P, B, noise, env, _, _, count, T = V
    N = P.N
    M = P.M
    if b.shape[0] != SAMPLE_HEAD + 2 * (N + M):
        return -2
    k = count[0]
    t = k * T
    if count[1] != k:
        plant_measure_kernel(P, B, t, noise[k % noise.shape[0]], env)
        count[1] = k
    vec = plant_vectors(P, B)
    b[0] = t
    b[1] = vec[F_N_M][0]
    b[2] = N
    i = SAMPLE_HEAD
    for src, n in ((vec[Q_M], N), (vec[TH_M], M), (vec[TAU_EXT_M], N), (vec[F], M)):
        for j in range(n):
            b[i + j] = src[j]
        i += n
    return 0


@jit_hot_inline
def plant_advance(V, u_in):
    """Hold ``u_in`` (M,) over the current period of the tuple ``V`` (see :func:`plant_sample`).

    Samples the period first if not yet done, then saturates, logs and
    advances it (:func:`plant_step_kernel`) and counts it. Returns the index
    of the first non-finite state entry (the period not counted), -1 when all
    are finite, -3 when they are and the noise block is used up (draw the
    next), or -2 when ``u_in`` has the wrong length (nothing is changed then).
    """
    P, B, noise, env, u, row, count, T = V
    if u_in.shape[0] != u.shape[0]:
        return -2
    k = count[0]
    if count[1] != k:
        plant_measure_kernel(P, B, k * T, noise[k % noise.shape[0]], env)
        count[1] = k
    for i in range(u.shape[0]):
        u[i] = u_in[i]
    bad = plant_step_kernel(P, B, u, env, row)
    if bad >= 0:
        return bad
    count[0] = k + 1
    return -3 if (k + 1) % noise.shape[0] == 0 else -1


@jit_hot_inline
def plant_advance_sample(V, u_in, b):
    """:func:`plant_advance`, then the next period sampled into ``b`` as :func:`plant_sample`.

    The sample is taken only when the period was stepped, finite, and the
    noise block is not used up (the return -1): it is the one the next
    :func:`plant_sample` would take, since nothing changes the plant between
    two steps but the noise block. Returns as :func:`plant_advance`.
    """
    bad = plant_advance(V, u_in)
    if bad == -1:
        plant_sample(V, b)
    return bad


@jit_entry
def plant_measure_packed(addr, tref, b):
    """:func:`plant_sample` on the tuple packed at ``addr`` (:mod:`tendonarm._packed`)."""
    return plant_sample(load(addr, tref), b)


@jit_entry
def plant_step_packed(addr, tref, u_in, b):
    """:func:`plant_advance_sample` on the tuple packed at ``addr``."""
    return plant_advance_sample(load(addr, tref), u_in, b)


class Plant:
    """The plant of ``params`` (arm, tendons, hysteretic springs, motors, environment, sensors).

    Parameters
    ----------
    params : SystemParams
    x0 : array_like, shape (2N + 3M + 1,), optional
        Initial state (see :func:`~tendonarm.sim.simulator.state_names`);
        default at rest at ``q0`` with the controller's pretension, as
        :func:`~tendonarm.sim.simulate` starts.
    rng : int or numpy.random.Generator, optional
        Seed of the force sensor's noise; default ``params.seed`` (the same
        draws as :func:`~tendonarm.sim.simulate`).

    See Also
    --------
    tendonarm.Controller : The controller stepped the same way.
    tendonarm.simulate : The compiled closed loop.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 4.3 and appendix A (the arm's model).
    .. [2] E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential Equations I:
       Nonstiff Problems*, 2nd ed. Springer, 1993 (the Runge-Kutta step).
    """

    def __init__(self, params: SystemParams, *, x0: Any = None, rng=None):
        self.params = params
        N, M = params.n_joints, params.n_tendons
        self._P = plant_arrays(params)
        x = initial_state(params)
        if x0 is not None:
            x0 = np.asarray(x0, dtype=np.float64)
            if x0.shape != x.shape:
                raise ParameterError(f"x0 must have shape {x.shape} (see state_names)")
            x = x0.copy()
        self._x = np.ascontiguousarray(x)
        self._B = plant_buffers(params, self._x)
        self._env = np.zeros(2)
        self._u = np.zeros(M)
        self._u_in = np.zeros(M)  # a converted u of the general path
        self._row = np.zeros(len(plant_channels(params)))
        # simulate's noise rows (sensor_noise), drawn a block at a time
        gen = np.random.default_rng(params.seed if rng is None else rng)
        self._noise_stream = SensorNoiseStream(params.sensors, N, rng=gen, seed=params.seed, M=M)
        self._noise_block = np.zeros((_NOISE_BLOCK, 2 * N + 1 + M))
        self._T = params.controller.T
        self._count = np.array([0, -1], dtype=np.int64)  # periods stepped, period sampled
        self._nb = SAMPLE_HEAD + 2 * (N + M)
        self._next = None  # the next period's sample, taken by step(), not yet handed out
        # the kernels' fixed arguments (plant_sample's V), packed once when compiled
        self._values = (self._P, self._B, self._noise_block, self._env, self._u, self._row,
                        self._count, float(self._T))  # fmt: skip
        if is_compiled():
            pk = Packed(self._values)
            self._packed, self._addr, self._tref = pk, pk.addr, pk.tref
            self._sample = packed_entry(plant_measure_packed, pk, ANY_VECTOR)
            self._advance = packed_entry(plant_step_packed, pk, ANY_VECTOR, ANY_VECTOR)
        else:  # the same kernels on the tuple itself
            self._addr, self._tref = 0, None
            values = self._values
            self._sample = lambda _a, _t, b: plant_sample(values, b)
            self._advance = lambda _a, _t, u, b: plant_advance_sample(values, u, b)
        self._draw_noise()

    def _draw_noise(self) -> None:
        # a generator's stream does not depend on how it is split: the rows are simulate's
        self._noise_block[:] = self._noise_stream.draw(_NOISE_BLOCK)  # in place: it is packed

    @property
    def k(self) -> int:
        """Control periods stepped."""
        return int(self._count[0])

    @property
    def t(self) -> float:
        """Time of the current instant ``k T`` [s]."""
        return self.k * self._T

    @property
    def T(self) -> float:
        """Control period [s]."""
        return self._T

    @property
    def q(self) -> np.ndarray:
        """True joint angles [rad], shape (N,) (a copy)."""
        return self._x[: self.params.n_joints].copy()

    @property
    def state(self) -> np.ndarray:
        """The state vector (see :attr:`state_names`), a copy."""
        return self._x.copy()

    @property
    def state_names(self) -> list[str]:
        """Names of the entries of :attr:`state`."""
        return state_names(self.params)

    def measure(self) -> SampledMeasurement:
        """The sensors at the current instant: encoders, force sensor, and the true tensions.

        Returns
        -------
        SampledMeasurement
            Time [s], ``q`` (N,) [rad], ``theta_m`` (M,) [rad], ``tau_ext`` (N,) [Nm],
            the true tensions ``f`` (M,) [N] and the normal force [N], in one
            vector of its own.
        """
        b = self._next
        if b is None:
            b = _empty(self._nb)
            self._sample(self._addr, self._tref, b)
        else:  # handed out once: a second measure() samples into a vector of its own
            self._next = None
        m = _new(SampledMeasurement)
        _setattr(m, "sample", b)
        return m

    def step(self, u: Any) -> None:
        """Hold the motor torques ``u``, saturated at the limit, for one control period.

        Parameters
        ----------
        u : array_like, shape (M,)
            Motor torques [Nm].

        Raises
        ------
        NumericalError
            The state became non-finite during the period.
        """
        b = _empty(self._nb)  # the next period's sample, for measure()
        if u.__class__ is _ndarray and u.dtype is _F64 and u.ndim == 1:
            bad = self._advance(self._addr, self._tref, u, b)
            if bad == -1:
                self._next = b
                return
        else:
            bad = -2
        self._next = None
        if bad == -2:  # not a float64 vector of M: converted, or refused
            try:
                self._u_in[:] = u
            except ValueError:
                raise ParameterError(
                    f"u must be {self.params.n_tendons} motor torques, got shape {np.shape(u)}"
                ) from None
            bad = self._advance(self._addr, self._tref, self._u_in, b)
            if bad == -1:
                self._next = b
                return
        if bad >= 0:
            raise divergence_error(self.params, self.k, bad)
        if bad == -3:
            self._draw_noise()

    @property
    def signals(self) -> dict[str, float]:
        """The plant's channels of the last stepped period (as :func:`simulate` logs them)."""
        names = (c for c, _ in plant_channels(self.params))
        return dict(zip(names, self._row.tolist(), strict=True))

    @property
    def log_row(self) -> np.ndarray:
        """The last stepped period's plant log row (a copy)."""
        return self._row.copy()

    def __repr__(self) -> str:
        return f"Plant({self.params.name!r}, k = {self.k}, t = {self.t:g} s)"
