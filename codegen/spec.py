"""Controller spec: TOML -> validated frozen dataclasses.

Every field carries its unit, range and description (they feed the C comments). Validation
is strict: unknown keys, missing keys, wrong types and shapes, non-finite numbers and values
out of range raise :class:`SpecError` whose message names the key and the rule, on one line.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

MAX_ORDER = 8


class SpecError(ValueError):
    """A spec that breaks a rule; the message is one line: '<file>: <key>: <rule>'."""


@dataclass(frozen=True)
class FieldDoc:
    unit: str
    range: str
    description: str


def _doc(unit: str, rng: str, description: str) -> Any:
    return field(metadata={"doc": FieldDoc(unit, rng, description)})


def _opt(unit: str, rng: str, description: str, default: Any) -> Any:
    """An optional field: its default applies when the key is absent, and a field at its
    default is left out of the canonical form (so older specs keep their hash)."""
    return field(default=default, metadata={"doc": FieldDoc(unit, rng, description), "omit_default": True})


@dataclass(frozen=True)
class ControllerSection:
    name: str = _doc("-", "C identifier, [a-z][a-z0-9_]*", "C symbol prefix of the generated code")
    order: int = _doc("-", "1..8", "relative degree r of the integrator chain")
    gains: tuple[float, ...] = _doc("chain units", "> 0, r entries", "HOSMC gains l_1..l_r")
    sample_time: float = _doc("s", "> 0", "controller sample time Ts")
    dv_form: str = _doc(
        "-",
        '"psi" or "v0"',
        "dV0/dsigma_r used by the adaptation: 'psi' is paper eq. (39) (psi_r typed from the "
        "recursion), 'v0' is the derivative of Hong's V0 taken symbolically (equal to psi_r)",
    )
    scheme: str = _opt(
        "-", '"explicit" or "implicit"',
        "discretisation of the relay: 'explicit' is the paper's (u = -l_r sgn(sw) at the sample), "
        "'implicit' the exact solution of the backward-Euler inclusion (docs/discretization.md)", "explicit")
    horizon: float = _opt(
        "s", ">= 0", "backward-Euler step H of the implicit law, apart from the sample time "
        "(0: the sample time, the consistent scheme of the bare chain)", 0.0)
    solver_iterations: int = _opt(
        "-", "1..64", "Illinois steps of the implicit law for r >= 3 (r = 1, 2: closed form)", 24)

    def step(self) -> float:
        """The implicit law's backward-Euler step in seconds (horizon, or Ts when 0)."""
        return self.horizon if self.horizon > 0 else self.sample_time


@dataclass(frozen=True)
class RbfnnSection:
    centers: tuple[tuple[float, ...], ...] = _doc("sigma units", "m x r", "Gaussian centres c_j")
    widths: tuple[float, ...] = _doc("sigma units", "> 0, m entries", "Gaussian widths r_j")
    eta: float = _doc("-", ">= 0", "adaptation gain eta of w' = eta dV0/dsigma_r h(sigma)")
    weight_limit: float = _doc(
        "control units", "> 0", "projection bound |w_j| <= weight_limit (an addition to the paper)"
    )
    psi_limit: float = _doc(
        "psi units", "> 0",
        "clamp of dV0/dsigma_r in the adaptation (an addition; keeps the product bounded in Q)",
    )
    sigma_clip: float = _doc(
        "sigma units", "> 0",
        "the adaptation evaluates psi_r = [sigma_r]^b - [v_(r-1)]^b with both degree-1 terms clamped "
        "to +-sigma_clip: outside the RBF support h is negligible, and the clamp bounds psi_r's range "
        "so that its Q format resolves it",
    )
    enabled: bool = _opt("-", "true or false", "the network on (u = u0 - w^T h) or off (u = u0)", True)
    scales: tuple[float, ...] = _opt(
        "sigma units", "> 0, r entries", "region-3 network: its input is sigma_i / scales_i (empty: 1)", ())
    leak: float = _opt("1/s", ">= 0", "region-3 network: leakage (sigma-modification) of the weights", 0.0)
    signal: str = _opt(
        "-", '"sw" or "psi"', "region-3 network: adaptation signal, the degree-1 switching argument sw or "
        "the paper's dV0/dsigma_r = psi_r (clamped to +-psi_limit)", "sw")


