"""DISCON library (generated_c/discon/) at the field's own hosts' call conventions: any host
interval (OpenFAST's 0.00625 s deck, ROSCO's ControllerInterface at 0.1 s, 500 floats without
record 129), checkpoint/restart (status -8/-9, ROSCO's convention) bit for bit per format, and
the DISCON bugs of issue 12 item 4 (a test each)."""

from __future__ import annotations

import ctypes
import itertools
import math
import shutil
import subprocess
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from codegen import discon
from test_discon_lib import CTRL, GEN, MSG_LEN, TS, Host, expected_pitch, signals, write_in

FORMATS = ["f64", "f32", "q"]
_ids = itertools.count()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return discon.build(CTRL, GEN, tmp_path_factory.mktemp("discon_hosts_build"))


def load(built: Path, where: Path, tag: str) -> ctypes.CDLL:
    """A fresh copy of the library: its own instance table (a fresh process, as far as the
    DISCON can tell)."""
    copy = where / f"libdiscon_{tag}.so"
    shutil.copy(built, copy)
    dll = ctypes.CDLL(str(copy), mode=ctypes.RTLD_LOCAL)
    dll.DISCON.restype = None
    dll.DISCON.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int),
                           ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p]
    return dll


@pytest.fixture()
def lib(built: Path, tmp_path: Path) -> ctypes.CDLL:
    return load(built, tmp_path, "t")


def schedule(dt: float, n_calls: int) -> list[int]:
    """Controller samples due after each host call, from the documented rule: Ts / DT as the
    fraction p/q (limit_denominator recovers the same small fraction from the float32 record),
    sample k runs at the first call c with c q >= k p."""
    r = Fraction(TS) / Fraction(float(np.float32(dt)))
    f = r.limit_denominator(1000)
    assert abs(float(f) - float(r)) <= 1e-7 * float(r)
    p, q = f.numerator, f.denominator
    return [c * q // p + 1 for c in range(n_calls)]


def host_signals(dt: float, duration: float, seed: int = 5) -> list[tuple[float, float, float]]:
    """Smooth measurements at the host's own interval."""
    n = int(round(duration / dt))
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    rot = 1.267 + 0.05 * np.sin(0.7 * t) + 0.004 * rng.standard_normal(n)
    pitch = np.radians(14.9 + 2.0 * np.sin(0.3 * t))
    rate = np.radians(1.5 * np.sin(0.2 * t + 0.4))
    return [(float(a), float(b), float(c)) for a, b, c in zip(rot, pitch, rate)]


# ---------------------------------------------------------------------------- host intervals

@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("dt", [0.00625, 0.1, 0.0125, 0.003, 0.03, 0.0025])
def test_any_host_interval_runs_the_documented_schedule(lib: ctypes.CDLL, tmp_path: Path,
                                                         dt: float, fmt: str) -> None:
    """The command after each call equals the generated controller stepped on the samples the
    schedule says are due, each on the measurement of the call where it runs, held between."""
    sig = host_signals(dt, 3.0)
    due = schedule(dt, len(sig))
    host = Host(lib, write_in(tmp_path, f"format = {fmt}\n"), f"dt{dt}", dt=dt)
    got = []
    samples: list[tuple[float, float, float]] = []
    last = 0
    for c, (rot, pitch, rate) in enumerate(sig):
        fail, msg = host.call(0.0 if c == 0 else 1.0, c * dt, rot, pitch, rate)
        assert fail >= 0, msg
        if c == 0:
            assert f"host interval {float(np.float32(dt)):g} s" in msg, msg
        samples += [(rot, pitch, rate)] * (due[c] - last)
        last = due[c]
        got.append(host.pitch)
    want = expected_pitch(fmt, samples)
    held = [want[n - 1] for n in due]
    diff = [c for c, (a, b) in enumerate(zip(got, held)) if a != b]
    assert not diff, f"first differing call {diff[0]}: {got[diff[0]]!r} != {held[diff[0]]!r}"
    # the number of samples run matches the controller's own clock within one sample
    assert abs(due[-1] - (len(sig) - 1) * dt / TS) <= 1 + 1e-9


def test_schedule_timing_error_is_below_one_host_interval() -> None:
    """The documented bound: each sample runs 0 <= delay < DT after k Ts (0.00625 s: 0, 2.5, 5,
    1.25, 3.75 ms)."""
    for dt in (0.00625, 0.003, 0.0125, 0.1):
        due = schedule(dt, 4000)
        run_at = {}
        for c, n in enumerate(due):
            for k in range(len(run_at), n):
                run_at[k] = c
        delays = [run_at[k] * dt - k * TS for k in run_at]
        assert min(delays) > -1e-12 and max(delays) < dt - 1e-12, dt
    due = schedule(0.00625, 9)
    first = [next(c for c, n in enumerate(due) if n > k) for k in range(5)]
    assert [round(c * 0.00625 - k * TS, 6) for k, c in enumerate(first)] == \
        [0.0, 0.0025, 0.005, 0.00125, 0.00375]


def test_rosco_call_convention_500_floats_no_record_129(lib: ctypes.CDLL, tmp_path: Path) -> None:
    """ROSCO's ControllerInterface: 500 floats, record 129 = 0, string lengths without the null,
    record 28 = 1, first call at 1 rad/s and zero pitch, DT 0.1 s: starts with a truthful
    warning (no "0 records") and regulates without errors."""
    inf = write_in(tmp_path, "format = f32\n")
    for dt in (0.1, 0.00625):
        sw = np.zeros(500, dtype=np.float32)
        infile = str(inf).encode()
        outname = f"simDEBUG{dt}".encode()
        sw[2], sw[60], sw[19], sw[20], sw[26], sw[27] = dt, 3, 1.0, 1.0, 10, 1
        sw[48], sw[49], sw[50], sw[51] = 500, len(infile), len(outname), 500
        fail = ctypes.c_int(0)
        msg = ctypes.create_string_buffer(1000)

        def call(sw: np.ndarray = sw, fail: ctypes.c_int = fail, infile: bytes = infile,
                 outname: bytes = outname, msg: Any = msg) -> tuple[int, str]:
            lib.DISCON(sw.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), ctypes.byref(fail),
                       infile, outname, msg)
            return fail.value, msg.value.decode()

        f0, m0 = call()
        assert f0 == 1, m0
        assert "record 129 is 0" in m0 and "0 records" not in m0 and "1011" in m0, m0
        sw[0] = 1
        for k in range(1, 50):
            sw[1], sw[3], sw[20] = k * dt, sw[41], 1.267
            sw[19] = 1.267 * 97
            f, m = call()
            assert f == 0, m
        assert 0.0 <= sw[41] <= math.pi / 2 and sw[41] == sw[44]
        assert sw[46] == np.float32(43093.55)


