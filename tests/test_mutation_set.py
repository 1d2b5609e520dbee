"""``make mutate``'s set stays applicable: a change elsewhere that makes a mutation stale fails
here, in ``make test``, not only in the next ``make mutate`` (which runs for minutes).

Each edit's text occurs exactly as often as it says in the current tree, each mutation changes
something and names tests that exist, and the set covers the kinds issue 14 asks for. The
engine's edit step is exercised on a scratch copy, which must leave this checkout untouched.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # tools/ is not installed: the checkout's
from tools import mutate  # noqa: E402
from tools.mutations import MUTATIONS  # noqa: E402

KINDS = {"rounding", "format", "flag", "watchdog", "plant", "gain", "kernel", "exponent", "sign", "crc",
         "alive", "discon"}


def test_the_set_is_large_and_covers_every_kind() -> None:
    assert len(MUTATIONS) >= 24
    assert len({m.name for m in MUTATIONS}) == len(MUTATIONS)
    assert {m.kind for m in MUTATIONS} == KINDS


@pytest.mark.parametrize("m", MUTATIONS, ids=[m.name for m in MUTATIONS])
def test_each_mutation_applies_and_names_existing_tests(m: mutate.Mutation) -> None:
    for e in m.edits:
        text = (ROOT / e.path).read_text()
        assert text.count(e.old) == e.count, f"{m.name}: {e.path} holds {e.old!r} {text.count(e.old)} times"
        assert e.old != e.new
    assert m.tests
    for t in m.tests:
        path, _, name = t.partition("::")
        assert (ROOT / path).is_file(), f"{m.name}: no {path}"
        if name:
            assert re.search(rf"^def {re.escape(name)}\(", (ROOT / path).read_text(), re.M), f"{m.name}: no {t}"
    if any(e.path.startswith(("codegen/", "can_bridge/ecu_template/", "can_bridge/gen_codec", "can_bridge/crc8"))
           for e in m.edits):
        assert m.regen, f"{m.name} mutates a generator: it must regenerate generated_c/ in the copy"


def test_apply_edits_a_copy_and_reports_a_stale_edit(tmp_path: Path) -> None:
    m = next(x for x in MUTATIONS if x.name == "crc_polynomial")
    before = (ROOT / m.edits[0].path).read_text()
    mutate.scratch_copy(tmp_path, [e.path for e in m.edits])
    mutate.apply(m, tmp_path)
    assert (tmp_path / m.edits[0].path).read_text() == before.replace(m.edits[0].old, m.edits[0].new)
    assert (ROOT / m.edits[0].path).read_text() == before
    with pytest.raises(ValueError, match="stale"):
        mutate.apply(m, tmp_path)  # applied already: the old text is gone
