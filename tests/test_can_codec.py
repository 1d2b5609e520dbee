"""CAN codec: CRC-8, Python round trips, range rejection, and the generated C against cantools."""

from __future__ import annotations

import ctypes
import re
import subprocess
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_bridge import codec, gen_codec
from can_bridge.codec import CodecError, Command, E2EStatus, Fault, Mode, Sensors, Status
from can_bridge.crc8 import CHECK, crc8, crc8_bitwise
from codegen.toolchain import C_FLAGS

STRICT = [*C_FLAGS, "-Wsign-conversion"]  # the project's flags, and stricter still for the codec
DATE = re.compile(r"\b(Mon|Tue|Wed|Thu|Fri|Sat|Sun) (Jan|Feb|Mar|Apr|May|Jun|Jul|Aug|Sep|Oct|Nov|Dec) ")
MESSAGES = [m.name for m in codec.database().messages]


# ---- CRC-8 -------------------------------------------------------------------------------


def test_crc8_check_value() -> None:
    assert crc8(b"123456789") == CHECK == 0x4B
    assert crc8_bitwise(b"123456789") == 0x4B


@given(st.binary(max_size=16))
def test_crc8_table_equals_bitwise(data: bytes) -> None:
    assert crc8(data) == crc8_bitwise(data)


def test_crc8_known_vectors() -> None:
    # AUTOSAR SWS_CRCLibrary, Crc_CalculateCRC8 examples
    assert crc8(bytes(4)) == 0x59
    assert crc8(bytes([0xF2, 0x01, 0x83])) == 0x37
    assert crc8(bytes([0xFF] * 4)) == 0x74


# ---- Python round trips ---------------------------------------------------------------------


def _grid(lo: float, hi: float, k: int) -> st.SearchStrategy[float]:
    """Values on the signal's 2**-k grid inside [lo, hi] (what survives the bus exactly)."""
    return st.integers(int(lo * 2**k), int(hi * 2**k)).map(lambda r: r / 2**k)


sensors_st = st.builds(
    Sensors,
    seq=st.integers(0, 4095),
    rotor_speed_rpm=_grid(0, 30, 16),
    platform_pitch_deg=_grid(-30, 30, 14),
    platform_pitch_rate_deg_s=_grid(-10, 10, 14),
    blade_pitch_deg=_grid(-5, 95, 12),
)


@given(sensors_st, st.integers(0, 15))
def test_sensors_round_trip_exact(s: Sensors, alive: int) -> None:
    a, b = codec.pack_sensors(s, alive)
    assert codec.unpack_sensors(a, b) == s
    checker = codec.E2EChecker()
    assert checker.check(codec.SENSORS_A, a).ok and checker.check(codec.SENSORS_B, b).ok
    assert a[1] & 0x0F == alive and b[1] & 0x0F == alive


@given(
    st.integers(0, 4095), _grid(-5, 95, 16), st.sampled_from(list(Mode)), st.integers(0, 15)
)
def test_command_round_trip_exact(seq: int, pitch: float, mode: Mode, alive: int) -> None:
    c = Command(seq=seq, pitch_cmd_deg=pitch, mode=mode)
    assert codec.unpack_command(codec.pack_command(c, alive)) == c


@given(
    st.sampled_from(list(Mode)),
    st.integers(0, 63).map(Fault),
    st.integers(0, 0xFFFF),
    st.integers(0, 2**24 - 1).map(lambda r: r / 4096),
)
def test_status_round_trip_exact(mode: Mode, faults: Fault, flags: int, w: float) -> None:
    s = Status(mode=mode, faults=faults, ctrl_flags=flags, w_norm=w)
    assert codec.unpack_status(codec.pack_status(s, 0)) == s


@given(st.floats(0, 30), st.floats(-10, 10))
def test_quantisation_is_round_half_up(speed: float, rate: float) -> None:
    q = codec.quantize_sensors(Sensors(0, speed, 0.0, rate, 0.0))
    assert abs(q.rotor_speed_rpm - speed) <= 2**-17
    assert abs(q.platform_pitch_rate_deg_s - rate) <= 2**-15
    # ties go up (towards +inf), not to even
    assert codec.quantize(codec.SENSORS_A, "ROTOR_SPEED", 2.5 * 2**-16) == 3
    assert codec.quantize(codec.SENSORS_A, "PLATFORM_PITCH_RATE", -2.5 * 2**-14) == -2


