"""``Controller``: the layered controller as a steppable object, for a user's own loop.

The same compiled step that :func:`~tendonarm.sim.simulate` runs
(:func:`~tendonarm.control.stack.controller_step`), over arrays allocated
once: each :meth:`Controller.step` copies a :class:`Measurement` into them,
runs one control period and returns the motor torques. Against a real rig
the measurement comes from its sensors every control period ``T``; against
the simulated :class:`~tendonarm.sim.steppable.Plant` the pair gives what
``simulate`` gives::

    >>> import tendonarm
    >>> p = tendonarm.make("arm1x2")
    >>> plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    >>> for _ in range(100):
    ...     plant.step(ctrl.step(plant.measure()))
    >>> round(plant.t, 6)
    0.1

A step allocates nothing in the kernel; from Python a round costs a few
microseconds (``python_step_us`` in ``tendonarm bench``): the kernel's fixed
arguments are packed once (:mod:`tendonarm._packed`), the step counters live
in an array the kernel advances, and a :class:`SampledMeasurement` (what
``Plant.measure`` returns) reaches the kernel as one flat vector, its arrays
made only when read. A step therefore unboxes an address, that vector and the
output array; a :class:`Measurement` of one's own, its four arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types

from tendonarm._jit import is_compiled, jit_entry, jit_hot_inline
from tendonarm._packed import ANY_VECTOR, Packed, load, packed_entry
from tendonarm.control.spec import ControllerSpec, controller_spec
from tendonarm.control.stack import controller_buffers, controller_init, controller_step_kernel
from tendonarm.errors import ParameterError
from tendonarm.model.params import SystemParams, as_array

__all__ = [
    "Controller",
    "ControllerState",
    "Measurement",
    "SampledMeasurement",
    "controller_round",
    "controller_sampled_round",
    "controller_step_packed",
    "controller_step_sampled",
]

_F64 = np.dtype(np.float64)
_empty = np.empty


@dataclass(frozen=True, eq=False)
class Measurement:
    """What the sensors give at one control instant.

    Attributes
    ----------
    t : float
        Time [s].
    q : ndarray, shape (N,)
        Joint encoders [rad].
    theta_m : ndarray, shape (M,)
        Motor encoders [rad].
    tau_ext : ndarray, shape (N,)
        External torque from the force sensor [Nm] (zeros without one; the
        on-line estimator needs it).
    f : ndarray, shape (M,), optional
        Tendon tensions [N] where a tension sensor gives them (the simulated
        plant gives the true ones); needed only with
        ``controller.tension_feedback = "ideal"``.
    F_n : float
        Normal contact force of a task-space contact from the force sensor [N]
        (the force task and the task-space on-line estimate read it).

    See Also
    --------
    tendonarm.Controller : Reads it every period.
    tendonarm.Plant : Gives it.
    """

    t: float
    q: np.ndarray
    theta_m: np.ndarray
    tau_ext: np.ndarray
    f: np.ndarray | None = None
    F_n: float = 0.0


@dataclass(frozen=True, eq=False)
class ControllerState:
    """A saved :class:`Controller` state (:meth:`Controller.save_state`); arrays are copies."""

    z: np.ndarray
    cs: np.ndarray
    k: int
    n_infeasible: int
    log: np.ndarray
    tau_m: np.ndarray


#: Entries of a :class:`SampledMeasurement`'s vector before the arrays: t, F_n, N.
SAMPLE_HEAD = 3


class _Sampled:
    """A field of a :class:`SampledMeasurement`, made from its vector when first read."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, m, owner=None):
        if m is None:
            return self
        b = m.sample
        N = int(b[2])
        M = (b.shape[0] - SAMPLE_HEAD - 2 * N) // 2
        q, th = SAMPLE_HEAD + N, SAMPLE_HEAD + N + M
        te = th + N
        d = m.__dict__  # the frozen dataclass's fields live there; these are made once
        d["t"], d["F_n"] = float(b[0]), float(b[1])
        d["q"], d["theta_m"] = b[SAMPLE_HEAD:q], b[q:th]
        d["tau_ext"], d["f"] = b[th:te], b[te : te + M]
        return d[self.name]


