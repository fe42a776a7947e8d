"""`make bench`: run every bench/bench_*.py in turn; each prints its own figures."""

import subprocess
import sys
import time
from pathlib import Path

here = Path(__file__).parent
failed = []
for script in sorted(here.glob("bench_*.py")):
    print(f"\n=== {script.name} ===", flush=True)
    t0 = time.perf_counter()
    code = subprocess.call([sys.executable, str(script)])
    print(f"--- {script.name}: {time.perf_counter() - t0:.1f} s, exit {code}", flush=True)
    if code:
        failed.append(script.name)
if failed:
    sys.exit(f"benchmarks failed: {', '.join(failed)}")
