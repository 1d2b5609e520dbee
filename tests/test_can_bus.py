"""Back-to-back bus tests (python-can's pattern): one class on ``virtual``, re-run on SocketCAN.

The SocketCAN subclass is marked ``vcan`` and runs inside user-mode Linux (``.ci/vcan-tests``).
"""

from __future__ import annotations

import itertools
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator

import can
import pytest
from can.interfaces.virtual import VirtualBus

from can_bridge import codec, prebuild
from can_bridge.bus import BusSpecError, FastVirtualBus, make_bus, parse_spec
from can_bridge.codec import Command, Sensors

TIMEOUT = 2.0  # s, generous: UML latency is noisy
_names = itertools.count()


class TestBackToBackVirtual:
    """Two buses on one channel: what one sends, the other receives, unchanged and in order."""

    @pytest.fixture
    def spec(self) -> str:
        return f"virtual:b2b{next(_names)}"

    @pytest.fixture
    def pair(self, spec: str) -> Iterator[tuple[can.BusABC, can.BusABC]]:
        with make_bus(spec) as a, make_bus(spec) as b:
            yield a, b

    def test_single_frame(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        a, b = pair
        a.send(can.Message(arbitration_id=0x123, data=b"\x01\x02\x03", is_extended_id=False))
        msg = b.recv(timeout=TIMEOUT)
        assert msg is not None
        assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id) == (
            0x123, b"\x01\x02\x03", False,
        )

    def test_sender_does_not_receive_its_own_frame(
        self, pair: tuple[can.BusABC, can.BusABC]
    ) -> None:
        a, b = pair
        a.send(can.Message(arbitration_id=0x10, data=b"\x00", is_extended_id=False))
        assert b.recv(timeout=TIMEOUT) is not None
        assert a.recv(timeout=0.05) is None

    def test_order_and_count(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        a, b = pair
        got = []
        for i in range(100):  # lockstep: vcan has no flow control
            a.send(can.Message(arbitration_id=0x200 + (i % 8), data=i.to_bytes(2, "big"),
                               is_extended_id=False))
            msg = b.recv(timeout=TIMEOUT)
            assert msg is not None, f"frame {i} lost"
            got.append(int.from_bytes(msg.data, "big"))
        assert got == list(range(100))

    def test_fowt_frames_survive_the_bus(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        a, b = pair
        s = Sensors(seq=77, rotor_speed_rpm=12.1, platform_pitch_deg=-2.5,
                    platform_pitch_rate_deg_s=0.25, blade_pitch_deg=14.8)
        sa, sb = codec.pack_sensors(s, alive=3)
        cmd = codec.pack_command(Command(seq=77, pitch_cmd_deg=15.0), alive=9)
        for name, data in ((codec.SENSORS_A, sa), (codec.SENSORS_B, sb), (codec.PITCH_CMD, cmd)):
            a.send(codec.to_message(name, data))
        rx = [b.recv(timeout=TIMEOUT) for _ in range(3)]
        assert all(m is not None for m in rx)
        checker = codec.E2EChecker()
        names = [codec.name_of(m.arbitration_id) for m in rx if m is not None]
        assert names == [codec.SENSORS_A, codec.SENSORS_B, codec.PITCH_CMD]
        datas = [bytes(m.data) for m in rx if m is not None]
        assert all(checker.check(n, d).ok for n, d in zip(names, datas, strict=True))
        assert codec.unpack_sensors(datas[0], datas[1]) == codec.quantize_sensors(s)
        assert codec.unpack_command(datas[2]) == Command(seq=77, pitch_cmd_deg=15.0)

    def test_recv_timeout_returns_none(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        _, b = pair
        t0 = time.monotonic()
        assert b.recv(timeout=0.1) is None
        assert time.monotonic() - t0 >= 0.09

    def test_round_trip_time(self, pair: tuple[can.BusABC, can.BusABC], spec: str) -> None:
        """Ping-pong between two buses of one process; the numbers are reported, not asserted."""
        a, b = pair
        rtt = []
        for i in range(200):
            t0 = time.perf_counter()
            a.send(can.Message(arbitration_id=0x100, data=i.to_bytes(2, "big"),
                               is_extended_id=False))
            msg = b.recv(timeout=TIMEOUT)
            assert msg is not None and bytes(msg.data) == i.to_bytes(2, "big")
            rtt.append((time.perf_counter() - t0) * 1e6)
        med = statistics.median(rtt)
        print(f"\nsend->recv {spec.split(':')[0]}: median {med:.0f} us, max {max(rtt):.0f} us")
        assert med > 0


@pytest.mark.vcan
class TestBackToBackSocketcan(TestBackToBackVirtual):
    """The same tests on kernel SocketCAN (vcan0)."""

    @pytest.fixture
    def spec(self, vcan_channel: str) -> str:
        return f"socketcan:{vcan_channel}"

    def test_kernel_filter(self, pair: tuple[can.BusABC, can.BusABC], spec: str) -> None:
        a, _ = pair
        with make_bus(spec, can_filters=[{"can_id": 0x321, "can_mask": 0x7FF,
                                          "extended": False}]) as c:
            for ident in (0x320, 0x321, 0x322):
                a.send(can.Message(arbitration_id=ident, data=b"", is_extended_id=False))
            msg = c.recv(timeout=TIMEOUT)
            assert msg is not None and msg.arbitration_id == 0x321
            assert c.recv(timeout=0.1) is None

    def test_cross_process_round_trip(self, vcan_channel: str) -> None:
        """python-can <-> python-can in two processes (the SIL shape); reports the RTT."""
        n = 200
        peer = (
            "import sys, can\n"
            "from can_bridge.bus import make_bus\n"
            f"with make_bus('socketcan:{vcan_channel}', can_filters=[{{'can_id': 0x111,"
            " 'can_mask': 0x7FF, 'extended': False}]) as bus:\n"
            "    print('ready', flush=True)\n"
            f"    for _ in range({n}):\n"
            "        m = bus.recv(timeout=10)\n"
            "        if m is None: sys.exit(3)\n"
            "        bus.send(can.Message(arbitration_id=0x222, data=m.data,"
            " is_extended_id=False))\n"
        )
        proc = subprocess.Popen([sys.executable, "-c", peer], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        rtt = []
        with make_bus(f"socketcan:{vcan_channel}", can_filters=[
            {"can_id": 0x222, "can_mask": 0x7FF, "extended": False}
        ]) as bus:
            for i in range(n):
                t0 = time.perf_counter()
                bus.send(can.Message(arbitration_id=0x111, data=i.to_bytes(4, "big"),
                                     is_extended_id=False))
                msg = bus.recv(timeout=TIMEOUT)
                assert msg is not None and bytes(msg.data) == i.to_bytes(4, "big"), i
                rtt.append((time.perf_counter() - t0) * 1e6)
        assert proc.wait(timeout=30) == 0
        rtt.sort()
        stats = {"n": n, "median_us": round(statistics.median(rtt), 1),
                 "p99_us": round(rtt[int(0.99 * (n - 1))], 1), "max_us": round(rtt[-1], 1)}
        path = prebuild.BUILD / "rtt.json"
        data = json.loads(path.read_text()) if path.exists() else {}
        data["python_python_2proc"] = stats
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=2, sort_keys=True))
        print(f"\nRTT python<->python (2 processes): {stats}")


class TestBusSpec:
    """Spec parsing: explicit, with clear errors."""

    @pytest.mark.parametrize(
        ("spec", "interface", "channel", "options"),
        [
            ("virtual", "virtual", "fowt", {}),
            ("virtual:x1", "virtual", "x1", {}),
            ("socketcan", "socketcan", "vcan0", {}),
            ("socketcan:vcan1", "socketcan", "vcan1", {}),
            ("pcan:PCAN_USBBUS1,bitrate=500000,fd=false", "pcan", "PCAN_USBBUS1",
             {"bitrate": 500000, "fd": False}),
        ],
    )
    def test_parse(self, spec: str, interface: str, channel: str, options: dict) -> None:
        p = parse_spec(spec)
        assert (p.interface, p.channel, p.options) == (interface, channel, options)

    @pytest.mark.parametrize(
        ("spec", "fragment"),
        [
            ("", "empty"),
            ("nosuchbus:x", "unknown python-can interface 'nosuchbus'"),
            ("pcan", "needs a channel"),
            ("virtual:x,bitrate", "option 'bitrate' is not KEY=VALUE"),
            ("virtual:x,channel=y", "option 'channel' is set by the spec"),
        ],
    )
    def test_errors_name_the_part(self, spec: str, fragment: str) -> None:
        with pytest.raises(BusSpecError, match=fragment):
            parse_spec(spec)

    def test_config_files_are_ignored(self, tmp_path, monkeypatch) -> None:
        """A ~/.canrc that says 'socketcan' must not change what make_bus('virtual') opens."""
        (tmp_path / ".canrc").write_text("[default]\ninterface = socketcan\nchannel = can9\n")
        monkeypatch.setenv("HOME", str(tmp_path))
        monkeypatch.setenv("CAN_INTERFACE", "socketcan")
        monkeypatch.setenv("CAN_CHANNEL", "can9")
        with make_bus("virtual:cfgtest") as bus:
            assert isinstance(bus, VirtualBus)  # python-can's (FastVirtualBus is one)
            assert bus.channel_info == "Virtual bus channel cfgtest"


class TestFastVirtualBus:
    """make_bus("virtual") is python-can's virtual bus with a cheaper copy and queue: frames
    cross to and from stock ``can.Bus(interface="virtual")`` buses, each receiver gets its own
    copy with the fields stock python-can sets, and filters, echo and bounded queues behave."""

    FIELDS = ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "dlc", "data",
              "is_fd", "is_rx", "bitrate_switch", "error_state_indicator", "channel")

    def test_same_frames_as_stock(self) -> None:
        ch = f"fast{next(_names)}"
        msgs = [can.Message(arbitration_id=0x110, data=b"\x01\x02\x03", is_extended_id=False),
                can.Message(arbitration_id=0x18FEF1FE, data=bytes(range(8)), is_extended_id=True),
                can.Message(arbitration_id=0x120, is_remote_frame=True, dlc=4, is_extended_id=False),
                can.Message(arbitration_id=0x121, data=bytes(64), is_fd=True, bitrate_switch=True,
                            error_state_indicator=True, is_extended_id=False)]
        with make_bus(f"virtual:{ch}") as fast_tx, make_bus(f"virtual:{ch}") as fast_rx, \
                can.Bus(interface="virtual", channel=ch, ignore_config=True) as stock:
            assert type(fast_tx) is FastVirtualBus and type(stock) is VirtualBus
            for m in msgs:
                fast_tx.send(m)
            got_fast = [fast_rx.recv(TIMEOUT) for _ in msgs]
            got_stock = [stock.recv(TIMEOUT) for _ in msgs]
            for m, a, b in zip(msgs, got_fast, got_stock):
                assert a is not None and b is not None and a is not m and b is not m
                assert [getattr(a, f) for f in self.FIELDS] == [getattr(b, f) for f in self.FIELDS]
                assert a.data == m.data and a.channel == ch and a.is_rx
                assert a.data is not b.data and a.data is not m.data  # a copy per receiver
            stock.send(msgs[1])  # the other way: a stock sender into the fast queues
            for bus in (fast_tx, fast_rx):
                r = bus.recv(TIMEOUT)
                assert r is not None and r.data == msgs[1].data and r.arbitration_id == msgs[1].arbitration_id
            assert fast_rx.recv(0.0) is None and stock.recv(0.0) is None

    def test_sender_may_reuse_its_message(self) -> None:
        ch = f"fast{next(_names)}"
        with make_bus(f"virtual:{ch}") as a, make_bus(f"virtual:{ch}") as b:
            m = can.Message(arbitration_id=0x110, data=bytearray(b"\x01\x02"), is_extended_id=False)
            a.send(m)
            m.data[0] = 0xFF
            r = b.recv(TIMEOUT)
            assert r is not None and bytes(r.data) == b"\x01\x02"

    def test_echo_filters_and_bounded_queue(self) -> None:
        ch = f"fast{next(_names)}"
        flt = [{"can_id": 0x111, "can_mask": 0x7FF, "extended": False}]
        with make_bus(f"virtual:{ch}", receive_own_messages=True) as a, \
                make_bus(f"virtual:{ch}", can_filters=flt) as b, \
                make_bus(f"virtual:{ch}", rx_queue_size=1) as c:
            assert not isinstance(c.queue, type(a.queue))  # bounded: python-can's queue.Queue
            a.send(can.Message(arbitration_id=0x110, data=b"\x00", is_extended_id=False))
            echo = a.recv(TIMEOUT)
            assert echo is not None and not echo.is_rx
            assert b.recv(0.05) is None  # filtered out
            with pytest.raises(can.CanOperationError):  # c's queue of one is full
                a.send(can.Message(arbitration_id=0x111, data=b"\x01", is_extended_id=False), timeout=0.01)
            r = b.recv(TIMEOUT)
            assert r is not None and r.arbitration_id == 0x111
