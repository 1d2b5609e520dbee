"""Fault injection: each kind does what it says, seeded, and every frame is accounted for."""

from __future__ import annotations

import itertools

import can
import pytest

from can_bridge import codec
from can_bridge.bus import make_bus
from can_bridge.codec import Command, E2EStatus
from can_bridge.faults import (
    FaultInjector,
    FaultSpec,
    FaultSpecError,
    FaultyBus,
    format_fault_spec,
    parse_fault_spec,
)

_names = itertools.count()


def _frames(n: int) -> list[can.Message]:
    return [codec.to_message(codec.PITCH_CMD,
                             codec.pack_command(Command(seq=i, pitch_cmd_deg=1.0), alive=i))
            for i in range(n)]


def _seqs(msgs: list[can.Message]) -> list[int]:
    return [codec.unpack_command(bytes(m.data)).seq for m in msgs]


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _run(spec: str, n: int = 1000, clock: FakeClock | None = None) -> tuple[
        FaultInjector, list[can.Message]]:
    inj = FaultInjector(spec, clock or FakeClock())
    out: list[can.Message] = []
    for m in _frames(n):
        out += inj.process(m)
    return inj, out


def test_parse_full_spec_round_trips() -> None:
    text = "loss=0.1,delay=0.02,dup=0.05,reorder=0.05,bitflip=0.01,silence=100-130,babble=0.5"
    spec = parse_fault_spec(text)
    assert spec == FaultSpec(loss=0.1, delay=0.02, dup=0.05, reorder=0.05, bitflip=0.01,
                             silence=(100.0, 130.0), babble=0.5)
    assert parse_fault_spec(format_fault_spec(spec)) == spec
    assert parse_fault_spec("silence=1.5s-2s").silence_in_seconds
    assert not parse_fault_spec("").active and parse_fault_spec("loss=0.1").active


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("lose=0.1", "unknown key 'lose'"),
        ("loss=1.5", "loss='1.5' is not a probability"),
        ("dup=x", "dup='x' is not a probability"),
        ("delay=-1", "delay='-1'"),
        ("silence=130-100", "silence='130-100'"),
        ("silence=1s-2", "silence='1s-2'"),
        ("babble_id=0x800", "babble_id='0x800'"),
        ("silence_every=10s", "silence_every='10s' needs silence"),
        ("silence=1s-3s,silence_every=2s", "a period longer than the window"),
        ("silence=10-30,silence_every=5s", "in the same unit"),
        ("loss", "loss needs a value"),
        ("loss=0.1,loss=0.2", "loss given twice"),
    ],
)
def test_parse_errors_name_the_key(text: str, fragment: str) -> None:
    with pytest.raises(FaultSpecError, match=fragment) as err:
        parse_fault_spec(text)
    assert "\n" not in str(err.value)


def test_no_faults_is_transparent() -> None:
    inj, out = _run("", 50)
    assert _seqs(out) == list(range(50)) and inj.counts == {"sent": 50}


def test_loss_rate_and_determinism() -> None:
    inj, out = _run("loss=0.1,seed=3")
    assert 60 <= inj.counts["lost"] <= 140
    assert len(out) == 1000 - inj.counts["lost"]
    _, again = _run("loss=0.1,seed=3")
    assert _seqs(again) == _seqs(out)
    _, other = _run("loss=0.1,seed=4")
    assert _seqs(other) != _seqs(out)
    # every loss between the first and the last delivered frame shows up as an alive jump
    chk = codec.E2EChecker()
    seen = sum(chk.check(codec.PITCH_CMD, bytes(m.data)).lost for m in out)
    delivered = [e.index for e in inj.events if e.kind == "sent"]
    assert seen == (delivered[-1] - delivered[0] + 1) - len(delivered) > 0


def test_dup_gives_alive_repeats() -> None:
    inj, out = _run("dup=0.05,seed=1")
    assert 20 <= inj.counts["duplicated"] <= 80
    assert len(out) == 1000 + inj.counts["duplicated"]
    chk = codec.E2EChecker()
    repeats = [chk.check(codec.PITCH_CMD, bytes(m.data)).status for m in out]
    assert repeats.count(E2EStatus.ALIVE_REPEAT) == inj.counts["duplicated"]


