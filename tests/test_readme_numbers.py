"""The README's Table I, seed 1, re-run and held to its regression bands (issue 14, item 3).

The figures and bands live in one place, ``tests/data/readme_numbers.json``, written by
``python -m tools.readme_numbers --update`` from the command it names. Here: the README quotes
that file (each cell is the file's value rounded to the printed digits), and a fresh run of the
command gives every cell of the cheap columns within its band: relative 0.5 % for means, 1 %
for standard deviations and travel (the run is deterministic; the bands absorb platform
rounding only). Generic over the table: every row of the README's Table I and every column of
``tools.readme_numbers.COLUMNS`` is checked. The expensive figures (bench, SIL speed) are held
to theirs by ``make check-numbers``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tools/ is not installed: the checkout's
from tools import readme_numbers as rn  # noqa: E402


def test_the_readme_quotes_the_data_file() -> None:
    problems = rn.check_readme()
    assert not problems, "\n".join(problems)


def test_a_drifted_readme_figure_is_reported() -> None:
    text = rn.README.read_text()
    header, *rows = rn.markdown_table(text, rn.TABLE1_ANCHOR)
    col = header.index(next(iter(rn.COLUMNS)))
    cell = rows[0][col]
    first = cell.split("/")[0].strip()
    drifted = text.replace(f"| {cell} |", f"| {cell.replace(first, first + '9', 1)} |", 1)
    assert drifted != text
    assert any("the README says" in p for p in rn.check_readme(text=drifted))


def test_a_drifted_ratio_in_the_prose_is_reported() -> None:
    text = rn.README.read_text()
    doc = rn.load()
    sentence, (nc, nr, ni), (dc, dr, di) = rn.DERIVED[0]
    quoted = sentence.format(x=doc["table1"]["values"][nc][nr][ni] / doc["table1"]["values"][dc][dr][di])
    assert quoted in text
    assert any("should say" in p for p in rn.check_readme(text=text.replace(quoted, quoted + "7")))


def test_every_table1_row_and_column_is_covered() -> None:
    doc = rn.load()
    header, *rows = rn.markdown_table(rn.README.read_text(), rn.TABLE1_ANCHOR)
    assert set(rn.COLUMNS) <= set(header)
    assert {r[0] for r in rows} == set(rn.ROWS)
    assert set(doc["table1"]["values"]) == set(rn.COLUMNS)
    for col in rn.COLUMNS:
        assert set(doc["table1"]["values"][col]) == set(rn.ROWS), col


@pytest.fixture(scope="module")
def table1(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, list[float]]]:
    return rn.run_table1(Path(tmp_path_factory.mktemp("table1")))


def test_table1_seed1_within_its_bands(table1: dict[str, dict[str, list[float]]]) -> None:
    problems = rn.compare_table1(table1, rn.load())
    assert not problems, "\n".join(problems)
