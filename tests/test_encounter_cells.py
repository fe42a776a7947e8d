"""The run-time warnings' stored benchmark cells are the docs' standard tables, cell for cell."""

import re
from pathlib import Path

import pytest

from losavoid.encounter_check import BENCHMARK_CELLS

DOCS = Path(__file__).parents[1] / "docs" / "compare"
TABLES = ("standard.md", "standard-variants.md")  # docs/make_compare.py standard(-variants)


def _rates(text: str, title: str) -> dict[tuple[str, str, float], tuple[int, str]]:
    """``{(method, encounter, ratio): (n, rate as printed)}`` of the table under ``title``."""
    lines = text[text.index(title) :].splitlines()[2:]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        encounter, ratio = cells[0].split(" @ ")
        for method, value in zip(header[2:], cells[2:], strict=True):
            out[(method, encounter, float(ratio))] = (int(cells[1]), value.split(" ")[0])
    return out


@pytest.fixture(scope="module")
def tables():
    violation, contact = {}, {}
    for name in TABLES:
        text = (DOCS / name).read_text()
        assert "Suite `standard`" in text, name
        violation |= _rates(text, "Safety-distance violation rate")
        violation |= _rates(text, "Escape test")  # the pursuer cells (violation only)
        contact |= _rates(text, "Contact rate")
    return violation, contact


def test_every_stored_cell_is_the_standard_tables_count(tables):
    violation, contact = tables
    for method, encounters in BENCHMARK_CELLS.items():
        for encounter, cells in encounters.items():
            for ratio, n, lost, touched in cells:
                key = (method, encounter, ratio)
                assert key in violation, key
                assert violation[key] == (n, f"{lost / n:.3f}"), (key, lost)
                if encounter != "pursuer":  # the escape test's table has no contact column
                    assert contact[key] == (n, f"{touched / n:.3f}"), (key, touched)


def test_every_cell_of_the_tables_is_stored_for_the_los_laws(tables):
    violation, _ = tables
    stored = {
        (m, e, r)
        for m, encounters in BENCHMARK_CELLS.items()
        for e, cells in encounters.items()
        for r, *_ in cells
    }
    los_laws = {k for k in violation if re.fullmatch(r"los(-\w+)?", k[0])}
    assert los_laws and los_laws == stored
