"""Shared pytest fixtures and options.

* ``vcan_channel``: a real SocketCAN channel (``$VCAN_CHANNEL``, default ``vcan0``). Skips with
  the reason when there is none; with ``REQUIRE_VCAN=1`` (set by ``.ci/vcan-tests`` inside
  user-mode Linux) it fails instead, so CI can't pass by skipping.
* ``--update-golden``: rewrite golden files instead of comparing; every golden comparison goes
  through the ``golden`` fixture, which honours it.
"""

from __future__ import annotations

import os
import shutil
import socket
from collections.abc import Callable
from pathlib import Path

import pytest

VCAN_CHANNEL = os.environ.get("VCAN_CHANNEL", "vcan0")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        dest="update_golden",
        help="rewrite golden files (generated_c/, tests/golden/) instead of comparing",
    )


def vcan_unavailable_reason(channel: str = VCAN_CHANNEL) -> str | None:
    """Why no real SocketCAN ``channel`` is usable here, or None if it is."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no AF_CAN support"
    if not os.path.exists(f"/sys/class/net/{channel}"):
        return (
            f"no {channel} interface: this kernel lacks vcan or it was not created "
            "(run the vcan tests with: bash .ci/vcan-tests)"
        )
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((channel,))
    except OSError as exc:
        return f"cannot bind a CAN_RAW socket on {channel}: {exc}"
    return None


@pytest.fixture(scope="session")
def vcan_channel() -> str:
    """Name of a working SocketCAN channel; skip (or fail under REQUIRE_VCAN=1) otherwise."""
    reason = vcan_unavailable_reason()
    if reason:
        if os.environ.get("REQUIRE_VCAN") == "1":
            pytest.fail(f"REQUIRE_VCAN=1 but {reason}")
        pytest.skip(reason)
    return VCAN_CHANNEL


@pytest.fixture
def golden(request: pytest.FixtureRequest) -> Callable[[Path, dict[str, str]], None]:
    """``golden(folder, texts)``: the committed folder holds exactly these files with exactly
    these texts (a stale, extra or missing file fails, naming it); with ``--update-golden`` the
    folder is rewritten instead (review the diff)."""

    def check(folder: Path, texts: dict[str, str]) -> None:
        if request.config.getoption("update_golden"):
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            for name, text in texts.items():
                (folder / name).write_text(text)
            return
        have = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
        assert have == sorted(texts), f"{folder}: files differ from what the generator makes (make gen): " \
            f"extra {sorted(set(have) - set(texts))}, missing {sorted(set(texts) - set(have))}"
        for name, text in sorted(texts.items()):
            assert (folder / name).read_text() == text, f"{folder / name} is stale: run make gen"

    return check