@pytest.mark.parametrize("dt", [1e-22, 1e-300, 5e-7, 1.5, 1e30, -0.01])
def test_extreme_record_3_is_refused_cleanly(lib: ctypes.CDLL, tmp_path: Path, dt: float) -> None:
    """(long)(Ts / dt + 0.5) used to overflow for a tiny record 3; now the range is checked
    first and the message names the record, the value and the rule."""
    host = Host(lib, write_in(tmp_path, ""), dt=dt)
    fail, msg = host.call(0.0)
    assert fail == -1, msg
    assert "communication interval" in msg and "(record 3)" in msg, msg
    assert any(w in msg for w in ("shorter than 1e-06 s", "longer than 1 s", "must be positive")), msg
    assert host.call(1.0)[0] == -1  # nothing was started


def test_record_3_must_stay_constant(lib: ctypes.CDLL, tmp_path: Path) -> None:
    host = Host(lib, write_in(tmp_path, ""), dt=0.00625)
    assert host.call(0.0)[0] >= 0
    host.dt = 0.0125
    fail, msg = host.call(1.0, 0.00625)
    assert fail == -1 and "record 3" in msg and "0.0125 s but was 0.00625 s" in msg, msg


# ---------------------------------------------------------------------------- issue 12, item 4

def test_dev_zero_as_input_file_returns_with_a_clear_message(lib: ctypes.CDLL) -> None:
    fail, msg = Host(lib, "/dev/zero").call(0.0)
    assert fail == -1 and "/dev/zero:1: NUL byte" in msg, msg


