"""Encode and decode the frames of ``fowt.dbc`` with cantools, plus their E2E protection.

Every frame carries, per the DBC:

* byte 0: CRC-8/SAE-J1850 (polynomial 0x1D, init 0xFF, xor-out 0xFF, not reflected; the
  ``Crc_CalculateCRC8`` of AUTOSAR E2E profiles 1/2) over the message's ``E2E_DataID`` byte
  followed by data bytes 1..7, see :mod:`can_bridge.crc8`;
* bits 8..11: a 4-bit alive counter, +1 (mod 16) per frame of that message.

Scales are powers of two, so a decoded float is exactly ``raw * 2**-k``. Physical values are
quantised here with the project's one rule (round half up, :mod:`codegen.rounding`), and a
value outside the DBC ``[min|max]`` raises :class:`CodecError` naming the field: it is never
wrapped or saturated silently (:func:`saturate` is the explicit clamp a sensor applies).
"""

from __future__ import annotations

import enum
import math
from math import floor, ldexp
from dataclasses import dataclass
from fractions import Fraction
from collections.abc import Callable
from functools import cache
from operator import itemgetter
from importlib import resources
from typing import Any

import can
import cantools
from cantools.database.can import Database, Message

from can_bridge.crc8 import INIT as CRC_INIT, TABLE as CRC_TABLE, XOR_OUT as CRC_XOR_OUT
from codegen.rounding import round_half_up

ALIVE_MOD = 16
SEQ_MOD = 4096
DBC_NAME = "fowt.dbc"

SENSORS_A = "SENSORS_A"
SENSORS_B = "SENSORS_B"
PITCH_CMD = "PITCH_CMD"
CTRL_STATUS = "CTRL_STATUS"
HEARTBEAT_SIM = "HEARTBEAT_SIM"
HEARTBEAT_ECU = "HEARTBEAT_ECU"


class CodecError(ValueError):
    """A frame or value that the contract rejects; the message names the field."""


class Mode(enum.IntEnum):
    """ECU mode (``VAL_ ... MODE`` in the DBC). 0 is ``INIT`` so a zeroed state is valid."""

    INIT = 0
    NORMAL = 1
    HOLD = 2
    RAMP_TO_SAFE = 3
    SAFE = 4


class Fault(enum.IntFlag):
    """Fault bits of CTRL_STATUS; bit i of this flag is DBC bit 16 + i."""

    NONE = 0
    TIMEOUT = 1
    CRC = 2
    ALIVE_REPEAT = 4
    ALIVE_JUMP = 8
    STALE = 16
    OUT_OF_RANGE = 32


_FAULT_SIGNALS = {
    Fault.TIMEOUT: "FAULT_TIMEOUT",
    Fault.CRC: "FAULT_CRC",
    Fault.ALIVE_REPEAT: "FAULT_ALIVE_REPEAT",
    Fault.ALIVE_JUMP: "FAULT_ALIVE_JUMP",
    Fault.STALE: "FAULT_STALE",
    Fault.OUT_OF_RANGE: "FAULT_OUT_OF_RANGE",
}
#: (bit of Fault, its CTRL_STATUS signal)
FAULT_BITS = tuple((int(bit), sig) for bit, sig in _FAULT_SIGNALS.items())


class E2EStatus(enum.Enum):
    """Result of the end-to-end check of one received frame."""

    OK = "ok"
    CRC_ERROR = "crc_error"
    ALIVE_REPEAT = "alive_repeat"
    ALIVE_JUMP = "alive_jump"


@dataclass(frozen=True)
class E2EResult:
    """E2E verdict; ``lost`` is how many frames the alive counter says were skipped."""

    status: E2EStatus
    alive: int
    lost: int = 0

    @property
    def ok(self) -> bool:
        return self.status is E2EStatus.OK


@dataclass(frozen=True)
class Sensors:
    """One controller sample of measurements (SENSORS_A + SENSORS_B); the fields are named as
    the simulator's Measurement (sim_python.controller) and carried by :data:`SENSOR_SIGNALS`."""

    seq: int  #: sample number mod 4096
    rotor_speed_rpm: float
    platform_pitch_deg: float
    platform_pitch_rate_deg_s: float
    blade_pitch_deg: float


