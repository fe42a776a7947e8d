"""Redraw docs/compare.md's tables and pictures: `.venv/bin/python docs/make_compare.py [NAME...]`.

Runs (or resumes) `losavoid compare` for each comparison below into `out/compare-<name>/`
(heavy: run it under `flock /tmp/losavoid-cpu.lock`), then copies each `table.md` to
`docs/compare/<name>.md` and its per-cell pictures to `docs/img/compare-<name>-*.png`.
docs/compare.md is written by hand from those tables. With names, only those comparisons.
`LOSAVOID_COMPARE_WORKERS=N` runs the chunks on a Dask LocalCluster of N workers.
"""

import os
import shutil
import sys
from pathlib import Path

from losavoid.cli.compare import DEFAULT_METHODS
from losavoid.experiments.compare import run_compare

here = Path(__file__).parent
suites = here / "suites"
STRESS = "los,los-side,los-ttc,orca,cbf,orca-cam,cbf-cam,none"
RUNS = {
    "standard": ("standard", DEFAULT_METHODS),
    "standard-variants": ("standard", "los-ahead,los-near,los-size"),
    "size-larger": (str(suites / "size-larger.yaml"), "los-ttc,none"),
    "size-smaller": (str(suites / "size-smaller.yaml"), "los-ttc,none"),
    "stress-5": (str(suites / "stress-5.yaml"), STRESS),
    "stress-10": (str(suites / "stress-10.yaml"), STRESS),
    "fov-60": (str(suites / "fov-60.yaml"), "los,los-side,los-ttc,orca,cbf,orca-cam,none"),
    "ttc-h4m05": (str(suites / "ttc-h4m05.yaml"), "los-ttc,none"),
    "ttc-h4m05-larger": (str(suites / "ttc-h4m05-larger.yaml"), "los-ttc,none"),
    "ttc-h4m05-stress-5": (str(suites / "ttc-h4m05-stress-5.yaml"), "los-ttc,none"),
}


def main() -> None:
    workers = int(os.environ.get("LOSAVOID_COMPARE_WORKERS", "0")) or None
    (here / "compare").mkdir(exist_ok=True)
    for name in sys.argv[1:] or list(RUNS):
        suite, methods = RUNS[name]
        out = here.parent / "out" / f"compare-{name}"
        run_compare(
            suite, methods.split(","), out, progress=True, workers=workers,
            note=lambda line: print(f"note: {line}"),
        )  # fmt: skip
        shutil.copyfile(out / "table.md", here / "compare" / f"{name}.md")
        for pic in ("cells", "contact"):
            shutil.copyfile(out / f"compare-{pic}.png", here / "img" / f"compare-{name}-{pic}.png")
        print(f"wrote docs/compare/{name}.md and docs/img/compare-{name}-*.png")


if __name__ == "__main__":  # Dask's worker processes import this file
    main()
