"""CRC-8/SAE-J1850 as used by AUTOSAR E2E profiles 1/2 (``Crc_CalculateCRC8``).

Parameters: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, no reflection.
Check value: ``crc8(b"123456789") == 0x4B``. The C twin is ``CRC8_C`` in
:mod:`can_bridge.gen_codec`; both use the same 256-entry table built from the polynomial.
"""

from __future__ import annotations

from collections.abc import Iterable

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF
CHECK = 0x4B  # CRC of b"123456789"


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


TABLE: tuple[int, ...] = _make_table()


def crc8(data: Iterable[int], init: int = INIT) -> int:
    """Return the CRC-8/SAE-J1850 of ``data`` (bytes or ints 0..255)."""
    crc = init
    for byte in data:
        crc = TABLE[crc ^ byte]
    return crc ^ XOR_OUT


def crc8_bitwise(data: Iterable[int]) -> int:
    """Bit-by-bit reference implementation, used by tests to check :data:`TABLE`."""
    crc = INIT
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ XOR_OUT
