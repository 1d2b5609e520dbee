"""Construct python-can buses from a short spec string, always explicitly.

Spec grammar: ``INTERFACE[:CHANNEL][,KEY=VALUE...]``

* ``virtual`` / ``virtual:NAME``  in-process bus (default channel ``fowt``)
* ``socketcan`` / ``socketcan:CHANNEL``  kernel SocketCAN (default channel ``vcan0``)
* any other python-can interface by name, e.g. ``pcan:PCAN_USBBUS1,bitrate=500000``

Every bus is built with ``ignore_config=True``: python-can would otherwise merge settings from
``~/.canrc``, ``/etc/can.conf`` and ``CAN_*`` environment variables into the bus.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import can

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


def make_bus(spec: str, **kwargs: object) -> can.BusABC:
    """Open the bus described by ``spec``; ``kwargs`` (e.g. ``can_filters``) go to python-can.

    The caller owns the bus and must ``shutdown()`` it (or use it as a context manager).
    """
    parsed = parse_spec(spec)
    options = {**parsed.options, **kwargs}
    if parsed.interface == "virtual":
        # A virtual bus never echoes to itself unless asked; say it explicitly anyway.
        options.setdefault("receive_own_messages", False)
    return can.Bus(
        interface=parsed.interface,
        channel=parsed.channel,
        ignore_config=True,
        **options,  # type: ignore[arg-type]
    )