class SampledMeasurement(Measurement):
    """A :class:`Measurement` held as one vector, as :meth:`tendonarm.Plant.measure` gives it.

    ``sample`` is ``[t, F_n, N, q (N), theta_m (M), tau_ext (N), f (M)]``
    (``N`` as a float); the fields are views of it, made when first read, so
    a :class:`~tendonarm.Controller` step reads the vector directly and a
    round that does not look at the fields builds none of them. Otherwise it
    is a :class:`Measurement` (``dataclasses.replace`` of it gives one with
    the fields as given and no vector).

    Attributes
    ----------
    sample : ndarray, shape (3 + 2N + 2M,) or None
        The vector (owned by this measurement); None when made from fields.
    """

    sample: np.ndarray | None = None
    t = _Sampled()
    F_n = _Sampled()
    q = _Sampled()
    theta_m = _Sampled()
    tau_ext = _Sampled()
    f = _Sampled()


@jit_hot_inline
def controller_round(V, t, F_n, q, th, te, f, u):
    """One step on the controller's tuple ``V``, the measurement copied in, the torques out.

    ``V`` is ``(C, Z, q_m, th_m, tau_ext_m, f_true, excitation, tau_m, log,
    count)``; ``q, th, te, f`` the measurement's arrays, ``u`` (M,) receives
    the motor torques [Nm]. ``count`` (2,) int64 holds the steps taken, which
    picks the excitation row (the last, zero, row after the end), and the
    clipped tension commands; both advance. Returns the number of clipped
    commands of this step, or -1 when ``t`` is not finite and -2 when an
    array has the wrong length (nothing is changed then).
    """
    C, Z, q_m, th_m, te_m, f_true, exc, tau_m, log, count = V
    if (
        q.shape[0] != q_m.shape[0]
        or th.shape[0] != th_m.shape[0]
        or te.shape[0] != te_m.shape[0]
        or f.shape[0] != f_true.shape[0]
        or u.shape[0] != tau_m.shape[0]
    ):
        return -2
    if not math.isfinite(t):
        return -1
    for i in range(q_m.shape[0]):
        q_m[i] = q[i]
        te_m[i] = te[i]
    for i in range(th_m.shape[0]):
        th_m[i] = th[i]
        f_true[i] = f[i]
    row = exc[min(count[0], exc.shape[0] - 1)]
    n = controller_step_kernel(C, Z, t, q_m, th_m, te_m, F_n, f_true, row, tau_m, log)
    count[0] += 1
    count[1] += n
    for i in range(tau_m.shape[0]):
        u[i] = tau_m[i]
    return n


@jit_hot_inline
def controller_sampled_round(V, b, u):
    """:func:`controller_round` on a :class:`SampledMeasurement`'s vector ``b``.

    Returns -2 when ``b`` is not of the controller's N and M (nothing is
    changed then), else as :func:`controller_round`.
    """
    N = V[2].shape[0]
    M = V[3].shape[0]
    if b.shape[0] != SAMPLE_HEAD + 2 * (N + M) or b[2] != N:
        return -2
    q = SAMPLE_HEAD + N
    th = q + M
    te = th + N
    return controller_round(V, b[0], b[1], b[SAMPLE_HEAD:q], b[q:th], b[th:te], b[te : te + M], u)


@jit_entry
def controller_step_packed(addr, tref, t, F_n, q, th, te, f, u):
    """:func:`controller_round` on the tuple packed at ``addr`` (:mod:`tendonarm._packed`)."""
    return controller_round(load(addr, tref), t, F_n, q, th, te, f, u)


@jit_entry
def controller_step_sampled(addr, tref, b, u):
    """:func:`controller_sampled_round` on the tuple packed at ``addr``."""
    return controller_sampled_round(load(addr, tref), b, u)


