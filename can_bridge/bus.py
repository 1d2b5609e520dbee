"""Construct python-can buses from a short spec string, always explicitly.

Spec grammar: ``INTERFACE[:CHANNEL][,KEY=VALUE...]``

* ``virtual`` / ``virtual:NAME``  in-process bus (default channel ``fowt``)
* ``socketcan`` / ``socketcan:CHANNEL``  kernel SocketCAN (default channel ``vcan0``)
* any other python-can interface by name, e.g. ``pcan:PCAN_USBBUS1,bitrate=500000``

Every bus is built with ``ignore_config=True``: python-can would otherwise merge settings from
``~/.canrc``, ``/etc/can.conf`` and ``CAN_*`` environment variables into the bus.

A ``virtual`` bus is :class:`FastVirtualBus`: python-can's own virtual bus (same channel
registry, so it exchanges frames with any ``can.Bus(interface="virtual")`` of the process),
whose per-frame copy and receive queue cost a few microseconds instead of ~35.
"""

from __future__ import annotations

import errno
import math
import queue
import socket
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import can
from can.bus import LOG as _RECV_LOG
from can.interfaces.socketcan.socketcan import SocketcanBus, build_can_frame, capture_message
from can.interfaces.virtual import VirtualBus, channels_lock

DEFAULT_CHANNELS = {"virtual": "fowt", "socketcan": "vcan0"}


class BusSpecError(ValueError):
    """A bus spec that cannot be parsed."""


@dataclass(frozen=True)
class BusSpec:
    """A parsed bus spec."""

    interface: str
    channel: str
    options: dict[str, object] = field(default_factory=dict)


