"""Write the seed corpora of tests/fuzz/ from the frames of a real SIL run.

    python -m tests.fuzz.make_corpus [--out tests/fuzz/corpus]

A 2 s lockstep SIL (paper scenario, Python ECU with the generated q controller on the virtual
bus) is logged; its sensor frames, passed through the project's fault injector
(:class:`can_bridge.faults.FaultInjector`, seeded) for a few fault cases, become inputs of the
``ecu`` harness (encoding in ``fuzz_ecu.c``: a frame op per frame, a 10 ms clock op per sample);
every message's frames of that run become inputs of the ``can`` harness. The ``discon`` and
``step_<fmt>`` seeds are host call sequences and controller samples around the region-3
operating point (:func:`discon_inputs`, :func:`step_inputs`; encodings in fuzz_discon.c and
fuzz_step.c), seeded. Output is a pure function of the run, which is deterministic: re-running
writes the same files.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import random
import struct
import tempfile
from pathlib import Path

import can

from can_bridge import codec, sil
from can_bridge.faults import FaultInjector
from can_bridge.log import read_log
from sim_python.run import Case
from tests.fuzz.run import GEN, STEP_FOLDER

HERE = Path(__file__).resolve().parent
#: the ecu harness's frame ops (fuzz_ecu.c): 1 = SENSORS_A, 2 = SENSORS_B, 3 = any id (4 bytes follow)
OP = {codec.message(codec.SENSORS_A).frame_id: 1, codec.message(codec.SENSORS_B).frame_id: 2}
TICK_10MS = 10 << 2
#: fault case -> (spec for the injector, samples, optional config header bytes)
CASES: dict[str, tuple[str, int, bytes]] = {
    "lockstep": ("", 60, b"\x00"),
    "bitflip": ("bitflip=0.1,seed=6", 60, b"\x00"),
    "dup": ("dup=0.1,seed=4", 60, b"\x00"),
    "loss": ("loss=0.1,seed=3", 60, b"\x00"),
    "reorder": ("reorder=0.1,seed=5", 60, b"\x00"),
    "babble": ("babble=0.2,babble_burst=2,seed=7", 40, b"\x00"),
    # period 10, timeout 40, hold 40 ms, 100 deg/s, recover_n 3: silence to SAFE and back
    "silence": ("silence=40-260", 200, bytes([0x01, 9, 9, 10, 199, 2])),
}


def sil_frames(duration: float = 2.0) -> list[can.Message]:
    """Every frame of a lockstep SIL run, as logged by the simulator's node."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "can.blf"
        sil.run(sil.SilConfig(case=Case(duration=duration), log_path=path))
        return list(read_log(path))


def ecu_input(sensor_frames: list[can.Message], spec: str, samples: int, header: bytes) -> bytes:
    """The sensor frames of ``samples`` samples through the injector, as an ecu harness input."""
    inj = FaultInjector(spec or "seed=0", clock=lambda: 0.0)
    out = bytearray(header)
    for k in range(samples):
        for msg in sensor_frames[2 * k:2 * k + 2]:
            for f in inj.process(msg):
                op = OP.get(f.arbitration_id)
                if op is None:
                    out += bytes([3]) + f.arbitration_id.to_bytes(4, "little") + bytes(f.data)
                else:
                    out += bytes([op]) + bytes(f.data)
        out.append(TICK_10MS)
    return bytes(out)


def can_inputs(frames: list[can.Message]) -> dict[str, bytes]:
    """Per message: its index (as fuzz_can.c orders them), max_delta 1, its first 16 frames."""
    names = (codec.SENSORS_A, codec.SENSORS_B, codec.PITCH_CMD, codec.CTRL_STATUS,
             codec.HEARTBEAT_SIM, codec.HEARTBEAT_ECU)
    out = {}
    for i, name in enumerate(names):
        ident = codec.message(name).frame_id
        data = [bytes(f.data) for f in frames if f.arbitration_id == ident][:16]
        if data:
            out[name.lower()] = bytes([i, 1]) + b"".join(data)
    return out


# ---------------------------------------------------------------- step_<fmt> (fuzz_step.c)

#: bytes of a raw input sample per format
RAW_SIZE = {"f64": 8, "f32": 4, "q": 4}
_CTYPES = {"double": "d", "float": "f", "int32_t": "i", "int64_t": "q", "uint32_t": "I"}