def test_heartbeat_round_trip() -> None:
    for node in ("SIM", "ECU"):
        hb = codec.Heartbeat(node=node, state=1, uptime_ms=2**32 - 1)
        assert codec.unpack_heartbeat(node, codec.pack_heartbeat(hb, 4)) == hb


# ---- rejection, never wrapping ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "fragment"),
    [
        ("rotor_speed_rpm", 30.0001, "SENSORS_A.ROTOR_SPEED = 30.0001 rpm outside [0, 30]"),
        ("rotor_speed_rpm", -0.001, "SENSORS_A.ROTOR_SPEED"),
        ("platform_pitch_rate_deg_s", 10.5, "SENSORS_A.PLATFORM_PITCH_RATE"),
        ("platform_pitch_deg", -31.0, "SENSORS_B.PLATFORM_PITCH"),
        ("blade_pitch_deg", 95.01, "SENSORS_B.BLADE_PITCH"),
        ("blade_pitch_deg", float("nan"), "not finite"),
        ("blade_pitch_deg", float("inf"), "not finite"),
        ("seq", 4096, "seq = 4096"),
        ("seq", -1, "seq = -1"),
    ],
)
def test_sensor_out_of_range_rejected(field: str, value: float, fragment: str) -> None:
    good = {"seq": 1, "rotor_speed_rpm": 12.0, "platform_pitch_deg": 1.0,
            "platform_pitch_rate_deg_s": 0.1, "blade_pitch_deg": 10.0}
    with pytest.raises(CodecError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        codec.pack_sensors(Sensors(**{**good, field: value}), 0)


def test_command_out_of_range_rejected() -> None:
    with pytest.raises(CodecError, match="PITCH_CMD.PITCH_CMD = 95.5 deg outside"):
        codec.pack_command(Command(seq=0, pitch_cmd_deg=95.5), 0)
    with pytest.raises(CodecError, match="CTRL_STATUS.W_NORM"):
        codec.pack_status(Status(mode=Mode.NORMAL, w_norm=4096.0), 0)


def test_decode_rejects_raw_outside_range() -> None:
    """A raw value that fits the bits but not the DBC range (a 19-bit 16 deg/s rate)."""
    a, _ = codec.pack_sensors(Sensors(0, 1.0, 0.0, 9.0, 0.0), 0)
    msg = codec.message(codec.SENSORS_A)
    raw = dict(msg.decode(a, scaling=False, decode_choices=False))
    raw["PLATFORM_PITCH_RATE"] = 2**18 - 1
    bad = bytearray(msg.encode(raw, scaling=False, strict=False))
    with pytest.raises(CodecError, match="SENSORS_A.PLATFORM_PITCH_RATE"):
        codec.unpack(codec.SENSORS_A, bytes(bad))


def test_unpack_rejects_wrong_length() -> None:
    with pytest.raises(CodecError, match="PITCH_CMD: length 7, expected 8"):
        codec.unpack_command(bytes(7))


def test_e2e_checker_verdicts() -> None:
    chk = codec.E2EChecker()
    frames = [codec.pack_command(Command(seq=i, pitch_cmd_deg=1.0), alive=i) for i in range(16)]
    assert chk.check(codec.PITCH_CMD, frames[0]).status is E2EStatus.OK
    assert chk.check(codec.PITCH_CMD, frames[0]).status is E2EStatus.ALIVE_REPEAT
    assert chk.check(codec.PITCH_CMD, frames[1]).status is E2EStatus.OK
    jump = chk.check(codec.PITCH_CMD, frames[4])
    assert (jump.status, jump.lost) == (E2EStatus.ALIVE_JUMP, 2)
    assert chk.check(codec.PITCH_CMD, frames[5]).ok  # resynchronised after the jump
    bad = bytes([frames[6][0]]) + bytes([frames[6][1] ^ 0x80]) + frames[6][2:]
    assert chk.check(codec.PITCH_CMD, bad).status is E2EStatus.CRC_ERROR
    assert chk.check(codec.PITCH_CMD, frames[6]).ok  # CRC error did not move the counter
    # wrap-around 15 -> 0 is a normal step
    chk2 = codec.E2EChecker()
    assert chk2.check(codec.PITCH_CMD, frames[15]).ok and chk2.check(codec.PITCH_CMD, frames[0]).ok


def test_data_id_is_in_the_crc() -> None:
    """The same payload under another message's Data ID fails its CRC check."""
    a, _ = codec.pack_sensors(Sensors(3, 1.0, 0.0, 0.0, 0.0), 0)
    assert codec.data_id(codec.SENSORS_A) != codec.data_id(codec.SENSORS_B)
    assert codec.E2EChecker().check(codec.SENSORS_B, a).status is E2EStatus.CRC_ERROR


def test_every_frame_is_protected() -> None:
    ids = set()
    for m in codec.database().messages:
        assert m.length == 8 and not m.is_extended_frame and not m.is_fd
        ids.add(codec.data_id(m.name))
        for sig in m.signals:
            assert sig.minimum is not None and sig.maximum is not None, f"{m.name}.{sig.name}"
            codec.scale_bits(m.name, sig.name)  # raises unless the scale is 2**-k
    assert len(ids) == len(codec.database().messages)


# ---- generated C against cantools --------------------------------------------------------------


def _ctype(sig) -> str:  # type: ignore[no-untyped-def]
    bits = next(b for b in (8, 16, 32, 64) if sig.length <= b)
    return f"{'' if sig.is_signed else 'u'}int{bits}_t"


def _driver_source() -> str:
    """Per message: pack from / unpack to an int64 array in DBC signal order."""
    pre = gen_codec.DATABASE_NAME
    out = ['#include <stdint.h>', f'#include "{pre}.h"', f'#include "{pre}_e2e.h"', ""]
    for m in codec.database().messages:
        n = m.name.lower()
        out.append(f"int drv_pack_{n}(const int64_t *raw, uint8_t *dst);")
        out.append(f"int drv_pack_{n}(const int64_t *raw, uint8_t *dst)\n{{")
        out.append(f"    struct {pre}_{n}_t msg;\n    (void){pre}_{n}_init(&msg);")
        for i, sig in enumerate(m.signals):
            out.append(f"    msg.{sig.name.lower()} = ({_ctype(sig)})raw[{i}];")
        out.append(f"    return {pre}_{n}_pack(dst, &msg, {m.length}u);\n}}")
        out.append(f"int drv_unpack_{n}(const uint8_t *src, int64_t *raw);")
        out.append(f"int drv_unpack_{n}(const uint8_t *src, int64_t *raw)\n{{")
        out.append(f"    struct {pre}_{n}_t msg;\n    int rc = {pre}_{n}_unpack(&msg, src, {m.length}u);")
        for i, sig in enumerate(m.signals):
            out.append(f"    raw[{i}] = (int64_t)msg.{sig.name.lower()};")
        in_range = " && ".join(
            f"{pre}_{n}_{s.name.lower()}_is_in_range(msg.{s.name.lower()})" for s in m.signals
        )
        out.append(f"    return (rc == 0 && !({in_range})) ? -100 : rc;\n}}")
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def clib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    tmp: Path = tmp_path_factory.mktemp("fowt_can_c")
    gen_codec.generate(tmp)
    gen = tmp / gen_codec.SUBDIR
    (gen / "driver.c").write_text(_driver_source())
    objs = []
    for src in ("fowt_can.c", "fowt_can_e2e.c", "driver.c"):
        obj = gen / (src + ".o")
        proc = subprocess.run(["gcc", *STRICT, "-O1", "-fPIC", "-c", str(gen / src), "-o",
                               str(obj)], capture_output=True, text=True, check=False)
        assert proc.returncode == 0, f"{src} does not compile with {STRICT}:\n{proc.stderr}"
        objs.append(str(obj))
    lib = gen / "libfowt_can_test.so"
    subprocess.run(["gcc", "-shared", "-o", str(lib), *objs], check=True)
    return ctypes.CDLL(str(lib))


def _c_pack(clib: ctypes.CDLL, name: str, raw: dict[str, int]) -> bytes:
    m = codec.message(name)
    arr = (ctypes.c_int64 * len(m.signals))(*(raw[s.name] for s in m.signals))
    buf = (ctypes.c_uint8 * m.length)()
    assert getattr(clib, f"drv_pack_{name.lower()}")(arr, buf) == m.length
    clib.fowt_can_e2e_protect(ctypes.c_uint8(codec.data_id(name)), buf,
                              ctypes.c_size_t(m.length), ctypes.c_uint8(raw["ALIVE"]))
    return bytes(buf)


def _c_unpack(clib: ctypes.CDLL, name: str, data: bytes) -> tuple[int, dict[str, int]]:
    m = codec.message(name)
    arr = (ctypes.c_int64 * len(m.signals))()
    buf = (ctypes.c_uint8 * m.length)(*data)
    rc = getattr(clib, f"drv_unpack_{name.lower()}")(buf, arr)
    return rc, {s.name: arr[i] for i, s in enumerate(m.signals)}


def _random_values(draw: st.DrawFn, name: str) -> dict[str, float]:
    values = {}
    for sig in codec.message(name).signals:
        if sig.name in ("CRC", "ALIVE"):
            continue
        k = codec.scale_bits(name, sig.name)
        lo, hi = int(sig.minimum * 2**k), int(sig.maximum * 2**k)
        values[sig.name] = draw(st.integers(lo, hi)) / 2**k
    return values


@st.composite
def frames_st(draw: st.DrawFn) -> tuple[str, dict[str, float], int]:
    name = draw(st.sampled_from(MESSAGES))
    return name, _random_values(draw, name), draw(st.integers(0, 15))


@settings(max_examples=300, deadline=None)
@given(frames_st())
def test_c_pack_equals_cantools_encode(
    clib: ctypes.CDLL, frame: tuple[str, dict[str, float], int]
) -> None:
    name, values, alive = frame
    py = codec.pack(name, values, alive)
    raw = codec.to_raw(name, dict(values, CRC=0, ALIVE=alive))
    assert _c_pack(clib, name, raw) == py, name
    rc, back = _c_unpack(clib, name, py)
    assert rc == 0
    assert back == dict(raw, CRC=py[0])  # unpack(pack(x)) == x, raw for raw


def test_c_range_check_flags_out_of_range_raw(clib: ctypes.CDLL) -> None:
    """The C is_in_range() catches what the bits allow but the DBC forbids."""
    raw = codec.to_raw(codec.PITCH_CMD, {"CRC": 0, "ALIVE": 0, "MODE": 1, "SEQ": 0,
                                         "PITCH_CMD": 0.0})
    raw["PITCH_CMD"] = 96 * 2**16
    rc, _ = _c_unpack(clib, codec.PITCH_CMD, _c_pack(clib, codec.PITCH_CMD, raw))
    assert rc == -100


def test_c_crc_matches_python(clib: ctypes.CDLL) -> None:
    clib.fowt_can_crc8_update.restype = ctypes.c_uint8
    buf = (ctypes.c_uint8 * 9)(*b"123456789")
    assert clib.fowt_can_crc8_update(ctypes.c_uint8(0xFF), buf, ctypes.c_size_t(9)) ^ 0xFF == 0x4B


class _Rx(ctypes.Structure):
    _fields_ = [("last_alive", ctypes.c_uint8), ("seen", ctypes.c_uint8),
                ("max_delta", ctypes.c_uint8), ("lost", ctypes.c_uint8)]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 15), st.booleans()), min_size=1, max_size=30))
