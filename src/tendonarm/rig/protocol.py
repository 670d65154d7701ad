"""Protocol v1 between a controller and a rig: the one definition of every packet.

Both ends (:mod:`tendonarm.rig.transport`, :mod:`tendonarm.rig.emulator`), the
C header (:mod:`tendonarm.rig.cheader`) and the table of ``docs/rig.md``
(:func:`protocol_table`) are generated from the field tables below. Every
packet is little-endian and of a fixed size: a 24-byte header (magic, protocol
version, packet type, sequence, reflected sequence, the sender's monotonic
time), a payload of fixed-size fields and a CRC32 trailer (zlib's, over every
byte before it). Arrays are sized for at most :data:`MAX_JOINTS` joints and
:data:`MAX_TENDONS` tendons; the handshake states how many are used, the rest
are zero.

Packets are read and written in place (:class:`PacketBuffer`): a
``bytearray`` with numpy views of its fields made once, so that a period
allocates nothing for its packets.
"""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import asdict, dataclass

import numpy as np

from tendonarm.errors import TendonarmError

__all__ = [
    "ARM_CHANNELS",
    "COMMAND",
    "HELLO",
    "MAGIC",
    "MAX_JOINTS",
    "MAX_TENDONS",
    "PACKETS",
    "REFUSE",
    "STATE",
    "VERSION",
    "WELCOME",
    "ArmInfo",
    "HandshakeError",
    "PacketBuffer",
    "PacketSpec",
    "SeqTracker",
    "arm_info",
    "protocol_table",
]

#: protocol version; a peer stating another one is refused at the handshake
VERSION = 1
#: first four bytes of every packet, "TARG" read as a little-endian uint32
MAGIC = 0x47524154
MAX_JOINTS = 6
MAX_TENDONS = 12

# packet types
HELLO, WELCOME, REFUSE, STATE, COMMAND = 1, 2, 3, 4, 5

# flags of ArmInfo.flags (the rig's WELCOME)
FLAG_LOCKSTEP = 1
# bits of ArmInfo.channels: which state fields the rig fills
ARM_CHANNELS = {"q": 1, "theta_m": 2, "tau_ext": 4, "F_n": 8, "f": 16}
# bits of STATE.status
RIG_RUNNING, RIG_SAFE_STOP, RIG_HELD = 1, 2, 4
# bits of COMMAND.status
CTRL_RUNNING, CTRL_CLAMPED, CTRL_HELD = 1, 2, 4

_TYPES = {"u16": ("<u2", "uint16_t", "H"), "u32": ("<u4", "uint32_t", "I"),
          "u64": ("<u8", "uint64_t", "Q"), "f64": ("<f8", "double", "d")}  # fmt: skip

# (name, type, count, unit, meaning)
HEADER = (
    ("magic", "u32", 1, "-", f"0x{MAGIC:08X} ('TARG')"),
    ("version", "u16", 1, "-", f"protocol version ({VERSION})"),
    ("type", "u16", 1, "-", "1 hello, 2 welcome, 3 refuse, 4 state, 5 command"),
    ("seq", "u32", 1, "-", "sender's sequence number, +1 per packet sent"),
    ("ack", "u32", 1, "-", "sequence of the last valid packet received from the peer"),
    ("t_ns", "u64", 1, "ns", "sender's monotonic clock at sending"),
)
TRAILER = (("crc", "u32", 1, "-", "CRC32 (zlib, IEEE 802.3) of every byte before it"),)
_ARM = (
    ("tau_limit", "f64", 1, "Nm", "motor torque limit |tau_m| <= tau_limit"),
    ("n_joints", "u16", 1, "-", f"joints N (<= {MAX_JOINTS})"),
    ("n_tendons", "u16", 1, "-", f"tendons M (<= {MAX_TENDONS})"),
    ("period_ns", "u32", 1, "ns", "control period T"),
    ("channels", "u32", 1, "-", "state fields filled: 1 q, 2 theta_m, 4 tau_ext, 8 F_n, 16 f"),
    ("arm_hash", "u32", 1, "-", "CRC32 of the arm's description (arm_info)"),
    ("flags", "u32", 1, "-", "1: the rig runs in lockstep (one period per command)"),
)
_STATE = (
    ("q", "f64", MAX_JOINTS, "rad", "joint encoders"),
    ("theta_m", "f64", MAX_TENDONS, "rad", "motor encoders"),
    ("tau_ext", "f64", MAX_JOINTS, "Nm", "force sensor, joint torques"),
    ("f", "f64", MAX_TENDONS, "N", "tendon tension sensors (channels bit 16)"),
    ("F_n", "f64", 1, "N", "force sensor, normal force of a task-space contact"),
    ("status", "u32", 1, "-", "1 running, 2 safe stop, 4 this period held the last command"),
    ("hold_ns", "u32", 1, "ns", "time from the command received to this state sent"),
)
_COMMAND = (
    ("tau_m", "f64", MAX_TENDONS, "Nm", "motor torques, clamped to the limit"),
    ("status", "u32", 1, "-", "1 running, 2 a torque was clamped, 4 held (no fresh state)"),
    ("stop", "u32", 1, "-", "1: stop now (safe stop, zero torque)"),
)


