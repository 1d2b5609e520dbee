"""Write the seed corpora of tests/fuzz/ from the frames of a real SIL run.

    python -m tests.fuzz.make_corpus [--out tests/fuzz/corpus]

A 2 s lockstep SIL (paper scenario, Python ECU with the generated q controller on the virtual
bus) is logged; its sensor frames, passed through the project's fault injector
(:class:`can_bridge.faults.FaultInjector`, seeded) for a few fault cases, become inputs of the
``ecu`` harness (encoding in ``fuzz_ecu.c``: a frame op per frame, a 10 ms clock op per sample);
every message's frames of that run become inputs of the ``can`` harness. Output is a pure
function of the run, which is deterministic: re-running writes the same files.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import can

from can_bridge import codec, sil
from can_bridge.faults import FaultInjector
from can_bridge.log import read_log
from sim_python.run import Case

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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.fuzz.make_corpus")
    p.add_argument("--out", default=str(HERE / "corpus"))
    args = p.parse_args(argv)
    frames = sil_frames()
    sensors = [f for f in frames if f.arbitration_id in OP]
    written = []
    for harness, files in (("ecu", {n: ecu_input(sensors, *c) for n, c in CASES.items()}),
                           ("can", can_inputs(frames))):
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
