"""Issue 12 item 1, the property: for any sequence of inputs, NaN, Inf, huge values, values just
beyond or inside the margin and (q) raw integer extremes included, the generated step keeps its
state finite and inside its declared ranges, flags exactly the samples it must, and once the inputs
are normal again it re-joins: exactly the run it was promised to be, and the clean run within a
stated number of samples where the law's memory of the inputs is not an integrator (REJOIN).

Per spec and format, hypothesis draws batches of BATCH sequences (tests/property/sequences.py: a
clean operating-region trajectory with bursts of bad samples; one to four sequences drawn field by
field, the rest by numpy from a seed hypothesis draws, as hypothesis costs about 2 ms a sequence
here); each batch runs through the generated C
in one native call per variant (tests/property/batch.c, compiled with the project's flags):
the sequence with its bursts ("bad"), the same with each invalid sample replaced by the last valid
one ("held"), and without the bursts ("clean"). Checked at every sample of every sequence:

1. the state: every member finite and inside the range the spec JSON declares (q: raw 2^-frac);
   the outputs: finite and inside the ranges of the range analysis (the q fields', which hold for
   every format);
2. the flags: IN_BAD exactly where an input is invalid, IN_CLAMP exactly where a valid input lies
   outside its range, IN_FAULT exactly from the fault_after-th consecutive invalid sample on (the
   rule restated from the spec in sequences.classify, not read from the C); "held" has neither
   IN_BAD nor IN_FAULT;
3. (a) the contract, exact: "bad" equals "held" bit for bit in every output and state member, the
   input flags and the bad-sample counter aside;
4. (b) the outputs in REJOIN re-join "clean" within its number of samples after the last bad
   sample, to its tolerance, for bursts of invalid samples no longer than fault_after after a valid
   first sample.

And the Python reference gives the same bits as the C on the first REFERENCE_SEQUENCES sequences
of each format.

Count: HOSMC_PROP_SEQUENCES sequences per spec and format (default 2000: `make test`);
`make test-property` runs 10^5 (issue 12's figure). Each test asserts that it ran that many.
Hypothesis is derandomized and writes no database: a run is repeatable.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings

from codegen.controller import DEFAULT_FOWT_SPEC, Controller, shipped
from tests.property import sequences as S
from tests.property.native_batch import BatchStep

SEQUENCES = int(os.environ.get("HOSMC_PROP_SEQUENCES", "2000"))
BATCH = 500  #: sequences per hypothesis example (one native call per variant)
#: of those, run through the Python reference too (vectorised over lanes; about 14 s per 1000)
REFERENCE_SEQUENCES = int(os.environ.get("HOSMC_PROP_REFERENCE", "500"))
FORMATS = ("f64", "f32", "q")
#: the default law, the paper's law (RBFNN weights: an integrator of the history), one chain
SPECS = (DEFAULT_FOWT_SPEC, "fowt_r3.toml", "chain_r3_stable.toml")
IN_FLAGS = ("IN_BAD", "IN_CLAMP", "IN_FAULT")

# (b), the re-join with the clean run: per spec, (samples after the last bad one, {output: tolerance}),
# for bursts of invalid samples no longer than fault_after, the first sample valid (a burst of valid
# samples, clamped or not, is data the law must use: nothing to re-join from).
# - The default law: its speed path (the low-pass, the error, the differentiator, the switching
#   argument) sees the inputs only, so once they are clean it forgets the burst, exponentially (the
#   4 rad/s low-pass: 100 samples are four of its time constants). Measured (make test-property,
#   10^5 sequences per format, about 22 000 of them with such bursts; the test prints it per N), the
#   largest difference N samples after the last bad sample, the largest of f64 / f32 / q:
#              N = 0    25     50     100     150
#     e, sigma1    0.079  0.079  0.053  0.0036  0.0031   [rpm; chain units, c = 1/rpm]
#     sigma2       0.53   0.29   0.29   0.093   0.093
#     sw           0.55   0.38   0.38   0.094   0.094
#   The tolerance at N = 100 is twice the measured value, rounded up to one significant digit.
# - The paper's law: e has no filter, so it re-joins at the first clean sample, exactly; its
#   differentiator (fixed Lipschitz constant, order 2) still differs by ~0.5 (sigma_1) 150 samples on,
#   and the RBFNN weights integrate a different history: they never re-join; their difference is
#   bounded by the declared weight range, which check 1 holds.
# - The chain law: sw and u0 are functions of the current inputs, exact at the first clean sample;
#   the weights, as in the paper's law.
# The pitch path (u, rho, beta_ref, pitch_cmd) of the FOWT laws does not re-join in this open-loop
# test: the pitch reference integrates the law's rate and only the plant's feedback pulls two pitch
# histories together (a closed-loop property); the contract (a) holds it exactly.
REJOIN: dict[str, tuple[int, dict[str, float]]] = {
    DEFAULT_FOWT_SPEC: (100, {"e": 0.01, "sigma1": 0.01, "sigma2": 0.2, "sw": 0.2}),
    "fowt_r3.toml": (0, {"e": 0.0}),
    "chain_r3_stable.toml": (0, {"sw": 0.0, "u0": 0.0}),
}
REJOIN_MEASURED = (0, 25, 50, 100, 150)  #: samples after the burst at which the differences are printed

RUN: dict[tuple[str, str], int] = {}  # sequences checked per (spec, fmt): the count is asserted


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("prop")


def _struct(bs: BatchStep, raw: np.ndarray) -> np.ndarray:
    x = np.empty(raw.shape[:2], bs.in_dtype)
    for i, name in enumerate(bs.in_dtype.names or ()):
        x[name] = raw[..., i]
    return x


def _bits(a: np.ndarray) -> np.ndarray:
    """Raw bits of a numeric field, for bit-for-bit comparison (NaN == NaN of the same bits)."""
    return a.view(f"u{a.dtype.itemsize}")


def _value(ctrl: Controller, fmt: str, rec: np.ndarray, name: str) -> np.ndarray:
    x = rec[name].astype(np.float64)
    if fmt != "q":
        return x
    frac = {str(f["name"]): int(f["frac_bits"]) for f in ctrl.fields(fmt) if "frac_bits" in f}
    return np.ldexp(x, -frac[name])


def _seq_where(mask: np.ndarray) -> str:
    n, k = np.argwhere(mask)[0][:2]
    return f"sequence {n} of the batch, sample {k}"


def check_batch(ctrl: Controller, fmt: str, bs: BatchStep, seqs: list[S.Sequence],
                reference: bool) -> dict[str, Any]:
    """Every check of the module docstring on one batch; the re-join differences it measured."""
    bad, clean = S.raw_inputs(ctrl, fmt, seqs)
    invalid, clamped = S.classify(ctrl, fmt, bad)
    held = S.held(ctrl, fmt, bad, invalid)
    ob, sb = bs.run(_struct(bs, bad))
    oh, sh = bs.run(_struct(bs, held))
    prog = ctrl.program
    bit = {n: np.uint32(1 << prog.flag_bit(n)) for n in IN_FLAGS}

    # 1. state and outputs finite and in their declared ranges, at every sample
    for f in ctrl.fields(fmt):
        if f["role"] == "state":
            lo, hi = f["range"]
            v = _value(ctrl, fmt, sb, f["name"])
            ok = np.isfinite(v) & (v >= lo) & (v <= hi)
            assert ok.all(), (f"{ctrl.name} {fmt}: state {f['name']} = {v[~ok][0]!r} outside [{lo}, {hi}] "
                              f"at {_seq_where(~ok)}: {seqs[np.argwhere(~ok)[0][0]]}")
    for f in ctrl.fields("q"):
        if f["role"] == "output" and f.get("range"):
            lo, hi = f["range"]
            v = _value(ctrl, fmt, ob, f["name"])
            ok = np.isfinite(v) & (v >= lo) & (v <= hi)
            assert ok.all(), (f"{ctrl.name} {fmt}: output {f['name']} = {v[~ok][0]!r} outside [{lo}, {hi}] "
                              f"at {_seq_where(~ok)}: {seqs[np.argwhere(~ok)[0][0]]}")

    # 2. the input flags, exactly where the rule says
    any_bad = np.asarray(invalid.any(axis=2))
    run = np.zeros(any_bad.shape, np.int64)  # consecutive samples with an invalid input
    for k in range(any_bad.shape[1]):
        run[:, k] = np.where(any_bad[:, k], (run[:, k - 1] if k else 0) + 1, 0)
    want = {"IN_BAD": any_bad, "IN_CLAMP": clamped.any(axis=2), "IN_FAULT": run >= ctrl.spec.io.fault_after}
    for name, w in want.items():
        got = (ob["flags"] & bit[name]) != 0
        assert np.array_equal(got, w), (f"{ctrl.name} {fmt}: flag {name} is {bool(got[got != w][0])} at "
                                        f"{_seq_where(got != w)}: {seqs[np.argwhere(got != w)[0][0]]}")
        if name != "IN_CLAMP":
            assert not ((oh["flags"] & bit[name]) != 0).any(), f"{ctrl.name} {fmt}: {name} in the held run"

    # 3. (a) bad == held, bit for bit, the input flags and the counter aside
    in_mask = np.uint32(sum(int(b) for b in bit.values()))
    for name in bs.out_dtype.names or ():
        a, h = _bits(ob[name]), _bits(oh[name])
        if name == "flags":
            a, h = a & ~in_mask, h & ~in_mask
        assert np.array_equal(a, h), (f"{ctrl.name} {fmt}: output {name} differs from the held run at "
                                      f"{_seq_where(a != h)}: {seqs[np.argwhere(a != h)[0][0]]}")
    for name in bs.st_dtype.names or ():
        if name == "bad_count":
            continue
        a, h = _bits(sb[name]), _bits(sh[name])
        assert np.array_equal(a, h), (f"{ctrl.name} {fmt}: state {name} differs from the held run at "
                                      f"{_seq_where(a != h)}: {seqs[np.argwhere(a != h)[0][0]]}")

    # the reference, bit for bit with the C (first REFERENCE_SEQUENCES of the format)
    if reference:
        ref = ctrl.reference(fmt)
        params, state = ref.default_params(), ref.init_state(len(seqs))
        dt = {"f64": np.float64, "f32": np.float32, "q": np.int64}[fmt]
        names = [v.name for v in prog.inputs]
        for k in range(S.LENGTH):
            o, state = ref.step(params, state, {n: bad[:, k, i].astype(dt) for i, n in enumerate(names)})
            for name in bs.out_dtype.names or ():
                c = ob[name][:, k]
                r = np.asarray(o[name]).astype(c.dtype)
                assert np.array_equal(_bits(c), _bits(r)), (
                    f"{ctrl.name} {fmt}: reference output {name} differs from the C at sample {k} of sequence "
                    f"{int(np.argmax(_bits(c) != _bits(r)))}")
            for name in bs.st_dtype.names or ():
                c = sb[name][:, k]
                r = np.asarray(state[name]).astype(c.dtype)
                assert np.array_equal(_bits(c), _bits(r)), (
                    f"{ctrl.name} {fmt}: reference state {name} differs from the C at sample {k} of sequence "
                    f"{int(np.argmax(_bits(c) != _bits(r)))}")

    # 4. (b) the re-join with the clean run: measured for every law, asserted on the default law
    oc, _ = bs.run(_struct(bs, clean))
    ends = np.array([max((b.start + b.length for b in s.bursts), default=0) for s in seqs])
    longest = np.array([max((b.length for b in s.bursts), default=0) for s in seqs])
    # a burst of valid samples is data, not damage: (b) is stated for bursts whose samples are all invalid
    injected = np.zeros(invalid.shape, bool)  # per sample and input: a burst wrote it
    for n, s in enumerate(seqs):
        for b in s.bursts:
            for i in range(invalid.shape[2]):
                if b.inputs >> i & 1:
                    injected[n, b.start:b.start + b.length, i] = True
    only_invalid = ~(injected & ~invalid).any(axis=(1, 2))
    samples = np.arange(S.LENGTH)
    # and after the first sample: an invalid first sample is replaced by the row's hold (no sample to
    # hold yet), from which the filters start (the default law's speed from 0 rpm: a step of the
    # rated speed when the data arrives, a start-up transient rather than a re-join)
    short = only_invalid & (longest <= ctrl.spec.io.fault_after) & ~any_bad[:, 0]
    diff: dict[tuple[str, int], float] = {}  # (output, samples after the burst) -> largest difference
    n_after, tol = REJOIN[next(k for k in REJOIN if ctrl.spec.source.endswith(k))]
    for name in tol:
        d = np.abs(_value(ctrl, fmt, ob, name) - _value(ctrl, fmt, oc, name))
        for m in REJOIN_MEASURED:
            sel = (samples[None, :] >= (ends + m)[:, None]) & short[:, None]
            diff[(name, m)] = float(d[sel].max()) if sel.any() else 0.0
        worse = (samples[None, :] >= (ends + n_after)[:, None]) & short[:, None] & (d > tol[name])
        assert not worse.any(), (
            f"{ctrl.name} {fmt}: {name} {d[worse].max():.3g} from the clean run {n_after} samples after a burst of "
            f"<= {ctrl.spec.io.fault_after} invalid samples (tolerance {tol[name]}) at {_seq_where(worse)}: "
            f"{seqs[np.argwhere(worse)[0][0]]}")
    return {"rejoin": diff, "rejoin_sequences": int(short.sum()),
            "flag_samples": {n: int(w.sum()) for n, w in want.items()},
            "kinds": {kd for sq in seqs for b in sq.bursts for kd in b.kinds}}


def _run(spec: str, fmt: str, build_dir: Path) -> None:
    ctrl = shipped(spec)
    for s in ctrl.inputs:  # the q kinds "at the margin" and the rule's restatement need exact thresholds
        if fmt == "q":
            f = S.q_frac(ctrl, s)
            m = ctrl.spec.io.margin(s)
            for t in (s.min, s.max, s.min - m, s.max + m, ctrl.spec.io.hold(s)):
                assert float(np.ldexp(t, f)).is_integer(), f"{spec} {s.name}: {t} is not a multiple of 2^-{f}"
    bs = BatchStep(ctrl, fmt, build_dir)
    worst: dict[tuple[str, int], float] = {}
    n_rejoin = [0]
    flagged = dict.fromkeys(IN_FLAGS, 0)  # samples with each input flag: the run reached every path
    kinds_seen: set[str] = set()
    RUN[(spec, fmt)] = 0

    # no shrink phase: an example is BATCH sequences (about a second), shrinking would rerun hundreds;
    # the failure message names the failing sequence in full and hypothesis prints the example
    @settings(max_examples=max(1, SEQUENCES // BATCH), derandomize=True, database=None, deadline=None,
              phases=[Phase.explicit, Phase.generate], suppress_health_check=[HealthCheck.too_slow,
              HealthCheck.data_too_large], print_blob=True)
    @given(S.batches(len(ctrl.inputs), fmt, BATCH))
    def prop(seqs: list[S.Sequence]) -> None:
        r = check_batch(ctrl, fmt, bs, seqs, reference=RUN[(spec, fmt)] < REFERENCE_SEQUENCES)
        RUN[(spec, fmt)] += len(seqs)
        n_rejoin[0] += r["rejoin_sequences"]
        kinds_seen.update(r["kinds"])
        for name, c in r["flag_samples"].items():
            flagged[name] += c
        for k, v in r["rejoin"].items():
            worst[k] = max(worst.get(k, 0.0), v)

    prop()
    n = RUN[(spec, fmt)]
    print(f"\n{spec} {fmt}: {n} sequences of {S.LENGTH} samples; {n_rejoin[0]} with bursts of <= fault_after "
          "invalid samples only after a valid first one: their largest difference from the clean run N samples after the\n    last bad one:")
    for name in dict.fromkeys(k for k, _ in worst):
        print(f"    {name:8s}" + "  ".join(f"N={m}: {worst[(name, m)]:.3g}" for m in REJOIN_MEASURED))
    print(f"    samples flagged: {flagged}")
    assert n >= SEQUENCES, f"{spec} {fmt}: hypothesis ran {n} sequences, {SEQUENCES} were asked for"
    assert kinds_seen == set(S.kinds(fmt)), f"{spec} {fmt}: kinds never drawn: {set(S.kinds(fmt)) - kinds_seen}"
    assert min(flagged.values()) > 0 and n_rejoin[0] > 0, f"{spec} {fmt}: a path was never reached: {flagged}, {n_rejoin}"


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("spec", SPECS)
def test_any_input_sequence(spec: str, fmt: str, build_dir: Path) -> None:
    _run(spec, fmt, build_dir)
