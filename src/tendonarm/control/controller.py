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

A step allocates nothing in the kernel; from Python a call costs a few
microseconds (``python_step_us`` in ``tendonarm bench``): the kernel's fixed
arguments are packed once (:mod:`tendonarm._packed`), so a step unboxes an
address, three scalars and the measurement's four arrays, and the kernel
copies those in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types

from tendonarm._jit import is_compiled, jit_hot
from tendonarm._packed import ANY_VECTOR, Packed, load, packed_entry
from tendonarm.control.spec import ControllerSpec, controller_spec
from tendonarm.control.stack import controller_buffers, controller_init, controller_step_kernel
from tendonarm.errors import ParameterError
from tendonarm.model.params import SystemParams, as_array

__all__ = ["Controller", "ControllerState", "Measurement", "controller_step_packed"]

_F64 = np.dtype(np.float64)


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


def compiled_entry(kernel, *args):
    """``kernel``'s compiled entry point for these argument types (the kernel itself uncompiled).

    Calling the entry point skips the dispatcher's type resolution, which for
    the kernels' parameter tuples (a hundred fields) costs more than the step
    itself. The caller must always pass arguments of exactly these types.
    """
    if not is_compiled():
        return kernel
    sig = tuple(kernel.typeof_pyval(a) for a in args)
    kernel.compile(sig)  # or load it from the cache; nothing runs
    return kernel.overloads[sig].entry_point


@jit_hot
def controller_step_packed(addr, tref, t, F_n, k, q, th, te, f):
    """:func:`controller_step_kernel` on the arguments packed at ``addr``, measurement copied in.

    The packed tuple is ``(C, Z, q_m, th_m, tau_ext_m, f_true, excitation,
    tau_m, log)``; ``q, th, te, f`` are the measurement's arrays and ``k`` the
    step, which picks the excitation row (the last, zero, row after the end).
    Returns the number of clipped tension commands, or -1 when ``t`` is not
    finite and -2 when an array has the wrong length (nothing is changed then).
    """
    C, Z, q_m, th_m, te_m, f_true, exc, tau_m, log = load(addr, tref)
    if (
        q.shape[0] != q_m.shape[0]
        or th.shape[0] != th_m.shape[0]
        or te.shape[0] != te_m.shape[0]
        or f.shape[0] != f_true.shape[0]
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
    last = exc.shape[0] - 1
    row = exc[min(k, last)]
    return controller_step_kernel(C, Z, t, q_m, th_m, te_m, F_n, f_true, row, tau_m, log)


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
    k : int
        Steps taken since the start or the last :meth:`reset`.
    n_infeasible : int
        Tension commands that had to be clipped.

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
            self._C, self.spec.bank.new_state(), np.zeros(self.spec.memory_size)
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
        self._rows = list(self._exc)  # one view per step's excitation, made once
        self.reset()
        # the kernel's arguments; step() sets the time (2), F_n (6) and the excitation row (8)
        self._argv = [self._C, self._buffers, 0.0, self._q, self._th, self._te, 0.0, self._f,
                      self._rows[0], self._tau, self._log]  # fmt: skip
        self._entry = None  # the unpacked kernel's, made when first needed
        self._fast = None
        if is_compiled():
            self._packed = Packed(
                (self._C, self._buffers, self._q, self._th, self._te, self._f, self._exc,
                 self._tau, self._log)
            )  # fmt: skip
            self._fast = packed_entry(
                controller_step_packed, self._packed, types.float64, types.float64,
                types.int64, ANY_VECTOR, ANY_VECTOR, ANY_VECTOR, ANY_VECTOR,
            )  # fmt: skip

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
        self.k = 0
        self.n_infeasible = 0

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
        if self._fast is not None:
            q, th, te, f = m.q, m.theta_m, m.tau_ext, m.f
            if f is None:
                f = self._f
            try:
                fits = (
                    q.dtype is _F64 and th.dtype is _F64 and te.dtype is _F64 and f.dtype is _F64
                    and q.ndim == 1 and th.ndim == 1 and te.ndim == 1 and f.ndim == 1
                )  # fmt: skip
            except AttributeError:  # not arrays: the general path converts them
                fits = False
            if fits:
                pk = self._packed
                n = self._fast(pk.addr, pk.tref, m.t, m.F_n, self.k, q, th, te, f)
                if n >= 0:
                    self.n_infeasible += n
                    self.k += 1
                    return self._tau.copy()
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
        argv = self._argv
        argv[2] = t
        argv[6] = float(m.F_n)
        k = self.k
        argv[8] = self._rows[k] if k < len(self._rows) else self._rows[-1]
        if self._entry is None:
            self._entry = compiled_entry(controller_step_kernel, *argv)
        self.n_infeasible += self._entry(*argv)
        self.k = k + 1
        return self._tau.copy()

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
        self.k = state.k
        self.n_infeasible = state.n_infeasible

    def __repr__(self) -> str:
        return f"Controller({self.params.name!r}, k = {self.k}, t = {self.k * self.T:g} s)"