@dataclass(frozen=True)
class PacketSpec:
    """One packet type: its number, name and payload fields.

    Attributes
    ----------
    type : int
        The header's ``type``.
    name : str
    what : str
        Who sends it, when.
    payload : tuple
        ``(name, type, count, unit, meaning)`` per field, in order.
    """

    type: int
    name: str
    what: str
    payload: tuple

    @property
    def fields(self) -> tuple:
        """Header, payload and trailer fields, in wire order."""
        return HEADER + self.payload + TRAILER

    @property
    def dtype(self) -> np.dtype:
        """The packet as a packed little-endian numpy structured type."""
        fields = [(n, _TYPES[t][0], (c,)) for n, t, c, *_ in self.fields]
        return np.dtype([f if f[2] != (1,) else f[:2] for f in fields])

    @property
    def size(self) -> int:
        """Bytes on the wire."""
        return self.dtype.itemsize


PACKETS = {
    HELLO: PacketSpec(HELLO, "hello", "controller -> rig at the handshake: its arm", _ARM),
    WELCOME: PacketSpec(WELCOME, "welcome", "rig -> controller: accepted, the rig's arm", _ARM),
    REFUSE: PacketSpec(REFUSE, "refuse", "rig -> controller: refused, the rig's arm", _ARM),
    STATE: PacketSpec(STATE, "state", "rig -> controller: the sensors, once per period", _STATE),
    COMMAND: PacketSpec(COMMAND, "command", "controller -> rig: once per period", _COMMAND),
}
_HEADER_DTYPE = np.dtype([(n, _TYPES[t][0]) for n, t, *_ in HEADER])
HEADER_SIZE = _HEADER_DTYPE.itemsize  # 24
_COUNTERS_AT = _HEADER_DTYPE.fields["seq"][1]
# the header and the trailer as struct formats: one call reads or writes them (a period's
# packets are read and written without numpy scalar indexing)
_HEADER_STRUCT = struct.Struct("<" + "".join(_TYPES[t][2] for _, t, *_ in HEADER))
_COUNTERS = struct.Struct("<" + "".join(_TYPES[t][2] for _, t, *_ in HEADER[3:]))  # seq ack t_ns
_CRC = struct.Struct("<" + _TYPES[TRAILER[0][1]][2])


class HandshakeError(TendonarmError):
    """The two ends disagree on the protocol or the arm: nothing moves."""


