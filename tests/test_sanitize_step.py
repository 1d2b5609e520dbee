"""The generated FOWT step under ASan + UBSan with 1 % bad samples (tests/fuzz/sanitize.py; the
issue-12 run is 10^6 steps per format, here 10^5): no sanitizer report in any format; the
fixed-point state stays finite and in its declared ranges whatever the samples; the float state
does with every finite bad sample (huge, out of range, the type's extremes). With NaN and Inf
samples the float state stays finite only once the step validates its inputs (issue 12 item 1):
until the header defines FOWT_HOSMC_FLAG_IN_BAD that case is a skip that prints its count."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.fuzz import run as fuzz
from tests.fuzz import sanitize

STEPS = 100_000


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which(fuzz.CC) is None:
        pytest.skip(f"{fuzz.CC} not installed (make setup installs it)")
    return tmp_path_factory.mktemp("sanitize")


@pytest.mark.parametrize("fmt", sanitize.FORMATS)
def test_finite_bad_samples_keep_the_state_finite_and_in_range(fmt: str, out: Path) -> None:
    r = sanitize.run(fmt, STEPS, 10, 1, out, finite=True)
    assert not r["sanitizer_finding"], r
    assert r["bad_samples"] > STEPS // 200  # about 1 %
    assert r["state_nonfinite_steps"] == r["state_out_of_range_steps"] == r["output_bad_steps"] == 0, r


@pytest.mark.parametrize("fmt", sanitize.FORMATS)
def test_any_bad_sample(fmt: str, out: Path) -> None:
    r = sanitize.run(fmt, STEPS, 10, 1, out)
    assert not r["sanitizer_finding"], r
    validates = fmt == "q" or "FOWT_HOSMC_FLAG_IN_BAD" in (fuzz.GEN / "fowt_r2_implicit" / "fowt_hosmc.h").read_text()
    if not validates:
        assert r["state_nonfinite_steps"] > 0  # the poisoning this case waits for the fix of
        pytest.skip(f"{fmt}: the generated step has no input validation yet (issue 12 item 1): the state was "
                    f"non-finite after {r['state_nonfinite_steps']} of {STEPS} steps (first at step "
                    f"{r['first_nonfinite_step']}); this case asserts 0 once FOWT_HOSMC_FLAG_IN_BAD exists")
    assert r["state_nonfinite_steps"] == r["state_out_of_range_steps"] == r["output_bad_steps"] == 0, r
