"""Redraw docs/compare.md's tables and pictures: `.venv/bin/python docs/make_compare.py`.

Runs (or resumes) `losavoid compare --suite standard --out out/compare-standard`
with every method, copies its two pictures into docs/img/ and writes its
tables between the markers in docs/compare.md.
"""

import shutil
from pathlib import Path

from losavoid.experiments.compare import run_compare, table_markdown
from losavoid.experiments.compare_command import DEFAULT_METHODS

here = Path(__file__).parent
out = here.parent / "out" / "compare-standard"
res = run_compare("standard", DEFAULT_METHODS.split(","), out, progress=True)
res = res[res.method.isin(DEFAULT_METHODS.split(","))]
for src, dst in (
    ("collision-vs-speed-ratio.png", "compare-speed-ratio.png"),
    ("collision-by-encounter.png", "compare-encounter.png"),
):
    shutil.copyfile(out / src, here / "img" / dst)
note = here / "compare.md"
text = note.read_text()
begin, end = "<!-- tables:begin -->", "<!-- tables:end -->"
head, rest = text.split(begin, 1)
_, tail = rest.split(end, 1)
note.write_text(f"{head}{begin}\n{table_markdown(res)}{end}{tail}")
print(f"wrote {note} and docs/img/compare-*.png")