@dataclass(frozen=True)
class IoSignal:
    """One value a host exchanges with the controller: the I/O contract's row.

    `name` is the C member of the input/output struct and the op list's name; `measurement`
    (inputs) or `command` (outputs) the host-side quantity (sim_python's Measurement/Command
    field) and `signal` the DBC signal that carries it ("MESSAGE.SIGNAL"); consumers (the
    simulator, the SIL nodes, the ECU binding, the DISCON) read the mapping from here."""

    name: str = _doc("-", "C identifier", "C member of the input/output struct and op-list name")
    unit: str = _doc("-", "text", "physical unit")
    min: float = _doc("unit", "< max", "declared lower bound (inputs: the range the analysis assumes)")
    max: float = _doc("unit", "> min", "declared upper bound")
    description: str = _doc("-", "text", "what the value is (goes into the C header)")
    frac: int | None = _doc(
        "bits", "-8..46, optional",
        "fixed Q fraction bits on the host side (raw = value * 2^frac), e.g. the CAN signal's "
        "scaling; inputs: the controller's Q format of the input")
    measurement: str | None = _doc("-", "optional", "inputs: the host's measurement that feeds it")
    command: str | None = _doc("-", "optional", "outputs: the host's command field it drives")
    signal: str | None = _doc("-", '"MESSAGE.SIGNAL", optional', "the DBC signal that carries it")
    margin: float | None = _opt(
        "unit", ">= 0, optional",
        "inputs: a sample beyond [min - margin, max + margin] (or not finite) is invalid and replaced by "
        "the last valid one; within the margin it is clamped to [min, max] (default: a tenth of the span)", None)
    hold: float | None = _opt(
        "unit", "in [min, max], optional",
        "inputs: the value held before the first valid sample (default: 0 clamped to [min, max])", None)


@dataclass(frozen=True)
class IoSection:
    inputs: tuple[IoSignal, ...] = _doc("-", "one per controller input, in record order", "[[io.input]] rows")
    outputs: tuple[IoSignal, ...] = _doc("-", "outputs a host reads", "[[io.output]] rows")
    fault_after: int = _opt("samples", "1..100000",
                            "consecutive samples with an invalid input after which the fault flag is raised", 10)

    def input(self, name: str) -> IoSignal:
        return next(s for s in self.inputs if s.name == name)

    @staticmethod
    def margin(s: IoSignal) -> float:
        """How far beyond its declared range an input may lie and still be valid."""
        return s.margin if s.margin is not None else 0.1 * (s.max - s.min)

    @staticmethod
    def hold(s: IoSignal) -> float:
        """The value an input holds before its first valid sample."""
        return s.hold if s.hold is not None else min(max(0.0, s.min), s.max)

    def output(self, name: str) -> IoSignal:
        return next(s for s in self.outputs if s.name == name)


@dataclass(frozen=True)
class FowtSection:
    """The FOWT adapter (paper Sec. IV-B): measured signals -> chain -> pitch command."""

    rated_rotor_speed: float = _doc("rpm", "> 0", "omega_rd, rated rotor speed")
    k_y: float = _doc("s/deg", ">= 0", "platform-pitch-rate weight in e = w_r - w_rd (1 - k_y w_y)")
    sigma_gain: float = _doc("1/rpm", "> 0", "c: sigma_i = c T^(i-1) d^(i-1)e/dt^(i-1), the chain units")
    time_scale: float = _doc("s", "> 0", "T: the chain runs in time t/T; its input u = c T^3 d3e/dt3")
    estimate_max: tuple[float, ...] = _doc(
        "rpm, rpm/s, rpm/s^2", "> 0, 3 entries",
        "bounds of the differentiator estimates of e, de/dt, d2e/dt2 (clamped: keeps the Q ranges valid)")
    input_gain: float = _doc(
        "rpm/s per deg", "!= 0", "g_sn: de/dt per degree of blade pitch at the operating point (negative)"
    )
    diff_lipschitz: float = _doc("rpm/s^3", "> 0", "L, Lipschitz bound of e''' for Levant's differentiator")
    diff_lambda: tuple[float, ...] = _doc("-", "> 0, 3 entries", "Levant's differentiator coefficients")
    actuator_freq: float = _doc("rad/s", "> 0", "omega_0 of the 2nd-order pitch actuator model")
    actuator_damping: float = _doc("-", "> 0", "xi of the pitch actuator model")
    pitch_min: float = _doc("deg", "< pitch_max", "lowest blade-pitch command")
    pitch_max: float = _doc("deg", "> pitch_min", "highest blade-pitch command")
    pitch_rate_max: float = _doc("deg/s", "> 0", "pitch-rate limit of the reference")


