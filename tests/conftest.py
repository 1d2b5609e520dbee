"""Shared pytest fixtures and options.

* ``vcan_channel``: a real SocketCAN channel (``$VCAN_CHANNEL``, default ``vcan0``). Skips with
  the reason when there is none; with ``REQUIRE_VCAN=1`` (set by ``.ci/vcan-tests`` inside
  user-mode Linux) it fails instead, so CI can't pass by skipping.
* ``--update-golden``: rewrite golden files instead of comparing; tests read it with
  ``request.config.getoption("--update_golden")``.
"""

from __future__ import annotations

import os
import socket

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