class Controller:
    """The layered controller of ``params`` as an object stepped once per control period.

    Parameters
    ----------
    params : SystemParams
        The controller's parameters, references and excitation are read from it.
    q0 : array_like, shape (N,), optional
        Joint angles at rest when the controller starts [rad]; default
        ``params.arm.q0``. The filters start settled there.
    excitation : ndarray, shape (n_steps, N), optional
        Added to the joint torque command, one row per step [Nm]; default the
        white noise ``params.reference`` describes over ``params.duration``
        (as :func:`~tendonarm.sim.simulate` draws it). Zero after the last row.
    rng : int, optional
        Seed of the default excitation; default ``params.seed``.

    Attributes
    ----------
    spec : ControllerSpec

    See Also
    --------
    tendonarm.Plant : The simulated arm, stepped the same way.
    tendonarm.Measurement : What one period reads.
    tendonarm.simulate : The compiled closed loop.
    tendonarm.design_controller : Its gains and matrices.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 4.4 (the layered controller) and 6.2 (the on-line
       estimation).
    .. [2] K. Ohnishi, M. Shibata and T. Murakami, "Motion control for advanced mechatronics,"
       *IEEE/ASME Transactions on Mechatronics*, vol. 1, no. 1, pp. 56-67, 1996 (the disturbance
       observer).
    .. [3] T. Murakami, F. Yu and K. Ohnishi, "Torque sensorless control in
       multidegree-of-freedom manipulator," *IEEE Transactions on Industrial Electronics*, vol. 40,
       no. 2, pp. 259-265, 1993 (the reaction force observer).
    """

    def __init__(
        self,
        params: SystemParams,
        *,
        q0: Any = None,
        excitation: np.ndarray | None = None,
        rng: int | None = None,
    ):
        from tendonarm.sim.simulator import excitation_signal

        self.params = params
        self.spec: ControllerSpec = controller_spec(params)
        N, M = params.n_joints, params.n_tendons
        self._C = self.spec.arrays
        self._buffers = controller_buffers(
            self._C, self.spec.bank.new_state(), np.zeros(self.spec.memory_size), bind=False
        )
        self._z, self._cs = self._buffers.z, self._buffers.cs
        self._log = np.zeros(len(self.spec.channels))
        self._tau = np.zeros(M)
        self._l0 = np.zeros(M)
        self._q, self._th, self._te = np.zeros(N), np.zeros(M), np.zeros(N)
        self._f = np.zeros(M)
        if excitation is None:
            excitation = excitation_signal(params, rng=params.seed if rng is None else rng)
        exc = np.ascontiguousarray(np.asarray(excitation, dtype=np.float64))
        if exc.ndim != 2 or exc.shape[1] != N:
            raise ParameterError(f"excitation must have shape (n_steps, N = {N}), got {exc.shape}")
        self._exc = np.vstack([exc, np.zeros((1, N))])  # the last row: no excitation
        self._q0 = as_array(params.arm.q0 if q0 is None else q0).copy()
        self._count = np.zeros(2, dtype=np.int64)  # steps taken, clipped tension commands
        self._M = M
        self.reset()
        # the kernels' fixed arguments (controller_round's V), packed once when compiled
        self._values = (self._C, self._buffers, self._q, self._th, self._te, self._f,
                        self._exc, self._tau, self._log, self._count)  # fmt: skip
        if is_compiled():
            pk = Packed(self._values)
            self._packed, self._addr, self._tref = pk, pk.addr, pk.tref
            self._round = packed_entry(
                controller_step_packed, pk, types.float64, types.float64,
                ANY_VECTOR, ANY_VECTOR, ANY_VECTOR, ANY_VECTOR, ANY_VECTOR,
            )  # fmt: skip
            self._sampled = packed_entry(controller_step_sampled, pk, ANY_VECTOR, ANY_VECTOR)
        else:  # the same rounds on the tuple itself
            self._addr, self._tref = 0, None
            values = self._values
            self._round = lambda _a, _t, *args: controller_round(values, *args)
            self._sampled = lambda _a, _t, b, u: controller_sampled_round(values, b, u)

    @property
    def k(self) -> int:
        """Steps taken since the start or the last :meth:`reset`."""
        return int(self._count[0])

    @property
    def n_infeasible(self) -> int:
        """Tension commands that had to be clipped since the start or the last :meth:`reset`."""
        return int(self._count[1])

    @property
    def T(self) -> float:
        """Control period [s]."""
        return self._C.T

    @property
    def rest_elongations(self) -> np.ndarray:
        """Spring elongations the controller wants at rest at ``q0`` [m], shape (M,)."""
        return self._l0.copy()

    def reset(self, q0: Any = None) -> None:
        """Start again: filters settled at rest at ``q0``.

        Parameters
        ----------
        q0 : array_like, shape (N,), optional
            Joint angles to start from [rad]; default the constructor's.
        """
        if q0 is not None:
            self._q0 = as_array(q0).copy()
        if self._q0.shape != (self.params.n_joints,):
            raise ParameterError(
                f"q0 must have {self.params.n_joints} entries, got shape {self._q0.shape}"
            )
        self._z[:] = 0.0
        self._cs[:] = 0.0
        self._log[:] = 0.0
        self._tau[:] = 0.0
        controller_init(self._C, self._q0, self._z, self._cs, self._l0)
        self._count[:] = 0

    def step(self, m: Measurement) -> np.ndarray:
        """One control period: the measurement in, the saturated motor torques out.

        Parameters
        ----------
        m : Measurement
            The sample of this period; ``m.t`` is its time [s] (the references
            are functions of it). Call once per control period.

        Returns
        -------
        ndarray, shape (M,)
            Motor torques [Nm], within the torque limit.
        """
        if m.__class__ is SampledMeasurement:
            b = m.sample
            if b is not None:
                u = _empty(self._M)
                if self._sampled(self._addr, self._tref, b, u) >= 0:
                    return u
        q, th, te, f = m.q, m.theta_m, m.tau_ext, m.f
        if f is None:
            f = self._f  # the last tensions given
        try:
            fits = (
                q.dtype is _F64 and th.dtype is _F64 and te.dtype is _F64 and f.dtype is _F64
                and q.ndim == 1 and th.ndim == 1 and te.ndim == 1 and f.ndim == 1
            )  # fmt: skip
        except AttributeError:  # not arrays: the general path converts them
            fits = False
        if fits:
            u = _empty(self._M)
            if self._round(self._addr, self._tref, m.t, m.F_n, q, th, te, f, u) >= 0:
                return u
        return self._step_general(m)

    def _step_general(self, m: Measurement) -> np.ndarray:
        """:meth:`step` for any measurement: copies, converts and checks in Python."""
        try:
            self._q[:] = m.q
            self._th[:] = m.theta_m
            self._te[:] = m.tau_ext
            if m.f is not None:
                self._f[:] = m.f
        except ValueError as exc:
            raise ParameterError(f"measurement of the wrong shape: {exc}") from None
        t = float(m.t)
        if not math.isfinite(t):
            raise ParameterError(f"measurement time must be finite, got {m.t!r}")
        u = _empty(self._M)
        self._round(self._addr, self._tref, t, float(m.F_n), self._q, self._th, self._te,
                    self._f, u)  # fmt: skip
        return u

    @property
    def signals(self) -> dict[str, float]:
        """The controller's channels of the last step (:attr:`ControllerSpec.channels`)."""
        return dict(zip((c for c, _ in self.spec.channels), self._log.tolist(), strict=True))

    @property
    def log_row(self) -> np.ndarray:
        """The last step's controller log row (a copy), columns as :attr:`signals`."""
        return self._log.copy()

    def save_state(self) -> ControllerState:
        """A copy of everything the next step depends on.

        Returns
        -------
        ControllerState
            For :meth:`restore_state`.
        """
        return ControllerState(
            self._z.copy(),
            self._cs.copy(),
            self.k,
            self.n_infeasible,
            self._log.copy(),
            self._tau.copy(),
        )

    def restore_state(self, state: ControllerState) -> None:
        """Continue from a state of :meth:`save_state`.

        Parameters
        ----------
        state : ControllerState
            Saved by a controller of the same parameters.
        """
        if state.z.shape != self._z.shape or state.cs.shape != self._cs.shape:
            raise ParameterError("the saved state belongs to a controller of another layout")
        self._z[:] = state.z
        self._cs[:] = state.cs
        self._log[:] = state.log
        self._tau[:] = state.tau_m
        self._count[:] = (state.k, state.n_infeasible)

    def __repr__(self) -> str:
        return f"Controller({self.params.name!r}, k = {self.k}, t = {self.k * self.T:g} s)"