#: which DBC signal carries each Sensors field (ranges and scales: the DBC)
SENSOR_SIGNALS = (("rotor_speed_rpm", SENSORS_A, "ROTOR_SPEED"),
                  ("platform_pitch_rate_deg_s", SENSORS_A, "PLATFORM_PITCH_RATE"),
                  ("platform_pitch_deg", SENSORS_B, "PLATFORM_PITCH"),
                  ("blade_pitch_deg", SENSORS_B, "BLADE_PITCH"))


@dataclass(frozen=True)
class Command:
    """PITCH_CMD: the controller's answer to sensor sample ``seq``."""

    seq: int  #: echo of Sensors.seq
    pitch_cmd_deg: float  #: -5..95 deg, Q.16
    mode: Mode = Mode.NORMAL


@dataclass(frozen=True)
class Status:
    """CTRL_STATUS: ECU mode, faults, controller flags and the adaptation norm."""

    mode: Mode
    faults: Fault = Fault.NONE
    ctrl_flags: int = 0  #: low 16 bits of the step flags
    w_norm: float = 0.0  #: |w|, 0..4096, Q.12


@dataclass(frozen=True)
class Heartbeat:
    """HEARTBEAT_SIM or HEARTBEAT_ECU (``node`` is "SIM" or "ECU")."""

    node: str
    state: int
    uptime_ms: int


@cache
def database() -> Database:
    """The DBC contract, loaded once from the package data."""
    text = resources.files("can_bridge").joinpath(DBC_NAME).read_text(encoding="ascii")
    db = cantools.database.load_string(text, database_format="dbc")
    assert isinstance(db, Database)
    for msg in db.messages:
        _check_layout(msg)
    return db


def _check_layout(msg: Message) -> None:
    # The E2E code below assumes CRC in byte 0 and the alive counter at bits 8..11.
    crc, alive = msg.get_signal_by_name("CRC"), msg.get_signal_by_name("ALIVE")
    if (crc.start, crc.length, alive.start, alive.length) != (0, 8, 8, 4):
        raise CodecError(f"{msg.name}: CRC must be 0|8 and ALIVE 8|4 in {DBC_NAME}")
    if msg.dbc is None or "E2E_DataID" not in msg.dbc.attributes:
        raise CodecError(f"{msg.name}: missing E2E_DataID attribute in {DBC_NAME}")


def message(name: str) -> Message:
    """The cantools message ``name``; unknown names raise :class:`CodecError`."""
    try:
        return database().get_message_by_name(name)
    except KeyError:
        raise CodecError(f"unknown message {name!r}") from None


@cache
def data_id(name: str) -> int:
    """The per-message E2E Data ID byte that seeds the CRC."""
    msg = message(name)
    assert msg.dbc is not None
    return int(msg.dbc.attributes["E2E_DataID"].value)


def frame_crc(name: str, data: bytes) -> int:
    """CRC-8 of a frame: over its Data ID byte, then bytes 1.. (byte 0 holds the CRC)."""
    return _crc_after(_crc_seed(name), data)


@cache
def _crc_seed(name: str) -> int:
    """The CRC register after the Data ID byte (crc8's table step from its initial value)."""
    return CRC_TABLE[CRC_INIT ^ data_id(name)]


def _crc_after(crc: int, data: bytes) -> int:
    """crc8 continued from ``crc`` over bytes 1.. of ``data``, with its final xor."""
    for byte in data[1:]:  # the loop the layouts' compiled crc unrolls (the tests' reference)
        crc = CRC_TABLE[crc ^ byte]
    return crc ^ CRC_XOR_OUT


@cache
def scale_bits(name: str, signal: str) -> int:
    """k such that the signal's scale is 2**-k (0 for integer signals)."""
    sig = message(name).get_signal_by_name(signal)
    frac = Fraction(sig.scale)
    if frac.numerator != 1 or frac.denominator & (frac.denominator - 1):
        raise CodecError(f"{name}.{signal}: scale {sig.scale} is not 2**-k")
    return frac.denominator.bit_length() - 1


def quantize(name: str, signal: str, value: float) -> int:
    """Physical value -> raw integer (round half up), range-checked against the DBC."""
    f = _fields(name).get(signal)
    if f is None:
        raise CodecError(f"{name}: unknown signal {signal!r}")
    return _quantize_field(name, f, value)