@dataclass(frozen=True)
class DifferentiatorSection:
    """Levant's differentiator of order n = r - 1 on the speed error (region-3 controller)."""

    scheme: str = _doc("-", '"explicit" or "implicit"',
                       "forward Euler (Levant 2003) or the backward-Euler inclusion with its output map")
    lipschitz: float = _doc("rpm/s^r", "> 0", "L, the bound of the error's r-th derivative")
    kappa: tuple[float, ...] = _doc("-", "> 0, r entries", "gains kappa_0..kappa_(r-1): k_i = kappa_i L^((i+1)/r)")
    estimate_max: tuple[float, ...] = _doc(
        "rpm, rpm/s, rpm/s^2", "> 0, r entries",
        "bounds of the state (estimates of e, e', ..) (clamped: keeps the Q ranges valid)")
    newton_steps: int = _opt("-", "1..16", "Newton steps of the implicit step's root for n >= 2", 6)


@dataclass(frozen=True)
class Region3Section:
    """The region-3 blade-pitch adapter: rated speed, chain units, limits of the reference."""

    rated_rotor_speed: float = _doc("rpm", "> 0", "omega_rd, rated rotor speed")
    sigma_gain: float = _doc("1/rpm", "> 0", "c: sigma_i = c T^(i-1) d^(i-1)e/dt^(i-1), the chain units")
    time_scale: float = _doc("s", "> 0", "T: the chain runs in time t/T")
    pitch_min: float = _doc("deg", "< pitch_max", "lowest blade-pitch reference")
    pitch_max: float = _doc("deg", "> pitch_min", "highest blade-pitch reference")
    rate_max: float = _doc("deg/s", "> 0", "pitch-rate limit of the reference (holds at every sample)")
    accel_max: float = _opt("deg/s^2", ">= 0", "pitch-acceleration limit of the reference (0: none)", 0.0)


@dataclass(frozen=True)
class ScheduleSection:
    """The input gain over region 3, on a pitch grid that fixed point indexes with a shift."""

    grid: tuple[float, ...] = _doc("deg", "2 entries: first, step = 2^k", "the pitch grid: first node and step")
    input_gain: tuple[float, ...] = _doc(
        "rpm/s per deg", "< 0, >= 2 entries",
        "g_sn: de/dt per degree of blade pitch at the trim of each grid node (negative)")
    gain_min: float = _doc("rpm/s per deg", "> 0", "|g| floor applied to the nodes")


@dataclass(frozen=True)
class FiltersSection:
    """The measurement path: which speed, ROSCO-style low-pass and notch, the platform term."""

    speed: str = _doc("-", '"rotor" or "generator"',
                      "the speed signal: the rotor speed (input rotor_speed), or the generator speed "
                      "(input generator_speed, divided by gear_ratio in the step)")
    lowpass_order: int = _doc("-", "0 (off), 1 or 2", "speed low-pass order (ROSCO F_LPFType)")
    gear_ratio: float = _opt("-", "> 0", "gearbox ratio: generator speed / rotor speed", 97.0)
    lowpass_freq: float = _opt("rad/s", "> 0", "speed low-pass corner frequency", 3.0)
    lowpass_damping: float = _opt("-", "> 0", "second-order low-pass damping", 0.7)
    notch_freq: float = _opt("rad/s", ">= 0", "speed notch centre (0: off)", 0.0)
    notch_beta_num: float = _opt("-", ">= 0", "notch numerator damping (depth)", 0.0)
    notch_beta_den: float = _opt("-", "> 0", "notch denominator damping (width)", 0.25)
    k_y: float = _opt("s/deg", ">= 0", "platform-pitch-rate weight in e = w - w_rd (1 - k_y w_y)", 0.0)


@dataclass(frozen=True)
class ActuatorSection:
    """The output stage: the pitch reference itself, or the inverse of the host's actuator."""

    stage: str = _opt("-", '"none" or "second_order"',
                      "'none': the command is the reference; 'second_order': beta* = beta + (2 xi/w0) rho + a/w0^2",
                      "none")
    w0: float = _opt("rad/s", "> 0", "actuator natural frequency", 2 * math.pi)
    xi: float = _opt("-", "> 0", "actuator damping", 0.7)


