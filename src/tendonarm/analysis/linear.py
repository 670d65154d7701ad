"""The linearized one-joint position loop, q^d -> q, with python-control (thesis 5.6, Fig. 5.8).

(And the static force of the force task from the position loop's stiffness,
:func:`predicted_press_force`, the independent check of E6's steady forces.)

One joint of inertia ``M`` and viscous friction ``b`` in contact with a
Kelvin-Voigt environment ``(Ke, De)`` is driven by the joint controller of
4.4.3 (Figure 4.8)::

    (M s^2 + b s) q = G_tau(s) [F(s) q^d + C(s) (q^d - q) + E_hat(s) q] - (Ke + De s) q

with

- ``C(s) = (Kp + Kd s) wc / (s + wc)``, the PD with filter whose gains place a
  triple pole at ``-qTC`` for ``M s^2 + b s``
  (:func:`~tendonarm.control.design.triple_pole_gains`);
- ``F(s) = Mn s^2 + b s``, the feed-forward of the arm dynamics (4.17), optional;
- ``E_hat(s) = Ke_hat + De_hat V(s)``, the feedback of the estimated environment
  torque (chapter 5.6, 6), ``V(s) = s wv/(s + wv)`` the controller's
  pseudo-derivative at ``velocity_cut`` (ideal ``V = s`` when ``velocity_cut``
  is None); ``E_hat = 0`` without the feedback;
- ``G_tau(s) = (wf/(s + wf))^4``, the equivalent tension loop G_F of (4.16):
  the joint torque follows its command through the 4th-order 150 rad/s
  pre-filter (``fCcut``); None drops it (an ideal torque source).

Hence the closed loop (the environment's contact offset ``q_c`` only shifts
the operating point)::

    T(s) = q/q^d = G_tau (F + C) / (M s^2 + (b + De) s + Ke + G_tau (C - E_hat)).

At s = 0, ``T(0) = Kp / (Kp + Ke - Ke_hat)``: without the feedback
``Kp / (Kp + Ke)`` (the PD's static error against a stiff environment), with
exact feedback ``Ke_hat = Ke`` exactly 1 (0 dB), whatever the filters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

import control
from tendonarm.control.design import design_controller
from tendonarm.control.force import controller_model
from tendonarm.control.spec import controller_spec
from tendonarm.errors import ParameterError
from tendonarm.model.params import SystemParams

__all__ = [
    "JointLoop",
    "PressPrediction",
    "closed_loop",
    "dc_gain_db",
    "joint_loop",
    "normal_stiffness",
    "predicted_dc_gain_db",
    "predicted_press_force",
]


@dataclass(frozen=True)
class JointLoop:
    """Numbers of the linearized one-joint loop.

    Attributes
    ----------
    inertia : float
        Joint inertia ``M`` of the plant [kg m^2].
    nominal_inertia : float
        ``Mn``, the controller's model of it (feed-forward) [kg m^2].
    friction : float
        Joint viscous friction ``b`` [Nm s/rad].
    Kp, Kd, wc : float
        PD with filter [Nm/rad], [Nm s/rad], [rad/s] (``cp.qKp``, ``cp.qKd``, ``cp.qcut``).
    Ke, De : float
        The true environment [Nm/rad], [Nm s/rad].
    Ke_hat, De_hat : float
        The controller's estimate used by the feedback of tau_env.
    velocity_cut : float or None
        Pseudo-derivative cut-off of the damping compensation [rad/s].
    torque_cut : float or None
        Cut-off of the 4th-order tension loop G_F [rad/s] (``fCcut``).
    feedforward : bool
        Whether ``F(s) = Mn s^2 + b s`` is included.
    qTC : float
        The designed triple pole [rad/s].
    """

    inertia: float
    nominal_inertia: float
    friction: float
    Kp: float
    Kd: float
    wc: float
    Ke: float
    De: float
    Ke_hat: float
    De_hat: float
    velocity_cut: float | None
    torque_cut: float | None
    feedforward: bool
    qTC: float

    def with_changes(self, **changes: Any) -> JointLoop:
        """A copy with fields replaced.

        Parameters
        ----------
        **changes
            Field names and their new values.

        Returns
        -------
        JointLoop
        """
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields.

        Returns
        -------
        dict
            Field -> float, bool or None.
        """
        return {
            k: (None if v is None else (bool(v) if isinstance(v, bool) else float(v)))
            for k, v in self.__dict__.items()
        }


