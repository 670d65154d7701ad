"""The controller's on-line estimate at the end of a run, judged as ``identify`` judges a fit.

A run with ``controller.env_compensation = "online"`` ends with an estimate
``(Ke_hat, De_hat)`` of the environment. :class:`OnlineJudge` reads the run's
log (chunk by chunk, as :class:`~tendonarm.control.force_report.RunNotes`
does, so that a streamed run is judged whole) and gives an
:class:`OnlineEstimate`: the final values, their standard deviations from the
kernel's final ``P`` (the logged ``P_Ke``, ``P_De``), whether the estimate has
converged and a verdict (:mod:`tendonarm.ident.materials.inloop` says how).
``simulate`` puts its dict into ``meta["online_estimate"]`` and ``log.json``'s
``meta.online_estimate``; a run without on-line estimation has ``None``
(``null``) there, never a value.

The regressors are rebuilt from the measured channels through the estimator's
own filters: the joint angle ``q_meas`` and torque ``tau_ext_meas`` of the
environment's joint, or for a wall or an object the ``penetration`` [m] and the
force it pressed with (``F_n_meas``, or ``F_n_hat`` with
``controller.force_estimate = "observer"``). The angle noise (the encoder's
quantization ``step^2 / 12`` plus ``sensors.joint_encoder_noise``) is assessed for
joint contacts only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["OnlineEstimate", "OnlineJudge", "online_estimate"]


@dataclass(frozen=True)
class OnlineEstimate:
    """The on-line estimate of a run at its end, judged.

    Attributes
    ----------
    Ke, De : float or None
        Final ``Ke_hat`` [Nm/rad or N/m] and ``De_hat`` [Nm s/rad or N s/m]; None when
        the estimator never updated.
    Ke_std, De_std : float or None
        Their standard deviations ``sqrt(sigma^2 P)`` from the final ``P`` (white errors).
    converged : bool
        The start's pull on the estimate is within two sd or 2 % of it.
    verdict : str
        ``"good"`` or ``"poor: <reason>"``.
    verdict_code : str
        A :class:`~tendonarm.ident.diagnostics.VerdictCode` value.
    reasons, reason_codes : tuple of str
        Every reason of a poor verdict and its code (empty for a good one).
    details : dict
        The figures behind the verdict
        (:meth:`~tendonarm.ident.materials.inloop.InloopJudge.result`).

    Examples
    --------
    >>> OnlineEstimate.from_dict({"Ke": 8.0, "Ke_std": 0.01, "De": 2.5, "De_std": 0.01,
    ...     "converged": True, "verdict": "good", "verdict_code": "good"}).summary()
    'on-line estimate: Ke 8 +- 0.01, De 2.5 +- 0.01, converged; good'
    """

    Ke: float | None
    Ke_std: float | None
    De: float | None
    De_std: float | None
    converged: bool
    verdict: str
    verdict_code: str
    reasons: tuple[str, ...] = ()
    reason_codes: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def good(self) -> bool:
        """True for a good verdict."""
        return self.verdict_code == "good"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OnlineEstimate:
        """From the dict of ``meta["online_estimate"]`` (``log.json``).

        Parameters
        ----------
        d : dict
            Keys of :meth:`to_dict`.

        Returns
        -------
        OnlineEstimate
        """
        return cls(
            d["Ke"], d["Ke_std"], d["De"], d["De_std"], bool(d["converged"]), d["verdict"],
            d["verdict_code"], tuple(d.get("verdict_reasons", ())),
            tuple(d.get("verdict_reason_codes", ())), dict(d.get("details", {})),
        )  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``Ke``, ``Ke_std``, ``De``, ``De_std``, ``converged``, ``verdict``,
        ``verdict_code``, for a poor one ``verdict_reasons`` and ``verdict_reason_codes``,
        and ``details``.

        Returns
        -------
        dict
        """
        out = {"Ke": self.Ke, "Ke_std": self.Ke_std, "De": self.De, "De_std": self.De_std,
               "converged": self.converged, "verdict": self.verdict,
               "verdict_code": self.verdict_code}  # fmt: skip
        if not self.good:
            out["verdict_reasons"] = list(self.reasons)
            out["verdict_reason_codes"] = list(self.reason_codes)
        out["details"] = self.details
        return out

    def summary(self, units: tuple[str, str] = ("", "")) -> str:
        """One line: the values with their sd, converged or not, the verdict.

        Parameters
        ----------
        units : tuple of str
            Units of Ke and De, appended to the values.

        Returns
        -------
        str
        """
        if self.Ke is None:
            return f"on-line estimate: none; {self.verdict}"
        uk, ud = (f" {u}" if u else "" for u in units)
        state = "converged" if self.converged else "not converged"
        return (
            f"on-line estimate: Ke {self.Ke:.4g} +- {self.Ke_std:.2g}{uk}, "
            f"De {self.De:.4g} +- {self.De_std:.2g}{ud}, {state}; {self.verdict}"
        )


