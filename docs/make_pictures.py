"""Redraw the pictures the docs show: `.venv/bin/python docs/make_pictures.py`."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario
from losavoid.viz.plots import plot_run

out = Path(__file__).parent / "img"
out.mkdir(exist_ok=True)
for name in ("thesis-1", "thesis-2", "thesis-3", "thesis-4"):
    sc = load_scenario(name)
    run = run_scenario(sc)
    fig = plot_run(run.trajectory, sc, run.summary)
    fig.savefig(out / f"{name}.png", dpi=70)
    plt.close(fig)
    print(f"wrote {out / name}.png")

# the scenario docs/scenarios.md measures the follower's turn-rate bound b on
example = Path(__file__).parents[1] / "examples" / "first-hour-l-path.yaml"
sc = load_scenario(example)
run = run_scenario(sc)
fig = plot_run(run.trajectory, sc, run.summary)
fig.savefig(out / "first-hour.png", dpi=70)
plt.close(fig)
print(f"wrote {out / 'first-hour.png'}")