def _value(text: str) -> object:
    """Option values: int, float, true/false, else the string itself."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def parse_spec(spec: str) -> BusSpec:
    """Parse ``INTERFACE[:CHANNEL][,KEY=VALUE...]``; errors name the offending part."""
    if not isinstance(spec, str) or not spec.strip():
        raise BusSpecError("bus spec: empty (expected e.g. 'virtual' or 'socketcan:vcan0')")
    head, *opts = spec.strip().split(",")
    interface, _, channel = head.partition(":")
    interface = interface.strip()
    if not interface.isidentifier():
        raise BusSpecError(f"bus spec {spec!r}: interface {interface!r} is not a name")
    if interface not in can.VALID_INTERFACES:
        raise BusSpecError(
            f"bus spec {spec!r}: unknown python-can interface {interface!r}"
        )
    channel = channel.strip() or DEFAULT_CHANNELS.get(interface, "")
    if not channel:
        raise BusSpecError(f"bus spec {spec!r}: interface {interface!r} needs a channel")
    options: dict[str, object] = {}
    for opt in opts:
        key, eq, val = opt.partition("=")
        key = key.strip()
        if not eq or not key.isidentifier():
            raise BusSpecError(f"bus spec {spec!r}: option {opt!r} is not KEY=VALUE")
        if key in ("interface", "channel", "ignore_config"):
            raise BusSpecError(f"bus spec {spec!r}: option {key!r} is set by the spec itself")
        options[key] = _value(val.strip())
    return BusSpec(interface, channel, options)


def copy_message(msg: can.Message, timestamp: float, channel: Any, is_rx: bool) -> can.Message:
    """What python-can's VirtualBus.send hands each receiver (``deepcopy(msg)`` with the
    timestamp, channel and direction set), built slot by slot: the data is copied, the
    other fields are immutable values."""
    out = can.Message.__new__(can.Message)
    out.timestamp = timestamp
    out.arbitration_id = msg.arbitration_id
    out.is_extended_id = msg.is_extended_id
    out.is_remote_frame = msg.is_remote_frame
    out.is_error_frame = msg.is_error_frame
    out.channel = channel
    out.dlc = msg.dlc
    out.data = bytearray(msg.data)
    out.is_fd = msg.is_fd
    out.is_rx = is_rx
    out.bitrate_switch = msg.bitrate_switch
    out.error_state_indicator = msg.error_state_indicator
    return out


class FastVirtualBus(VirtualBus):
    """python-can's virtual bus (pinned 4.6.1), the same delivery and order, cheaper per frame.

    * send: one copy per receiver built by :func:`copy_message` instead of ``copy.deepcopy``
      (a generic deep copy of the message's slots costs ~20 us, this ~1 us);
    * the receive queue, when unbounded (``rx_queue_size=0``, the default), is a
      ``queue.SimpleQueue`` (C, lock-free for the caller) instead of a ``queue.Queue``; stock
      virtual buses put into it through the same ``put(msg, block, timeout)`` call, and a
      bounded queue keeps python-can's ``queue.Queue``;
    * a receive with timeout 0 on an empty queue returns at once instead of raising and
      catching ``queue.Empty``.
    """

    def __init__(self, channel: Any = "channel-0", receive_own_messages: bool = False,
                 rx_queue_size: int = 0, **kwargs: Any) -> None:
        super().__init__(channel, receive_own_messages=receive_own_messages,
                         rx_queue_size=rx_queue_size, **kwargs)
        if rx_queue_size == 0:
            fast: queue.SimpleQueue[can.Message] = queue.SimpleQueue()
            with channels_lock:
                old = self.queue
                while not old.empty():  # nothing can be there yet; moved in order all the same
                    fast.put(old.get_nowait())
                self.channel[self.channel.index(old)] = fast  # type: ignore[call-overload]
                self.queue = fast  # type: ignore[assignment]

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """BusABC.recv; without filters (every frame matches) one queue read, else BusABC's."""
        if self._filters is not None:
            return super().recv(timeout)
        msg = self._recv_internal(timeout)[0]
        if msg is not None and _RECV_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
            _RECV_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
        return msg

    def recv_nowait(self) -> can.Message | None:
        """``recv(timeout=0)``: the oldest frame waiting, or None at once (one call, no tuple)."""
        if self._filters is not None:
            return super().recv(0.0)
        self._check_if_open()
        q = self.queue
        if q.empty():
            return None
        try:
            msg = q.get(block=False)
        except queue.Empty:
            return None
        if _RECV_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
            _RECV_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
        return msg

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        self._check_if_open()
        q = self.queue
        if timeout == 0:
            if q.empty():
                return None, False
            try:
                return q.get(block=False), False
            except queue.Empty:
                return None, False
        try:
            return q.get(block=True, timeout=timeout), False
        except queue.Empty:
            return None, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        own = self.queue
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is own and not self.receive_own_messages:
                continue
            try:
                bus_queue.put(copy_message(msg, timestamp, self.channel_id, bus_queue is not own),
                              block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def send_data(self, arbitration_id: int, data: bytes) -> None:
        """:meth:`send` of ``can.Message(arbitration_id=..., data=data, is_extended_id=False,
        is_fd=False)`` (a classic 11-bit data frame, what ``codec.to_message`` makes), without
        building the sender's message: each receiver gets the copy :meth:`send` would give it."""
        self._check_if_open()
        timestamp = 0.0 if self.preserve_timestamps else time.time()
        own = self.queue
        new = can.Message.__new__
        for bus_queue in self.channel:
            if bus_queue is own and not self.receive_own_messages:
                continue
            out = new(can.Message)
            out.timestamp = timestamp
            out.arbitration_id = arbitration_id
            out.is_extended_id = out.is_remote_frame = out.is_error_frame = False
            out.channel = self.channel_id
            out.data = bytearray(data)
            out.dlc = len(out.data)
            out.is_fd = out.bitrate_switch = out.error_state_indicator = False
            out.is_rx = bus_queue is not own
            bus_queue.put(out, block=True, timeout=None)  # unbounded, or python-can's blocking put


class _NoWait:
    """A socket whose recvmsg does not block (MSG_DONTWAIT), for python-can's capture_message."""

    __slots__ = ("sock",)

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock

    def recvmsg(self, bufsize: int, ancbufsize: int) -> Any:
        return self.sock.recvmsg(bufsize, ancbufsize, socket.MSG_DONTWAIT)


class FastSocketcanBus(SocketcanBus):
    """python-can's SocketCAN bus (pinned 4.6.1) with fewer system calls per frame.

    A system call costs ~0.2 us natively but 10-90 us inside user-mode Linux (and the clock is
    one there: no vDSO). Per frame python-can makes three to send (time, select, send) and
    three to receive (time, select, recvmsg); here:

    * send: one ``send(MSG_DONTWAIT)``; a full transmit queue is the same "Transmit buffer
      full" error python-can raises after its zero-timeout select (with a timeout given,
      python-can's own wait for room);
    * receive with timeout 0: one ``recvmsg(MSG_DONTWAIT)``;
    * receive with a timeout of at least :attr:`RCVTIMEO_MIN_S` (lockstep's wait): one
      blocking ``recvmsg`` that the kernel ends after the timeout (``SO_RCVTIMEO``, set again
      only when the timeout changes) instead of select + recvmsg; the kernel counts that
      timeout in scheduler ticks (up to 10 ms late), so a shorter one (a real-time deadline)
      keeps python-can's select; no BusABC clock reads either way (the kernel filters, so
      every frame read is one asked for).

    The frames, their fields and timestamps are python-can's (its capture_message parses them).
    """

    RCVTIMEO_MIN_S = 0.5  #: shortest timeout left to SO_RCVTIMEO (its tick rounding <= 2 %)

    def __init__(self, channel: str = "", **kwargs: Any) -> None:
        super().__init__(channel, **kwargs)
        self._nowait = _NoWait(self.socket)
        self._rcvtimeo: float | None = None  #: the SO_RCVTIMEO set (None: none, block forever)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self._filters is not None and not self._is_filtered:
            return super().recv(timeout)  # software filters: BusABC's loop
        msg = self._recv_internal(timeout)[0]
        if msg is not None and _RECV_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
            _RECV_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
        return msg

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if timeout is not None and timeout < 0:
            timeout = 0.0
        if timeout is not None and 0 < timeout < self.RCVTIMEO_MIN_S:
            return super()._recv_internal(timeout)  # select: to the microsecond
        if timeout != 0 and timeout != self._rcvtimeo:
            self._set_rcvtimeo(timeout)
        try:
            sock = self._nowait if timeout == 0 else self.socket
            msg = capture_message(sock, self.channel == "")  # type: ignore[arg-type]
        except can.CanOperationError as exc:
            if exc.error_code in (errno.EAGAIN, errno.EWOULDBLOCK):
                return None, self._is_filtered
            raise
        if msg is not None and not msg.channel and self.channel:
            msg.channel = self.channel
        return msg, self._is_filtered

    def _set_rcvtimeo(self, timeout: float | None) -> None:
        """SO_RCVTIMEO = ``timeout`` (rounded up to the microsecond; None: 0, no limit)."""
        us = 0 if timeout is None else max(1, math.ceil(timeout * 1e6))
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("@ll", us // 1_000_000, us % 1_000_000))
        self._rcvtimeo = timeout

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if timeout or (self.channel == "" and msg.channel):
            super().send(msg, timeout)  # a wait for room, or an address per frame: python-can's
            return
        data = build_can_frame(msg)
        try:
            sent = self.socket.send(data, socket.MSG_DONTWAIT)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ENOBUFS):
                raise can.CanOperationError("Transmit buffer full") from None
            raise can.CanOperationError(f"Failed to transmit: {exc.strerror}", exc.errno) from exc
        if sent != len(data):
            raise can.CanOperationError("Transmit buffer full")


def make_bus(spec: str, **kwargs: object) -> can.BusABC:
    """Open the bus described by ``spec``; ``kwargs`` (e.g. ``can_filters``) go to python-can.

    The caller owns the bus and must ``shutdown()`` it (or use it as a context manager).
    """
    parsed = parse_spec(spec)
    options = {**parsed.options, **kwargs}
    if parsed.interface == "virtual":
        # A virtual bus never echoes to itself unless asked; say it explicitly anyway.
        options.setdefault("receive_own_messages", False)
        return FastVirtualBus(parsed.channel, **options)  # type: ignore[arg-type]
    if parsed.interface == "socketcan" and hasattr(socket, "AF_CAN"):
        return FastSocketcanBus(parsed.channel, **options)  # type: ignore[arg-type]
    return can.Bus(
        interface=parsed.interface,
        channel=parsed.channel,
        ignore_config=True,
        **options,  # type: ignore[arg-type]
    )
