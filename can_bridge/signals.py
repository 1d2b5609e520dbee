"""The controller's I/O contract on the bus: the spec's ``[[io.*]]`` rows against the DBC.

The spec says which DBC signal carries each controller input and output (and which
measurement feeds it); the DBC says how the signal is scaled and bounded. :func:`bus_map`
checks that the two agree (scale = 2^-frac, same range, the codec's Sensors field is the
row's measurement) and gives the ECU binding and the SIL what they need. The simulator's side
of the bus (:func:`sensors_of`, :func:`quantize_measurement`, :class:`QuantizedController`)
applies the DBC's saturation and quantisation, exactly as a frame on the bus would.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache

from can_bridge import codec
from codegen.controller import Controller
from sim_python.controller import Command, Controller as SimController, Measurement


class ContractError(ValueError):
    """The spec's I/O contract and the DBC do not fit together (the message says where)."""


@dataclass(frozen=True)
class BusInput:
    """One controller input and the signal that carries it."""

    name: str  #: controller input (C member of <p>_input_<t>_t)
    message: str
    signal: str
    frac: int  #: raw = value * 2^frac on the bus and in the q controller
    measurement: str  #: the Sensors / Measurement field

    @property
    def raw_field(self) -> str:
        """Member of the ECU's sensors_t holding the raw integer (ecu_ctrl.h)."""
        return f"{self.signal.lower()}_raw"


@dataclass(frozen=True)
class BusMap:
    ctrl: Controller
    inputs: tuple[BusInput, ...]
    command: codec.CommandFormat


def _split(where: str, signal: str | None) -> tuple[str, str]:
    if signal is None:
        raise ContractError(f"{where}: no DBC signal declared (signal = \"MESSAGE.SIGNAL\")")
    msg, _, sig = signal.partition(".")
    try:
        codec.message(msg).get_signal_by_name(sig)
    except KeyError:
        raise ContractError(f"{where}: signal {signal!r} is not in {codec.DBC_NAME}") from None
    return msg, sig


def _same_range(where: str, msg: str, sig: str, lo: float, hi: float) -> None:
    s = codec.message(msg).get_signal_by_name(sig)
    if (s.minimum, s.maximum) != (lo, hi):
        raise ContractError(f"{where}: range [{lo}, {hi}] differs from {msg}.{sig}'s [{s.minimum}, {s.maximum}] in "
                            f"{codec.DBC_NAME}")


def bus_map(ctrl: Controller) -> BusMap:
    """The checked mapping of a FOWT controller onto the DBC."""
    src = ctrl.spec.source
    sensor_field = {(m, s): a for a, m, s in codec.SENSOR_SIGNALS}
    inputs = []
    for i, row in enumerate(ctrl.inputs):
        where = f"{src}: io.input[{i}] ({row.name})"
        msg, sig = _split(where, row.signal)
        k = codec.scale_bits(msg, sig)
        if row.frac != k:
            raise ContractError(f"{where}: frac {row.frac} but {msg}.{sig} is scaled 2^-{k}: the raw CAN integer "
                                "must be the Q input")
        _same_range(where, msg, sig, row.min, row.max)
        if sensor_field.get((msg, sig)) != row.measurement:
            raise ContractError(f"{where}: measurement {row.measurement!r} but {msg}.{sig} carries "
                                f"{sensor_field.get((msg, sig))!r}")
        inputs.append(BusInput(row.name, msg, sig, k, row.measurement or ""))
    out = ctrl.spec.io.output("pitch_cmd")
    where = f"{src}: io.output (pitch_cmd)"
    msg, sig = _split(where, out.signal)
    if (msg, sig) != (codec.PITCH_CMD, codec.PITCH_CMD):
        raise ContractError(f"{where}: the command must travel in {codec.PITCH_CMD}.{codec.PITCH_CMD}")
    fmt = codec.command_format()
    if out.frac != fmt.frac:
        raise ContractError(f"{where}: frac {out.frac} but {msg}.{sig} is scaled 2^-{fmt.frac}")
    _same_range(where, msg, sig, out.min, out.max)
    return BusMap(ctrl, tuple(inputs), fmt)


# ---- the simulator's side: the DBC's saturation and quantisation --------------------------

def sensors_of(m: Measurement, seq: int = 0) -> codec.Sensors:
    """The sensor sample the simulator puts on the bus (saturated to the DBC, not yet quantised)."""
    return codec.Sensors(seq, **{a: v for (a, _, _), v in zip(codec.SENSOR_SIGNALS, sensor_values(m))})


def sensor_values(m: Measurement) -> list[float]:
    """:func:`sensors_of`'s fields in :data:`codec.SENSOR_SIGNALS` order, without the Sensors."""
    out = []
    for a, msg, sig, lo, hi in _saturation():
        v = getattr(m, a)
        if v != v:  # NaN: codec.saturate names the signal
            codec.saturate(msg, sig, v)
        # min(max(v, lo), hi) as the builtins compare (lo only if lo > v, hi only if hi < that)
        v = lo if lo > v else v
        out.append(hi if hi < v else v)
    return out


@cache
def _saturation() -> tuple[tuple[str, str, str, float, float], ...]:
    """codec.saturate's range of each sensor signal (the DBC's [min|max]), read once."""
    out = []
    for a, msg, sig in codec.SENSOR_SIGNALS:
        s = codec.message(msg).get_signal_by_name(sig)
        assert s.minimum is not None and s.maximum is not None
        out.append((a, msg, sig, float(s.minimum), float(s.maximum)))
    return tuple(out)


def quantize_measurement(m: Measurement) -> Measurement:
    """``m`` as the ECU sees it after the bus."""
    s = codec.quantize_sensors(sensors_of(m))
    return dataclasses.replace(m, **{a: getattr(s, a) for a, _, _ in codec.SENSOR_SIGNALS})


class QuantizedController:
    """``inner`` behind the same quantisation as the CAN path (the in-process reference of SIL)."""

    def __init__(self, inner: SimController) -> None:
        self.inner = inner
        self.name = inner.name
        self.ts = inner.ts

    def step(self, m: Measurement) -> Command:
        c = self.inner.step(quantize_measurement(m))
        return Command(codec.quantize_command(c.pitch_deg), c.gen_torque_nm, c.diag)

    def close(self) -> None:
        self.inner.close()