class PacketBuffer:
    """One packet in place: a ``bytearray`` and a numpy view of each field.

    Parameters
    ----------
    kind : int
        A packet type (:data:`STATE`, :data:`COMMAND` ...).

    Attributes
    ----------
    buf : bytearray
        The packet's bytes.
    f : dict of str to ndarray
        A writable view of each field: shape (1,) for a scalar, (count,) for
        an array.
    seq, ack : int
        The header's counters of the last packet :meth:`check` found valid (-1 before).
    """

    def __init__(self, kind: int):
        self.spec = PACKETS[kind]
        self.size = self.spec.size
        self.buf = bytearray(self.size)
        self.view = memoryview(self.buf)
        rec = np.frombuffer(self.buf, dtype=self.spec.dtype)
        self.f = {n: rec[n].reshape(-1) for n, *_ in self.spec.fields}
        self.f["magic"][0] = MAGIC
        self.f["version"][0] = VERSION
        self.f["type"][0] = kind
        self._body = self.view[: self.size - 4]
        self._crc_at = self.size - _CRC.size
        self.seq = self.ack = -1

    def seal(self, seq: int, ack: int, t_ns: int) -> memoryview:
        """Write the header's counters and time and the CRC; return the bytes to send.

        Parameters
        ----------
        seq, ack : int
            This packet's sequence and the peer's last valid one.
        t_ns : int
            The sender's monotonic time [ns].

        Returns
        -------
        memoryview
            The whole packet.
        """
        _COUNTERS.pack_into(self.buf, _COUNTERS_AT, seq, ack, t_ns)
        _CRC.pack_into(self.buf, self._crc_at, zlib.crc32(self._body))
        return self.view

    def check(self, nbytes: int) -> str:
        """Validate bytes received into :attr:`buf`: ``"ok"`` or what is wrong.

        The header's ``seq`` and ``ack`` of a packet found ``"ok"`` are then
        :attr:`seq` and :attr:`ack`.

        Parameters
        ----------
        nbytes : int
            How many bytes arrived.

        Returns
        -------
        str
            ``"ok"``, ``"size"``, ``"magic"``, ``"crc"``, ``"version"`` or ``"type"``.
        """
        if nbytes != self.size:
            return "size"
        magic, version, kind, seq, ack, _ = _HEADER_STRUCT.unpack_from(self.buf)
        if magic != MAGIC:
            return "magic"
        if zlib.crc32(self._body) != _CRC.unpack_from(self.buf, self._crc_at)[0]:
            return "crc"
        if version != VERSION:
            return "version"
        if kind != self.spec.type:
            return "type"
        self.seq, self.ack = seq, ack
        return "ok"


def peek_header(data: bytes) -> dict[str, int] | None:
    """The header of ``data`` whatever its type or version (None if too short or no magic).

    Parameters
    ----------
    data : bytes
        A received datagram.

    Returns
    -------
    dict or None
        ``magic``, ``version``, ``type``, ``seq``, ``ack``, ``t_ns``.
    """
    if len(data) < HEADER_SIZE:
        return None
    h = np.frombuffer(data, dtype=_HEADER_DTYPE, count=1)[0]
    if int(h["magic"]) != MAGIC:
        return None
    return {n: int(h[n]) for n, *_ in HEADER}


class SeqTracker:
    """Sequence numbers of one direction: accepts only newer packets, counts the rest.

    Attributes
    ----------
    last : int
        The newest sequence accepted (-1 before the first).
    lost, duplicated, out_of_order : int
        Packets never seen (gaps), seen twice, arriving after a newer one.
    """

    def __init__(self):
        self.last = -1
        self.lost = 0
        self.duplicated = 0
        self.out_of_order = 0

    def accept(self, seq: int) -> bool:
        """Whether packet ``seq`` is new (then it becomes :attr:`last`).

        Parameters
        ----------
        seq : int

        Returns
        -------
        bool
        """
        if seq > self.last:
            if self.last >= 0:
                self.lost += seq - self.last - 1
            self.last = seq
            return True
        if seq == self.last:
            self.duplicated += 1
        else:
            self.out_of_order += 1
            self.lost -= 1  # counted as lost when the gap was seen; it came, late
        return False


