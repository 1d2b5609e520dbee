"""The simulator node's E2E counters on the wire, against the DBC and the receiving check.

The codec's round-trip tests pack whatever alive value they are given; here the transmitter
picks it: ``SimNode`` sends 40 samples on a python-can virtual bus, and each message's alive
counter (byte 1, low nibble) must run 0, 1, 2, ... modulo 2^n, n the ALIVE signal's length in
``can_bridge/fowt.dbc`` (the wrap is part of the protocol), with a CRC the receiver accepts:
a Python ``E2EChecker`` with max_delta 1 and the generated C check on the same frames see
every frame OK and none lost.
"""

from __future__ import annotations

import ctypes
import itertools

import can
import pytest

from can_bridge import codec, gen_codec
from can_bridge.codec import E2EStatus, Sensors
from can_bridge.nodes import SimNode
from codegen.toolchain import SHARED, compile_c

N = 40
_ids = itertools.count()


class _Rx(ctypes.Structure):  # fowt_can_e2e_rx_t
    _fields_ = [("last_alive", ctypes.c_uint8), ("seen", ctypes.c_uint8),
                ("max_delta", ctypes.c_uint8), ("lost", ctypes.c_uint8)]


@pytest.fixture(scope="module")
def c_e2e(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    d = tmp_path_factory.mktemp("e2e")
    for name, text in gen_codec.render().items():
        (d / name).write_text(text)
    lib = compile_c([d / "fowt_can.c", d / "fowt_can_e2e.c"], d / "libe2e.so", include=[d], extra=SHARED)
    return ctypes.CDLL(str(lib))


def sent_frames() -> dict[str, list[bytes]]:
    channel = f"e2e_sender_{next(_ids)}"
    with can.Bus(interface="virtual", channel=channel) as tx, can.Bus(interface="virtual", channel=channel) as rx:
        node = SimNode(tx)
        for k in range(N):
            node.send_sensors(Sensors(0, 12.1, 1.8, 0.1 * (k % 7), 10.0))
        frames: dict[str, list[bytes]] = {}
        while (msg := rx.recv(timeout=0.5)) is not None:
            name = codec.database().get_message_by_frame_id(msg.arbitration_id).name
            frames.setdefault(name, []).append(bytes(msg.data))
    return frames


def test_alive_counters_count_modulo_the_dbc_width(c_e2e: ctypes.CDLL) -> None:
    frames = sent_frames()
    assert set(frames) == {codec.SENSORS_A, codec.SENSORS_B}
    for name, datas in frames.items():
        width = codec.message(name).get_signal_by_name("ALIVE").length
        assert [d[1] & 0x0F for d in datas] == [k % 2**width for k in range(N)], name
        py = codec.E2EChecker(max_delta=1)
        rx, did = _Rx(), ctypes.c_uint8(codec.data_id(name))
        for k, d in enumerate(datas):
            r = py.check(name, d)
            assert (r.status, r.lost) == (E2EStatus.OK, 0), (name, k, r)
            got = c_e2e.fowt_can_e2e_check(ctypes.byref(rx), did, (ctypes.c_uint8 * 8)(*d), ctypes.c_size_t(8))
            assert (got, rx.lost) == (0, 0), (name, k, got)