def test_reorder_swaps_neighbours_only() -> None:
    inj, out = _run("reorder=0.05,seed=2")
    seqs = _seqs(out)
    assert sorted(seqs) == list(range(1000)) or inj.pending() == 1
    swaps = [i for i in range(len(seqs) - 1) if seqs[i] > seqs[i + 1]]
    assert len(swaps) == inj.counts["reordered"] - inj.pending() > 10
    assert all(seqs[i] == seqs[i + 1] + 1 for i in swaps)


def test_bitflip_breaks_the_crc_of_exactly_those_frames() -> None:
    inj, out = _run("bitflip=0.05,seed=5")
    flipped = {e.index for e in inj.events if e.kind == "flipped"}
    assert 20 <= len(flipped) <= 80
    bad = {i for i, m in enumerate(out)
           if codec.E2EChecker().check(codec.PITCH_CMD, bytes(m.data)).status
           is E2EStatus.CRC_ERROR}
    assert bad == flipped  # no loss configured: output index == input index


def test_silence_by_frame_index() -> None:
    inj, out = _run("silence=100-130", 200)
    assert _seqs(out) == list(range(100)) + list(range(130, 200))
    assert inj.counts["silenced"] == 30


def test_silence_by_seconds() -> None:
    clock = FakeClock()
    inj = FaultInjector("silence=1s-2s", clock)
    got = []
    for i, m in enumerate(_frames(40)):
        clock.t = i * 0.1
        got += inj.process(m)
    assert _seqs(got) == list(range(10)) + list(range(20, 40))


def test_silence_repeats_every_period() -> None:
    clock = FakeClock()
    inj = FaultInjector("silence=1s-2s,silence_every=3s", clock)
    got = []
    for i, m in enumerate(_frames(100)):
        clock.t = i * 0.1
        got += inj.process(m)
    quiet = {i for i in range(100) if any(a <= i / 10 < b for a, b in ((1, 2), (4, 5), (7, 8)))}
    assert _seqs(got) == [i for i in range(100) if i not in quiet]
    assert inj.silence_windows(9.0) == [(1.0, 2.0), (4.0, 5.0), (7.0, 8.0)]
    spec = parse_fault_spec("silence=1s-2s,silence_every=3s")
    assert parse_fault_spec(format_fault_spec(spec)) == spec and spec.silence_every == 3.0


def test_delay_holds_frames_until_due() -> None:
    clock = FakeClock()
    inj = FaultInjector("delay=0.5", clock)
    assert inj.process(_frames(1)[0]) == []
    clock.t = 0.49
    assert inj.due() == []
    clock.t = 0.5
    assert _seqs(inj.due()) == [0]
    assert inj.pending() == 0


def test_babble_floods_with_high_priority_junk() -> None:
    inj, out = _run("babble=0.5,babble_burst=4,seed=9", 200)
    junk = [m for m in out if m.arbitration_id == 0]
    bursts = {e.index for e in inj.events if e.kind == "babble"}
    assert len(junk) == inj.counts["babble"] == 4 * len(bursts)
    assert 60 <= len(bursts) <= 140
    assert all(len(m.data) == 8 for m in junk)
    assert _seqs([m for m in out if m.arbitration_id != 0]) == list(range(200))


def test_faulty_bus_on_virtual_accounts_for_every_frame() -> None:
    chan = f"virtual:faults{next(_names)}"
    with make_bus(chan) as raw, make_bus(chan) as rx:
        bus = FaultyBus(raw, "loss=0.2,dup=0.1,seed=11")
        for m in _frames(300):
            bus.send(m)
        got = []
        while (m := rx.recv(timeout=0.2)) is not None:
            got.append(m)
        inj = bus.injector
        assert len(got) == inj.counts["sent"] == 300 - inj.counts["lost"] + inj.counts[
            "duplicated"]
        bus.shutdown()
        raw.send(_frames(1)[0])  # the inner bus stays open
        assert rx.recv(timeout=1.0) is not None


def test_faulty_bus_releases_delayed_frames_during_recv() -> None:
    chan = f"virtual:faults{next(_names)}"
    with make_bus(chan) as raw, make_bus(chan) as peer:
        bus = FaultyBus(raw, "delay=0.05")
        bus.send(_frames(1)[0])
        assert peer.recv(timeout=0.01) is None
        assert bus.recv(timeout=0.2) is None  # nothing to receive, but the frame was released
        assert peer.recv(timeout=1.0) is not None