@dataclass(frozen=True)
class ArmInfo:
    """What each end states at the handshake.

    Attributes
    ----------
    version : int
        Protocol version.
    n_joints, n_tendons : int
    period_ns : int
        Control period [ns].
    tau_limit : float
        Motor torque limit [Nm].
    channels : int
        Bits of :data:`ARM_CHANNELS`: the state fields the rig fills.
    arm_hash : int
        CRC32 of the arm's description.
    flags : int
        1: the rig runs in lockstep.
    """

    version: int
    n_joints: int
    n_tendons: int
    period_ns: int
    tau_limit: float
    channels: int
    arm_hash: int
    flags: int = 0

    def write(self, pkt: PacketBuffer) -> None:
        """Fill a hello, welcome or refuse packet.

        Parameters
        ----------
        pkt : PacketBuffer
        """
        for name, *_ in _ARM:
            pkt.f[name][0] = getattr(self, name)
        pkt.f["version"][0] = self.version

    @classmethod
    def read(cls, pkt: PacketBuffer) -> ArmInfo:
        """The description in a hello, welcome or refuse packet.

        Parameters
        ----------
        pkt : PacketBuffer

        Returns
        -------
        ArmInfo
        """
        vals = {n: pkt.f[n][0].item() for n, *_ in _ARM}
        return cls(version=int(pkt.f["version"][0]), **vals)

    def mismatch(self, rig: ArmInfo, ours: str = "controller", theirs: str = "rig") -> str | None:
        """One line naming every value that differs, both sides' (None if they agree).

        Parameters
        ----------
        rig : ArmInfo
            The other end's description.
        ours, theirs : str
            How the line names the two ends.

        Returns
        -------
        str or None
        """
        diffs = []
        for name in ("version", "n_joints", "n_tendons", "period_ns", "tau_limit", "arm_hash"):
            a, b = getattr(self, name), getattr(rig, name)
            if a != b:
                fmt = (lambda v: f"0x{v:08x}") if name == "arm_hash" else (lambda v: f"{v:g}")
                label = "protocol version" if name == "version" else name
                diffs.append(f"{label}: {ours} {fmt(a)}, {theirs} {fmt(b)}")
        return "; ".join(diffs) or None


def arm_info(params, *, channels: int | None = None, flags: int = 0) -> ArmInfo:
    """The :class:`ArmInfo` of a scenario: sizes, period, limit, hash of its arm.

    The hash covers what a controller assumes of the hardware: the arm, the
    motors, the tendon routing ``Jj``, the springs, the sensors and the period
    (not the environment, the references or the controller's gains).

    Parameters
    ----------
    params : SystemParams
    channels : int, optional
        Bits of :data:`ARM_CHANNELS`; default every field.
    flags : int

    Returns
    -------
    ArmInfo

    Raises
    ------
    HandshakeError
        The arm has more joints or tendons than protocol v1 carries.
    """
    N, M = params.n_joints, params.n_tendons
    if N > MAX_JOINTS or M > MAX_TENDONS:
        raise HandshakeError(
            f"protocol v{VERSION} carries at most {MAX_JOINTS} joints and {MAX_TENDONS} "
            f"tendons; {params.name} has {N} and {M}"
        )
    d = params.to_dict()
    arm = {k: d.get(k) for k in ("arm", "motor", "Jj", "plant_spring", "hysteresis", "sensors")}
    arm["T"] = params.controller.T
    blob = json.dumps(arm, sort_keys=True, default=str).encode()
    return ArmInfo(
        version=VERSION,
        n_joints=N,
        n_tendons=M,
        period_ns=round(params.controller.T * 1e9),
        tau_limit=float(params.motor.torque_limit),
        channels=sum(ARM_CHANNELS.values()) if channels is None else channels,
        arm_hash=zlib.crc32(blob),
        flags=flags,
    )


def protocol_table() -> str:
    """Every packet of protocol v1 as Markdown tables: offset, field, type, count, unit, meaning.

    Returns
    -------
    str
        The text ``docs/rig.md`` carries (a test checks that it does).
    """
    out = []
    for spec in PACKETS.values():
        out.append(f"**{spec.name}** (type {spec.type}, {spec.size} bytes): {spec.what}\n")
        out.append("| offset | field | type | count | unit | meaning |")
        out.append("| ---: | --- | --- | ---: | --- | --- |")
        dt = spec.dtype
        for name, typ, count, unit, what in spec.fields:
            off = dt.fields[name][1]
            out.append(f"| {off} | `{name}` | {typ} | {count} | {unit} | {what} |")
        out.append("")
    return "\n".join(out)


def as_dict(info: ArmInfo) -> dict:
    """``info`` as a JSON-ready dict (for log.json)."""
    return asdict(info)