def test_c_e2e_check_matches_python(clib: ctypes.CDLL, seq: list[tuple[int, bool]]) -> None:
    verdict = {0: E2EStatus.OK, 1: E2EStatus.CRC_ERROR, 2: E2EStatus.ALIVE_REPEAT,
               3: E2EStatus.ALIVE_JUMP}
    py, rx = codec.E2EChecker(), _Rx()
    did = ctypes.c_uint8(codec.data_id(codec.PITCH_CMD))
    for alive, corrupt in seq:
        data = bytearray(codec.pack_command(Command(seq=alive, pitch_cmd_deg=0.0), alive))
        if corrupt:
            data[4] ^= 0x01
        want = py.check(codec.PITCH_CMD, bytes(data))
        buf = (ctypes.c_uint8 * 8)(*data)
        got = clib.fowt_can_e2e_check(ctypes.byref(rx), did, buf, ctypes.c_size_t(8))
        assert verdict[got] is want.status
        if want.status is not E2EStatus.CRC_ERROR:
            assert rx.lost == want.lost


def test_generated_codec_is_deterministic(tmp_path: Path) -> None:
    a, b = gen_codec.render(), gen_codec.render()
    assert a == b
    assert set(a) == {"fowt_can.h", "fowt_can.c", "fowt_can_e2e.h", "fowt_can_e2e.c"}
    for name, text in a.items():
        assert not DATE.search(text), f"{name} carries a date"
    assert "generated by cantools version 45.1.0.\n" in a["fowt_can.h"]
    paths = gen_codec.generate(tmp_path)
    assert [p.read_text() for p in paths] == list(a.values())


