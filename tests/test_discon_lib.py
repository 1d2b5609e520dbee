"""DISCON library (generated_c/discon/, codegen.discon): called through ctypes the way OpenFAST's
ServoDyn calls it (status 0, then 1 every step, then -1; float32 avrSWAP of 1018+ records;
records 49/50/51 give the string buffer sizes), bit for bit against the generated controller,
every bad input answered by aviFAIL < 0 and a message, several instances in one process, and
in the sim_python loop beside ROSCO."""

from __future__ import annotations

import ctypes
import itertools
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from codegen import discon
from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from codegen.native import GeneratedLaw

CTRL = shipped(DEFAULT_FOWT_SPEC)  # what make gen puts in generated_c/discon
#: whether the law reads the platform pitch rate at all (the region-3 law only with k_y > 0)
USES_PITCH_RATE = CTRL.spec.kind == "fowt" or (CTRL.spec.filters is not None and CTRL.spec.filters.k_y > 0)

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "generated_c" / "discon"
TS = 0.01
MSG_LEN = 1024
_ids = itertools.count()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The library compiled from the committed generated_c/discon/ with the strict flags."""
    return discon.build(CTRL, GEN, tmp_path_factory.mktemp("discon_build"))


@pytest.fixture()
def lib(built: Path, tmp_path: Path) -> ctypes.CDLL:
    """A fresh copy per test: its own instance table, so a failing test cannot leak slots."""
    copy = tmp_path / f"libdiscon_{next(_ids)}.so"
    shutil.copy(built, copy)
    dll = ctypes.CDLL(str(copy), mode=ctypes.RTLD_LOCAL)
    dll.DISCON.restype = None
    dll.DISCON.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int),
                           ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p]
    return dll


def write_in(tmp_path: Path, text: str, name: str = "hosmc.in") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


class Host:
    """One ServoDyn-like caller: its own avrSWAP, accINFILE and avcOUTNAME."""

    def __init__(self, lib: ctypes.CDLL, infile: Path | str, outname: str = "run",
                 n_swap: int = 1018, dt: float = TS) -> None:
        self.lib = lib
        self.sw = np.zeros(n_swap, dtype=np.float32)
        self.infile = str(infile).encode() + b"\0"
        self.outname = outname.encode() + b"\0"
        self.msg = ctypes.create_string_buffer(MSG_LEN)
        self.fail = ctypes.c_int(0)
        self.dt = dt
        self.sw[48] = MSG_LEN
        self.sw[49] = len(self.infile)
        self.sw[50] = len(self.outname)
        self.sw[128] = n_swap

    def call(self, status: float, t: float = 0.0, rot: float = 1.26, pitch: float = 0.25,
             rate: float = 0.0, gen: float | None = None) -> tuple[int, str]:
        """One DISCON call; rot [rad/s], pitch [rad], rate = platform pitch rate [rad/s]."""
        sw = self.sw
        sw[0], sw[1], sw[2] = status, t, self.dt
        sw[3] = sw[32] = sw[33] = pitch
        sw[9] = 0.0
        sw[19] = rot * 97.0 if gen is None else gen
        sw[20] = rot
        if len(sw) >= 1011:
            sw[1010] = rate
        self.fail.value = 0
        self.msg.value = b""
        self.lib.DISCON(sw.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), ctypes.byref(self.fail),
                        self.infile, self.outname, self.msg)
        return self.fail.value, self.msg.value.decode(errors="replace")

    @property
    def pitch(self) -> float:
        return float(self.sw[44])


def signals(n: int, seed: int = 3) -> list[tuple[float, float, float]]:
    """Smooth test inputs (rotor speed [rad/s], blade pitch [rad], platform pitch rate
    [rad/s]) around the 18 m/s operating point, with excursions past the declared ranges."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    rot = 1.267 + 0.05 * np.sin(0.7 * t) + 0.01 * rng.standard_normal(n)
    pitch = np.radians(14.9 + 2.0 * np.sin(0.3 * t))
    rate = np.radians(1.5 * np.sin(0.2 * t + 0.4))
    rot[n // 2] = 4.0  # 38 rpm: beyond the declared 30 rpm and its margin: an invalid sample (IN_BAD)
    rate[n // 3] = math.radians(20.0)
    return [(float(a), float(b), float(c)) for a, b, c in zip(rot, pitch, rate)]


def expected_pitch(fmt: str, sig: list[tuple[float, float, float]],
                   law: GeneratedLaw | None = None) -> list[float]:
    """What the wrapper must return: the generated C stepped on the same conversions
    (float32 record -> double, unit factor, round to the format; no clamp: the step validates
    its inputs). ``law``: step this one (its state is left after the last sample) instead of a
    fresh one. No run of invalid samples long enough for IN_FAULT (the fault response)."""
    law = law or GeneratedLaw(CTRL, fmt, "c")
    out = []
    for rot, pitch, rate in sig:
        phys = {"rotor_speed": float(np.float32(rot)) * (30.0 / math.pi),
                "platform_pitch_rate": float(np.float32(rate)) * (180.0 / math.pi),
                "blade_pitch": float(np.float32(pitch)) * (180.0 / math.pi)}
        raw = {k: law.quantise(k, v) for k, v in phys.items()}
        o = law.raw_step(raw)
        assert not int(o["flags"]) & (1 << CTRL.program.flag_bit("IN_FAULT")), "the signals raise IN_FAULT"
        deg = law.dequantise("pitch_cmd", o["pitch_cmd"])
        out.append(float(np.float32(deg * (math.pi / 180.0))))
    return out


def run(host: Host, sig: list[tuple[float, float, float]]) -> list[float]:
    """First call, then running calls, then the final call, as ServoDyn does."""
    out = []
    for k, (rot, pitch, rate) in enumerate(sig):
        fail, msg = host.call(0.0 if k == 0 else 1.0, k * host.dt, rot, pitch, rate)
        assert fail >= 0, msg
        out.append(host.pitch)
    fail, msg = host.call(-1.0, len(sig) * host.dt, *sig[-1][:2])
    assert fail == 0, msg
    return out


# ---------------------------------------------------------------------------- generation

def test_generated_folder_is_what_the_generator_makes(golden) -> None:
    golden(GEN, discon.texts(CTRL))


def test_library_exports_only_discon_and_needs_no_libm(built: Path) -> None:
    import subprocess
    syms = subprocess.run(["nm", "-D", "--defined-only", str(built)], capture_output=True,
                          text=True, check=True).stdout.split()
    assert "DISCON" in syms
    assert not [s for s in syms if s.startswith("fowt_hosmc_")], "controller symbols leak"
    undef = subprocess.run(["nm", "-D", "-u", str(built)], capture_output=True, text=True,
                           check=True).stdout
    for fn in ("sqrt", "exp", "pow", "floor", "ldexp", "cbrt"):
        assert f" {fn}@" not in undef and f" {fn}f@" not in undef, f"libm call {fn}"


# ---------------------------------------------------------------------------- ServoDyn calls

@pytest.mark.parametrize("fmt", ["f64", "f32", "q"])
def test_servodyn_sequence_bit_exact_against_generated_c(lib: ctypes.CDLL, tmp_path: Path,
                                                         fmt: str) -> None:
    sig = signals(400)
    host = Host(lib, write_in(tmp_path, f"format = {fmt}\nsample_time = 0.01\n"))
    got = run(host, sig)
    want = expected_pitch(fmt, sig)
    diff = [k for k, (a, b) in enumerate(zip(got, want)) if a != b]
    assert not diff, f"first differing step {diff[0]}: {got[diff[0]]!r} != {want[diff[0]]!r}"
    sw = host.sw
    assert sw[41] == sw[42] == sw[43] == sw[44]  # 42-44 = collective
    assert sw[46] == np.float32(43093.55)  # OC3 constant torque above rated
    assert (sw[34], sw[35], sw[54], sw[55]) == (1.0, 0.0, 0.0, 0.0)
    assert 0.0 <= min(got) and max(got) <= math.pi / 2


def test_default_format_is_f32_and_first_call_reports_it(lib: ctypes.CDLL, tmp_path: Path) -> None:
    host = Host(lib, write_in(tmp_path, "# defaults only\n"))
    fail, msg = host.call(0.0)
    assert fail == 0 and "format f32" in msg
    sig = signals(50)
    assert run(Host(lib, write_in(tmp_path, "", "empty.in"), "b"), sig) == expected_pitch("f32", sig)


def test_subsampling_holds_the_command_between_samples(lib: ctypes.CDLL, tmp_path: Path) -> None:
    """DT = Ts/4: the controller steps on every 4th call (the first included) and holds."""
    inf = write_in(tmp_path, "format = q\n")
    sig = signals(200)
    fast = Host(lib, inf, "fast", dt=TS / 4)
    got = []
    for k, (rot, pitch, rate) in enumerate(sig):
        for j in range(4):
            fail, msg = fast.call(0.0 if k == j == 0 else 1.0, (4 * k + j) * TS / 4, rot, pitch, rate)
            assert fail >= 0, msg
            if j == 0:
                got.append(fast.pitch)
            else:
                assert fast.pitch == got[-1], "command not held between samples"
    assert "a sample every 4 calls" in Host(lib, inf, "probe", dt=TS / 4).call(0.0)[1]
    assert got == expected_pitch("q", sig)


def test_two_instances_in_one_process_are_independent(lib: ctypes.CDLL, tmp_path: Path) -> None:
    a_in = write_in(tmp_path, "format = f32\n", "a.in")
    b_in = write_in(tmp_path, "format = q\nw_rd = 12.0\n", "b.in")
    sa, sb = signals(300, seed=1), signals(300, seed=2)
    a, b = Host(lib, a_in, "turbine1"), Host(lib, b_in, "turbine2")
    # same file, other OUTNAME: a third instance
    c = Host(lib, a_in, "turbine3")
    got_a: list[float] = []
    got_b: list[float] = []
    got_c: list[float] = []
    for k in range(300):
        for h, s, acc in ((a, sa, got_a), (b, sb, got_b), (c, sb, got_c)):
            fail, msg = h.call(0.0 if k == 0 else 1.0, k * TS, *s[k][:2], s[k][2])
            assert fail >= 0, msg
            acc.append(h.pitch)
    solo_a = run(Host(lib, a_in, "solo_a"), sa)
    solo_c = run(Host(lib, a_in, "solo_c"), sb)
    assert got_a == solo_a and got_c == solo_c
    assert got_a != got_c and got_b != got_c
    # b ran with its own override (w_rd = 12.0): not the default-parameter q trajectory
    assert got_b != expected_pitch("q", sb)


def test_instance_table_full_then_freed(lib: ctypes.CDLL, tmp_path: Path) -> None:
    inf = write_in(tmp_path, "")
    hosts = [Host(lib, inf, f"t{i}") for i in range(discon.N_INSTANCES)]
    for h in hosts:
        assert h.call(0.0)[0] >= 0
    extra = Host(lib, inf, "one_too_many")
    fail, msg = extra.call(0.0)
    assert fail == -1 and "slots" in msg
    assert hosts[0].call(-1.0) == (0, "")
    assert extra.call(0.0)[0] >= 0  # the freed slot is reused


def test_overrides_and_generator_speed_signal(lib: ctypes.CDLL, tmp_path: Path) -> None:
    sig = signals(200)
    base = run(Host(lib, write_in(tmp_path, "format = f64\n", "a.in"), "a"), sig)
    h = Host(lib, write_in(tmp_path, "format = f64\ngen_torque = 40000\nw_rd = 12.0\n", "b.in"), "b")
    assert h.call(0.0, 0.0, *sig[0][:2])[0] == 0
    assert h.sw[46] == 40000.0
    moved = run(Host(lib, write_in(tmp_path, "format = f64\nw_rd = 12.0\n", "c.in"), "c"), sig)
    assert moved != base
    # generator speed / gearbox ratio instead of the rotor speed record (rotor record zeroed)
    g = Host(lib, write_in(tmp_path, "format = f64\nspeed_signal = generator\n", "d.in"), "d")
    out = []
    for k, (rot, pitch, rate) in enumerate(sig):
        assert g.call(0.0 if k == 0 else 1.0, k * TS, 0.0, pitch, rate, gen=rot * 97.0)[0] >= 0
        out.append(g.pitch)
    assert max(abs(x - y) for x, y in zip(out, base)) < 1e-3
    assert out != run(Host(lib, write_in(tmp_path, "format = f64\n", "e.in"), "e"),
                      [(0.0, p, r) for _, p, r in sig])


def test_short_swap_array_falls_back_to_zero_pitch_rate(lib: ctypes.CDLL, tmp_path: Path) -> None:
    """auto without record 1011 (avrSWAP of 500 records): rate 0 and a warning (aviFAIL 1)."""
    sig = signals(100)
    short = Host(lib, write_in(tmp_path, "platform_pitch_rate = auto\n", "a.in"), "a", n_swap=500)
    fail, msg = short.call(0.0, 0.0, *sig[0][:2])
    assert fail == 1 and "1011" in msg
    short.call(-1.0)
    got = run(Host(lib, write_in(tmp_path, "", "b.in"), "b", n_swap=500), sig)
    zero = run(Host(lib, write_in(tmp_path, "platform_pitch_rate = zero\n", "c.in"), "c"), sig)
    assert got == zero
    with_rate = run(Host(lib, write_in(tmp_path, "", "d.in"), "d"), sig)
    # the rate reaches the command only when the law reads it (k_y = 0: it does not)
    assert (got != with_rate) == USES_PITCH_RATE


def test_final_call_for_unknown_instance_is_only_a_warning(lib: ctypes.CDLL, tmp_path: Path) -> None:
    fail, msg = Host(lib, write_in(tmp_path, "")).call(-1.0)
    assert fail == 1 and "not running" in msg


# ---------------------------------------------------------------------------- bad input

BAD_FILES = {
    "unknown key": ("colour = red\n", "unknown key 'colour'"),
    "bad format": ("format = f16\n", "format must be"),
    "bad number": ("w_rd = twelve\n", "bad value 'twelve' for parameter w_rd"),
    "trailing junk": ("gen_torque = 4e4 Nm\n", "gen_torque must be"),
    "param out of range": ("w_rd = 100\n", "parameter w_rd out of its range"),
    "q range": ("w_rd = 1e9\nformat = q\n", "parameter w_rd out of its range"),
    "sample time": ("sample_time = 0.0125\n", "sample_time"),
    "ts fixed": ("ts = 0.02\n", "fixed by the controller's sample time"),
    "duplicate": ("format = q\nformat = f32\n", "given twice"),
    "no equals": ("format f32\n", "expected 'key = value'"),
    "rate mode": ("platform_pitch_rate = maybe\n", "platform_pitch_rate must be"),
    "speed mode": ("speed_signal = wind\n", "speed_signal must be"),
    "gearbox": ("gearbox_ratio = -97\n", "gearbox_ratio must be"),
    "nan value": ("w_rd = nan\n", "bad value"),
    "long line": ("# " + "x" * 400 + "\n", "longer than"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_input_file(lib: ctypes.CDLL, tmp_path: Path, case: str) -> None:
    text, expect = BAD_FILES[case]
    host = Host(lib, write_in(tmp_path, text))
    fail, msg = host.call(0.0)
    assert fail == -1 and expect in msg, msg
    # nothing was started: a running call is refused, and a good file starts cleanly
    assert host.call(1.0)[0] == -1
    assert Host(lib, write_in(tmp_path, "", "good.in")).call(0.0)[0] >= 0


def test_missing_input_file(lib: ctypes.CDLL, tmp_path: Path) -> None:
    fail, msg = Host(lib, tmp_path / "nope.in").call(0.0)
    assert fail == -1 and "cannot open input file" in msg and "nope.in" in msg


def _record(n: int, value: float) -> Any:
    def poke(h: Host) -> None:
        h.sw[n - 1] = value
    return poke


BAD_CALLS = {
    "status 1 before 0": (None, 1.0, "before the first call"),
    "status 7": (None, 7.0, "record 1 (status)"),
    "checkpoint": (None, -8.0, "checkpoint (status -8) before the first call"),
    "restart": (None, -9.0, "cannot open checkpoint file"),
    "actuator type": (_record(10, 1.0), 0.0, "record 10"),
    "dt 1e-22": (_record(3, 1e-22), 0.0, "communication interval 1e-22 s (record 3) is shorter"),
    "dt 2": (_record(3, 2.0), 0.0, "communication interval 2 s (record 3) is longer"),
    "dt 0": (_record(3, 0.0), 0.0, "communication interval 0 s (record 3) must be positive"),
    # a non-finite record: its number and the value the host sent
    "dt nan": (_record(3, math.nan), 0.0, "record 3 is not a finite number (nan)"),
    "rotor speed inf": (_record(21, math.inf), 0.0, "record 21 is not a finite number (inf; rotor speed"),
    "rate nan": (_record(1011, math.nan), 0.0, "record 1011 is not a finite number (nan; platform pitch rate)"),
    "infile length 0": (_record(50, 0.0), 0.0, "record 50 (accINFILE length) = 0"),
    "outname length nan": (_record(51, math.nan), 0.0, "record 51 is not a finite number (nan)"),
}


@pytest.mark.parametrize("case", sorted(BAD_CALLS))
def test_bad_records(lib: ctypes.CDLL, tmp_path: Path, case: str) -> None:
    poke, status, expect = BAD_CALLS[case]
    host = Host(lib, write_in(tmp_path, ""))
    if poke is None:
        fail, msg = host.call(status)
    else:
        # a first call with normal records except the spoiled one
        sw = host.sw
        sw[0], sw[1], sw[2], sw[3], sw[19], sw[20] = status, 0.0, TS, 0.25, 122.0, 1.26
        poke(host)
        host.fail.value, host.msg.value = 0, b""
        lib.DISCON(sw.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), ctypes.byref(host.fail),
                   host.infile, host.outname, host.msg)
        fail, msg = host.fail.value, host.msg.value.decode()
    assert fail == -1 and expect in msg, msg


def test_status_0_twice_is_refused_and_running_instance_survives(lib: ctypes.CDLL,
                                                                tmp_path: Path) -> None:
    host = Host(lib, write_in(tmp_path, ""))
    assert host.call(0.0)[0] == 0
    fail, msg = host.call(0.0)
    assert fail == -1 and "already running" in msg
    assert host.call(1.0, TS)[0] == 0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_speed_during_the_run_is_held_not_fatal(lib: ctypes.CDLL, tmp_path: Path,
                                                              bad: float) -> None:
    """A short run of non-finite speed samples (shorter than io.fault_after) goes to the
    controller, which holds the last valid sample: the commands equal those of a run in which
    the host repeated the last valid speed, and the call succeeds."""
    sig = signals(60)
    spoiled = [(bad, p, r) if 20 <= k < 24 else (w, p, r) for k, (w, p, r) in enumerate(sig)]
    held = [(sig[19][0], p, r) if 20 <= k < 24 else (w, p, r) for k, (w, p, r) in enumerate(sig)]
    host = Host(lib, write_in(tmp_path, "format = f64\n"))
    out = []
    for k, (rot, pitch, rate) in enumerate(spoiled):
        fail, msg = host.call(0.0 if k == 0 else 1.0, k * TS, rot, pitch, rate)
        assert fail == 0, msg
        out.append(host.pitch)
    assert out == expected_pitch("f64", held)
    assert host.call(1.0, 2 * TS)[0] == 0  # the instance is still there


def test_no_message_buffer_still_fails_cleanly(lib: ctypes.CDLL, tmp_path: Path) -> None:
    host = Host(lib, write_in(tmp_path, "colour = red\n"))
    host.sw[48] = 0.0  # record 49: no room for a message
    host.msg.value = b"untouched"
    sw = host.sw
    sw[0], sw[2] = 0.0, TS
    host.fail.value = 0
    lib.DISCON(sw.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), ctypes.byref(host.fail),
               host.infile, host.outname, host.msg)
    assert host.fail.value == -1 and host.msg.value == b"untouched"


def test_message_is_truncated_to_record_49(lib: ctypes.CDLL, tmp_path: Path) -> None:
    host = Host(lib, tmp_path / ("d" * 200 + ".in"))
    host.sw[48] = 16.0
    host.msg.value = b"x" * 100
    fail, msg = host.call(0.0)
    assert fail == -1 and len(msg) == 15


def test_too_long_infile_name(lib: ctypes.CDLL, tmp_path: Path) -> None:
    """The message names the string and the length the host gave for it (record 50)."""
    host = Host(lib, "/" + "a" * 2000)
    host.sw[49] = 2001.0
    fail, msg = host.call(0.0)
    assert fail == -1 and "accINFILE is longer than the 1023 characters" in msg, msg
    assert "record 50 gives its length as 2001" in msg, msg


# ---------------------------------------------------------------------------- simulator loop

def test_in_the_sim_python_loop_beside_rosco(built: Path, tmp_path: Path) -> None:
    from sim_python.discon import DisconController, prepare_rosco_infile, rosco_library
    from sim_python.plant import Plant
    from sim_python.runner import simulate
    from sim_python.scenario import build_inputs, get_scenario, with_changes

    plant = Plant()
    sc = with_changes(get_scenario("constant"), value=18.0)
    dur = 60.0
    inputs = build_inputs(sc, dur, TS / 2, 1)
    x0 = plant.trim(18.0).state
    ours = DisconController(built, write_in(tmp_path, "format = q\n"), ts=TS, out_dir=tmp_path)
    try:
        r = simulate(ours, inputs, dur, x0, plant=plant)
    finally:
        ours.close()
    last = r["t"] >= 30.0
    assert np.all(np.isfinite(r["blade_pitch_deg"]))
    assert np.mean(r["rotor_speed_rpm"][last]) == pytest.approx(12.1, abs=0.1)
    assert np.mean(r["gen_torque_nm"][last]) == pytest.approx(43093.55, rel=1e-6)
    # the same C through the simulator's own ctypes binding: same closed loop to rounding
    # of the float32 records
    from sim_python.generated import GeneratedController
    direct = simulate(GeneratedController(CTRL, "q", "c"), inputs, dur, x0, plant=plant)
    assert np.max(np.abs(r["rotor_speed_rpm"] - direct["rotor_speed_rpm"])) < 0.05
    found = rosco_library()
    if found is None:
        pytest.skip("ROSCO side skipped: rosco wheel not installed "
                    "(.venv/bin/pip install --no-deps rosco==2.10.6)")
    rlib, src = found
    rosco = DisconController(rlib, prepare_rosco_infile(src, tmp_path / "rosco"), ts=TS,
                             out_dir=tmp_path)
    try:
        rr = simulate(rosco, inputs, dur, x0, plant=plant)
    finally:
        rosco.close()
    ours_std = float(np.std(r["rotor_speed_rpm"][last]))
    rosco_std = float(np.std(rr["rotor_speed_rpm"][last]))
    print(f"constant 18 m/s, 30-60 s: rotor speed std ours {ours_std:.4f} rpm, ROSCO {rosco_std:.4f} rpm")
    assert np.mean(rr["rotor_speed_rpm"][last]) == pytest.approx(12.1, abs=0.15)
    assert ours_std < 0.2 and rosco_std < 0.2