@dataclass(frozen=True)
class Spec:
    controller: ControllerSection
    rbfnn: RbfnnSection
    io: IoSection
    fowt: FowtSection | None
    source: str  # file name, for messages
    differentiator: DifferentiatorSection | None = None
    region3: Region3Section | None = None
    schedule: ScheduleSection | None = None
    filters: FiltersSection | None = None
    actuator: ActuatorSection | None = None

    @property
    def kind(self) -> str:
        """'chain' (sigma in, u out), 'fowt' (the paper's explicit r = 3 adapter, [fowt]) or
        'region3' (the region-3 design: [region3], [differentiator], [schedule], [filters])."""
        return "region3" if self.region3 is not None else "fowt" if self.fowt is not None else "chain"

    @property
    def order(self) -> int:
        return self.controller.order

    @property
    def m(self) -> int:
        return len(self.rbfnn.widths)

    def canonical(self) -> dict[str, Any]:
        """The spec as plain data with sorted keys: its hash goes into every banner."""
        out: dict[str, Any] = {}
        for sec in SECTIONS:
            val = getattr(self, sec)
            if val is not None:
                out[sec] = _plain(val)
        return out

    def doc(self, key: str, index: int | None = None) -> tuple[str, str]:
        """(unit, description) of a spec key such as "fowt.estimate_max" (entry `index` of a
        list, whose unit may be a comma-separated list): the C header's member docs come from
        here, so they cannot drift from the spec."""
        sec, _, name = key.partition(".")
        d = field_docs(type(getattr(self, sec)))[name]
        units = [u.strip() for u in d.unit.split(",")]
        unit = units[index] if index is not None and len(units) > 1 else d.unit
        where = key if index is None else f"{key}[{index}]"
        return unit, f"{d.description} (spec {where})"

    def sha256(self) -> str:
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


SECTIONS = ("controller", "rbfnn", "io", "fowt", "differentiator", "region3", "schedule", "filters", "actuator")