def test_committed_codec_is_current(golden) -> None:
    golden(Path(__file__).resolve().parents[1] / "generated_c" / gen_codec.SUBDIR, gen_codec.render())


@pytest.mark.parametrize("name", [codec.SENSORS_A, codec.SENSORS_B, codec.PITCH_CMD, codec.CTRL_STATUS,
                                  codec.HEARTBEAT_SIM, codec.HEARTBEAT_ECU])
def test_compiled_layout_equals_cantools(name: str) -> None:
    """pack/unpack run on the compiled layout; cantools' own encode/decode is the oracle."""
    import random

    rng = random.Random(11)
    msg = codec.message(name)
    for _ in range(300):
        raw = {s.name: rng.randint(round(s.minimum / s.scale), round(s.maximum / s.scale)) for s in msg.signals}
        raw["CRC"], alive = 0, rng.randrange(16)
        raw["ALIVE"] = alive
        phys = {k: v * msg.get_signal_by_name(k).scale for k, v in raw.items() if k not in ("CRC", "ALIVE")}
        data = codec.pack(name, phys, alive)
        ref = bytearray(msg.encode(raw, scaling=False, strict=True))
        ref[0] = codec.frame_crc(name, bytes(ref))
        assert data == bytes(ref)
        back = codec.unpack(name, data)
        dec = msg.decode(data, scaling=True, decode_choices=False)
        assert back == {k: pytest.approx(v, abs=0) for k, v in dec.items()}
        assert all(back[k] == v for k, v in dec.items())


