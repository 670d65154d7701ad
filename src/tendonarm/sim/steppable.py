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
from numba import types

from tendonarm._jit import is_compiled, jit_hot
from tendonarm._packed import ANY_VECTOR, Packed, load, packed_entry
from tendonarm.control.controller import Measurement, compiled_entry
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
_new, _setattr = object.__new__, object.__setattr__


@jit_hot
def plant_measure_kernel(P, B, t, noise_row, env):
    """:func:`sample_plant` under the held torque; ``env`` (2,) receives Ke, De."""
    Ke, De = sample_plant(P, B, t, noise_row, plant_vectors(P, B))
    env[0] = Ke
    env[1] = De
    return 0


@jit_hot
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


@jit_hot
def plant_measure_packed(addr, tref, t, k_noise):
    """:func:`plant_measure_kernel` on the packed ``(P, B, noise_block, env, u, row)``.

    ``k_noise`` is the row of the noise block to sample with.
    """
    P, B, noise, env, _, _ = load(addr, tref)
    return plant_measure_kernel(P, B, t, noise[k_noise], env)


@jit_hot
def plant_step_packed(addr, tref, u_in):
    """:func:`plant_step_kernel` on the packed ``(P, B, noise_block, env, u, row)``, ``u_in`` in.

    Returns the index of the first non-finite state entry, -1 when all are
    finite, or -2 when ``u_in`` has the wrong length (nothing is changed then).
    """
    P, B, _, env, u, row = load(addr, tref)
    if u_in.shape[0] != u.shape[0]:
        return -2
    for i in range(u.shape[0]):
        u[i] = u_in[i]
    return plant_step_kernel(P, B, u, env, row)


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

    Attributes
    ----------
    k : int
        Control periods stepped.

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
        self._row = np.zeros(len(plant_channels(params)))
        self._noise = np.zeros(2 * N + 1 + M)  # the loop's noise row (see sensor_noise)
        # simulate's noise rows (sensor_noise), drawn a block at a time
        gen = np.random.default_rng(params.seed if rng is None else rng)
        self._noise_stream = SensorNoiseStream(params.sensors, N, rng=gen, seed=params.seed, M=M)
        self._noise_block = np.zeros((_NOISE_BLOCK, 2 * N + 1 + M))
        self._T = params.controller.T
        self._sampled = -1  # the period whose sample V holds
        self.k = 0
        self._measure_args = [self._P, self._B, 0.0, self._noise, self._env]
        self._step_args = (self._P, self._B, self._u, self._env, self._row)
        self._fast_measure = self._fast_step = None
        if is_compiled():  # the fixed arguments packed once (tendonarm._packed)
            self._packed = Packed(
                (self._P, self._B, self._noise_block, self._env, self._u, self._row)
            )
            self._fast_measure = packed_entry(
                plant_measure_packed, self._packed, types.float64, types.int64
            )
            self._fast_step = packed_entry(plant_step_packed, self._packed, ANY_VECTOR)
            self._measure = self._step = None  # the unpacked kernels', made when first needed
        else:
            self._measure = plant_measure_kernel
            self._step = plant_step_kernel
        self._draw_noise()
        # the rows sample_plant fills: q_m, th_m, tau_ext_m, f, and the normal force F_n_m
        V = self._B.V
        self._views = (V[Q_M, :N], V[TH_M, :M], V[TAU_EXT_M, :N], V[F, :M])
        self._F_n = V[F_N_M, :1]

    def _draw_noise(self) -> None:
        # a generator's stream does not depend on how it is split: the rows are simulate's
        k = self.k % _NOISE_BLOCK
        if k == 0:  # in place: the packed kernels hold the block
            self._noise_block[:] = self._noise_stream.draw(_NOISE_BLOCK)
        if self._fast_measure is None:
            self._noise[:] = self._noise_block[k]  # in place: the measure kernel's argument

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

    def _sample(self) -> None:
        k = self.k
        if self._sampled != k:
            if self._fast_measure is not None:
                pk = self._packed
                self._fast_measure(pk.addr, pk.tref, k * self._T, k % _NOISE_BLOCK)
            else:
                a = self._measure_args
                a[2] = k * self._T
                self._measure(*a)
            self._sampled = k

    def measure(self) -> Measurement:
        """The sensors at the current instant: encoders, force sensor, and the true tensions.

        Returns
        -------
        Measurement
            Time [s], ``q`` (N,) [rad], ``theta_m`` (M,) [rad], ``tau_ext`` (N,) [Nm],
            the true tensions ``f`` (M,) [N] and the normal force [N].
        """
        self._sample()
        q, th, te, f = self._views
        m = _new(Measurement)
        # what the frozen dataclass's __init__ builds, six object.__setattr__ calls in one
        d = {"t": self.k * self._T, "q": q.copy(), "theta_m": th.copy(), "tau_ext": te.copy()}
        d["f"], d["F_n"] = f.copy(), self._F_n[0].item()
        _setattr(m, "__dict__", d)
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
        self._sample()  # the period's sample under the previous torque, if not yet measured
        bad = -2
        if self._fast_step is not None and u.__class__ is np.ndarray and u.dtype is _F64:
            if u.ndim == 1:
                bad = self._fast_step(self._packed.addr, self._packed.tref, u)
        if bad == -2:  # not a float64 vector of M: the general path converts or refuses it
            bad = self._step_general(u)
        if bad >= 0:
            raise divergence_error(self.params, self.k, bad)
        self.k += 1
        self._draw_noise()

    def _step_general(self, u: Any) -> int:
        try:
            self._u[:] = u
        except ValueError:
            raise ParameterError(
                f"u must be {self.params.n_tendons} motor torques, got shape {np.shape(u)}"
            ) from None
        if self._step is None:
            self._step = compiled_entry(plant_step_kernel, *self._step_args)
        return self._step(*self._step_args)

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