@functools.cache
def _spec_fields() -> dict:
    return json.loads(next((GEN / STEP_FOLDER).glob("*_spec.json")).read_text())["fields"]


def _fields(fmt: str, role: str) -> list[dict]:
    return [f for f in _spec_fields()[fmt] if f["role"] == role]


def state_fields(fmt: str) -> list[dict]:
    """The step harness's state struct, member by member (the generated spec JSON lists every
    member with its C type, Q format and range: one place, so a new law's state needs no edit)."""
    return _fields(fmt, "state")


#: declared input ranges (the step's spec, io.input), in fuzz_step.c's order
INPUT_RANGES = tuple(tuple(f["range"]) for f in _fields("f64", "input"))


def _u16_in(value: float, lo: float, hi: float) -> bytes:
    return int(round((value - lo) / (hi - lo) * 65535)).to_bytes(2, "little")


def step_trajectory(n: int, t0: int = 0) -> bytes:
    """n clean steps (encoding 0 for every input): rotor speed 12.1 +- 0.6 rpm, platform pitch
    rate +- 0.4 deg/s, blade pitch 14 deg: the region-3 operating point."""
    out = bytearray()
    for k in range(t0, t0 + n):
        wr = 12.1 + 0.6 * math.sin(0.05 * k) + 0.1 * math.sin(0.9 * k)
        rate = 0.4 * math.sin(0.02 * k + 1.0)
        out += bytes([0]) + _u16_in(wr, *INPUT_RANGES[0]) + _u16_in(rate, *INPUT_RANGES[1]) \
            + _u16_in(14.0, *INPUT_RANGES[2])
    return bytes(out)


def _pack_state(fmt: str, values: dict[str, float | int]) -> bytes:
    """The state struct's bytes (C layout on x86-64: each member at its own alignment, the size
    rounded to the largest). Float members take values, q members raw integers."""
    fields = state_fields(fmt)
    out = bytearray()
    for f in fields:
        code = _CTYPES[f["ctype"]]
        size = struct.calcsize(code)
        out += bytes(-len(out) % size)
        out += struct.pack("<" + code, values[f["name"]])
    return bytes(out + bytes(-len(out) % max(struct.calcsize(_CTYPES[f["ctype"]]) for f in fields)))


def _raw(f: dict, value: float) -> int:
    return int(round(value * 2 ** f["frac_bits"])) if f.get("frac_bits") is not None else value


def edge_state(fmt: str) -> bytes:
    """A state at the ends of its declared ranges (members alternately at the top and the bottom,
    'started' 1, compensation terms 0), so the next steps push against the bounds."""
    values: dict[str, float | int] = {}
    for k, f in enumerate(state_fields(fmt)):
        lo, hi = f.get("range") or (0.0, 0.0)
        v = 0.0 if f["name"].endswith("_c") else (hi if k % 2 == 0 or f["name"] == "started" else lo)
        values[f["name"]] = _raw(f, v) if fmt == "q" else v
    return _pack_state(fmt, values)


def poisoned_state(fmt: str) -> bytes:
    """A restored state check_state must refuse (issue 12 item 2): in q the first 64-bit member (a
    weight) at INT64_MAX (signed overflow in an unchecked step) or else the first member at
    INT32_MAX; in float the first member NaN and the second +Inf."""
    fields = state_fields(fmt)
    values: dict[str, float | int] = {}
    for f in fields:
        lo, hi = f.get("range") or (0.0, 0.0)
        mid = (lo + hi) / 2
        values[f["name"]] = _raw(f, mid) if fmt == "q" else mid
    if fmt == "q":
        wide = [f for f in fields if f["ctype"] == "int64_t"]
        values[(wide or fields)[0]["name"]] = 2 ** 63 - 1 if wide else 2 ** 31 - 1
    else:
        values[fields[0]["name"]] = math.nan
        values[fields[1]["name"]] = math.inf
    return _pack_state(fmt, values)


