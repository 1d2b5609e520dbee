"""CAN logs that CAN tools open: BLF (Vector binary) or ASC (Vector ASCII), via python-can.

Write with :class:`CanLog` (a python-can ``Listener``, so it can also sit on a ``Notifier``),
read back with :func:`read_log` (``can.LogReader``), decode with the DBC in :func:`decode_log`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Self

import can

from can_bridge import codec

FORMATS = {".blf": can.BLFWriter, ".asc": can.ASCWriter}


class LogFormatError(ValueError):
    """A log path whose suffix is not a supported format."""


def _writer_class(path: Path) -> type[can.io.generic.FileIOMessageWriter]:
    try:
        return FORMATS[path.suffix.lower()]  # type: ignore[return-value]
    except KeyError:
        raise LogFormatError(
            f"log path {str(path)!r}: suffix must be one of {', '.join(FORMATS)}"
        ) from None


class CanLog(can.Listener):
    """Writes every frame given to :meth:`write` (or received as a Listener) to ``path``.

    ``channel`` is stored in each frame so the log shows which bus it came from.
    """

    def __init__(self, path: Path | str, channel: int = 1) -> None:
        self.path = Path(path)
        cls = _writer_class(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = cls(self.path, channel=channel)
        self._channel = channel
        self.count = 0
        self._stopped = False

    def write(self, msg: can.Message, is_rx: bool | None = None) -> None:
        """Log ``msg``; ``is_rx`` overrides its direction flag (True = received)."""
        # BLF stores the channel as a 16-bit number, which python-can takes from the trailing
        # digits of a channel name ("vcan0" -> 0; a unique virtual channel name may give a
        # number > 65535): log every frame on this log's own channel number
        rx = msg.is_rx if is_rx is None else is_rx
        if msg.is_rx != rx or msg.channel != self._channel:
            msg = can.Message(
                timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id, data=bytes(msg.data), is_rx=rx,
                channel=self._channel, dlc=msg.dlc,
            )
        self._writer.on_message_received(msg)
        self.count += 1

    def on_message_received(self, msg: can.Message) -> None:
        self.write(msg)

    def stop(self) -> None:
        """Flush and close the file (idempotent: a Notifier may stop it too)."""
        if not self._stopped:
            self._stopped = True
            self._writer.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()


def read_log(path: Path | str) -> Iterator[can.Message]:
    """Frames of a BLF or ASC log, in file order, through ``can.LogReader``.

    python-can's readers may return timestamps relative to the first frame: compare
    differences, not absolute values.
    """
    p = Path(path)
    _writer_class(p)
    yield from can.LogReader(p)


@dataclass(frozen=True)
class DecodedFrame:
    """One logged frame decoded with the DBC (``name`` None for IDs outside the DBC)."""

    timestamp: float
    arbitration_id: int
    is_rx: bool
    name: str | None
    signals: dict[str, float | int]
    e2e: codec.E2EStatus | None
    error: str | None = None  # decode error (e.g. out of range), if any


def decode_log(path: Path | str) -> list[DecodedFrame]:
    """Decode every frame of the log; E2E checks run per message in file order."""
    checkers = {True: codec.E2EChecker(), False: codec.E2EChecker()}  # per direction
    out = []
    for msg in read_log(path):
        name = codec.name_of(msg.arbitration_id)
        signals: dict[str, float | int] = {}
        e2e, error = None, None
        if name is not None:
            data = bytes(msg.data)
            e2e = checkers[msg.is_rx].check(name, data).status
            try:
                signals = codec.unpack(name, data)
            except codec.CodecError as exc:
                error = str(exc)
        out.append(DecodedFrame(msg.timestamp, msg.arbitration_id, msg.is_rx, name, signals,
                                e2e, error))
    return out


def summarize(path: Path | str) -> Counter[str]:
    """Frame counts per message name (``"0x..."`` for IDs outside the DBC)."""
    return Counter(
        f.name if f.name is not None else f"0x{f.arbitration_id:03X}" for f in decode_log(path)
    )
