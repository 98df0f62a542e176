"""Read a motion take (GMS or CSV) and plot its markers' paths over the
prints they left.

    python examples/python/gms_paths.py [TAKE] [--small] [--out paths.png]

Without TAKE it plays the repository's data/two-markers.gms: the two
markers of data/two-markers.csv sent by `phyxel send --udp` and recorded by
`phyxel record` (what the app's "Record markers" writes too).
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import phyxel

here = pathlib.Path(__file__).resolve().parents[2]
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("take", nargs="?", default=str(here / "data" / "two-markers.gms"))
ap.add_argument("--small", action="store_true", help="a quick run (CI)")
ap.add_argument("--out", default="paths.png")
a = ap.parse_args()

sim = phyxel.Simulation(phyxel.Model.preset("loose-soil-tracks"), backend="cpu")
sim.add_source("file", a.take)  # played at the simulation's time
seconds = 0.5 if a.small else 3.0
track = {}
while sim.time < seconds:
    sim.step(20)
    for mid, x, y, _ in sim.markers:
        track.setdefault(int(mid), []).append((x, y))

fig, ax = plt.subplots(figsize=(6, 6))
w, h = sim.grid
ext = sim.model.check()["pitch"][0] * w
ax.imshow(sim.deformation, origin="lower", cmap="bone", extent=[0, ext, 0, ext * h / w])
for mid, pts in sorted(track.items()):
    p = np.array(pts)
    ax.plot(p[:, 0], p[:, 1], lw=1.5, label=f"marker {mid}")
ax.legend()
ax.set_title(f"{pathlib.Path(a.take).name}: {len(track)} markers over {sim.time:.1f} s")
fig.savefig(a.out, dpi=100, bbox_inches="tight")
print(f"wrote {a.out}")