def test_oversized_input_file_is_refused(lib: ctypes.CDLL, tmp_path: Path) -> None:
    big = write_in(tmp_path, ("# padding\n" * 7000))  # 70,000 bytes of comments
    fail, msg = Host(lib, big).call(0.0)
    assert fail == -1 and f"larger than {discon.INFILE_MAX} bytes" in msg, msg


def test_pitch_min_above_pitch_max_is_refused(lib: ctypes.CDLL, tmp_path: Path) -> None:
    inf = write_in(tmp_path, "pitch_min = 30\npitch_max = 20\n")
    fail, msg = Host(lib, inf).call(0.0)
    assert fail == -1, msg
    assert "pitch_min = 30 deg is above pitch_max = 20 deg" in msg and str(inf) in msg, msg
    ok = write_in(tmp_path, "pitch_min = 20\npitch_max = 20\n", "ok.in")
    assert Host(lib, ok, "equal").call(0.0)[0] >= 0  # an empty interval is not asked for


def test_nan_generator_speed_is_ignored_when_rotor_speed_is_used(lib: ctypes.CDLL,
                                                               tmp_path: Path) -> None:
    sig = signals(100)
    rotor = Host(lib, write_in(tmp_path, "format = f64\n", "a.in"), "rotor")
    out = []
    for k, (rot, pitch, rate) in enumerate(sig):
        fail, msg = rotor.call(0.0 if k == 0 else 1.0, k * TS, rot, pitch, rate, gen=math.nan)
        assert fail >= 0, msg
        out.append(rotor.pitch)
    assert out == expected_pitch("f64", sig)
    # the signal in use is still checked at the first call (nothing valid to hold yet)
    gen = Host(lib, write_in(tmp_path, "format = f64\nspeed_signal = generator\n", "b.in"), "gen")
    fail, msg = gen.call(0.0, 0.0, math.nan, 0.25, 0.0, gen=math.nan)
    assert fail == -1 and "record 20 is not a finite number (nan; generator speed" in msg, msg
    fail, msg = Host(lib, write_in(tmp_path, "format = f64\n", "c.in"), "rot").call(
        0.0, 0.0, math.nan, 0.25, 0.0, gen=122.0)
    assert fail == -1 and "record 21 is not a finite number (nan; rotor speed" in msg, msg


def test_record_129_is_checked_and_named(lib: ctypes.CDLL, tmp_path: Path) -> None:
    host = Host(lib, write_in(tmp_path, ""))
    host.sw[128] = 100.0
    fail, msg = host.call(0.0)
    assert fail == -1 and "record 129 (avrSWAP size) = 100" in msg, msg
    short = Host(lib, write_in(tmp_path, "platform_pitch_rate = ext\n", "e.in"), "e", n_swap=600)
    fail, msg = short.call(0.0)
    assert fail == -1 and "avrSWAP has 600 records (record 129)" in msg, msg
    none = Host(lib, write_in(tmp_path, "platform_pitch_rate = ext\n", "f.in"), "f", n_swap=500)
    none.sw[128] = 0.0
    fail, msg = none.call(0.0)
    assert fail == -1 and "did not give the avrSWAP size (record 129 is 0)" in msg, msg


GUARD = r"""
import ctypes, mmap, sys
import numpy as np
lib = ctypes.CDLL(sys.argv[1])
lib.DISCON.restype = None
libc = ctypes.CDLL(None)
libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
page = mmap.PAGESIZE
buf = mmap.mmap(-1, 2 * page, prot=mmap.PROT_READ | mmap.PROT_WRITE)
base = ctypes.addressof(ctypes.c_char.from_buffer(buf))
assert libc.mprotect(base + page, page, 0) == 0        # the page after the array: no access
n = int(sys.argv[2])
sw = (ctypes.c_float * n).from_address(base + page - 4 * n)  # the array ends at the guard
infile, outname = sys.argv[3].encode(), b"guarded"
sw[2], sw[3], sw[19], sw[20] = 0.00625, 0.26, 122.9, 1.267
sw[48], sw[49], sw[50], sw[128] = 1000.0, len(infile), len(outname), float(sys.argv[4])
fail, msg = ctypes.c_int(0), ctypes.create_string_buffer(1000)
for k in range(40):
    sw[0], sw[1] = (0.0 if k == 0 else 1.0), k * 0.00625
    lib.DISCON(sw, ctypes.byref(fail), infile, outname, msg)
    assert fail.value >= 0, msg.value
print(msg.value.decode() if k == 0 else "ok", sw[44])
"""