def step_inputs(fmt: str) -> dict[str, bytes]:
    """Seeds of the step harness of one format: a clean run, a run from a restored state (seeded
    pseudo-random bytes, which the harness projects into the ranges), a NaN / special sample in
    the middle of a clean run, raw samples of the format's type."""
    rng = random.Random(12)
    special = bytes([0x02 | 0x08 | 0x20, 0, 1, 2])  # every input special: NaN, +Inf, -Inf
    raw = bytearray()
    for _ in range(40):
        raw += bytes([0x15]) + b"".join(rng.randbytes(RAW_SIZE[fmt]) for _ in range(3))
    return {"clean": b"\x00" + step_trajectory(300),
            "restored_edges": b"\x01" + edge_state(fmt) + step_trajectory(100),
            "restored_poisoned": b"\x03" + poisoned_state(fmt) + step_trajectory(20),
            "restored": b"\x01" + rng.randbytes(len(edge_state(fmt))) + step_trajectory(200),
            "special": b"\x00" + step_trajectory(50) + special + step_trajectory(100, 50),
            "huge": b"\x00" + step_trajectory(50) + bytes([0x02, 6]) + step_trajectory(100, 50),
            "raw": b"\x00" + bytes(raw)}


# ---------------------------------------------------------------- discon (fuzz_discon.c)

def _call(op: int, dtb: int = 0, msz: int = 255, w: int = 0, pitch: int = 140, rate: int = 128,
          extra: bytes = b"") -> bytes:
    """One host call of fuzz_discon.c: op, record 3, record 49, the op's own bytes (a corruption,
    a raw status), the measurements."""
    return bytes([op, dtb, msz]) + extra + bytes([w & 0xFF, pitch, rate])


def _run(first: int, n: int, dtb: int = 0, arr: int = 0) -> bytes:
    ops = _call(arr << 4 | 0, dtb)
    for k in range(n):
        ops += _call(arr << 4 | 1, dtb, w=int(8 * math.sin(0.1 * k)), rate=128 + int(20 * math.sin(0.05 * k)))
    return bytes([first]) + ops


def discon_inputs() -> dict[str, bytes]:
    """Seeds of the DISCON harness: runs in each format and array convention, host intervals,
    checkpoint and restart, a corrupted restart file (re-checksummed, so the state checks see
    it), the generator speed, an override, a raw input file, a bad status."""
    chkp = _run(1, 20) + _call(3) + b"".join(_call(1) for _ in range(10)) + _call(2) + _call(4) \
        + b"".join(_call(1) for _ in range(10))
    # q: the top byte of z0 (state bytes 4..7) flipped, re-checksummed: a restart must refuse it
    corrupt = _run(2, 20) + _call(3) + _call(2) + _call(5 | 8, extra=bytes([0x07, 0x80, 0x60])) \
        + b"".join(_call(1) for _ in range(5))
    garbled = _run(1, 20) + _call(3) + _call(2) + _call(5, extra=bytes([0x60, 0x00, 0x40])) + _call(1)
    text = b"format = q\nsample_time = 0.01\npitch_min = 30\npitch_max = 20\n\0junk"
    return {"f32_rosco_500": _run(1, 60),
            "f64_openfast_3300": _run(0, 60, arr=7),
            "q_dt_0.00625": _run(2, 60, dtb=1),
            "f32_dt_0.1_129": _run(1, 30, dtb=2, arr=4),
            "checkpoint_restart": chkp,
            "corrupt_restart": corrupt,
            "garbled_restart": garbled,
            "generator_speed": _run(1 | 4, 50) + _call(1, w=-128),
            "ext_rate_1011": _run(0 | 8, 30, arr=6),
            "override": bytes([1 | 16, 1 << 2 | 0, 40]) + _run(1, 30)[1:],
            "raw_infile": bytes([3]) + len(text).to_bytes(2, "little") + text + _run(1, 5)[1:],
            "bad_status": _run(1, 5) + _call(6, extra=bytes([0, 0, 0xC0, 0x7F]))}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fuzz.make_corpus")
    p.add_argument("--out", default=str(HERE / "corpus"))
    args = p.parse_args(argv)
    frames = sil_frames()
    sensors = [f for f in frames if f.arbitration_id in OP]
    written = []
    for harness, files in (("ecu", {n: ecu_input(sensors, *c) for n, c in CASES.items()}),
                           ("can", can_inputs(frames)), ("discon", discon_inputs()),
                           *((f"step_{fmt}", step_inputs(fmt)) for fmt in ("f64", "f32", "q"))):
        d = Path(args.out) / harness
        d.mkdir(parents=True, exist_ok=True)
        for stale in d.iterdir():
            stale.unlink()
        for name, blob in files.items():
            (d / name).write_bytes(blob)
            written.append(f"{harness}/{name} ({len(blob)} bytes)")
    print("corpus: " + ", ".join(written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