def joint_loop(
    params: SystemParams,
    *,
    joint: int = 0,
    Ke: float | None = None,
    De: float | None = None,
    Ke_hat: float | None = None,
    De_hat: float | None = None,
    feedforward: bool | None = None,
    velocity_filter: bool = True,
    torque_lag: bool = True,
) -> JointLoop:
    """The one-joint loop of ``params`` (its controller design, its environment).

    Parameters
    ----------
    params : SystemParams
        The joint's inertia is the nominal one of the design (``Mn[j, j]``), which
        is exact for a one-joint arm.
    joint : int
        Joint index j.
    Ke, De : float, optional
        Environment [Nm/rad], [Nm s/rad]; default ``params.environment`` (a
        joint-level contact) or zero.
    Ke_hat, De_hat : float, optional
        The compensation's estimate; default: exact (equal to Ke, De).
    feedforward : bool, optional
        Default ``params.controller.feedforward``.
    velocity_filter : bool
        Model the controller's pseudo-derivative at ``velocity_cut``.
    torque_lag : bool
        Model the tension loop G_F (4th order at ``fCcut``).

    Returns
    -------
    JointLoop

    See Also
    --------
    tendonarm.analysis.closed_loop : Its transfer function.
    tendonarm.analysis.predicted_dc_gain_db : Its static gain.
    tendonarm.design_controller : The gains it reads.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 4.4.3 (the joint angle control) and 5.6 (the experiment
       with and without the feedback of the environment torque).
    .. [2] K. J. Åström and R. M. Murray, *Feedback Systems: An Introduction for Scientists and
       Engineers*, 2nd ed. Princeton University Press, 2021.
    """
    N = params.n_joints
    if not 0 <= joint < N:
        raise ParameterError(f"joint must be in 0..{N - 1}, got {joint}")
    spec = controller_spec(params)  # the running controller's gains and filters
    d = spec.design
    (Kp, Kd, wc), _, _ = spec.joint_pd()
    env = params.environment
    if Ke is None:
        Ke = env.Ke if env.kind == "joint" and env.joint == joint else 0.0
    if De is None:
        De = env.De if env.kind == "joint" and env.joint == joint else 0.0
    cp = params.controller
    Mjj = float(d.Mn[joint, joint])
    return JointLoop(
        inertia=Mjj,
        nominal_inertia=Mjj,
        friction=float(params.arm.friction[joint]),
        Kp=float(Kp[joint]),
        Kd=float(Kd[joint]),
        wc=float(wc[joint]),
        Ke=float(Ke),
        De=float(De),
        Ke_hat=float(Ke if Ke_hat is None else Ke_hat),
        De_hat=float(De if De_hat is None else De_hat),
        velocity_cut=spec.role("vel").cut if velocity_filter else None,
        # G_F, the response the tension pre-filter gives the tension loop
        torque_cut=spec.role("pref").cut if torque_lag else None,
        feedforward=bool(cp.feedforward if feedforward is None else feedforward),
        qTC=float(cp.qTC),
    )


