"""CAN log round trip: write BLF/ASC with python-can, read with can.LogReader, decode with the DBC."""

from __future__ import annotations

import time
from pathlib import Path

import can
import pytest

from can_bridge import codec
from can_bridge.codec import Command, E2EStatus, Mode, Sensors, Status
from can_bridge.log import CanLog, LogFormatError, decode_log, read_log, summarize


def _traffic() -> list[tuple[can.Message, bool]]:
    """A few SIL cycles: sensors out (tx), command and status in (rx), plus a foreign frame."""
    out = []
    t = 1000.0
    for seq in range(5):
        s = Sensors(seq, 12.0 + seq / 64, -1.5, 0.25, 10.0 + seq)
        a, b = codec.pack_sensors(s, alive=seq)
        c = codec.pack_command(Command(seq, 10.0 + seq, Mode.NORMAL), alive=seq)
        st = codec.pack_status(Status(Mode.NORMAL, w_norm=0.5), alive=seq)
        for name, data, rx in ((codec.SENSORS_A, a, False), (codec.SENSORS_B, b, False),
                               (codec.PITCH_CMD, c, True), (codec.CTRL_STATUS, st, True)):
            m = codec.to_message(name, data)
            m.timestamp = t
            t += 0.001
            out.append((m, rx))
    out.append((can.Message(timestamp=t, arbitration_id=0x7E0, data=b"\x01\x02",
                            is_extended_id=False), True))
    return out


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_log_round_trip(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"can{suffix}"
    traffic = _traffic()
    with CanLog(path) as log:
        for msg, rx in traffic:
            log.write(msg, is_rx=rx)
    assert log.count == len(traffic)
    back = list(read_log(path))
    assert len(back) == len(traffic)
    for (want, rx), got in zip(traffic, back, strict=True):
        assert got.arbitration_id == want.arbitration_id
        assert bytes(got.data) == bytes(want.data)
        assert got.is_rx == rx
        assert got.timestamp - back[0].timestamp == pytest.approx(
            want.timestamp - traffic[0][0].timestamp, abs=1e-5)


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_log_decodes_with_the_dbc(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"can{suffix}"
    with CanLog(path) as log:
        for msg, rx in _traffic():
            log.write(msg, is_rx=rx)
    frames = decode_log(path)
    cmds = [f for f in frames if f.name == codec.PITCH_CMD]
    assert [f.signals["SEQ"] for f in cmds] == list(range(5))
    assert [f.signals["PITCH_CMD"] for f in cmds] == [10.0 + i for i in range(5)]
    sa = [f for f in frames if f.name == codec.SENSORS_A]
    assert [f.signals["ROTOR_SPEED"] for f in sa] == [12.0 + i / 64 for i in range(5)]
    assert all(f.e2e is E2EStatus.OK for f in frames if f.name is not None)
    assert frames[-1].name is None and frames[-1].arbitration_id == 0x7E0
    assert summarize(path) == {codec.SENSORS_A: 5, codec.SENSORS_B: 5, codec.PITCH_CMD: 5,
                               codec.CTRL_STATUS: 5, "0x7E0": 1}


def test_log_flags_corrupted_frames(tmp_path: Path) -> None:
    path = tmp_path / "bad.asc"
    data = bytearray(codec.pack_command(Command(1, 5.0), alive=0))
    data[3] ^= 0x04
    with CanLog(path) as log:
        log.write(codec.to_message(codec.PITCH_CMD, bytes(data)), is_rx=True)
    (frame,) = decode_log(path)
    assert frame.e2e is E2EStatus.CRC_ERROR


def test_log_listener_on_a_notifier(tmp_path: Path) -> None:
    path = tmp_path / "notifier.blf"
    with can.Bus(interface="virtual", channel="logtest", ignore_config=True) as tx, \
         can.Bus(interface="virtual", channel="logtest", ignore_config=True) as rx:
        log = CanLog(path)
        notifier = can.Notifier(rx, [log])
        for msg, _ in _traffic()[:8]:
            tx.send(msg)
        deadline = time.monotonic() + 5.0
        while log.count < 8 and time.monotonic() < deadline:
            time.sleep(0.01)
        notifier.stop()
        log.stop()
    assert summarize(path)[codec.SENSORS_A] == 2


def test_unknown_log_format_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="suffix must be one of .blf, .asc"):
        CanLog(tmp_path / "can.txt")


@pytest.mark.parametrize("suffix", ["blf", "asc"])
def test_any_channel_name_is_logged(tmp_path: Path, suffix: str) -> None:
    """A unique virtual channel name whose trailing digits exceed BLF's 16-bit channel field."""
    path = tmp_path / f"c.{suffix}"
    with CanLog(path) as log:
        for ch in ("virtual:sil-3f2a99887766", "vcan0"):
            log.write(can.Message(arbitration_id=0x120, data=b"\x01" * 8, is_extended_id=False, channel=ch,
                                  timestamp=time.time()))
    frames = list(read_log(path))
    assert len(frames) == 2 and all(bytes(f.data) == b"\x01" * 8 for f in frames)
