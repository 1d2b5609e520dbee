"""hosts.tune: a spec change becomes the DISCON input file's parameter overrides (no OpenFAST here)."""

from __future__ import annotations

import pytest

from codegen.controller import DEFAULT_FOWT_SPEC, shipped
from codegen.spec import SpecError
from hosts.tune import overrides


def test_horizon_change_is_the_laws_derived_constants():
    lines = overrides(["controller.horizon=1.8"])  # shipped: 1.5
    got = {k.strip(): float(v) for k, v in (ln.split("=") for ln in lines)}
    h = 1.8 / shipped(DEFAULT_FOWT_SPEC).spec.region3.time_scale
    assert got == pytest.approx({"law_h_pow1": h, "law_h_pow2": h * h, "law_inv_h": 1 / h, "law_t12": h / 2,
                                 "law_h_l1": h, "law_h2_l1_2": h * h}, rel=1e-15)
    names = {p.name for p in shipped(DEFAULT_FOWT_SPEC).program.params}
    assert set(got) <= names  # every key is a parameter the DISCON accepts


def test_no_change_no_override_and_structural_changes_refused():
    assert overrides([]) == []
    with pytest.raises(SpecError, match="op list"):
        overrides(["filters.lowpass_order=1"])
    with pytest.raises(SpecError, match="SECTION.KEY=VALUE"):
        overrides(["controller.nope=1"])