def closed_loop(loop: JointLoop, *, env_feedback: bool) -> control.TransferFunction:
    """``T(s) = q(s)/q^d(s)`` of the loop, with or without the feedback of tau_env.

    Parameters
    ----------
    loop : JointLoop
    env_feedback : bool
        Include ``E_hat(s) = Ke_hat + De_hat V(s)`` in the joint torque command.

    Returns
    -------
    control.TransferFunction
        SISO, continuous time, over the common denominator ``Dg Dc Dv`` (no
        cancellation attempted, so its order is the loop's full order).

    See Also
    --------
    tendonarm.analysis.joint_loop : The loop's numbers.
    tendonarm.analysis.dc_gain_db : Its static gain.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 5.6, Figures 5.8-5.10.
    .. [2] K. J. Åström and R. M. Murray, *Feedback Systems: An Introduction for Scientists and
       Engineers*, 2nd ed. Princeton University Press, 2021.
    """
    P = np.polynomial.polynomial
    # polynomials in ascending powers of s; the loop is assembled over a common
    # denominator so that no numerical pole-zero cancellation is needed
    Nc = np.array([loop.Kp * loop.wc, loop.Kd * loop.wc])  # C = Nc / Dc
    Dc = np.array([loop.wc, 1.0])
    F = np.array([0.0, loop.friction, loop.nominal_inertia]) if loop.feedforward else np.zeros(1)
    if loop.torque_cut is None:
        Ng, Dg = np.ones(1), np.ones(1)
    else:
        wf = loop.torque_cut
        Ng, Dg = np.array([wf**4]), P.polypow(np.array([wf, 1.0]), 4)
    if env_feedback:
        if loop.velocity_cut is None:  # E = Ke_hat + De_hat s
            Ne, Dv = np.array([loop.Ke_hat, loop.De_hat]), np.ones(1)
        else:  # E = Ke_hat + De_hat s wv / (s + wv)
            wv = loop.velocity_cut
            Ne = np.array([loop.Ke_hat * wv, loop.Ke_hat + loop.De_hat * wv])
            Dv = np.array([wv, 1.0])
    else:
        Ne, Dv = np.zeros(1), np.ones(1)
    plant = np.array([loop.Ke, loop.friction + loop.De, loop.inertia])
    num = P.polymul(Ng, P.polymul(P.polyadd(P.polymul(F, Dc), Nc), Dv))
    den = P.polyadd(
        P.polymul(P.polymul(plant, Dg), P.polymul(Dc, Dv)),
        P.polymul(Ng, P.polysub(P.polymul(Nc, Dv), P.polymul(Ne, Dc))),
    )
    num = np.trim_zeros(num, "b")
    den = np.trim_zeros(den, "b")
    scale = den[-1]
    return control.tf(num[::-1] / scale, den[::-1] / scale)


def dc_gain_db(sys: control.TransferFunction) -> float:
    """Static gain of a transfer function in dB.

    Parameters
    ----------
    sys : control.TransferFunction
        A stable SISO system.

    Returns
    -------
    float
        ``20 log10 |T(0)|`` [dB].

    See Also
    --------
    tendonarm.analysis.closed_loop : The transfer function.
    tendonarm.analysis.predicted_dc_gain_db : The same in closed form.
    """
    g = float(np.real(control.dcgain(sys)))
    return 20.0 * math.log10(abs(g))


def predicted_dc_gain_db(loop: JointLoop, *, env_feedback: bool) -> float:
    """The analytic static gain of the joint loop.

    Parameters
    ----------
    loop : JointLoop
        Its ``Kp``, ``Ke`` and ``Ke_hat``.
    env_feedback : bool
        With the feedback of the estimated environment torque (Ke_hat = 0 without).

    Returns
    -------
    float
        ``20 log10(Kp / (Kp + Ke - Ke_hat))`` [dB].

    See Also
    --------
    tendonarm.analysis.dc_gain_db : The same from python-control.
    tendonarm.analysis.joint_loop : The loop's numbers.

    References
    ----------
    .. [1] "Interaction control in a tendon arm mechanism: identification of the environment's
       parameters", Master's thesis; here: 5.6, Table 5.4 (-12.45 dB without the feedback of
       tau_env).
    """
    ke_hat = loop.Ke_hat if env_feedback else 0.0
    return 20.0 * math.log10(loop.Kp / (loop.Kp + loop.Ke - ke_hat))


@dataclass(frozen=True)
class PressPrediction:
    """The static force of the force task, predicted from the position loop's stiffness.

    Attributes
    ----------
    force : float
        Steady contact force [N].
    stiffness : float
        The position loop's stiffness along the surface normal at ``q`` [N/m].
    depth : float
        Steady penetration of the end point [m].
    q : ndarray, shape (N,)
        The contact pose [rad].
    """

    force: float
    stiffness: float
    depth: float
    q: np.ndarray


