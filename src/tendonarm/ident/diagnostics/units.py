"""The units of an identified contact, the one table of them: :class:`ContactUnits`.

A joint contact is identified from an angle [rad] and a torque [Nm]; a Cartesian one
(a wall or an object, ``identify_contact(surface_known=True)``) from a penetration [m]
and a normal force [N]. Every parameter's unit follows from those two.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["JOINT", "TASK_SPACE", "ContactUnits"]


@dataclass(frozen=True)
class ContactUnits:
    """Units of a contact's measured signals and of its identified parameters.

    Parameters
    ----------
    angle : str
        Unit of the angle or penetration (``"rad"`` or ``"m"``).
    torque : str
        Unit of the torque or force (``"Nm"`` or ``"N"``).
    torque_word : str
        What the measured effort is called in text (``"torque"`` or ``"force"``).
    """

    angle: str
    torque: str
    torque_word: str

    @property
    def parameters(self) -> dict[str, str]:
        """The unit of each reported parameter (``Ke``, ``De``, ``k``, ``n``, ``lambda``,
        ``q_c``, ``torque_offset``); ``"-"`` for the dimensionless exponent ``n``."""
        a, f = self.angle, self.torque
        return {
            "Ke": f"{f}/{a}", "De": f"{f} s/{a}", "k": f"{f}/{a}^n", "n": "-",
            "lambda": f"{f} s/{a}^(n+1)", "q_c": a, "torque_offset": f,
        }  # fmt: skip

    def parameters_of(self, model: str) -> dict[str, str]:
        """The unit of each parameter of one model (the standard linear solid's ``k`` is a
        stiffness, Hunt-Crossley's ``k`` is per ``angle^n``).

        Parameters
        ----------
        model : {"kv", "hc", "sls", "hcu", "zhc"}

        Returns
        -------
        dict of str to str
        """
        a, f = self.angle, self.torque
        out = dict(self.parameters)
        if model == "sls":
            out.update({"k": f"{f}/{a}", "k_m": f"{f}/{a}", "tau_r": "s"})
        elif model == "hcu":
            out.update({"rho": "-", "m": "-"})
        elif model == "zhc":
            out.update({"k_m": f"{f}/{a}", "tau_r": "s", "J_s": f"{f} s^2/{a}"})
        return out

    def of(self, name: str, model: str = "kv") -> str:
        """The unit of parameter ``name`` as a summary line prints it (``""`` for ``n``).

        Parameters
        ----------
        name : str
            A key of :meth:`parameters_of`.
        model : str
            The model whose parameter it is.

        Returns
        -------
        str
        """
        unit = self.parameters_of(model)[name]
        return "" if unit == "-" else unit


#: A joint contact: angle [rad], torque [Nm].
JOINT = ContactUnits("rad", "Nm", "torque")
#: A Cartesian contact: penetration [m], normal force [N].
TASK_SPACE = ContactUnits("m", "N", "force")