@pytest.mark.parametrize("n, rec129", [(500, 0.0), (129, 129.0), (1010, 1010.0),
                                     (1011, 1011.0)])
def test_no_record_beyond_the_hosts_array_is_touched(built: Path, tmp_path: Path, n: int,
                                                     rec129: float) -> None:
    """The array ends at a page the process may not touch (mprotect): a read or write past
    the host's array would kill the child with SIGSEGV."""
    inf = write_in(tmp_path, "")
    res = subprocess.run([sys.executable, "-c", GUARD, str(built), str(n), str(inf), str(rec129)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"rc {res.returncode}: {res.stderr[-2000:]}"
    assert res.stdout.startswith("ok"), res.stdout


# ---------------------------------------------------------------------------- checkpoint/restart

def _drive(host: Host, sig: list[tuple[float, float, float]], start: int, status0: float
           ) -> tuple[list[float], list[str]]:
    out, msgs = [], []
    for j, (rot, pitch, rate) in enumerate(sig):
        k = start + j
        fail, msg = host.call(status0 if j == 0 else 1.0, k * host.dt, rot, pitch, rate)
        assert fail >= 0, msg
        out.append(host.pitch)
        msgs.append(msg)
    return out, msgs


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("dt", [0.01, 0.00625, 0.1])
def test_checkpoint_restart_continues_bit_for_bit(built: Path, tmp_path: Path, fmt: str,
                                                  dt: float) -> None:
    """Run N calls, checkpoint (status -8) at call N, run M more; a fresh copy of the library
    restarts (status -9) at call N and runs M more: the same commands, bit for bit."""
    n, m = 230, 170
    sig = host_signals(dt, (n + m) * dt)
    inf = write_in(tmp_path, f"format = {fmt}\nw_rd = 12.05\n")
    root = str(tmp_path / "run.SrvD")
    a = Host(load(built, tmp_path, "a"), inf, root, dt=dt)
    head, _ = _drive(a, sig[:n], 0, 0.0)
    tail_a, msgs = _drive(a, sig[n:], n, -8.0)
    chkp = tmp_path / f"run{n}.fowt_hosmc.chkp"
    assert chkp.is_file() and f"checkpoint written to '{chkp}'" in msgs[0], msgs[0]
    b = Host(load(built, tmp_path, "b"), inf, root, dt=dt)
    tail_b, msgs_b = _drive(b, sig[n:], n, -9.0)
    assert "restarted from" in msgs_b[0], msgs_b[0]
    diff = [j for j, (x, y) in enumerate(zip(tail_a, tail_b)) if x != y]
    assert not diff, f"first differing call after the restart: {diff[0]}"
    # the controller moved in that stretch (the test would see a frozen restart)
    assert len(set(tail_a)) > 10 and head[-1] != tail_a[-1]
    # and an uninterrupted run gives the same commands too
    c = Host(load(built, tmp_path, "c"), inf, str(tmp_path / "whole"), dt=dt)
    whole, _ = _drive(c, sig, 0, 0.0)
    assert whole == head + tail_a


def test_restart_refuses_a_corrupt_or_foreign_checkpoint(built: Path, tmp_path: Path) -> None:
    inf = write_in(tmp_path, "format = q\n")
    root = str(tmp_path / "run")
    a = Host(load(built, tmp_path, "a"), inf, root)
    _drive(a, signals(30), 0, 0.0)
    fail, msg = a.call(-8.0, 30 * TS)
    assert fail == 0, msg
    chkp = tmp_path / "run30.fowt_hosmc.chkp"
    good = chkp.read_bytes()

    def restart(data: bytes) -> str:
        chkp.write_bytes(data)
        h = Host(load(built, tmp_path, f"r{next(_ids)}"), inf, root)
        fail, msg = h.call(-9.0, 30 * TS)
        assert fail == -1, msg
        return msg

    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0x40
    assert "fails its checksum" in restart(bytes(flipped))
    assert "truncated" in restart(good[:-10])
    assert "longer than a checkpoint" in restart(good + b"x")
    assert "not a fowt_hosmc DISCON checkpoint" in restart(b"garbage" * 20)
    foreign = bytearray(good)
    foreign[16:20] = b"0000"  # another spec hash
    assert "written by another build" in restart(bytes(foreign))
    chkp.write_bytes(good)
    h = Host(load(built, tmp_path, "ok"), inf, root)
    assert h.call(-9.0, 30 * TS)[0] == 0
    fail, msg = Host(load(built, tmp_path, "none"), inf, str(tmp_path / "other")).call(-9.0, 30 * TS)
    assert fail == -1 and "cannot open checkpoint file" in msg and "other30.fowt_hosmc.chkp" in msg


@pytest.mark.parametrize("fmt", ["q", "f64", "f32"])
def test_restart_refuses_a_state_outside_its_range(built: Path, tmp_path: Path, fmt: str) -> None:
    """The checkpoint holds the controller state byte for byte (the state struct of the format
    equals the generated C's state after the same samples); with a member corrupted (q: a
    weight w1, or else the pitch reference, at the type's maximum, issue 12: signed overflow in
    hosmc_q.h; float: NaN) and the checksum redone, the restart is refused by the generated
    check_state with one line naming the member: the check is on the values, not the bytes."""
    import struct

    from codegen.native import GeneratedLaw

    inf = write_in(tmp_path, f"format = {fmt}\n")
    root = str(tmp_path / "run")
    sig = signals(30)
    a = Host(load(built, tmp_path, "a"), inf, root)
    _drive(a, sig, 0, 0.0)
    assert a.call(-8.0, 30 * TS)[0] == 0
    chkp = tmp_path / "run30.fowt_hosmc.chkp"
    data = bytearray(chkp.read_bytes())
    head = 8 + 4 + 4 + 64
    payload = data[head:-4]
    law = GeneratedLaw(CTRL, fmt, "c")
    expected_pitch(fmt, sig, law)
    state = law.save_state()
    start = bytes(payload).find(state)  # the instance holds each format's state struct
    assert start >= 0, "checkpoint does not hold the controller state"
    # a weight (int64) when the law has a network, else the pitch reference (int32): its maximum
    name = "w1" if hasattr(law.State, "w1") else "beta_ref"
    fld = getattr(law.State, name)
    at = start + fld.offset
    code = {"q": "<q" if fld.size == 8 else "<i", "f64": "<d", "f32": "<f"}[fmt]
    payload[at:at + fld.size] = struct.pack(code, 2 ** (8 * fld.size - 1) - 1 if fmt == "q" else float("nan"))
    data[head:-4] = payload
    # re-sign with the file's own checksum rule (FNV-1a over everything before it)
    h = 2166136261
    for byte in bytes(data[:-4]):
        h = ((h ^ byte) * 16777619) & 0xFFFFFFFF
    data[-4:] = struct.pack("<I", h)
    chkp.write_bytes(bytes(data))
    fail, msg = Host(load(built, tmp_path, "b"), inf, root).call(-9.0, 30 * TS)
    assert fail == -1 and f"controller state {name} not finite or outside its declared range" in msg, msg
    assert f"fowt_hosmc_check_state_{fmt} returned" in msg and "\n" not in msg, msg


def test_checkpoint_of_unknown_instance_and_unwritable_place(lib: ctypes.CDLL, tmp_path: Path) -> None:
    inf = write_in(tmp_path, "")
    fail, msg = Host(lib, inf, "never_started").call(-8.0)
    assert fail == -1 and "checkpoint (status -8) before the first call" in msg, msg
    h = Host(lib, inf, str(tmp_path / "no_such_dir" / "run"))
    assert h.call(0.0)[0] >= 0
    fail, msg = h.call(-8.0, TS)
    assert fail == -1 and "cannot open" in msg and "for writing" in msg, msg
    assert h.call(1.0, TS)[0] == 0  # the instance survives a failed checkpoint


def test_message_buffer_of_rosco_size(lib: ctypes.CDLL, tmp_path: Path) -> None:
    """Record 49 = 500 (ROSCO's char_buffer): the message fits and ends with a null."""
    host = Host(lib, write_in(tmp_path, ""), n_swap=500)
    host.sw[48] = 500
    host.sw[128] = 0.0
    fail, msg = host.call(0.0)
    assert fail == 1 and 0 < len(msg) < 500 and len(msg) < MSG_LEN, msg


@pytest.mark.parametrize("fmt", ["f64", "f32", "q"])
def test_in_fault_holds_then_ramps_to_safe_and_back(lib: ctypes.CDLL, tmp_path: Path, fmt: str) -> None:
    """The rotor speed record turns invalid (far beyond its range and margin) for a long run:
    after io.fault_after samples the controller raises IN_FAULT and the DISCON, through its real
    ABI, holds the last command for safe_path.HOLD_S, then moves to pitch_max by at most
    RATE_DPS Ts a sample, says so once (aviFAIL 1); valid samples clear it (said once) and the
    command returns to the controller's at the same rate, then follows it bit for bit. The
    numbers are the ECU watchdog's defaults (one source, codegen.safe_path)."""
    from can_bridge.ecu import WatchdogConfig
    from codegen import safe_path
    from codegen.native import GeneratedLaw

    assert WatchdogConfig().hold_ms == round(1000 * safe_path.HOLD_S)
    assert WatchdogConfig().rate_dps == safe_path.RATE_DPS
    n_after = CTRL.spec.io.fault_after
    hold_n = round(safe_path.HOLD_S / TS)
    step = safe_path.RATE_DPS * TS
    pitch_max = float(CTRL.program.params[[v.name for v in CTRL.program.params].index("pitch_max")].default)
    n_good, n_bad, n_back = 300, 1400, 1400
    sig = signals(n_good + n_bad + n_back, seed=8)
    sig = [(1.267, p, r) for _, p, r in sig]  # a steady speed: no invalid sample outside the run
    sig[n_good:n_good + n_bad] = [(1000.0, p, r) for _, p, r in sig[n_good:n_good + n_bad]]  # 9549 rpm
    host = Host(lib, write_in(tmp_path, f"format = {fmt}\n"), "fault")
    law = GeneratedLaw(CTRL, fmt, "c")  # the controller on the same samples: what it commands
    rad, want, events = [], [], []
    for k, (rot, pitch, rate) in enumerate(sig):
        fail, msg = host.call(0.0 if k == 0 else 1.0, k * TS, rot, pitch, rate)
        assert fail >= 0, msg
        if k > 0 and fail == 1:
            events.append((k, msg))
        rad.append(host.pitch)
        ins = {"rotor_speed": float(np.float32(rot)) * (30.0 / math.pi),
               "platform_pitch_rate": float(np.float32(rate)) * (180.0 / math.pi),
               "blade_pitch": float(np.float32(pitch)) * (180.0 / math.pi)}
        o = law.raw_step({n: law.quantise(n, v) for n, v in ins.items()})
        want.append(float(np.float32(law.dequantise("pitch_cmd", o["pitch_cmd"]) * (math.pi / 180.0))))
    deg = np.degrees(np.array(rad, dtype=np.float64))
    k_fault = n_good + n_after - 1  # the n_after-th invalid sample raises IN_FAULT
    assert [k for k, _ in events] == [k_fault, n_good + n_bad], events
    assert "reports IN_FAULT" in events[0][1] and "holding" in events[0][1] and "\n" not in events[0][1]
    assert "IN_FAULT cleared" in events[1][1]
    assert rad[:k_fault] == want[:k_fault]  # the controller's own commands until the fault
    held = rad[k_fault - 1]
    assert rad[k_fault:k_fault + hold_n] == [held] * hold_n  # held for HOLD_S
    ramp = deg[k_fault + hold_n - 1:n_good + n_bad]
    tol = 1e-5  # float32 radians of the record
    assert np.all(np.diff(ramp) <= step + tol) and np.all(np.diff(ramp) >= -tol)  # bounded rate, to safe
    n_ramp = math.ceil((pitch_max - deg[k_fault - 1]) / step)
    assert abs(deg[k_fault + hold_n - 1 + n_ramp] - pitch_max) < tol  # reaches pitch_max within its bound
    back = deg[n_good + n_bad - 1:]
    assert np.all(np.abs(np.diff(back)) <= step + tol)  # back at the same bounded rate
    met = next(k for k in range(n_good + n_bad, len(sig)) if rad[k] == want[k])
    assert rad[met:] == want[met:]  # then the controller's commands again, bit for bit
    assert met - (n_good + n_bad) <= math.ceil(pitch_max / step) + 1