def normal_stiffness(params: SystemParams, q) -> float:
    """Static stiffness [N/m] of the joint position loop along the surface normal at ``q``.

    At rest the joint PD with filter is ``Kp`` per joint (its D part and
    filter vanish at s = 0) and the feed-forward's gravity is taken at
    ``q^d``, so the arm's joint stiffness is ``K = diag(Kp) + dg/dq``; a
    force along the normal ``n`` moves the end point by ``n^T J K^-1 J^T n``
    per newton along it.

    Parameters
    ----------
    params : SystemParams
        Its controller design and its surface (``environment.wall_normal``).
    q : array_like, shape (N,)
        Joint angles [rad].

    Returns
    -------
    float
        ``1 / (n^T J K^-1 J^T n)`` [N/m].
    """
    from tendonarm.model.arm import end_point_jacobian, gravity_torque

    q = np.asarray(q, dtype=float)
    # the running controller's Kp (controller_spec(params).joint_pd()'s), without building
    # its filters: E6 asks for this stiffness at 60 poses, 10 ms each that way
    Kp = design_controller(controller_model(params)).joint_Kp
    K = np.diag(np.asarray(Kp, dtype=float))
    h = 1e-6
    for j in range(q.size):  # dg/dq by central differences
        e = np.zeros(q.size)
        e[j] = h
        dg = gravity_torque(params.arm, q + e) - gravity_torque(params.arm, q - e)
        K[:, j] += dg / (2 * h)
    a = end_point_jacobian(params.arm, q).T @ np.asarray(params.environment.wall_normal, float)
    return float(1.0 / (a @ np.linalg.solve(K, a)))


def predicted_press_force(params: SystemParams, *, iterations: int = 30) -> PressPrediction:
    """Steady force of the force task with a fixed ``Ke_hat`` and no integral, from statics.

    The reference presses ``d_ref = F_ref / Ke_hat`` beyond the surface at the
    press point and the model's force ``Ke_hat d_ref = F_ref`` is fed forward;
    the arm settles where the object's ``Ke d`` balances it and the position
    loop's stiffness ``Kn`` along the normal (:func:`normal_stiffness`) holds the
    difference, ``Ke d = F_ref + Kn (d_ref - d)``:

        F = Ke (d_ref + F_ref / Kn) / (1 + Ke / Kn).

    ``Kn`` is evaluated at the contact pose, the press point ``d`` deep (inverse
    kinematics), iterated with ``d = F / Ke``. Nothing of a simulation enters.

    Parameters
    ----------
    params : SystemParams
        A force task (``force.reference > 0``) against a wall or object of
        stiffness ``environment.Ke`` [N/m], ``controller.Ke_hat`` [N/m].
    iterations : int
        Fixed-point iterations of the pose.

    Returns
    -------
    PressPrediction
    """
    from tendonarm.control.force import two_link_ik

    if not params.force.enabled:
        raise ParameterError("predicted_press_force needs a force task (force.reference > 0)")
    spec = controller_spec(params)
    C = spec.arrays
    Ke, Ke_hat, F_ref = params.environment.Ke, params.controller.Ke_hat, params.force.reference
    n = np.asarray(params.environment.wall_normal, dtype=float)
    L = np.asarray(params.arm.length, dtype=float)
    d_ref = F_ref / Ke_hat
    F, Kn, q = F_ref, 0.0, np.zeros(2)
    for _ in range(iterations):
        px, py = np.asarray(C.press) - (F / Ke) * n
        q = np.array(two_link_ik(px, py, L[0], L[1], C.elbow, C.qmargin))
        Kn = normal_stiffness(params, q)
        F = Ke * (d_ref + F_ref / Kn) / (1.0 + Ke / Kn)
    return PressPrediction(force=float(F), stiffness=Kn, depth=float(F / Ke), q=q)
