"""Running the controller on a rig: protocol v1, transports, the real-time loop, an emulator.

See ``docs/rig.md``. :func:`run` steps a
:class:`~tendonarm.control.controller.Controller` against a rig behind a
:class:`Transport` (:class:`UdpTransport` by default);
:class:`~tendonarm.rig.emulator.Emulator` is a simulated rig behind the same
protocol.
"""

from tendonarm.rig.loop import RigRun, run
from tendonarm.rig.transport import Command, LinkStats, RigState, Transport, UdpTransport

__all__ = ["Command", "LinkStats", "RigRun", "RigState", "Transport", "UdpTransport", "run"]