def _quantize_field(name: str, f: _Field, value: float) -> int:
    """:func:`quantize` on a compiled field (the same checks, in the same order)."""
    signal = f.name
    if f.k == 0 and type(value) is int and f.lo <= value <= f.hi:
        return value  # counters, flags, modes: already raw
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CodecError(f"{name}.{signal}: expected a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise CodecError(f"{name}.{signal} = {value}: not finite")
    if not f.lo <= value <= f.hi:
        raise CodecError(f"{name}.{signal} = {value}{f.unit} outside [{f.lo_text}, {f.hi_text}]{f.unit}")
    return round_half_up(float(value), f.k)


def saturate(name: str, signal: str, value: float) -> float:
    """Clamp ``value`` to the DBC range of ``name.signal`` (a sensor saturates; NaN is an error)."""
    if math.isnan(value):
        raise CodecError(f"{name}.{signal}: NaN")
    f = _fields(name).get(signal)
    if f is not None:  # float(sig.minimum), float(sig.maximum), read once
        return min(max(value, f.lo), f.hi)
    sig = message(name).get_signal_by_name(signal)
    assert sig.minimum is not None and sig.maximum is not None
    return min(max(value, float(sig.minimum)), float(sig.maximum))


@dataclass(frozen=True)
class CommandFormat:
    """PITCH_CMD.PITCH_CMD as the DBC defines it: raw = deg * 2^frac within [min, max]; the
    safe (feathered) command is the signal's start value (GenSigStartValue)."""

    frac: int
    min_raw: int
    max_raw: int
    safe_raw: int

    def clamp(self, raw: int) -> int:
        return max(self.min_raw, min(self.max_raw, raw))

    def to_deg(self, raw: int) -> float:
        return raw / (1 << self.frac)


@cache
def command_format() -> CommandFormat:
    sig = message(PITCH_CMD).get_signal_by_name(PITCH_CMD)
    k = scale_bits(PITCH_CMD, PITCH_CMD)
    assert sig.minimum is not None and sig.maximum is not None
    if sig.raw_initial is None:
        raise CodecError(f"{PITCH_CMD}.{PITCH_CMD}: the DBC gives no start value (GenSigStartValue: the safe pitch)")
    return CommandFormat(k, round_half_up(float(sig.minimum), k), round_half_up(float(sig.maximum), k),
                         int(sig.raw_initial))


def quantize_command(deg: float) -> float:
    """A pitch command as PITCH_CMD carries it: clamped to the DBC range, then quantised."""
    v = saturate(PITCH_CMD, PITCH_CMD, deg)
    return quantize(PITCH_CMD, PITCH_CMD, v) / (1 << scale_bits(PITCH_CMD, PITCH_CMD))


@dataclass(frozen=True)
class _Field:
    name: str
    start: int
    mask: int
    signed: bool
    k: int  #: scale 2**-k
    lo: float  #: physical range (the DBC's [min|max])
    hi: float
    unit: str
    lo_text: str  #: the range as the DBC writes it (for messages)
    hi_text: str


@dataclass(frozen=True)
class _Layout:
    """A message's signals compiled for packing into and out of one little-endian integer.

    Every signal of the DBC is Intel (little-endian) with a power-of-two scale and no
    offset, so a frame is sum((raw_i & mask_i) << start_i): the same bytes as cantools'
    encode (tests/test_can_codec.py compares them), at a fraction of its cost. The five
    functions are that sum and its inverse as straight-line Python, made once per message
    by :func:`_compile_layout`.
    """

    name: str
    length: int
    fields: tuple[_Field, ...]
    user: tuple[_Field, ...]  #: the fields a caller gives to pack (all but CRC and ALIVE)
    crc_seed: int  #: the CRC register after the Data ID byte
    names: tuple[str, ...]  #: the names of ``fields``
    #: (word) -> the raw integer of every field, in ``fields`` order (no range check)
    raw_list: Callable[[int], list[int]]
    #: (word) -> every field's physical value, in ``fields`` order; a value outside the DBC
    #: range raises CodecError naming it (:func:`unpack`'s checks)
    values: Callable[[int], list[float | int]]
    #: (values of ``user`` in that order, alive) -> payload (:func:`pack`'s checks and errors)
    pack: Callable[[Any, int], bytes]
    #: (raw integer per user signal name, alive) -> payload, or None when a raw is missing, not
    #: an int or outside the range, or the dict holds other keys (:func:`pack_raw` then
    #: takes the values' path, which raises naming the signal)
    pack_raw: Callable[[dict[str, int], int], bytes | None]
    #: (payload of the right length) -> its CRC-8 over the Data ID byte and bytes 1..
    crc: Callable[[bytes], int]


@cache
def _layout(name: str) -> _Layout:
    msg = message(name)
    out = []
    for sig in msg.signals:
        if sig.byte_order != "little_endian" or sig.offset != 0:
            raise CodecError(f"{name}.{sig.name}: only Intel byte order without offset is supported")
        assert sig.minimum is not None and sig.maximum is not None
        out.append(_Field(sig.name, sig.start, (1 << sig.length) - 1, sig.is_signed, scale_bits(name, sig.name),
                          float(sig.minimum), float(sig.maximum), f" {sig.unit}" if sig.unit else "",
                          str(sig.minimum), str(sig.maximum)))
    fields = tuple(out)
    user = tuple(f for f in out if f.name not in ("CRC", "ALIVE"))
    fn = _compile_layout(name, msg.length, fields, user, _crc_seed(name))
    return _Layout(name, msg.length, fields, user, _crc_seed(name), tuple(f.name for f in out),
                   fn["raw_list"], fn["values"], fn["pack"], fn["pack_raw"], fn["crc"])


def _compile_layout(name: str, length: int, fields: tuple[_Field, ...], user: tuple[_Field, ...],
                    seed: int) -> dict[str, Any]:
    """The layout's five functions (see :class:`_Layout`) as Python source with the numbers
    written in, executed once (as dataclasses makes ``__init__``): per field the operations
    of a loop over the fields, in field order, without the loop, its tuples or lookups.

    - Unpack: ``raw = (word >> start) & mask``, signed fields sign-extended as
      ``(raw ^ 2**(n-1)) - 2**(n-1)`` (the same integer as ``raw - 2**n if raw >= 2**(n-1)``),
      value ``raw / 2**k`` (exact); the range check in raw units, ``ceil(lo * 2**k) <= raw <=
      floor(hi * 2**k)`` (the same test as ``lo <= raw / 2**k <= hi`` for an int raw: a
      power-of-two scaling of a float is exact), left out for a field whose bits cannot leave
      the range.
    - Pack: an int in range goes as it is for k = 0; a float in range is rounded half up as
      codegen.rounding.round_half_up's exact case, ``t = value * 2**k; floor(t) + (t - floor(t)
      >= 0.5)`` (``value * 2**k`` is exact: k >= 0 and the range keeps it far from overflow);
      anything else goes to _quantize_field, which raises naming the signal.
    - The CRC: the table steps over bytes 1.., unrolled.
    """
    def rng(f: _Field) -> tuple[str, str]:
        """The range of an int raw as int literals (lo <= raw is ceil(lo) <= raw for an int)."""
        return str(math.ceil(ldexp(f.lo, f.k))), str(math.floor(ldexp(f.hi, f.k)))

    def raw_expr(f: _Field) -> str:
        r = f"(word >> {f.start}) & {f.mask:#x}" if f.start else f"word & {f.mask:#x}"
        if f.signed:
            half = (f.mask + 1) >> 1
            return f"((({r}) ^ {half:#x}) - {half:#x})"
        return f"({r})"

    src = ["def raw_list(word):", "    return [" + ", ".join(raw_expr(f) for f in fields) + "]", "",
           "def values(word):"]
    for i, f in enumerate(fields):
        src.append(f"    r{i} = {raw_expr(f)}")
        rmin, rmax = (-((f.mask + 1) >> 1), f.mask >> 1) if f.signed else (0, f.mask)
        lo, hi = ldexp(f.lo, f.k), ldexp(f.hi, f.k)
        if not (lo <= rmin and rmax <= hi):
            src.append(f"    if not {rng(f)[0]} <= r{i} <= {rng(f)[1]}:")
            src.append(f"        _out_of_range(F[{i}], r{i})")
    src.append("    return [" + ", ".join(f"r{i} / {1 << f.k}" if f.k else f"r{i}" for i, f in enumerate(fields)) + "]")
    src += ["", "def pack(v, alive):"]
    if user:
        src.append("    " + ", ".join(f"v{i}" for i in range(len(user))) + (", = v" if len(user) == 1 else " = v"))
    for i, f in enumerate(user):
        lo, hi = repr(f.lo), repr(f.hi)
        kw = "if"
        if f.k == 0:
            src += [f"    if type(v{i}) is int and {rng(f)[0]} <= v{i} <= {rng(f)[1]}:", f"        r{i} = v{i}"]
            kw = "elif"
        scaled = f"v{i} * {float(1 << f.k)!r}" if f.k else f"v{i}"
        src += [f"    {kw} type(v{i}) is float and {lo} <= v{i} <= {hi}:", f"        t = {scaled}",
                f"        r{i} = floor(t)", f"        r{i} += t - r{i} >= 0.5",
                "    else:", f"        r{i} = _quantize_field(NAME, U[{i}], v{i})"]
    words = [f"((r{i} & {f.mask:#x}) << {f.start})" for i, f in enumerate(user)]
    src.append("    word = " + " | ".join([f"((alive % {ALIVE_MOD}) << 8)"] + words))
    src.append("    return (word | crc(word.to_bytes(LENGTH, 'little'))).to_bytes(LENGTH, 'little')")
    src += ["", "def pack_raw(raws, alive):", "    get = raws.get"]
    for i, f in enumerate(user):
        lo, hi = rng(f)
        src += [f"    r{i} = get({f.name!r})", f"    if type(r{i}) is not int or not {lo} <= r{i} <= {hi}:",
                "        return None"]
    src += [f"    if len(raws) != {len(user)}:", "        return None"]
    src.append("    word = " + " | ".join([f"((alive % {ALIVE_MOD}) << 8)"] + words))
    src.append("    return (word | crc(word.to_bytes(LENGTH, 'little'))).to_bytes(LENGTH, 'little')")
    crc = f"{seed}"
    for j in range(1, length):
        crc = f"T[{crc} ^ data[{j}]]"
    src += ["", "def crc(data):", f"    return {crc} ^ {CRC_XOR_OUT}", ""]
    ns: dict[str, Any] = {"F": fields, "U": user, "NAME": name, "LENGTH": length, "T": CRC_TABLE,
                          "floor": floor, "_quantize_field": _quantize_field,
                          "_out_of_range": lambda f, raw: _out_of_range(name, f, raw)}
    ns["source"] = "\n".join(src)  # for a reader (print(codec._compile_layout(...)["source"]))
    exec(compile(ns["source"], f"<codec layout {name}>", "exec"), ns)
    return ns


def _out_of_range(name: str, f: _Field, raw: int) -> None:
    raise CodecError(f"{name}.{f.name} = {_phys(f, raw)} outside [{f.lo_text}, {f.hi_text}]")


@cache
def _fields(name: str) -> dict[str, _Field]:
    return {f.name: f for f in _layout(name).fields}


def _phys(f: _Field, raw: int) -> float | int:
    return raw if f.k == 0 else raw / (1 << f.k)


def to_raw(name: str, values: dict[str, Any]) -> dict[str, int]:
    """All signals of ``name`` as raw integers (what the C struct and the controller hold)."""
    lay = _layout(name)
    if len(values) != len(lay.fields) or any(f.name not in values for f in lay.fields):
        unknown = sorted(set(values) - {f.name for f in lay.fields})
        if unknown:
            raise CodecError(f"{name}: unknown signal {unknown[0]!r}")
        missing = [f.name for f in lay.fields if f.name not in values]
        raise CodecError(f"{name}: missing signal {missing[0]!r}")
    return {f.name: quantize(name, f.name, float(values[f.name])) for f in lay.fields}


def pack(name: str, values: dict[str, Any], alive: int) -> bytes:
    """Encode message ``name`` (physical values without CRC/ALIVE) and protect it.

    The alive counter is set to ``alive % 16`` and the CRC is computed last.
    """
    if "CRC" in values or "ALIVE" in values:
        raise CodecError(f"{name}: CRC and ALIVE are set by pack(), not by the caller")
    lay = _layout(name)
    if len(values) != len(lay.user):
        to_raw(name, dict(values, CRC=0, ALIVE=0))  # names the unknown or missing signal
    try:
        ordered = [values[f.name] for f in lay.user]
    except KeyError:
        to_raw(name, dict(values, CRC=0, ALIVE=0))
        raise
    return lay.pack(ordered, alive)


def pack_raw(name: str, raws: dict[str, int], alive: int) -> bytes:
    """:func:`pack` of raw integers (``raws[signal] = value * 2**k``, what the C struct holds):
    the bytes :func:`pack` makes of the values ``raw * 2**-k``, which are exact, and the same
    errors (a raw outside the DBC range goes through :func:`pack` to raise them)."""
    data = _layout(name).pack_raw(raws, alive)
    return _pack_values_of(name, raws, alive) if data is None else data


def _pack_values_of(name: str, raws: dict[str, Any], alive: int) -> bytes:
    """pack() of raw * 2**-k for every known signal (the other keys as given: pack names them)."""
    fields = _fields(name)
    return pack(name, {k: v / (1 << fields[k].k) if k in fields and type(v) is int else v
                       for k, v in raws.items()}, alive)


def unpack_raw(name: str, data: bytes) -> dict[str, int] | None:
    """The raw signal integers of a payload without range checks (as the C unpack), or None
    for a payload of the wrong length."""
    raws = unpack_raw_list(name, data)
    return None if raws is None else dict(zip(_layout(name).names, raws))


def unpack_raw_list(name: str, data: bytes) -> list[int] | None:
    """:func:`unpack_raw`'s integers in the layout's field order (positions: :func:`field_index`)."""
    lay = _layout(name)
    if len(data) != lay.length:
        return None
    return lay.raw_list(int.from_bytes(data, "little"))


def unpack(name: str, data: bytes) -> dict[str, float | int]:
    """Decode message ``name`` to physical values (exact), without E2E checks.

    Raises :class:`CodecError` on a wrong length or a value outside the DBC range.
    """
    return dict(zip(_layout(name).names, unpack_values(name, data)))


def unpack_values(name: str, data: bytes) -> list[float | int]:
    """:func:`unpack`'s values in the layout's field order (the same checks and errors)."""
    lay = _layout(name)
    if len(data) != lay.length:
        raise CodecError(f"{name}: length {len(data)}, expected {lay.length}")
    return lay.values(int.from_bytes(data, "little"))


@cache
def field_index(name: str) -> dict[str, int]:
    """Signal name -> its position in the layout (in :func:`unpack_values`, :func:`unpack_raw_list`)."""
    return {f.name: i for i, f in enumerate(_layout(name).fields)}


@cache
def frame_id(name: str) -> int:
    """The frame ID of message ``name``."""
    return int(message(name).frame_id)


def to_message(name: str, data: bytes) -> can.Message:
    """Wrap encoded bytes in a classic 11-bit python-can message (what
    ``can.Message(arbitration_id=..., data=data, is_extended_id=False, is_fd=False)`` makes,
    slot by slot)."""
    msg = can.Message.__new__(can.Message)
    msg.timestamp = 0.0
    msg.arbitration_id = frame_id(name)
    msg.is_extended_id = False
    msg.is_remote_frame = False
    msg.is_error_frame = False
    msg.channel = None
    msg.is_fd = False
    msg.is_rx = True
    msg.bitrate_switch = False
    msg.error_state_indicator = False
    msg.data = bytearray(data)
    msg.dlc = len(msg.data)
    return msg


@cache
def _names() -> dict[int, str]:
    # cantools' get_message_by_frame_id masks the ID with 0xFFFFFFFF for a DBC without J1939
    return {int(m.frame_id): m.name for m in database().messages}


def name_of(frame_id: int) -> str | None:
    """Message name for a frame ID, or None if the DBC does not define it."""
    return _names().get(frame_id)


# ---- typed API -------------------------------------------------------------------------


def _check_seq(seq: int) -> int:
    if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq < SEQ_MOD:
        raise CodecError(f"seq = {seq!r}: expected an int in [0, {SEQ_MOD - 1}]")
    return seq


def pack_sensors(s: Sensors, alive: int) -> tuple[bytes, bytes]:
    """SENSORS_A and SENSORS_B payloads for one sample (same SEQ, same alive value)."""
    return pack_sensor_values(s.seq, [getattr(s, attr) for attr, _, _ in SENSOR_SIGNALS], alive)


def pack_sensor_values(seq: int, values: list[Any], alive: int) -> tuple[bytes, bytes]:
    """:func:`pack_sensors` of ``Sensors(seq, ...)`` given as its fields in :data:`SENSOR_SIGNALS`
    order (no Sensors object made): the same payloads and errors."""
    (lay_a, pick_a), (lay_b, pick_b) = _sensor_plan()
    src = (_check_seq(seq), *values)
    return lay_a.pack(pick_a(src), alive), lay_b.pack(pick_b(src), alive)


@cache
def _sensor_plan() -> tuple[tuple[_Layout, Callable[[tuple[Any, ...]], tuple[Any, ...]]], ...]:
    """SENSORS_A and SENSORS_B: the layout, and what picks its user fields' values, in order,
    out of (SEQ, the values in SENSOR_SIGNALS order)."""
    pos = {(msg, sig): i + 1 for i, (_, msg, sig) in enumerate(SENSOR_SIGNALS)}
    out = []
    for name in (SENSORS_A, SENSORS_B):
        lay = _layout(name)
        pick = [0 if f.name == "SEQ" else pos[(name, f.name)] for f in lay.user]
        # itemgetter of several positions gives a tuple (of one, the value itself)
        out.append((lay, itemgetter(*pick) if len(pick) > 1 else (lambda src, i=pick[0]: (src[i],))))
    return tuple(out)


def unpack_sensors(a: bytes, b: bytes) -> Sensors:
    """Join SENSORS_A and SENSORS_B payloads; their SEQ must agree."""
    v = {SENSORS_A: unpack(SENSORS_A, a), SENSORS_B: unpack(SENSORS_B, b)}
    if v[SENSORS_A]["SEQ"] != v[SENSORS_B]["SEQ"]:
        raise CodecError(f"SENSORS_B.SEQ = {v[SENSORS_B]['SEQ']} differs from SENSORS_A.SEQ = {v[SENSORS_A]['SEQ']}")
    return Sensors(seq=int(v[SENSORS_A]["SEQ"]),
                   **{attr: float(v[msg][sig]) for attr, msg, sig in SENSOR_SIGNALS})


def quantize_sensors(s: Sensors) -> Sensors:
    """The sensors exactly as the ECU will see them after the bus (CAN quantisation)."""
    a, b = pack_sensors(s, 0)
    return unpack_sensors(a, b)


def pack_command(c: Command, alive: int) -> bytes:
    """PITCH_CMD payload."""
    return pack(
        PITCH_CMD,
        {"SEQ": _check_seq(c.seq), "PITCH_CMD": c.pitch_cmd_deg, "MODE": int(c.mode)},
        alive,
    )


def unpack_command(data: bytes) -> Command:
    """Decode a PITCH_CMD payload (no E2E check: use :class:`E2EChecker`)."""
    return Command(*unpack_command_fields(data))


def unpack_command_fields(data: bytes) -> tuple[int, float, Mode]:
    """:func:`unpack_command`'s (seq, pitch_cmd_deg, mode), the same checks, without the Command."""
    v = unpack_values(PITCH_CMD, data)
    seq, pitch, mode = _command_positions()
    return int(v[seq]), float(v[pitch]), _mode(int(v[mode]))


@cache
def _command_positions() -> tuple[int, int, int]:
    i = field_index(PITCH_CMD)
    return i["SEQ"], i["PITCH_CMD"], i["MODE"]


_MODES = {int(m): m for m in Mode}


def _mode(value: int) -> Mode:
    """Mode(value), a dict lookup for the valid values (Enum's call is slow)."""
    m = _MODES.get(value)
    return Mode(value) if m is None else m


def pack_status(st: Status, alive: int) -> bytes:
    """CTRL_STATUS payload."""
    values: dict[str, Any] = {
        "MODE": int(st.mode),
        "CTRL_FLAGS": st.ctrl_flags,
        "W_NORM": st.w_norm,
    }
    faults = int(st.faults)
    for bit, sig in FAULT_BITS:
        values[sig] = 1 if faults & bit else 0
    return pack(CTRL_STATUS, values, alive)


def unpack_status(data: bytes) -> Status:
    """Decode a CTRL_STATUS payload."""
    v = unpack_values(CTRL_STATUS, data)
    i = field_index(CTRL_STATUS)
    faults = 0
    for bit, sig in FAULT_BITS:
        if v[i[sig]]:
            faults |= bit
    return Status(
        mode=_mode(int(v[i["MODE"]])), faults=_fault(faults), ctrl_flags=int(v[i["CTRL_FLAGS"]]),
        w_norm=float(v[i["W_NORM"]]),
    )


@cache
def _fault(bits: int) -> Fault:
    """Fault(bits), made once per combination."""
    return Fault(bits)


def pack_heartbeat(hb: Heartbeat, alive: int) -> bytes:
    """HEARTBEAT_SIM or HEARTBEAT_ECU payload, chosen by ``hb.node``."""
    name = _heartbeat_name(hb.node)
    return pack(name, {"STATE": hb.state, "UPTIME_MS": hb.uptime_ms}, alive)


def unpack_heartbeat(node: str, data: bytes) -> Heartbeat:
    """Decode the heartbeat of ``node`` ("SIM" or "ECU")."""
    v = unpack(_heartbeat_name(node), data)
    return Heartbeat(node=node, state=int(v["STATE"]), uptime_ms=int(v["UPTIME_MS"]))


def _heartbeat_name(node: str) -> str:
    if node not in ("SIM", "ECU"):
        raise CodecError(f"heartbeat node = {node!r}: expected 'SIM' or 'ECU'")
    return f"HEARTBEAT_{node}"


# ---- E2E state -------------------------------------------------------------------------


class AliveCounters:
    """Transmit side: one 4-bit alive counter per message, starting at 0."""

    def __init__(self) -> None:
        self._next: dict[str, int] = {}

    def next(self, name: str) -> int:
        """The counter value for the next frame of ``name``, then advance it."""
        value = self._next.get(name, 0)
        self._next[name] = (value + 1) % ALIVE_MOD
        return value


class E2EChecker:
    """Receive side: CRC and alive-counter checks, per message.

    ``max_delta`` is the largest accepted counter step (1: every skipped frame is a jump).
    A CRC error leaves the state unchanged; a jump resynchronises to the new counter.
    """

    def __init__(self, max_delta: int = 1) -> None:
        if not 1 <= max_delta < ALIVE_MOD:
            raise CodecError(f"max_delta = {max_delta}: expected 1..{ALIVE_MOD - 1}")
        self.max_delta = max_delta
        self._last: dict[str, int] = {}

    def reset(self) -> None:
        """Forget all counters (the next frame of each message is accepted as first)."""
        self._last.clear()

    def check(self, name: str, data: bytes) -> E2EResult:
        """Check one received payload of message ``name``."""
        lay = _layout(name)
        if len(data) != lay.length:
            return E2EResult(E2EStatus.CRC_ERROR, alive=-1)
        alive = data[1] & 0x0F
        if data[0] != lay.crc(data):
            return E2EResult(E2EStatus.CRC_ERROR, alive=alive)
        last = self._last.get(name)
        self._last[name] = alive  # a repeat keeps the same value; a jump resynchronises
        if last is None:
            return _E2E_OK[alive][0]
        delta = (alive - last) % ALIVE_MOD
        if delta == 0:
            return _E2E_REPEAT[alive]
        if delta > self.max_delta:
            return _E2E_JUMP[alive][delta - 1]
        return _E2E_OK[alive][delta - 1]


# The verdicts are frozen values: each (status, alive, lost) made once, looked up by index.
_E2E_OK = [[E2EResult(E2EStatus.OK, alive=a, lost=n) for n in range(ALIVE_MOD)] for a in range(ALIVE_MOD)]
_E2E_JUMP = [[E2EResult(E2EStatus.ALIVE_JUMP, alive=a, lost=n) for n in range(ALIVE_MOD)] for a in range(ALIVE_MOD)]
_E2E_REPEAT = [E2EResult(E2EStatus.ALIVE_REPEAT, alive=a, lost=0) for a in range(ALIVE_MOD)]