def _plain(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if hasattr(v, "__dataclass_fields__"):
        return {f.name: _plain(getattr(v, f.name)) for f in fields(v)
                if not (f.metadata.get("omit_default") and getattr(v, f.name) == f.default)}
    return v


_DEFAULTS: dict[str, dict[str, Any]] = {
    "controller": {"dv_form": "psi"},
    "rbfnn": {"weight_limit": 1000.0, "psi_limit": 1.0e6, "sigma_clip": 8.0},
    "fowt": {"diff_lambda": [1.1, 1.5, 2.0], "actuator_freq": 2 * math.pi, "actuator_damping": 0.7,
             "estimate_max": [40.0, 50.0, 500.0]},
}


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, rule: str) -> SpecError:
        return SpecError(f"{self.source}: {key}: {rule}")

    def number(self, key: str, v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, f"must be a number (got {type(v).__name__} {v!r})")
        if not math.isfinite(v):
            raise self.fail(key, f"must be finite (got {v!r})")
        return float(v)

    def integer(self, key: str, v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be an integer (got {type(v).__name__} {v!r})")
        return v

    def string(self, key: str, v: Any) -> str:
        if not isinstance(v, str):
            raise self.fail(key, f"must be a string (got {type(v).__name__} {v!r})")
        return v

    def vector(self, key: str, v: Any, n: int | None, what: str = "") -> tuple[float, ...]:
        if not isinstance(v, list):
            raise self.fail(key, f"must be a list of numbers (got {type(v).__name__})")
        if n is not None and len(v) != n:
            raise self.fail(key, f"must have {n} entries{what} (got {len(v)})")
        return tuple(self.number(f"{key}[{i}]", x) for i, x in enumerate(v))

    def positive(self, key: str, v: float, strict: bool = True) -> float:
        if (v <= 0) if strict else (v < 0):
            raise self.fail(key, f"must be {'> 0' if strict else '>= 0'} (got {v!r})")
        return v

    def table(self, key: str, v: Any) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(key, "must be a table")
        return v

    def keys(self, sec: str, tbl: dict[str, Any], cls: type, optional: set[str]) -> dict[str, Any]:
        names = [f.name for f in fields(cls)]
        for k in tbl:
            if k not in names:
                raise self.fail(f"{sec}.{k}", f"unknown key (allowed: {', '.join(names)})")
        merged = dict(_DEFAULTS.get(sec, {}))
        for f in fields(cls):
            if f.metadata.get("omit_default"):
                merged[f.name] = list(f.default) if isinstance(f.default, tuple) else f.default
        merged.update(tbl)
        for k in names:
            if k not in merged and k not in optional:
                raise self.fail(f"{sec}.{k}", "missing key")
        return merged

    def boolean(self, key: str, v: Any) -> bool:
        if not isinstance(v, bool):
            raise self.fail(key, f"must be true or false (got {type(v).__name__} {v!r})")
        return v

    def choice(self, key: str, v: Any, allowed: tuple[str, ...]) -> str:
        v = self.string(key, v)
        if v not in allowed:
            raise self.fail(key, f"must be {' or '.join(repr(a).replace(chr(39), chr(34)) for a in allowed)} (got {v!r})")
        return v


def parse(data: dict[str, Any], source: str = "<spec>") -> Spec:
    """Validate a TOML document (already parsed) and build the frozen spec."""
    ck = _Checker(source)
    allowed = set(SECTIONS)
    for k in data:
        if k not in allowed:
            raise ck.fail(k, f"unknown section (allowed: {', '.join(sorted(allowed))})")
    for k in ("controller", "rbfnn", "io"):
        if k not in data:
            raise ck.fail(k, "missing section")

    c = ck.keys("controller", ck.table("controller", data["controller"]), ControllerSection, set())
    name = ck.string("controller.name", c["name"])
    if not re.fullmatch(r"[a-z][a-z0-9_]{0,30}", name):
        raise ck.fail("controller.name", f"must be a C identifier [a-z][a-z0-9_]* of at most 31 chars (got {name!r})")
    order = ck.integer("controller.order", c["order"])
    if not 1 <= order <= MAX_ORDER:
        raise ck.fail("controller.order", f"must be in 1..{MAX_ORDER} (got {order})")
    gains = ck.vector("controller.gains", c["gains"], order, " (one per order, r)")
    for i, g in enumerate(gains):
        ck.positive(f"controller.gains[{i}]", g)
    ts = ck.positive("controller.sample_time", ck.number("controller.sample_time", c["sample_time"]))
    dv_form = ck.string("controller.dv_form", c["dv_form"])
    if dv_form not in ("psi", "v0"):
        raise ck.fail("controller.dv_form", f'must be "psi" or "v0" (got {dv_form!r})')
    scheme = ck.choice("controller.scheme", c["scheme"], ("explicit", "implicit"))
    horizon = ck.positive("controller.horizon", ck.number("controller.horizon", c["horizon"]), strict=False)
    iters = ck.integer("controller.solver_iterations", c["solver_iterations"])
    if not 1 <= iters <= 64:
        raise ck.fail("controller.solver_iterations", f"must be in 1..64 (got {iters})")
    controller = ControllerSection(name, order, gains, ts, dv_form, scheme, horizon, iters)

    rb_tbl = ck.table("rbfnn", data["rbfnn"])
    enabled = ck.boolean("rbfnn.enabled", rb_tbl.get("enabled", True))
    if not enabled:  # an inactive network needs no shape
        rb_tbl = {"centers": [], "widths": [], "eta": 0.0, **rb_tbl}
    rb = ck.keys("rbfnn", rb_tbl, RbfnnSection, set())
    widths = ck.vector("rbfnn.widths", rb["widths"], None)
    m = len(widths)
    if m < 1 and enabled:
        raise ck.fail("rbfnn.widths", "must have at least one entry")
    for j, w in enumerate(widths):
        ck.positive(f"rbfnn.widths[{j}]", w)
    cen = rb["centers"]
    if not isinstance(cen, list) or len(cen) != m:
        got = len(cen) if isinstance(cen, list) else type(cen).__name__
        raise ck.fail("rbfnn.centers", f"must be an m x r list with m = {m} rows, one per width (got {got})")
    centers = tuple(ck.vector(f"rbfnn.centers[{j}]", row, order, " (r columns)") for j, row in enumerate(cen))
    eta = ck.positive("rbfnn.eta", ck.number("rbfnn.eta", rb["eta"]), strict=False)
    wl = ck.positive("rbfnn.weight_limit", ck.number("rbfnn.weight_limit", rb["weight_limit"]))
    pl = ck.positive("rbfnn.psi_limit", ck.number("rbfnn.psi_limit", rb["psi_limit"]))
    clip = ck.positive("rbfnn.sigma_clip", ck.number("rbfnn.sigma_clip", rb["sigma_clip"]))
    scales = ck.vector("rbfnn.scales", rb["scales"], None)
    if scales and len(scales) != order:
        raise ck.fail("rbfnn.scales", f"must have {order} entries (one per order, r) or none (got {len(scales)})")
    for i, x in enumerate(scales):
        ck.positive(f"rbfnn.scales[{i}]", x)
    leak = ck.positive("rbfnn.leak", ck.number("rbfnn.leak", rb["leak"]), strict=False)
    signal = ck.choice("rbfnn.signal", rb["signal"], ("sw", "psi"))
    rbfnn = RbfnnSection(centers, widths, eta, wl, pl, clip, enabled, scales, leak, signal)

    region3 = "region3" in data
    if region3 and "fowt" in data:
        raise ck.fail("fowt", "a spec has either [fowt] (the paper's adapter) or [region3] (the region-3 design)")
    for sec in ("differentiator", "schedule", "filters", "actuator"):
        if sec in data and not region3:
            raise ck.fail(sec, "belongs to a region-3 controller (a [region3] section)")
    filters = _parse_filters(ck, ck.table("filters", data["filters"])) if region3 and "filters" in data else None
    speed_input = "generator_speed" if filters is not None and filters.speed == "generator" else "rotor_speed"
    io = _parse_io(ck, ck.table("io", data["io"]), order, "fowt" in data or region3, speed_input)

    fowt = None
    if "fowt" in data:
        fowt = _parse_fowt(ck, ck.table("fowt", data["fowt"]), order)
    extra: dict[str, Any] = {}
    if region3:
        for sec in ("differentiator", "schedule", "filters"):
            if sec not in data:
                raise ck.fail(sec, "missing section (a region-3 controller needs it)")
        if order not in (2, 3):
            raise ck.fail("controller.order", f"must be 2 or 3 for a region-3 controller (got {order}): the chain "
                          "input is the pitch rate (2) or acceleration (3)")
        extra["region3"] = _parse_region3(ck, ck.table("region3", data["region3"]))
        extra["differentiator"] = _parse_diff(ck, ck.table("differentiator", data["differentiator"]), order)
        extra["schedule"] = _parse_schedule(ck, ck.table("schedule", data["schedule"]))
        extra["filters"] = filters
        extra["actuator"] = _parse_actuator(ck, ck.table("actuator", data.get("actuator", {})))
    elif scheme == "implicit" and "fowt" in data:
        raise ck.fail("controller.scheme", "the [fowt] adapter is the paper's explicit law; the implicit "
                      "scheme needs a region-3 controller ([region3])")
    return Spec(controller, rbfnn, io, fowt, source, **extra)


#: the inputs of each kind of controller, in record order (the op list reads them by name)
FOWT_INPUTS = ("rotor_speed", "platform_pitch_rate", "blade_pitch")
FOWT_OUTPUTS = ("pitch_cmd",)


def _parse_signal(ck: _Checker, key: str, row: Any, role: str) -> IoSignal:
    tbl = ck.table(key, row)
    host = "measurement" if role == "input" else "command"
    allowed = {"name", "unit", "min", "max", "description", "frac", "signal", host}
    if role == "input":
        allowed |= {"margin", "hold"}
    for k in tbl:
        if k not in allowed:
            raise ck.fail(f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    for k in ("name", "unit", "min", "max", "description"):
        if k not in tbl:
            raise ck.fail(f"{key}.{k}", "missing key")
    name = ck.string(f"{key}.name", tbl["name"])
    if not re.fullmatch(r"[a-z][a-z0-9_]{0,30}", name):
        raise ck.fail(f"{key}.name", f"must be a C identifier [a-z][a-z0-9_]* (got {name!r})")
    lo, hi = ck.number(f"{key}.min", tbl["min"]), ck.number(f"{key}.max", tbl["max"])
    if not lo < hi:
        raise ck.fail(f"{key}.min", f"must be < {key}.max (got {lo} >= {hi})")
    frac = None
    if "frac" in tbl:
        frac = ck.integer(f"{key}.frac", tbl["frac"])
        if not -8 <= frac <= 46:
            raise ck.fail(f"{key}.frac", f"must be in -8..46 (got {frac})")
        if max(abs(lo), abs(hi)) * 2.0**frac >= 2.0**31:
            raise ck.fail(f"{key}.frac", f"{frac} fraction bits do not hold [{lo}, {hi}] in int32")
    signal = None
    if "signal" in tbl:
        signal = ck.string(f"{key}.signal", tbl["signal"])
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_][A-Za-z0-9_]*", signal):
            raise ck.fail(f"{key}.signal", f'must be "MESSAGE.SIGNAL" (got {signal!r})')
    hv = ck.string(f"{key}.{host}", tbl[host]) if host in tbl else None
    margin = hold = None
    if "margin" in tbl:
        margin = ck.positive(f"{key}.margin", ck.number(f"{key}.margin", tbl["margin"]), strict=False)
    if "hold" in tbl:
        hold = ck.number(f"{key}.hold", tbl["hold"])
        if not lo <= hold <= hi:
            raise ck.fail(f"{key}.hold", f"must lie in [{lo}, {hi}] (got {hold})")
    return IoSignal(name, ck.string(f"{key}.unit", tbl["unit"]), lo, hi,
                    ck.string(f"{key}.description", tbl["description"]), frac,
                    hv if role == "input" else None, hv if role == "output" else None, signal, margin, hold)


def _parse_io(ck: _Checker, tbl: dict[str, Any], order: int, fowt: bool, speed: str = "rotor_speed") -> IoSection:
    for k in tbl:
        if k not in ("input", "output", "fault_after"):
            raise ck.fail(f"io.{k}", "unknown key (allowed: input, output, fault_after)")
    fault_after = ck.integer("io.fault_after", tbl.get("fault_after", 10))
    if not 1 <= fault_after <= 100000:
        raise ck.fail("io.fault_after", f"must be in 1..100000 (got {fault_after})")
    rows: dict[str, tuple[IoSignal, ...]] = {}
    for role in ("input", "output"):
        lst = tbl.get(role, [])
        if not isinstance(lst, list):
            raise ck.fail(f"io.{role}", "must be an array of tables ([[io.%s]])" % role)
        rows[role] = tuple(_parse_signal(ck, f"io.{role}[{i}]", r, role) for i, r in enumerate(lst))
    want = (speed, *FOWT_INPUTS[1:]) if fowt else tuple(f"sigma{i}" for i in range(1, order + 1))
    got = tuple(s.name for s in rows["input"])
    if got != want:
        raise ck.fail("io.input", f"must declare the inputs {', '.join(want)} in this order (got {', '.join(got) or 'none'})")
    names = [s.name for s in rows["output"]]
    allowed_out = FOWT_OUTPUTS if fowt else ("u", "u0", "unn", "psi_r", "sw")
    for i, n in enumerate(names):
        if n not in allowed_out:
            raise ck.fail(f"io.output[{i}].name", f"must be one of the controller's outputs {', '.join(allowed_out)} (got {n!r})")
        if names.index(n) != i:
            raise ck.fail(f"io.output[{i}].name", f"{n!r} is declared twice")
    return IoSection(rows["input"], rows["output"], fault_after)


def _parse_fowt(ck: _Checker, tbl: dict[str, Any], order: int) -> FowtSection:
    f = ck.keys("fowt", tbl, FowtSection, set())
    if order != 3:
        raise ck.fail("controller.order", f"must be 3 when a [fowt] section is present (got {order})")
    num = {k: ck.number(f"fowt.{k}", f[k]) for k in (
        "rated_rotor_speed", "k_y", "input_gain", "diff_lipschitz", "actuator_freq", "sigma_gain", "time_scale",
        "actuator_damping", "pitch_min", "pitch_max", "pitch_rate_max")}
    for k in ("rated_rotor_speed", "diff_lipschitz", "actuator_freq", "actuator_damping",
              "pitch_rate_max", "sigma_gain", "time_scale"):
        ck.positive(f"fowt.{k}", num[k])
    ck.positive("fowt.k_y", num["k_y"], strict=False)
    if num["input_gain"] == 0:
        raise ck.fail("fowt.input_gain", "must be non-zero (it is divided by)")
    if not num["pitch_min"] < num["pitch_max"]:
        raise ck.fail("fowt.pitch_min", "must be < fowt.pitch_max")
    lam = ck.vector("fowt.diff_lambda", f["diff_lambda"], 3)
    for i, x in enumerate(lam):
        ck.positive(f"fowt.diff_lambda[{i}]", x)
    emax = ck.vector("fowt.estimate_max", f["estimate_max"], 3)
    for i, x in enumerate(emax):
        ck.positive(f"fowt.estimate_max[{i}]", x)
    return FowtSection(diff_lambda=lam, estimate_max=emax, **num)


def _parse_region3(ck: _Checker, tbl: dict[str, Any]) -> Region3Section:
    f = ck.keys("region3", tbl, Region3Section, set())
    num = {k: ck.number(f"region3.{k}", f[k]) for k in (
        "rated_rotor_speed", "sigma_gain", "time_scale", "pitch_min", "pitch_max", "rate_max", "accel_max")}
    for k in ("rated_rotor_speed", "sigma_gain", "time_scale", "rate_max"):
        ck.positive(f"region3.{k}", num[k])
    ck.positive("region3.accel_max", num["accel_max"], strict=False)
    if not num["pitch_min"] < num["pitch_max"]:
        raise ck.fail("region3.pitch_min", "must be < region3.pitch_max")
    return Region3Section(**num)


def _parse_diff(ck: _Checker, tbl: dict[str, Any], order: int) -> DifferentiatorSection:
    f = ck.keys("differentiator", tbl, DifferentiatorSection, set())
    scheme = ck.choice("differentiator.scheme", f["scheme"], ("explicit", "implicit"))
    lip = ck.positive("differentiator.lipschitz", ck.number("differentiator.lipschitz", f["lipschitz"]))
    kappa = ck.vector("differentiator.kappa", f["kappa"], order, " (one per order, r)")
    for i, x in enumerate(kappa):
        ck.positive(f"differentiator.kappa[{i}]", x)
    emax = ck.vector("differentiator.estimate_max", f["estimate_max"], order, " (one per order, r)")
    for i, x in enumerate(emax):
        ck.positive(f"differentiator.estimate_max[{i}]", x)
    steps = ck.integer("differentiator.newton_steps", f["newton_steps"])
    if not 1 <= steps <= 16:
        raise ck.fail("differentiator.newton_steps", f"must be in 1..16 (got {steps})")
    return DifferentiatorSection(scheme, lip, kappa, emax, steps)


def _parse_schedule(ck: _Checker, tbl: dict[str, Any]) -> ScheduleSection:
    f = ck.keys("schedule", tbl, ScheduleSection, set())
    grid = ck.vector("schedule.grid", f["grid"], 2, " (first node, step)")
    step = grid[1]
    if not (step > 0 and math.frexp(step)[0] == 0.5):
        raise ck.fail("schedule.grid[1]", f"the step must be a power of two (fixed point indexes with a shift; got {step!r})")
    table = ck.vector("schedule.input_gain", f["input_gain"], None)
    if len(table) < 2:
        raise ck.fail("schedule.input_gain", f"must have at least 2 entries (got {len(table)})")
    for i, g in enumerate(table):
        if not g < 0:
            raise ck.fail(f"schedule.input_gain[{i}]", f"must be < 0 (pitching to feather slows the rotor; got {g!r})")
    gmin = ck.positive("schedule.gain_min", ck.number("schedule.gain_min", f["gain_min"]))
    return ScheduleSection(grid, table, gmin)


def _parse_filters(ck: _Checker, tbl: dict[str, Any]) -> FiltersSection:
    f = ck.keys("filters", tbl, FiltersSection, set())
    speed = ck.choice("filters.speed", f["speed"], ("rotor", "generator"))
    order = ck.integer("filters.lowpass_order", f["lowpass_order"])
    if order not in (0, 1, 2):
        raise ck.fail("filters.lowpass_order", f"must be 0, 1 or 2 (got {order})")
    num = {k: ck.number(f"filters.{k}", f[k]) for k in (
        "gear_ratio", "lowpass_freq", "lowpass_damping", "notch_freq", "notch_beta_num", "notch_beta_den", "k_y")}
    for k in ("gear_ratio", "lowpass_freq", "lowpass_damping", "notch_beta_den"):
        ck.positive(f"filters.{k}", num[k])
    for k in ("notch_freq", "notch_beta_num", "k_y"):
        ck.positive(f"filters.{k}", num[k], strict=False)
    if num["notch_beta_num"] > num["notch_beta_den"]:
        raise ck.fail("filters.notch_beta_num", "must be <= filters.notch_beta_den (a notch attenuates)")
    return FiltersSection(speed=speed, lowpass_order=order, **num)


def _parse_actuator(ck: _Checker, tbl: dict[str, Any]) -> ActuatorSection:
    f = ck.keys("actuator", tbl, ActuatorSection, set())
    stage = ck.choice("actuator.stage", f["stage"], ("none", "second_order"))
    w0 = ck.positive("actuator.w0", ck.number("actuator.w0", f["w0"]))
    xi = ck.positive("actuator.xi", ck.number("actuator.xi", f["xi"]))
    return ActuatorSection(stage, w0, xi)


def load(path: str | Path) -> Spec:
    """Read and validate a spec file; every problem is a one-line :class:`SpecError`."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as e:
        raise SpecError(f"{p}: cannot read spec ({e.strerror})") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise SpecError(f"{p}: not valid TOML ({e})") from None
    return parse(data, p.name)


def shipped_spec(name: str) -> Path:
    """Path of a spec shipped in codegen/specs/."""
    from importlib.resources import files

    return Path(str(files("codegen") / "specs" / name))


def field_docs(section_cls: type) -> dict[str, FieldDoc]:
    return {f.name: f.metadata["doc"] for f in fields(section_cls)}
