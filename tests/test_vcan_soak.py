"""The real-time soak, short: the generated C ECU over real SocketCAN vcan at the controller rate
(inside user-mode Linux, see .ci/vcan-tests). ``make soak`` runs it for 600 s."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from can_bridge import soak

pytestmark = pytest.mark.vcan


def test_realtime_soak_short(vcan_channel: str, tmp_path: Path) -> None:
    rc = soak.main(["realtime", "--duration", "5", "--bus", f"socketcan:{vcan_channel}", "--out", str(tmp_path)])
    doc = json.loads((tmp_path / "realtime.json").read_text())
    assert rc == 0 and all(c["ok"] for c in doc["checks"]), doc["checks"]
    assert doc["samples"] == 500 and doc["commands"]["sent"] == doc["commands"]["received"] == 500
    lat, misses = doc["latency"], doc["deadline_misses"]
    # every command comes (above); one that comes late is a counted, classified miss: nothing
    # here depends on how many there were (a shared machine decides that)
    assert 500 - misses <= lat["n"] <= 500 and 0 < lat["p50_ms"] <= lat["p99_ms"] <= lat["max_ms"]
    assert sum(doc["miss_causes"].values()) == misses and len(doc["misses"]) == min(misses, 50)
    assert doc["miss_causes"]["lost_frame"] == 0
    assert "| samples | latency p50 [ms] |" in (tmp_path / "soak.md").read_text()
    print(f"\nrealtime soak 5 s: latency {lat}, misses {doc['miss_causes']}")