@pytest.mark.parametrize("name", [codec.PITCH_CMD, codec.CTRL_STATUS, codec.SENSORS_A, codec.SENSORS_B])
def test_pack_raw_is_pack_of_the_exact_values(name: str) -> None:
    """pack_raw (the ECU node's path) makes pack's bytes for raw * 2^-k, edges included, and
    sends an out-of-range raw through pack's error."""
    import random

    rng = random.Random(7)
    fields = [f for f in codec._layout(name).fields if f.name not in ("CRC", "ALIVE")]
    for i in range(400):
        raws = {}
        for f in fields:
            lo, hi = round(f.lo * (1 << f.k)), round(f.hi * (1 << f.k))
            raws[f.name] = (lo, hi, 0 if lo <= 0 <= hi else lo)[i % 3] if i < 3 else rng.randint(lo, hi)
        values = {k: (v if codec._fields(name)[k].k == 0 else v / (1 << codec._fields(name)[k].k)) for k, v in raws.items()}
        assert codec.pack_raw(name, raws, i) == codec.pack(name, values, i)
    f = fields[-1]
    with pytest.raises(codec.CodecError, match=f.name):
        codec.pack_raw(name, {**{g.name: 0 if g.lo <= 0 else round(g.lo) for g in fields},
                              f.name: round(f.hi * (1 << f.k)) + 1}, 0)