class OnlineJudge:
    """Judges a run's on-line estimate from its log, chunk by chunk.

    Parameters
    ----------
    params : SystemParams
        The run (``controller.env_compensation = "online"``; otherwise
        :meth:`result` is None).
    """

    def __init__(self, params):
        self.params = params
        self.judge = None
        cp = params.controller
        if cp.env_compensation != "online":
            return
        from tendonarm.control.spec import controller_spec
        from tendonarm.ident.materials.inloop import InloopJudge
        from tendonarm.model.params import as_array
        from tendonarm.sim.simulator import ENV_UNITS

        spec = controller_spec(params)
        C, bank = spec.arrays, spec.bank

        def coefficients(role):
            i = spec.role(role).first
            n = bank.orders[i]
            return bank.b[i, : n + 1].copy(), bank.a[i, : n + 1].copy()

        self.task = int(C.task_space) == 1
        self.joint = int(C.env_joint)
        self.q_c = float(C.q_c_hat)
        s = params.sensors
        noise = 0.0 if self.task else math.sqrt(s.joint_encoder_step**2 / 12.0
                                                + s.joint_encoder_noise**2)  # fmt: skip
        x0 = math.nan if self.task else float(as_array(params.arm.q0)[self.joint]) - self.q_c
        self._x0 = x0
        self.units = ENV_UNITS[params.environment.kind]
        self._make = lambda x0: InloopJudge(
            C.T, float(C.est_beta), float(C.est_P0), (cp.Ke_hat, cp.De_hat),
            (coefficients("svf_q"), coefficients("svf_dq")), x0=x0,
            regressor_noise=noise, units=self.units,
        )  # fmt: skip

    def add(self, res) -> OnlineJudge:
        """Accumulate one stretch of the run (or the whole run).

        Parameters
        ----------
        res : SimulationResult
            Needs ``Ke_hat``, ``De_hat``, ``P_Ke``, ``P_De``, ``rls_updating`` and the
            measured channels of the module docstring.

        Returns
        -------
        OnlineJudge
            ``self``.
        """
        if self.params.controller.env_compensation != "online":
            return self
        if self.task:
            x = np.asarray(res["penetration"], float).ravel()
            obs = self.params.controller.force_estimate == "observer"
            y = np.asarray(res["F_n_hat" if obs else "F_n_meas"], float).ravel()
        else:
            x = np.asarray(res["q_meas"], float).reshape(len(res.time), -1)[:, self.joint]
            x = x - self.q_c
            y = np.asarray(res["tau_ext_meas"], float).reshape(len(res.time), -1)[:, self.joint]
        if self.judge is None:
            self.judge = self._make(float(x[0]) if self.task else self._x0)
        chan = [np.asarray(res[c], float).ravel() for c in ("Ke_hat", "De_hat", "P_Ke", "P_De")]
        self.judge.add(*chan, np.asarray(res["rls_updating"]).ravel(), x, y)
        return self

    def result(self) -> dict[str, Any] | None:
        """The judgement as ``meta["online_estimate"]`` holds it (:meth:`OnlineEstimate.to_dict`).

        Returns
        -------
        dict or None
            None for a run without on-line estimation.
        """
        if self.params.controller.env_compensation != "online" or self.judge is None:
            return None
        return OnlineEstimate.from_dict(self.judge.result()).to_dict()


def online_estimate(res) -> OnlineEstimate | None:
    """The judged on-line estimate of a run: from its ``meta``, else from its log.

    Parameters
    ----------
    res : SimulationResult
        A run (in memory, or opened from a folder).

    Returns
    -------
    OnlineEstimate or None
        None for a run without on-line estimation.
    """
    if "online_estimate" in res.meta:
        d = res.meta["online_estimate"]
    else:
        d = OnlineJudge(res.params).add(res).result()
    return None if d is None else OnlineEstimate.from_dict(d)
